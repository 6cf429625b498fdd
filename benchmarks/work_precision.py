"""Work against precision: error against the exact solution versus time and memory (issue 18 §4).

The problem has an exact solution, so that error means error: a sphere of radius
ρ = 0.25 (E = 10) in a matrix (E = 1), ν = 0.3 on both sides, and the body
B = [−0.4, 0.4]³.  The exact local solution (``corrected_study.radial_solution``,
a hydrostatic far field ``u → x``) is prescribed

* for the local methods on ∂B (a Gmsh mesh of B: Dirichlet data on the boundary dofs);
* for the nonlocal methods on a volume-constraint layer: the mesh is B padded by 2δ
  on every side (Gmsh mesh of ``[−0.4 − 2δ, 0.4 + 2δ]³``) and every dof located
  outside B is prescribed.

Error: relative L² error against the exact solution on the elements inside B (all of
the local mesh; on the padded mesh the elements whose vertices all lie in B).  δ = 2h
at every size (fixed δ/h).  Time: assembly (everything from the mesh to the matrix:
the interface geometry for the corrected model, the local matrix it needs) plus the
solve (``nlfem.solve.solve``: ``method="auto"`` for the symmetric matrices, AMG-GMRES for
the corrected model, tolerance 1e-8); meshing is not counted.  Memory: the process's
resident-set high-water mark after the size (sizes run in increasing order in one fresh
process per method, so it is that size's peak).  The smallest size is run twice and the
second run kept (JIT warm-up).

    python benchmarks/work_precision.py             # all methods (≈ 20 min on 2 idle cores)
    python benchmarks/work_precision.py --write     # also docs/performance.md and its figure
    python benchmarks/work_precision.py --quick     # two sizes per method, no files written
    python benchmarks/work_precision.py --write-only   # regenerate the docs from the JSON
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
# the methods, the JSON and the page's section are shared with bench_assembly.py's page
from performance_page import (JSON, METHODS, TARGETS, rate, reach_table,  # noqa: E402,F401
                              reached_by, section, table, time_to_reach, write_page)

FIGURE = os.path.join(HERE, "..", "docs", "img", "work_precision.png")

RHO, HALF, E_IN, E_OUT, NU, RATIO = 0.25, 0.4, 10.0, 1.0, 0.3, 2.0


def lame(E, nu):
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def _peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one(name, h, threads=2):
    """One (method, size): mesh, assemble, solve, error; a dict."""
    import skfem
    import nlfem
    from corrected_study import radial_solution
    from nlfem.app import meshes
    from nlfem.fe import interpolate, local_stiffness
    from nlfem.interface.geometry import FacetInterface
    from nlfem.norms import l2_error
    from nlfem.solve import solve

    degree, variant, strategy, _ = METHODS[name]
    inside_m, outside_m = lame(E_IN, NU), lame(E_OUT, NU)
    exact, _, _ = radial_solution(RHO, inside_m, outside_m)
    delta = RATIO * h
    pad = 2 * delta if variant else 0.0
    t0 = time.perf_counter()
    mesh = meshes.sphere_inclusion(h=h, size=2 * (HALF + pad), radius=RHO, origin=-(HALF + pad))
    t_mesh = time.perf_counter() - t0
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    basis = skfem.Basis(mesh, skfem.ElementVector(E), intorder=2 * degree + 2)
    inc = np.zeros(mesh.t.shape[1], bool)
    inc[mesh.subdomains["inclusion"]] = True
    lam = np.where(inc, inside_m[0], outside_m[0])
    mu = np.where(inc, inside_m[1], outside_m[1])
    tol_b = HALF + 1e-9
    if variant:
        D = np.flatnonzero(np.abs(basis.doflocs).max(axis=0) > tol_b)
        els = np.flatnonzero((np.abs(mesh.p[:, mesh.t]).max(axis=0) <= tol_b).all(axis=0))
    else:
        D = basis.get_dofs().all()
        els = np.arange(mesh.t.shape[1])
    uI = interpolate(basis, exact)
    F = np.zeros(basis.N)
    opts = nlfem.Options(threads=threads)
    t0 = time.perf_counter()
    if variant is None:
        K = local_stiffness(basis, lam, mu)
    else:
        model = nlfem.LPS(delta, lam, mu)
        quad = nlfem.Quadrature(strategy=strategy)
        iface = None
        if variant != "plain":
            iface = nlfem.Interface(FacetInterface(mesh, minus="inclusion", plus="matrix"),
                                    variant)
        K = nlfem.assemble(basis, model, quad, interface=iface, options=opts)
    t_asm = time.perf_counter() - t0
    sym = variant in (None, "plain")
    t0 = time.perf_counter()
    uh, info = solve(K, F, D, uI, method="auto" if sym else "gmres", tol=1e-8, basis=basis,
                     model=None if variant is None else model, symmetric=sym)
    t_solve = time.perf_counter() - t0
    zero = np.zeros(basis.N)
    err = l2_error(basis, uh, exact, elements=els) / l2_error(basis, zero, exact, elements=els)
    return dict(method=name, h=h, delta=delta if variant else None, degree=degree,
                tets=int(mesh.t.shape[1]), tets_body=int(els.size), dofs=int(basis.N),
                free=int(basis.N - D.size),
                nnz=int(K.nnz), t_mesh=t_mesh, t_asm=t_asm, t_solve=t_solve,
                t_total=t_asm + t_solve, solver=info.get("method"),
                iterations=int(info.get("iterations", 0)), err=float(err),
                peak_mib=_peak_mib())


def run_method(name, quick=False, threads=2):
    """All sizes of one method in this process (increasing size, smallest run twice)."""
    degree, variant, strategy, sizes = METHODS[name]
    sizes = sizes[:2] if quick else sizes
    if degree == 2 and variant == "plain":              # its smallest size takes minutes
        import nlfem
        import timing
        timing.jit_warmup(2, nlfem.Quadrature(strategy=strategy), threads)
    else:
        one(name, sizes[0], threads)                    # JIT warm-up, discarded
    rows = []
    for h in sizes:
        r = one(name, h, threads)
        print(json.dumps(r), file=sys.stderr, flush=True)
        rows.append(r)
    return rows


def run_all(quick=False, methods=None, save=None):
    """Every method in its own fresh process; the rows (``save(rows)`` after each method)."""
    import subprocess
    rows = []
    for name in methods or METHODS:
        args = [sys.executable, __file__, "--one", name] + (["--quick"] if quick else [])
        res = subprocess.run(args, capture_output=True, text=True)
        if res.returncode != 0:
            print(f"{name} failed:\n{res.stderr[-3000:]}", file=sys.stderr, flush=True)
            continue
        got = json.loads(res.stdout.strip().splitlines()[-1])
        for r in got:
            print(f"{name:24s} h={r['h']:<6g} dofs={r['dofs']:>7d} err={r['err']:.3e} "
                  f"asm={r['t_asm']:7.2f}s solve={r['t_solve']:6.2f}s ({r['solver']}, "
                  f"{r['iterations']} its) peak={r['peak_mib']:.0f} MiB", flush=True)
        rows += got
        if save:
            save(rows)
    return rows


def figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for name in METHODS:
        rr = sorted((r for r in rows if r["method"] == name), key=lambda r: -r["h"])
        if not rr:
            continue
        ls = "--" if name.startswith("local") else "-"
        a1.loglog([r["t_total"] for r in rr], [r["err"] for r in rr], "o" + ls, label=name)
        a2.loglog([r["peak_mib"] for r in rr], [r["err"] for r in rr], "o" + ls, label=name)
    a1.set_xlabel("assembly + solve [s]")
    a2.set_xlabel("process peak RSS [MiB]")
    from matplotlib.ticker import NullFormatter
    for a in (a1, a2):
        a.set_ylabel("relative L² error vs exact (body B)")
        a.grid(True, which="both", alpha=0.3)
        a.xaxis.set_minor_formatter(NullFormatter())
    a1.legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_docs(res):
    figure(res["rows"], FIGURE)
    write_page()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="two sizes per method, nothing written")
    ap.add_argument("--methods", nargs="+", default=None, help="a subset of the methods")
    ap.add_argument("--write", action="store_true", help="write the JSON and the docs")
    ap.add_argument("--write-only", action="store_true", help="regenerate the docs from the JSON")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_method(a.one, a.quick)))
        return
    if a.write_only:
        with open(JSON) as fh:
            write_docs(json.load(fh))
        return
    t0 = time.perf_counter()
    old = []
    if a.methods and os.path.exists(JSON):             # keep the other methods' rows
        with open(JSON) as fh:
            old = [r for r in json.load(fh)["rows"] if r["method"] not in a.methods]
    res = {}

    def save(rows):
        import docblock
        res.update(command="python benchmarks/work_precision.py --write",
                   machine=docblock.machine(), date=time.strftime("%Y-%m-%d %H:%M"),
                   seconds=time.perf_counter() - t0, rows=old + rows)
        tmp = JSON + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(res, fh, indent=1)
        os.replace(tmp, JSON)

    run_all(a.quick, a.methods, save if a.write and not a.quick else None)
    if res:
        write_docs(res)


if __name__ == "__main__":
    main()
