"""One fair way to time assemblies, shared by every benchmark that compares times (issue 18 §1).

The rule, used by ``bench_assembly.py``, ``profile_assembly.py``, ``bench_threads.py``,
``bench_solve.py``, ``coupling_study.py`` and ``bench_distributed.py``:

* **local** (scikit-fem's elasticity): :func:`warm_local` — one call discarded (it carries
  one-off start-up costs: imports, form compilation, caches), then the minimum of
  ``LOCAL_CALLS`` (3) calls in the same process;
* **nonlocal**: :func:`jit_warmup` on a tiny mesh first (numba compiles or loads its cache),
  then :func:`best_of` ``NONLOCAL_CALLS`` (2) calls;
* every table row runs in a fresh process (:func:`fresh_runs`: the script runs itself with
  a JSON spec), repeated in ``PROCESSES`` (3) fresh processes; tables print the spread
  (min–max) over them, and a ratio is taken inside each process before the spread.

:data:`CAPTION` says this in words, for the generated pages.  Nothing here imports nlfem
or scikit-fem at module level, so a script can import it before it decides what to run.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field

LOCAL_CALLS = 3
NONLOCAL_CALLS = 2
PROCESSES = 3


def caption(processes: int = PROCESSES, local_calls: int = LOCAL_CALLS,
            nonlocal_calls: int = NONLOCAL_CALLS) -> str:
    """The sentence that says how the times of a table were taken."""
    where = ("one fresh process" if processes == 1 else
             f"{processes} fresh processes; a cell shows the spread over them (min–max; one "
             f"number when they agree to the digits shown), and each ratio is taken within one "
             f"process before the spread")
    return (f"Times are wall-clock seconds. The local (scikit-fem) assembly is timed warm: one "
            f"call discarded, then the minimum of {local_calls} calls in the same process; the "
            f"nonlocal assembly is the best of {nonlocal_calls} calls after a JIT warm-up on a "
            f"tiny mesh. Every row runs in {where}.")


CAPTION = caption()


@dataclass
class Timed:
    """The best of several calls: wall and CPU seconds of the fastest, every call's wall time."""

    wall: float
    cpu: float
    walls: list = field(default_factory=list)
    value: object = None


def measure(fn, calls: int, warmup: int = 0) -> Timed:
    """Call ``fn()`` ``warmup`` times (discarded), then ``calls`` times; keep the fastest.

    The previous result is dropped before each call, so that at most one result (the
    last, returned in ``value``) is alive at a time and memory peaks stay those of one call.
    """
    out = None
    for _ in range(warmup):
        out = None
        out = fn()
    best_w, best_c, walls = float("inf"), float("inf"), []
    for _ in range(max(1, int(calls))):
        out = None
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        w, c = time.perf_counter() - w, time.process_time() - c
        walls.append(w)
        if w < best_w:
            best_w, best_c = w, c
    return Timed(best_w, best_c, walls, out)


def local_assembler(lam, mu):
    """``basis -> K`` of classical elasticity: scikit-fem's ``linear_elasticity`` for constant
    λ, μ, :func:`nlfem.fe.local_stiffness` (same form, coefficient fields) otherwise."""
    if isinstance(lam, (int, float)) and isinstance(mu, (int, float)):
        import skfem
        from skfem.models.elasticity import linear_elasticity
        form = linear_elasticity(float(lam), float(mu))
        return lambda basis: skfem.asm(form, basis)
    from nlfem.fe import local_stiffness
    return lambda basis: local_stiffness(basis, lam, mu)


def warm_local(basis, lam, mu, calls: int = LOCAL_CALLS, assemble=None) -> Timed:
    """The warm local assembly time: one discarded call, then the minimum of ``calls``.

    ``assemble`` (``basis -> K``) replaces the default :func:`local_assembler`.
    """
    fn = assemble or local_assembler(lam, mu)
    return measure(lambda: fn(basis), calls, warmup=1)


def best_of(fn, calls: int = NONLOCAL_CALLS) -> Timed:
    """The best of ``calls`` calls of ``fn()`` (the nonlocal assembly; JIT warmed up before)."""
    return measure(fn, calls, warmup=0)


def jit_warmup(degree: int = 1, quadrature=None, threads=None, lam: float = 1.5,
               mu: float = 1.0, cells: int = 3) -> None:
    """One nonlocal assembly on a ``cells``³ cube, so that no timed call compiles or loads
    numba code (λ ≠ μ: the dilatation kernels too)."""
    import numpy as np
    import skfem
    import nlfem
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    g = np.linspace(0, 1, cells + 1)
    small = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g), skfem.ElementVector(E))
    nlfem.assemble(small, nlfem.LPS(1.5 / cells, lam, mu), quadrature,
                   options=nlfem.Options(threads=threads))


