"""Speed, memory and scale of the LPS assembly, and which quadrature rule is accurate.

Times are taken the one fair way of ``benchmarks/timing.py`` (issue 18 §1): the local
(scikit-fem) assembly warm — one call discarded, then the minimum of 3 calls in the same
process —, the nonlocal one the best of 2 calls after a JIT warm-up on a tiny mesh; every
table row runs in ``--processes`` (3) fresh processes of this script (``--one``), and the
tables print the spread (min–max) over them, each ratio taken within one process.  Next to
the times: the scattered additions into K per nonzero (:func:`nlfem.core.assembly.write_counts`)
and the rate of the dilatation part (its additions over the time it adds to the λ = μ
assembly, both measured in the same process).  Results go to
``benchmarks/results/assembly_<section>.json`` (``--results DIR`` elsewhere); ``--write``
composes ``docs/performance.md`` (and ``docs/img/performance.png``) from whatever sections
have results, so each section can be rerun on its own.

Sections (times: 2 idle cores, 3 processes)::

    python benchmarks/bench_assembly.py speed      # ratio to local, δ = 2h, 3h; strategies (≈40 min)
    python benchmarks/bench_assembly.py scale      # 16³-40³ cells, 32³ at δ = 3h: assemble + solve (≈45 min)
    python benchmarks/bench_assembly.py p2         # P2 on 8³ cells against local P2 (≈5 min)
    python benchmarks/bench_assembly.py profile    # phases at 16³, δ = 2h and 3h (≈10 min)
    python benchmarks/bench_assembly.py accuracy   # quadrature sensitivity (padded patch test)
    python benchmarks/bench_assembly.py --write    # regenerate docs/performance.md from the results
    python benchmarks/bench_assembly.py speed --quick   # N = 8, 12 only
    python benchmarks/bench_assembly.py speed --sizes 8 --processes 1 --results /tmp/r  # a dry run

Setup: the unit cube meshed with ``MeshTet.init_tensor`` at N cells per side (6 N³
tetrahedra), λ = 1.5, μ = 1.  The patch test: cubic manufactured solution, b = −N u, u
prescribed on every dof whose basis function reaches into the layer of width 2δ at the
boundary, L² error on the elements whose vertices are all free.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402
from performance_page import (CASES, DOCS, HERE, RESULTS, SETTINGS, _s, fmt,  # noqa: E402
                              load, profile_table, write_page)

LAM, MU = 1.5, 1.0


def mesh(N, jitter=0.0, seed=0):
    import skfem
    g = np.linspace(0, 1, N + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    if jitter:
        rng = np.random.default_rng(seed)
        p = m.p.copy()
        inner = ~((np.abs(p) < 1e-12) | (np.abs(p - 1) < 1e-12)).any(axis=0)
        p[:, inner] += jitter / N * rng.uniform(-1, 1, size=(3, inner.sum()))
        m = skfem.MeshTet(p, m.t)
    return m


def patch_problem(basis, delta):
    """(u exact, f, D, x) of the cubic patch test, or None when the layer leaves nothing free."""
    from nlfem.fe import interpolate
    from nlfem.loads import body_force, layer_dofs
    from nlfem.manufactured import cubic_field
    u = cubic_field(1)
    Nu = u.navier(LAM, MU)
    try:
        D = layer_dofs(basis, 2 * delta)
    except ValueError:
        return None
    if D.size >= basis.N:
        return None
    return u, body_force(basis, lambda X: -Nu(X)), D, interpolate(basis, u)


def free_elements(basis, D):
    free = np.setdiff1d(np.arange(basis.N), D)
    fnodes = np.zeros(basis.mesh.p.shape[1], bool)
    fnodes[np.unique(free // 3)] = True
    return np.flatnonzero(fnodes[basis.mesh.t].all(axis=0))


def patch_error(basis, K, delta, model=None, method="auto"):
    """(L² error on the free elements, solve info) of the patch test; (None, None) if empty."""
    from nlfem.norms import l2_error
    from nlfem.solve import solve
    pp = patch_problem(basis, delta)
    if pp is None:
        return None, None
    u, f, D, x = pp
    uh, info = solve(K, f, D, x, method=method, basis=basis, model=model)
    els = free_elements(basis, D)
    if els.size == 0:
        return None, info
    return l2_error(basis, uh, u, els), info


def _quad(strategy="rays", order=None, dirs=None, dilatation="points"):
    import nlfem
    return nlfem.Quadrature(strategy=strategy, outer_order=order,
                            directions=None if dirs is None else tuple(dirs),
                            dilatation=dilatation)


def _basis(N, degree=1, jitter=0.0):
    import skfem
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh(N, jitter), skfem.ElementVector(E))


def _rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one_speed(N, ratio, strategy, order, dirs, threads, lam_eq_mu, with_patch, process=0,
              shear_split=False, dilatation="points", group_size=None):
    """One row of the speed table in this (fresh) process.

    Warm local time, best-of-2 nonlocal time, the write counts; with ``shear_split`` also
    the λ = μ assembly (best of 2) and the rate of the dilatation part; the patch-test
    errors (deterministic) only in process 0.
    """
    import nlfem
    timing.jit_warmup(1, _quad(strategy, order, dirs, dilatation), threads)
    basis = _basis(N)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(ratio / N, MU if lam_eq_mu else LAM, MU)
    quad = _quad(strategy, order, dirs, dilatation)
    opts = nlfem.Options(threads=threads, group_size=group_size)
    rss0 = _rss_mib()
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, quad, options=opts))
    K = tm.value
    out = dict(N=N, ratio=ratio, strategy=strategy, order=order, dirs=list(dirs),
               threads=threads, lam_eq_mu=lam_eq_mu, nelems=int(basis.mesh.t.shape[1]),
               ndofs=int(basis.N), nnz=int(K.nnz), t_local=t_local, t_asm=tm.wall,
               t_asm_calls=tm.walls, peak_mib=_rss_mib(), rss_before_mib=rss0)
    if with_patch and process == 0:
        out["err_struct"], _ = patch_error(basis, K, model.horizon)
    del K, tm
    if with_patch and process == 0:
        bj = _basis(N, jitter=0.2)
        Kj = nlfem.assemble(bj, model, quad, options=opts)
        out["err_jitter"], _ = patch_error(bj, Kj, model.horizon)
        del Kj
    c = timing.write_counts(basis, model, quad, threads, group_size)
    out.update(writes=c["total"], writes_dil=c["dilatation"], writes_per_nnz=c["total"] / out["nnz"])
    if shear_split and not lam_eq_mu:
        shear = nlfem.LPS(model.horizon, MU, MU)
        ts = timing.best_of(lambda: nlfem.assemble(basis, shear, quad, options=opts)).wall
        out["t_shear"] = ts
        out["dil_rate"] = c["dilatation"] / (out["t_asm"] - ts) if out["t_asm"] > ts else None
    return out


def one_scale(N, threads, process=0, ratio=2.0, calls=timing.NONLOCAL_CALLS):
    """One row of the scale table: assemble (best of ``calls``), solve (method="auto"),
    patch-test error, at δ = ``ratio`` h."""
    import nlfem
    from nlfem.app.io import cost_estimate
    from nlfem.norms import l2_error
    from nlfem.solve import solve
    timing.jit_warmup(1, None, threads)
    basis = _basis(N)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(ratio / N, LAM, MU)
    est = cost_estimate(basis.mesh, model.horizon)
    pp = patch_problem(basis, model.horizon)
    opts = nlfem.Options(threads=threads)
    rss0 = _rss_mib()
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, options=opts), calls)
    K, t_asm = tm.value, tm.wall
    del tm
    peak_asm = _rss_mib()
    csr_mib = (K.data.nbytes + K.indices.nbytes + K.indptr.nbytes) / 2 ** 20
    if pp is None:                                    # the 2δ layer covers the mesh
        uh, D, info, t_solve, err = None, np.arange(basis.N), dict(method="–", iterations=0,
                                                                   residual=0.0), None, None
    else:
        u, f, D, x = pp
        t0 = time.perf_counter()
        uh, info = solve(K, f, D, x, method="auto", basis=basis, model=model)
        t_solve = time.perf_counter() - t0
        els = free_elements(basis, D)
        err = l2_error(basis, uh, u, els) if els.size else None
    out = dict(N=N, ratio=ratio, calls=calls, threads=threads, nelems=int(basis.mesh.t.shape[1]),
               ndofs=int(basis.N), free=int(basis.N - D.size), nnz=int(K.nnz), csr_mib=csr_mib,
               t_local=t_local,
               t_asm=t_asm, rss_before_mib=rss0, peak_asm_mib=peak_asm,
               predicted_nnz=est["nnz_estimate"], predicted_peak_mib=est.get("assembly_peak_mib"),
               method=info["method"], reason=info.get("reason", ""),
               preconditioner=info.get("preconditioner"), iterations=int(info["iterations"]),
               t_solve=t_solve, residual=float(info["residual"]), peak_mib=_rss_mib(), err=err)
    del K, uh
    c = timing.write_counts(basis, model, None, threads)
    out.update(writes=c["total"], writes_per_nnz=c["total"] / out["nnz"])
    return out


def one_p2(N, threads, process=0):
    """One row of the P2 table: warm local P2, best-of-2 nonlocal P2, write counts."""
    import nlfem
    timing.jit_warmup(2, None, threads)
    basis = _basis(N, degree=2)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(2.0 / N, LAM, MU)
    opts = nlfem.Options(threads=threads)
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, options=opts))
    out = dict(N=N, threads=threads, nelems=int(basis.mesh.t.shape[1]), ndofs=int(basis.N),
               nnz=int(tm.value.nnz), t_local=t_local, t_asm=tm.wall, peak_mib=_rss_mib())
    del tm
    c = timing.write_counts(basis, model, None, threads)
    out.update(writes=c["total"], writes_per_nnz=c["total"] / out["nnz"])
    return out


def one_profile(N, ratio, threads, process=0):
    """The phase profile of profile_assembly.py (best of 2 per λ) in this process."""
    import profile_assembly
    return profile_assembly.profile(N, ratio, threads)


def run_one(spec):
    kind = spec.pop("kind")
    return {"speed": one_speed, "scale": one_scale, "p2": one_p2,
            "profile": one_profile}[kind](**spec)


def fresh(spec, keys=("t_local", "t_asm")):
    """The row of ``spec`` measured in SETTINGS["processes"] fresh processes, combined."""
    runs = timing.fresh_runs(__file__, spec, SETTINGS["processes"])
    return timing.combine(runs, keys)


def save(section, rows):
    results = SETTINGS["results"]
    os.makedirs(results, exist_ok=True)
    meta = dict(machine=f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
                        f"{platform.python_version()}", date=time.strftime("%Y-%m-%d %H:%M"),
                load=os.getloadavg()[0], processes=SETTINGS["processes"],
                local_calls=timing.LOCAL_CALLS, nonlocal_calls=timing.NONLOCAL_CALLS)
    path = os.path.join(results, f"assembly_{section}.json")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(dict(meta=meta, rows=rows), fh, indent=1)
    os.replace(tmp, path)


def section_speed(quick, sizes=None, resume=False):
    Ns = tuple(sizes) if sizes else ((8, 12) if quick else (8, 12, 16))
    plan = [dict(N=N, ratio=r, name="rays o2 4x8 (default)", shear_split=True)
            for r in (2.0, 3.0) for N in Ns]
    plan += [dict(N=N, ratio=2.0, name="indicator o2") for N in Ns[:2]]
    big = Ns[-1]
    plan += [dict(N=big, ratio=2.0, name=n) for n in ("rays o1 4x8", "rays o2 2x8", "rays o2 6x12")]
    plan += [dict(N=big, ratio=r, name="rays o2 4x8, θ element mean, groups 48") for r in (2.0, 3.0)]
    plan += [dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", threads=1),
             dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", lam_eq_mu=True)]
    done = [r for r in (load("speed") or {}).get("rows", []) if "t_asm_runs" in r] \
        if resume else []

    def key_of(r):
        return r["N"], r["ratio"], r["name"], r["threads"], r["lam_eq_mu"]

    rows = []

    def keep():
        """Save the rows so far and every measured row not reached yet (an interrupted
        --resume loses nothing)."""
        have = {key_of(r) for r in rows}
        save("speed", rows + [r for r in done if key_of(r) not in have])

    for p in plan:
        strategy, order, dirs, *extra = CASES[p["name"]]
        dil, gsize = extra if extra else ("points", None)
        key = (p["N"], p["ratio"], p["name"], p.get("threads", 2), p.get("lam_eq_mu", False))
        old = [r for r in done if key_of(r) == key]
        if old:                                         # --resume: measured already
            rows.append(old[0])
            continue
        d = fresh(dict(kind="speed", N=p["N"], ratio=p["ratio"], strategy=strategy,
                       order=order, dirs=list(dirs), threads=p.get("threads", 2),
                       dilatation=dil, group_size=gsize,
                       lam_eq_mu=p.get("lam_eq_mu", False),
                       with_patch=not p.get("lam_eq_mu", False),
                       shear_split=p.get("shear_split", False)),
                  keys=("t_local", "t_asm", "t_shear", "dil_rate"))
        d["name"] = p["name"]
        rows.append(d)
        print(f"{d['name']:22s} N={d['N']:3d} δ={d['ratio']:g}h thr={d['threads']} "
              f"λ=μ={d['lam_eq_mu']} local={_s(d, 't_local')}s nonlocal={_s(d, 't_asm')}s "
              f"ratio={_s(d, 'x_local', '{:.1f}', 'x')} writes/nnz={d['writes_per_nnz']:.0f} "
              f"dil={_s(d, 'dil_rate', '{:.2e}')} add/s peak={d['peak_mib']:.0f}MiB", flush=True)
        keep()
    keep()


#: the scale table's rows: (N, δ/h, fresh processes or None for ``--processes``, nonlocal
#: calls per process); the two largest run once in one process (issue 18 §5: 40³ at δ = 2h,
#: 32³ at δ = 3h, each about 3·10⁸ nonzeros and 10 minutes)
SCALE_PLAN = ((16, 2.0, None, 2), (24, 2.0, None, 2), (32, 2.0, None, 2), (40, 2.0, 1, 1),
              (32, 3.0, 1, 1))


def section_scale(sizes=None):
    plan = SCALE_PLAN if sizes is None else [(N, 2.0, None, 2) for N in sizes]
    rows = []
    for N, ratio, procs, calls in plan:
        keep = SETTINGS["processes"]
        if procs:
            SETTINGS["processes"] = procs
        try:
            d = fresh(dict(kind="scale", N=N, threads=2, ratio=ratio, calls=calls),
                      keys=("t_local", "t_asm", "t_solve"))
        finally:
            SETTINGS["processes"] = keep
        rows.append(d)
        print(f"N={N} δ={ratio:g}h: dofs={d['ndofs']} nnz={d['nnz']:,} asm={_s(d, 't_asm', '{:.1f}')}s "
              f"({_s(d, 'x_local', '{:.1f}', 'x')} local) writes/nnz={d['writes_per_nnz']:.0f} "
              f"peak={d['peak_mib']:.0f}MiB solve={d['method']} it={d['iterations']} "
              f"{_s(d, 't_solve', '{:.1f}')}s err={fmt(d['err'])}", flush=True)
        save("scale", rows)


def section_p2(sizes=(8,)):
    rows = []
    for N in sizes:
        d = fresh(dict(kind="p2", N=N, threads=2))
        rows.append(d)
        print(f"P2 N={N}: local={_s(d, 't_local')}s nonlocal={_s(d, 't_asm')}s "
              f"ratio={_s(d, 'x_local', '{:.1f}', 'x')} writes/nnz={d['writes_per_nnz']:.0f}",
              flush=True)
        save("p2", rows)


PROFILE_KEYS = ("total", "t_local", "reach", "block_pattern", "pass2", "add_private",
                "scatter_yy", "csr", "other")


def section_profile(Ns=(16,), ratios=(2.0, 3.0), threads=2):
    rows = []
    for N, ratio in [(N, r) for N in Ns for r in ratios]:
        runs = timing.fresh_runs(__file__, dict(kind="profile", N=N, ratio=ratio, threads=threads),
                                 SETTINGS["processes"])
        row = dict(runs[0])
        for lam in ("dil", "shear"):
            row[lam] = timing.combine([r[lam] for r in runs], PROFILE_KEYS,
                                      ratios=(("x_local", "total", "t_local"),))
        row["dil_rate_runs"] = [r["dil_rate"] for r in runs]
        row["dil_rate"] = timing.spread(row["dil_rate_runs"])[0]
        row["processes"] = len(runs)
        rows.append(row)
        print(profile_table([row]), flush=True)
        save("profile", rows)


ACCURACY = [("rays", 2, (4, 8)), ("rays", 2, (8, 16)), ("rays", 4, (8, 16)), ("rays", 3, (4, 8)),
            ("rays", 2, (3, 6)), ("rays", 2, (2, 8)), ("rays", 1, (4, 8)), ("indicator", 2, (4, 8))]


def section_accuracy(n=6, ratio=2.0):
    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    from test_assembly import _patch
    rows = []
    for strategy, order, dirs in ACCURACY:
        r = _patch(n, ratio, jitter=0.2, strategy=strategy, outer_order=order, directions=dirs)
        rows.append(dict(strategy=strategy, order=order, dirs=list(dirs), err=r["err"],
                         nodal=r["nodal"]))
        print(rows[-1], flush=True)
    r = _patch(n, ratio, jitter=0.2)
    rows.append(dict(strategy="local P1 (scikit-fem)", err=r["local"]))
    save("accuracy", rows)


SECTIONS = ("speed", "scale", "p2", "profile", "accuracy")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", help="sections to run: " + ", ".join(SECTIONS))
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="speed: N = 8, 12 only")
    ap.add_argument("--sizes", type=int, nargs="+", default=None,
                    help="N values (speed: 8 12 16, scale: 16 24 32, p2: 8, profile: 16)")
    ap.add_argument("--processes", type=int, default=timing.PROCESSES,
                    help=f"fresh processes per row (default {timing.PROCESSES})")
    ap.add_argument("--results", default=RESULTS, help="folder of the JSON results")
    ap.add_argument("--write", action="store_true", help="regenerate docs/performance.md")
    ap.add_argument("--resume", action="store_true",
                    help="speed: keep the rows already in the results, measure the rest")
    ap.add_argument("--docs", default=DOCS, help="folder --write writes performance.md (and "
                    "img/performance.png) into (default docs/)")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(json.loads(a.one))))
        return
    bad = [s for s in a.sections if s not in SECTIONS]
    if bad:
        ap.error(f"unknown section(s) {bad}; choose from {', '.join(SECTIONS)}")
    SETTINGS.update(processes=a.processes, results=a.results, docs=a.docs)
    for s in a.sections:
        if s == "speed":
            section_speed(a.quick, a.sizes, a.resume)
        elif s == "scale":
            section_scale(a.sizes)
        elif s == "p2":
            section_p2(a.sizes or [8])
        elif s == "profile":
            section_profile(a.sizes or [16])
        elif s == "accuracy":
            section_accuracy()
    if a.write:
        write_page()


if __name__ == "__main__":
    main()
