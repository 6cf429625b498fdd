"""The composite at scale: stiff spheres in a box, nonlocal only in shells around them.

Issue 19 item 3.  A unit cube with ``count`` stiff spheres (E = 10, ν = 0.3 inside;
E = 1, ν = 0.3 in the matrix, or ``--nu-matrix``), meshed by ``nlfem.app.meshes.inclusions`` (Gmsh, conforming,
graded: size ``h_f`` within ``3δ + 2h_f`` of every sphere, ``FAR h_f`` elsewhere; the spheres
keep ``WALL_GAP`` from the faces).  The LPS model
with the corrected interface variant (``nlfem.Interface(Γ, "corrected")``, Γ all sphere
surfaces) is used in the shells ``dist(x, Γ) < δ`` (``nlfem.coupling.near``: the elements with a vertex
there; width 2δ), local P1 FE
elsewhere (the splice coupling); δ = 2 h_f.  The face x = 0 is clamped (u = 0 on its
dofs, local rows), the face x = 1 carries the traction t = (0.1, 0, 0)
(``nlfem.loads.traction_load``), the other faces are free.  Solved with AMG-preconditioned
GMRES (the spliced matrix is not symmetric), the preconditioner one V-cycle of smoothed
aggregation on the local elasticity matrix (``preconditioner=K_loc``, the one assembled).

Phases timed (wall clock) with the peak resident memory after each (``ru_maxrss``):
mesh, local assembly (scikit-fem, reused by the splice), nonlocal assembly (the shells'
rows and the interface forms), solve, output (VTU through meshio).  On the smaller sizes
the fully nonlocal model (corrected variant everywhere) is solved as well, and the
table gives the coupled–fully nonlocal difference in the shells and the difference of
each to local FE (relative L² norms, mass matrix of the elements concerned).

Usage::

    python benchmarks/composite_scale.py one 0.05 [--full] [--nu-matrix 0.45]   # one size (JSON)
    python benchmarks/composite_scale.py table --sizes 0.04 0.032 --big 0.0088 --write
    python benchmarks/composite_scale.py table --big 0.0088 --nu-matrix 0.45 --write

``table`` runs every size in a fresh process (with the fully nonlocal model on the sizes
of ``--sizes``, the coupled model only for ``--big``), merges the rows into
``composite_scale.json`` next to this script (rows of (size, matrix ν) not rerun are kept) and, with
``--write``, writes the generated block of docs/coupling.md (``table --write`` alone:
from the JSON).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import docblock  # noqa: E402
DOC = HERE.parent / "docs" / "coupling.md"
JSON = HERE / "composite_scale.json"
BEGIN, END = "<!-- composite_scale:begin -->", "<!-- composite_scale:end -->"

COUNT, RADIUS, SEED, WALL_GAP, FAR = 20, 0.08, 3, 0.1, 3.0
E_IN, E_OUT, NU = 10.0, 1.0, 0.3
TRACTION = (0.1, 0.0, 0.0)


def _say(out, name):
    t, m = out["phases"][name]
    print(f"  {name}: {t:.1f} s, peak {m:.0f} MiB", file=sys.stderr, flush=True)


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _lame(E, nu):
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def one(hf: float, full: bool = False, threads: int | None = None, nu_matrix: float = NU) -> dict:
    """Build, assemble and solve the scene at fine size ``hf``; returns the phase table."""
    import skfem
    import nlfem
    from nlfem.app import meshes
    from nlfem.coupling import near, plan, splice_matrix
    from nlfem.fe import local_stiffness
    from nlfem.interface import FacetInterface
    from nlfem.loads import traction_load
    from nlfem.solve import solve

    out = {"h_fine": hf, "nu_matrix": nu_matrix, "nu_inclusions": NU, "phases": {}}
    delta = 2.0 * hf
    t0 = time.perf_counter()
    mesh = meshes.inclusions(h=FAR * hf, h_interface=hf, fine_width=3 * delta + 2 * hf,
                             shape="sphere", count=COUNT, radius=RADIUS, seed=SEED,
                             wall_gap=WALL_GAP, threads=1)
    out["phases"]["mesh"] = (time.perf_counter() - t0, _peak_mib())
    _say(out, "mesh")
    names = list(mesh.subdomains)
    incl = [n for n in names if n != "matrix"]
    # P1 with element-wise constant λ, μ: one quadrature point per element integrates the
    # local stiffness exactly, and scikit-fem's basis stores its values per point (at 10⁶
    # dofs the default 4 points take 9 GiB)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()), intorder=1)
    ne = mesh.t.shape[1]
    inside = np.zeros(ne, dtype=bool)
    for n in incl:
        inside[mesh.subdomains[n]] = True
    li, mi = _lame(E_IN, NU)
    lo, mo = _lame(E_OUT, nu_matrix)
    lam = np.where(inside, li, lo)
    mu = np.where(inside, mi, mo)
    model = nlfem.LPS(horizon=delta, lam=lam, mu=mu)
    out.update(dofs=int(basis.N), elements=int(ne), vertices=int(mesh.p.shape[1]),
               inclusions=len(incl), delta=delta)

    t0 = time.perf_counter()
    K_loc = local_stiffness(basis, lam, mu)
    out["phases"]["local assembly"] = (time.perf_counter() - t0, _peak_mib())
    _say(out, "local assembly")

    # distances beyond 8δ are never read by the forms (FacetInterface cutoff)
    gamma = FacetInterface(mesh, "matrix", incl, cutoff=8 * delta)
    iface = nlfem.Interface(gamma, "corrected")
    region = near(gamma, delta)               # shells of width 2δ around every sphere
    t0 = time.perf_counter()
    pl = plan(basis, model, region)
    K = splice_matrix(basis, model, region, interface=iface,
                      options=nlfem.Options(threads=threads), local=K_loc)
    out["phases"]["nonlocal assembly"] = (time.perf_counter() - t0, _peak_mib())
    _say(out, "nonlocal assembly")
    out.update(nonlocal_rows=int(3 * pl.nonlocal_rows.size), share=pl.share,
               outer_share=pl.outer_share, nnz=int(K.nnz))

    f = traction_load(basis, "xmax", TRACTION)
    D = basis.get_dofs(mesh.boundaries["xmin"]).all()
    t0 = time.perf_counter()
    u, info = solve(K, f, D, method="gmres", basis=basis, tol=1e-8, maxiter=3000,
                    preconditioner=K_loc)             # AMG on the local matrix already there
    out["phases"]["solve"] = (time.perf_counter() - t0, _peak_mib())
    _say(out, "solve")
    out["solver"] = {k: info.get(k) for k in ("method", "preconditioner", "iterations",
                                              "residual", "amg_levels")}

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        m = meshes.to_meshio(mesh, point_data={"u": u.reshape(-1, 3)},
                             cell_data={"inclusion": inside.astype(np.int32)})
        m.write(os.path.join(tmp, "composite.vtu"))
    out["phases"]["output"] = (time.perf_counter() - t0, _peak_mib())
    _say(out, "output")

    u_loc, _ = solve(K_loc, f, D, method="cg", basis=basis, tol=1e-10)
    shell = pl.region_elements
    out["diff_coupled_local"] = _rel(basis, u - u_loc, u_loc, None)
    out["diff_coupled_local_shells"] = _rel(basis, u - u_loc, u_loc, shell)
    if full:
        t0 = time.perf_counter()
        Kf = nlfem.assemble(basis, model, interface=iface, options=nlfem.Options(threads=threads))
        out["full_assembly"] = time.perf_counter() - t0
        uf, _ = solve(Kf, f, D, method="gmres", basis=basis, tol=1e-10, maxiter=3000,
                      preconditioner=K_loc)
        out["diff_coupled_full_shells"] = _rel(basis, u - uf, uf, shell)
        out["diff_coupled_full"] = _rel(basis, u - uf, uf, None)
        out["diff_full_local"] = _rel(basis, uf - u_loc, u_loc, None)
        out["diff_full_local_shells"] = _rel(basis, uf - u_loc, u_loc, shell)
    out["peak_mib"] = _peak_mib()
    return out


def _rel(basis, e, ref, elements) -> float:
    """``‖e‖ / ‖ref‖`` in L² over ``elements`` (a mask; None: the whole body): the scalar
    P1 mass matrix applied to each component (P1 vertex dofs, interleaved ``3 v + c``)."""
    import skfem
    from skfem.models.poisson import mass

    kw = {} if elements is None else {"elements": np.flatnonzero(elements)}
    M = mass.assemble(skfem.Basis(basis.mesh, skfem.ElementTetP1(), intorder=2, **kw))
    E, R = e.reshape(-1, 3), ref.reshape(-1, 3)
    num = sum(E[:, c] @ (M @ E[:, c]) for c in range(3))
    den = sum(R[:, c] @ (M @ R[:, c]) for c in range(3))
    return float(np.sqrt(num / den))


def _fmt_t(t):
    return f"{t:.1f}" if t < 100 else f"{t:.0f}"


def table(rows: list) -> str:
    head = ("| fine h | ν matrix | dofs | elements | nonlocal rows | mesh [s] | local asm [s] | "
            "nonlocal asm [s] | solve [s] (GMRES its) | output [s] | total [s] | peak memory "
            "[GiB] | coupled − fully nonlocal, shells | coupled − local | fully nonlocal − local "
            "|\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        ph = r["phases"]
        tot = sum(v[0] for v in ph.values())
        cf = f"{r['diff_coupled_full_shells']:.2e}" if "diff_coupled_full_shells" in r else "–"
        fl = f"{r['diff_full_local']:.3f}" if "diff_full_local" in r else "–"
        lines.append(
            f"| {r['h_fine']:g} | {r.get('nu_matrix', NU):g} | {r['dofs']:,} | {r['elements']:,} | {r['nonlocal_rows']:,} "
            f"({r['nonlocal_rows'] / r['dofs']:.0%}) | {_fmt_t(ph['mesh'][0])} | "
            f"{_fmt_t(ph['local assembly'][0])} | {_fmt_t(ph['nonlocal assembly'][0])} | "
            f"{_fmt_t(ph['solve'][0])} ({r['solver']['iterations']}) | {_fmt_t(ph['output'][0])} | "
            f"{_fmt_t(tot)} | {r['peak_mib'] / 1024:.1f} | {cf} | "
            f"{r['diff_coupled_local']:.3f} | {fl} |")
    return head + "\n".join(lines) + "\n"


def block(data: dict) -> str:
    rows = data["rows"]
    return (f"{BEGIN}\n*Generated by `python benchmarks/composite_scale.py table --write` on "
            f"{data['machine']}, {data['date']} (load average {data['load']:.1f} at the start; "
            "each size in a fresh process).*\n\n"
            f"Unit cube, {COUNT} spheres of radius {RADIUS} (E = {E_IN:g} inside, {E_OUT:g} "
            f"outside, ν = {NU} inside and as listed outside), Gmsh `inclusions` generator graded from the fine size h near "
            f"the spheres to {FAR:g}h elsewhere, spheres at least {WALL_GAP} from the faces, δ = 2h; nonlocal (LPS, corrected interface variant) in "
            "the shells dist(x, Γ) < δ (width 2δ), local P1 elsewhere; clamped at x = 0, traction "
            f"{TRACTION} at x = 1; GMRES to 1e-8 preconditioned by AMG on the local elasticity matrix. Differences: relative L² "
            "(whole body unless marked shells). Peak memory: the process's peak resident set.\n\n"
            + table(rows) + f"{END}\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("one")
    a.add_argument("h", type=float)
    a.add_argument("--full", action="store_true")
    a.add_argument("--threads", type=int, default=None)
    a.add_argument("--nu-matrix", type=float, default=NU)
    b = sub.add_parser("table")
    b.add_argument("--sizes", type=float, nargs="*", default=[],
                   help="fine sizes run with the fully nonlocal model too")
    b.add_argument("--big", type=float, nargs="*", default=[],
                   help="fine sizes run coupled only; rows of other sizes are kept from the JSON")
    b.add_argument("--nu-matrix", type=float, default=NU, help="Poisson ratio of the matrix")
    b.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    if args.cmd == "one":
        print(json.dumps(one(args.h, args.full, args.threads, args.nu_matrix)))
        return
    old = json.loads(JSON.read_text()) if JSON.exists() else {"rows": []}
    rows = [] if args.sizes or args.big else old["rows"]
    load = os.getloadavg()[0]
    for h, full in [(h, True) for h in args.sizes] + [(h, False) for h in args.big]:
        cmd = ([sys.executable, __file__, "one", str(h), "--nu-matrix", str(args.nu_matrix)]
               + (["--full"] if full else []))
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
        rows[-1]["load"] = load
        print(table(rows[-1:]), flush=True)
    def key(r):
        return r["h_fine"], r.get("nu_matrix", NU)
    keep = [r for r in old["rows"] if key(r) not in {key(x) for x in rows}]
    rows = sorted(keep + rows, key=lambda r: (r.get("nu_matrix", NU), -r["h_fine"]))
    if args.sizes or args.big:
        data = {"machine": docblock.machine(), "date": time.strftime("%Y-%m-%d %H:%M"),
                "load": max(r.get("load", load) for r in rows), "rows": rows}
        JSON.write_text(json.dumps(data, indent=1))
    else:                                   # nothing rerun: the page from the saved results
        data = old
    if args.write:
        docblock.write(DOC, BEGIN, END, block(data), "The composite at scale")


if __name__ == "__main__":
    main()
