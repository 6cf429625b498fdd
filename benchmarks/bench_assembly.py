"""Speed against error of the LPS assembly strategies (issue 2, "Must show" 5).

For each quadrature strategy and order, on the unit cube meshed with
``MeshTet.init_tensor`` at N cells per side and δ = 2h, 3h, prints (and writes to
``docs/performance.md`` / ``docs/img/performance.png`` with ``--write``):

* the scikit-fem local elasticity assembly time on the same mesh, in the same run;
* the nonlocal assembly time (JIT already compiled), the peak resident memory of
  the process that assembled (each case runs in a fresh subprocess), nnz(K);
* the patch-test error: cubic manufactured solution, b = −N u, u prescribed on
  every dof whose basis function reaches into the 2δ layer at the boundary;
  the L² error on the elements whose vertices are all free, on the structured
  mesh and on the same mesh with interior vertices jittered by 0.2 h; "–" when
  the layer leaves no free element.

Usage::

    python benchmarks/bench_assembly.py            # full table (about 15 minutes on 2 cores)
    python benchmarks/bench_assembly.py --quick    # N = 8, 12 only
    python benchmarks/bench_assembly.py --write    # also update docs/performance.md
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

CASES = {
    # name: (strategy, outer_order, directions)
    "rays o2 4x8 (default)": ("rays", 2, (4, 8)),
    "rays o1 4x8": ("rays", 1, (4, 8)),
    "rays o2 2x8": ("rays", 2, (2, 8)),
    "rays o2 6x12": ("rays", 2, (6, 12)),
    "indicator o2": ("indicator", 2, (4, 8)),
}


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


def patch_error(basis, K, delta, lam, mu):
    from nlfem.manufactured import cubic_field
    from nlfem.solve import body_force, interpolate, l2_error, layer_dofs, solve
    u = cubic_field(1)
    Nu = u.navier(lam, mu)
    try:
        D = layer_dofs(basis, 2 * delta)
    except ValueError:
        return None, 0
    free = np.setdiff1d(np.arange(basis.N), D)
    if free.size == 0:
        return None, 0
    x = interpolate(basis, u)
    uh, _ = solve(K, body_force(basis, lambda X: -Nu(X)), D, x)
    t = basis.mesh.t
    fnodes = np.zeros(basis.mesh.p.shape[1], bool)
    fnodes[np.unique(free // 3)] = True
    els = np.flatnonzero(fnodes[t].all(axis=0))
    if els.size == 0:
        return None, free.size
    return l2_error(basis, uh, u, els), free.size


def single(N, ratio, strategy, order, dirs, with_patch=True):
    """One case in this process; returns a dict (called in a subprocess)."""
    import skfem
    from skfem.models.elasticity import linear_elasticity
    import nlfem

    lam, mu = 1.5, 1.0
    h = 1.0 / N
    delta = ratio * h
    # warm up the JIT (cached on disk) on a tiny mesh
    small = skfem.Basis(mesh(3), skfem.ElementVector(skfem.ElementTetP1()))
    nlfem.assemble(small, nlfem.LPS(0.3, lam, mu), strategy=strategy, outer_order=order,
                   directions=dirs)
    m = mesh(N)
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    t0 = time.perf_counter()
    skfem.asm(linear_elasticity(lam, mu), basis)
    t_local = time.perf_counter() - t0
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu), strategy=strategy, outer_order=order,
                       directions=dirs)
    t_asm = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB (Linux: KiB)
    out = dict(N=N, ratio=ratio, strategy=strategy, order=order, dirs=list(dirs),
               nelems=int(m.t.shape[1]), ndofs=int(basis.N), nnz=int(K.nnz), t_local=t_local,
               t_asm=t_asm, peak_mib=peak, rss_before_mib=rss0 / 1024.0)
    if with_patch:
        out["err_struct"], out["free"] = patch_error(basis, K, delta, lam, mu)
        out["free"] = int(out["free"])
        del K
        mj = mesh(N, jitter=0.2)
        bj = skfem.Basis(mj, skfem.ElementVector(skfem.ElementTetP1()))
        Kj = nlfem.assemble(bj, nlfem.LPS(delta, lam, mu), strategy=strategy, outer_order=order,
                            directions=dirs)
        out["err_jitter"], _ = patch_error(bj, Kj, delta, lam, mu)
    return out


def run_case(N, ratio, name):
    strategy, order, dirs = CASES[name]
    cmd = [sys.executable, __file__, "--single", str(N), str(ratio), strategy, str(order),
           f"{dirs[0]},{dirs[1]}"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-2000:])
    d = json.loads(res.stdout.strip().splitlines()[-1])
    d["name"] = name
    return d


def fmt(v, f="{:.3e}"):
    return "–" if v is None else f.format(v)


def table(rows):
    lines = ["| strategy | N | δ/h | tets | nnz(K) | local asm [s] | nonlocal asm [s] | ratio | "
             "peak RSS [MiB] | patch L² (structured) | patch L² (jittered) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['N']} | {r['ratio']:g} | {r['nelems']} | {r['nnz']:,} | "
                     f"{r['t_local']:.2f} | {r['t_asm']:.2f} | {r['t_asm'] / r['t_local']:.1f}× | "
                     f"{r['peak_mib']:.0f} | {fmt(r.get('err_struct'))} | {fmt(r.get('err_jitter'))} |")
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name in CASES:
        for ratio, mk in ((2.0, "o"), (3.0, "s")):
            rr = [r for r in rows if r["name"] == name and r["ratio"] == ratio
                  and r.get("err_jitter") is not None]
            if rr:
                ax.loglog([r["t_asm"] for r in rr], [r["err_jitter"] for r in rr], mk + "-",
                          label=f"{name}, δ={ratio:g}h")
    ax.set_xlabel("assembly time [s]")
    ax.set_ylabel("patch-test L² error (jittered mesh, free elements)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


ACCURACY = [("rays", 2, (4, 8)), ("rays", 2, (8, 16)), ("rays", 4, (8, 16)), ("rays", 3, (4, 8)),
            ("rays", 2, (3, 6)), ("rays", 2, (2, 8)), ("rays", 1, (4, 8)), ("indicator", 2, (4, 8))]


def accuracy_table(n=6, ratio=2.0):
    """Quadrature sensitivity: the padded patch test (body n cells, 2δ layer outside), jittered."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
    from test_assembly import _patch
    lines = [f"| strategy | outer order | directions | L² error (body) | max nodal error (free dofs) |",
             "|---|---|---|---|---|"]
    for strategy, order, dirs in ACCURACY:
        r = _patch(n, ratio, jitter=0.2, strategy=strategy, outer_order=order, directions=dirs)
        lines.append(f"| {strategy} | {order} | {dirs[0]}×{dirs[1]} | {r['err']:.4e} | {r['nodal']:.3e} |")
        print(lines[-1], flush=True)
    r = _patch(n, ratio, jitter=0.2)
    lines.append(f"| local P1 (scikit-fem) | – | – | {r['local']:.4e} | – |")
    return "\n".join(lines)