def fresh_runs(script: str, spec: dict, processes: int = PROCESSES, flag: str = "--one",
               env: dict | None = None, cwd=None) -> list:
    """Run ``python script flag JSON(spec)`` in ``processes`` fresh processes, one after the
    other; each must print its result as JSON on its last line.  Returns those dicts, each
    with ``process`` (0, 1, ...) added."""
    out = []
    for k in range(max(1, int(processes))):
        s = dict(spec, process=k)
        res = subprocess.run([sys.executable, script, flag, json.dumps(s)], capture_output=True,
                             text=True, env=None if env is None else dict(os.environ, **env),
                             cwd=cwd)
        if res.returncode != 0:
            raise RuntimeError(f"{script} {flag} {json.dumps(s)} failed:\n{res.stderr[-3000:]}")
        d = json.loads(res.stdout.strip().splitlines()[-1])
        d["process"] = k
        out.append(d)
    return out


def spread(values) -> tuple:
    """(min, max) of the values that are not None; (None, None) when there are none."""
    v = [x for x in values if x is not None]
    return (min(v), max(v)) if v else (None, None)


def fmt_spread(values, fmt: str = "{:.2f}", suffix: str = "") -> str:
    """``"1.20–1.45"`` (min–max), one number when both print alike, ``"–"`` when empty."""
    lo, hi = spread(values)
    if lo is None:
        return "–"
    a, b = fmt.format(lo), fmt.format(hi)
    return a + suffix if a == b else f"{a}–{b}{suffix}"


def combine(runs: list, keys=("t_local", "t_asm"), ratios=(("x_local", "t_asm", "t_local"),)):
    """One row from the runs of one spec in several processes.

    The first run's fields, with every key in ``keys`` replaced by the list of its
    values over the runs (``<key>_runs``) and its minimum (``<key>``); each ratio
    ``(name, num, den)`` taken per run (``<name>_runs``, min in ``<name>``)."""
    row = dict(runs[0])
    for k in keys:
        vals = [r.get(k) for r in runs]
        row[k + "_runs"] = vals
        row[k] = spread(vals)[0]
    for name, num, den in ratios:
        vals = [r[num] / r[den] if r.get(num) is not None and r.get(den) else None for r in runs]
        row[name + "_runs"] = vals
        row[name] = spread(vals)[0]
    row["processes"] = len(runs)
    return row


def runs_of(row: dict, key: str) -> list:
    """The per-process values of ``key`` in a combined row (``[row[key]]`` for old rows)."""
    return row.get(key + "_runs", [row.get(key)])


def write_counts(basis, model, quadrature=None, threads=None, group_size=None) -> dict:
    """:func:`nlfem.core.assembly.write_counts` of ``assemble(basis, model, quadrature)``.

    Runs the horizon search (pass 1) again, untimed (or, for ``strategy="indicator"``,
    builds its candidate sets: groups of one); the dilatation is counted on the elements
    whose λ − μ is not zero, in the pass-2 groups :func:`assemble` forms.
    """
    from types import SimpleNamespace

    import numpy as np
    import nlfem
    from nlfem.core import assembly, kernels

    quad = quadrature or nlfem.Quadrature()
    m = basis.mesh
    X = assembly.outer_points(m, quad.resolved(assembly.element_degree(basis))[0])[0]
    cq = assembly._coefficients(model, m, X)[1]
    dil = cq if np.any(cq != 0.0) else False
    if quad.strategy == "indicator":       # groups of one, reach = candidate elements' dofs
        edofs = assembly.scalar_dofs(basis)
        gptr, gel = assembly.element_groups(m, 1)
        cptr, cand = assembly._candidate_elements(m, X, model.horizon)
        lptr, lsets = assembly._candidate_dofs(edofs, cptr, cand, gel)
        su = SimpleNamespace(groups=kernels.Groups(gptr, gel, lptr, lsets), edofs=edofs,
                             nsdofs=basis.N // 3)
        return assembly.write_counts(su, dil)
    su = assembly.setup(basis, model.horizon, quad, None, 1, threads)   # elements' own sets
    return assembly.write_counts(su, dil, group_size)   # pass-2 groups as assemble forms them