PAGE = """# Speed against error of the assembly strategies

Produced by `python benchmarks/bench_assembly.py --write` (this page is generated; rerun it to
refresh the numbers). Machine: {machine}. Every nonlocal assembly runs in a fresh process
(JIT compiled beforehand and cached), next to the scikit-fem local elasticity assembly on the
same mesh in the same process, so the ratio column is meaningful even on a busy machine.

Setup: the unit cube meshed with `MeshTet.init_tensor` at N cells per side (6 N³ tetrahedra),
P1, λ = 1.5, μ = 1; δ = 2h or 3h. "peak RSS" is the resident-set high-water mark of the
process that assembled (it includes Python, numpy, scikit-fem and numba themselves, about
200 MiB). The patch-test columns: cubic manufactured solution, b = −N u, u prescribed on every
dof whose basis function reaches into the layer of width 2δ at the boundary, L² error on the
elements whose vertices are all free ("–": the layer leaves none), on the structured mesh and
on the same mesh with interior vertices moved randomly by up to 0.2 h.

## Speed, memory, nnz

{table}

![error against time](img/performance.png)

## Quadrature sensitivity (which rule is accurate)

Padded patch test (body: unit cube with {n} cells per side, a 2δ constraint layer outside it,
δ = 2h, interior vertices jittered by 0.2 h). If a rule's quadrature error were negligible, its
numbers would not move when the rule is refined; the default (outer degree 2, 4×8 rays) is the
cheapest rule for which that holds (refining directions to 8×16 or the outer rule to degree 3–4
moves the body L² error in the third digit and the max nodal error by at most 15 %, i.e. the
remaining error is discretisation, not quadrature), while fewer directions (2×8: 9× the nodal
error; 3×6: 2×) or the 1-point outer rule (3×) carry visible quadrature error.

{accuracy}

## Reading the numbers

* The accurate default for P1 ("rays", outer degree 2, 4×8 directions; P2 uses degree 4 and
  8×16, see `patch_test.md`) treats the horizon exactly:
  rays stop at δ or at the mesh boundary and are split where they cross element faces, so the
  radial integrals are exact for P1/P2 fields; the only approximations are the outer rule and
  the 32 directions.
* The crude "indicator" rule keeps the quadrature-point pairs with |x − y| < δ; its ball
  moments have an O(h/δ) error, which does not vanish when δ ∝ h.
* On a structured mesh the ray rule is consistent to round-off (K I u = F on the free rows for
  cubic u, ≈1e-14), the indicator rule is not (relative defect 1e-2 … 2e-1 that does not shrink
  when δ ∝ h): `benchmarks/patch_test.py` and
  `tests/test_assembly.py::test_crude_indicator_rule_is_not_asymptotically_compatible`. On these
  small meshes the L² column is dominated by the interpolation error next to the constraint
  layer, which hides that defect; the nodal error (table above) and the consistency defect show it.
* Timings were taken on a 2-core machine that was shared with other jobs (both the local and the
  nonlocal assembly of a row run in the same process one after the other, so the ratio is the
  robust number; the N = 24 local time of one row was visibly disturbed).
* On an idle machine (`python benchmarks/bench_threads.py`, 2026-12-12, the same 2-core
  machine): 16³ cells, δ = 2h: local 0.78 s, nonlocal 12.89 s on 1 thread (16.5×) and 6.99 s on
  2 threads (8.9×); with λ = μ (no dilatation form) 2.58 s (3.3×).
* Cost is dominated by the dilatation form (every pair of dofs two balls apart couples):
  nnz(K) grows like (2δ + 2h)³ per row. With λ = μ the dilatation is skipped entirely.
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--single", nargs=5, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="N = 8, 12 only")
    ap.add_argument("--write", action="store_true", help="update docs/performance.md and the plot")
    a = ap.parse_args(argv)
    if a.single:
        N, ratio, strategy, order, dirs = a.single
        d = single(int(N), float(ratio), strategy, int(order), tuple(int(v) for v in dirs.split(",")))
        print(json.dumps(d))
        return
    Ns = (8, 12) if a.quick else (8, 12, 16)
    rows = []
    plan = [(N, r, name) for name in ("rays o2 4x8 (default)", "indicator o2")
            for r in (2.0, 3.0) for N in Ns]
    plan += [(16 if not a.quick else 12, 2.0, name) for name in CASES
             if name not in ("rays o2 4x8 (default)", "indicator o2")]
    if not a.quick:
        plan += [(24, 2.0, "rays o2 4x8 (default)")]
    for N, r, name in plan:
        d = run_case(N, r, name)
        rows.append(d)
        print(f"{name:24s} N={N:3d} δ={r:g}h tets={d['nelems']:6d} nnz={d['nnz']:>11,d} "
              f"local={d['t_local']:.2f}s nonlocal={d['t_asm']:.2f}s ({d['t_asm'] / d['t_local']:.1f}x) "
              f"peak={d['peak_mib']:.0f}MiB err_struct={fmt(d.get('err_struct'))} "
              f"err_jitter={fmt(d.get('err_jitter'))}", flush=True)
    print()
    print(table(rows))
    if a.write:
        import platform
        here = os.path.dirname(os.path.abspath(__file__))
        docs = os.path.join(here, "..", "docs")
        acc = accuracy_table()
        machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, " \
                  f"Python {platform.python_version()}"
        with open(os.path.join(docs, "performance.md"), "w") as f:
            f.write(PAGE.format(machine=machine, table=table(rows), accuracy=acc, n=6))
        with open(os.path.join(here, "bench_assembly.json"), "w") as f:
            json.dump(rows, f, indent=1)
        plot(rows, os.path.join(docs, "img", "performance.png"))


if __name__ == "__main__":
    main()
