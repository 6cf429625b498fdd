"""The corrected interface model (``variant="corrected"``) against plain LPS and the paper's model.

Three studies (issue 9, items 3 and 4), tables written into ``docs/interfaces.md``
between ``<!-- corrected:start -->`` and ``<!-- corrected:end -->`` with ``--write``:

* **bar**: the bimaterial bar of ``benchmarks/interface_study.py`` (bar
  [−0.6, 0.6] × [0, 6δ]², Γ: x = 0, μ₋ = 1, ν₋ = 0.45, μ₊ = contrast, ν₊ = 0.2,
  h = δ/2, u prescribed on the 2δ layer) with two exact local solutions:
  ``linear`` (piecewise linear, traction (1, 0.5, 0), b = 0) and ``smooth``
  (u = (S(x)/(λ+2μ), T(x)/μ, 0) on each side, S' = 1 + ½ sin 3x, T' = ½ + ¼ cos 3x,
  b = −(S'', T'', 0), continuous u and traction, [div u] ≠ 0);
* **sphere**: tutorial 5's Gmsh sphere inclusion through the scene pipeline
  (``model.variant``), difference to the scikit-fem local P1 solution in the whole
  body and in the band |d| < 2δ;
* **sphere-exact**: a Gmsh sphere inclusion (ρ = 0.25, contrast 10) in a box large
  enough for the band, with the exact radial solution prescribed on the constraint
  layer (no free surface), errors against it (:func:`radial_solution`).

    python benchmarks/corrected_study.py --write              # ≈ 15 min on 2 shared cores
    python benchmarks/corrected_study.py --part sphere --write   # one part; the others' saved
    python benchmarks/corrected_study.py --part none --write     # numbers (JSON) are reused
    python benchmarks/corrected_study.py --quick                 # δ ∈ {0.2, 0.1}, contrast 10
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import sys
import tempfile
import time

import numpy as np
import skfem

import nlfem
from nlfem.fe import interpolate, local_stiffness
from nlfem.interface import interface_matrix, side_materials
from nlfem.interface.corrected import corrected_matrix
from nlfem.loads import body_force, layer_dofs
from nlfem.norms import l2_error
from nlfem.solve import solve

ROOT = pathlib.Path(__file__).resolve().parents[1]
START, END = "<!-- corrected:start -->", "<!-- corrected:end -->"


def lame(E, nu):
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def _gmres(K, F, D, x0, free, tol=1e-10):
    import scipy.sparse.linalg as spla

    A = K[free][:, free].tocsc()
    rhs = F[free] - K[free][:, D] @ x0[D]
    ilu = spla.spilu(A, drop_tol=1e-4, fill_factor=10)
    count = [0]
    _, flag = spla.gmres(A, rhs, rtol=tol, M=spla.LinearOperator(A.shape, ilu.solve), restart=100,
                         maxiter=20, callback=lambda _: count.__setitem__(0, count[0] + 1),
                         callback_type="pr_norm")
    return count[0] if flag == 0 else -1


def bar_fields(lp, mp, lm, mm):
    """``{name: (exact u, body force b)}`` for the bar (module docstring)."""
    a_p, a_m, s_p, s_m = 1 / (lp + 2 * mp), 1 / (lm + 2 * mm), 0.5 / mp, 0.5 / mm

    def linear(x):
        X = x[0]
        return np.stack([np.where(X >= 0, a_p, a_m) * X, np.where(X >= 0, s_p, s_m) * X, 0 * X])

    def smooth(x):
        X = x[0]
        S = X + 0.5 / 3 * (1 - np.cos(3 * X))
        T = 0.5 * X + 0.25 / 3 * np.sin(3 * X)
        return np.stack([np.where(X >= 0, a_p, a_m) * S, np.where(X >= 0, 2 * s_p, 2 * s_m) * T,
                         0 * X])

    def b_smooth(x):
        return np.stack([-1.5 * np.cos(3 * x[0]), 0.75 * np.sin(3 * x[0]), 0 * x[0]])

    return {"linear": (linear, None), "smooth": (smooth, b_smooth)}


def bar_case(delta, contrast, ratio=2, length=1.2, width_factor=6, nu_minus=0.45, nu_plus=0.2,
             published=True):
    h = delta / ratio
    W = width_factor * delta
    gx = np.linspace(-length / 2, length / 2, int(round(length / h)) + 1)
    gy = np.linspace(0, W, int(round(W / h)) + 1)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lm, mm = lame(2 * (1 + nu_minus) * 1.0, nu_minus)
    lp, mp = lame(2 * (1 + nu_plus) * contrast, nu_plus)
    lam, mu = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    model = nlfem.LPS(delta, lam, mu)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    D = layer_dofs(basis, 2 * delta)
    free = np.setdiff1d(np.arange(basis.N), D)
    t0 = time.perf_counter()
    K0 = nlfem.assemble(basis, model)
    t_core = time.perf_counter() - t0
    t0 = time.perf_counter()
    Kc = (K0 + corrected_matrix(basis, model, plane, K=K0)).tocsr()
    t_corr = time.perf_counter() - t0
    mats = {"plain": (K0, t_core), "corrected": (Kc, t_core + t_corr)}
    if published:
        t0 = time.perf_counter()
        mats["alali-gunzburger"] = ((K0 + interface_matrix(basis, model, plane)).tocsr(),
                                    t_core + time.perf_counter() - t0)
    Kloc = local_stiffness(basis, lam, mu)
    cen = mesh.p[:, mesh.t].mean(axis=1)
    band = np.flatnonzero(np.abs(cen[0]) < 2 * delta)
    out = []
    for field, (exact, b) in bar_fields(lp, mp, lm, mm).items():
        uI = interpolate(basis, exact)
        F = np.zeros(basis.N) if b is None else body_force(basis, b)
        ref = l2_error(basis, 0 * uI, exact)
        uloc, _ = solve(Kloc, F, D, uI, method="direct")
        for var, (K, t_as) in mats.items():
            Fv = F
            if var == "alali-gunzburger" and b is not None:
                from nlfem.interface import interface_load
                Fv = interface_load(basis, b, plane, delta=delta)
            uh, info = solve(K, Fv, D, uI, method="direct", symmetric=(var == "plain"))
            r_ex = K @ uI - Fv
            row = dict(field=field, delta=delta, h=h, contrast=contrast, variant=var,
                       dofs=basis.N, free=int(free.size),
                       l2=l2_error(basis, uh, exact) / ref,
                       l2_band=l2_error(basis, uh, exact, elements=band) / ref,
                       l2_local=l2_error(basis, uloc, exact) / ref,
                       res_exact=float(np.linalg.norm(r_ex[free]) / np.linalg.norm((K @ uI)[D])),
                       res=info["residual"], gmres=_gmres(K, Fv, D, uI, free),
                       nan=bool(np.any(~np.isfinite(uh))), t_assemble=t_as)
            out.append(row)
            print("bar", row, flush=True)
    return out


def sphere(hs):
    sys.path.insert(0, str(ROOT / "examples"))
    from step5_sphere import RADIUS, SCENE

    from nlfem.app import meshes
    from nlfem.app.io import read_mesh
    from nlfem.app.scene import parse_scene
    from nlfem.app.study import make_basis, run
    from nlfem.interface.geometry import FacetInterface

    rows = []
    for h in hs:
        folder = pathlib.Path(tempfile.mkdtemp(prefix="nlfem-corr-"))
        msh = folder / "inclusion.msh"
        meshes.sphere_inclusion(h=h, radius=RADIUS, msh_file=msh)
        mesh = read_mesh(msh)
        gam = FacetInterface(mesh)
        cen = mesh.p[:, mesh.t].mean(axis=1)
        dcen = np.asarray(gam.signed_distance(cen))
        for variant in ("plain", "alali-gunzburger", "corrected", "plain, E₋ = E₊"):
            sc = copy.deepcopy(SCENE)
            sc["model"] = {"variant": variant.split(",")[0]}
            if variant.endswith("E₊"):       # no inclusion: the free-surface effect alone
                sc["materials"]["inclusion"] = dict(sc["materials"]["matrix"])
            scene = parse_scene(sc, base_dir=folder)
            t0 = time.perf_counter()
            res = run(scene, progress=False, write=False, mesh=mesh)
            dt = time.perf_counter() - t0
            eb = make_basis(res.mesh, "P1", intorder=4)
            zero = lambda x: np.zeros_like(x)  # noqa: E731
            band = np.flatnonzero(np.abs(dcen) < 2 * res.delta)
            diff = res.u_nonlocal - res.u_local
            nrm = l2_error(eb, res.u_local, zero)
            row = dict(h=res.h, delta=res.delta, tets=int(mesh.t.shape[1]), variant=variant,
                       rel=l2_error(eb, diff, zero) / nrm,
                       rel_band=(l2_error(eb, diff, zero, elements=band)
                                 / l2_error(eb, res.u_local, zero, elements=band)),
                       residual=res.summary["solver"]["nonlocal"]["residual"], time=dt)
            rows.append(row)
            print("sphere", row, flush=True)
    return rows


def radial_solution(rho, inside, outside):
    r"""Exact local solution of a sphere ``r < ρ`` (``inside = (λ, μ)``) in an infinite matrix.

    ``u = A x`` for ``r < ρ`` and ``u = (1 + C/r³) x`` outside (hydrostatic far field
    ``u → x``); continuity ``A = 1 + C/ρ³`` and traction continuity
    ``(3λ₋ + 2μ₋) A = (3λ₊ + 2μ₊) − 4μ₊ C/ρ³`` fix ``A`` and ``C``.  ``[div u] = 3(1 − A)``.
    """
    (l1, m1), (l2, m2) = inside, outside
    A, C = np.linalg.solve([[1.0, -1.0 / rho ** 3], [3 * l1 + 2 * m1, 4 * m2 / rho ** 3]],
                           [1.0, 3 * l2 + 2 * m2])

    def exact(x):
        r = np.sqrt((x ** 2).sum(axis=0))
        return np.where(r < rho, A, 1.0 + C / np.maximum(r, 1e-300) ** 3) * x

    return exact, A, C


def cond2(A):
    """2-norm condition number of a sparse square matrix: σ_max by ARPACK on A, 1/σ_min by
    ARPACK on A⁻¹ (one sparse LU, solves with A and Aᵀ); relative accuracy about 1e-3."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    A = sp.csc_matrix(A)
    lu = spla.splu(A)
    inv = spla.LinearOperator(A.shape, matvec=lu.solve, rmatvec=lambda x: lu.solve(x, trans="T"),
                              dtype=float)
    smax = spla.svds(A, k=1, return_singular_vectors=False, tol=1e-4)[0]
    sinv = spla.svds(inv, k=1, return_singular_vectors=False, tol=1e-4)[0]
    return float(smax * sinv), float(1.0 / sinv)


def sphere_exact_case(h, rho=0.25, ratio=1.5, E_in=10.0, E_out=1.0, nu=0.3):
    """Gmsh sphere inclusion, exact radial solution on the 2δ layer of a box large enough
    for the band: box side ``2ρ + 8δ + 2h``; errors against the exact solution."""
    from nlfem.app import meshes
    from nlfem.interface.geometry import FacetInterface

    delta = ratio * h
    S = 2 * rho + 8 * delta + 2 * h
    mesh = meshes.sphere_inclusion(h=h, size=S, radius=rho, origin=-S / 2)
    inside, outside = lame(E_in, nu), lame(E_out, nu)
    exact, A, _ = radial_solution(rho, inside, outside)
    gam = FacetInterface(mesh, minus="inclusion", plus="matrix")
    lam, mu = side_materials(mesh, gam, plus=outside, minus=inside)
    model = nlfem.LPS(delta, lam, mu)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()), intorder=4)
    D = layer_dofs(basis, 2 * delta)
    free = np.setdiff1d(np.arange(basis.N), D)
    uI = interpolate(basis, exact)
    t0 = time.perf_counter()
    K0 = nlfem.assemble(basis, model)
    t_core = time.perf_counter() - t0
    Kloc = local_stiffness(basis, lam, mu)
    t0 = time.perf_counter()
    Kc = (K0 + corrected_matrix(basis, model, gam, K=K0, K_local=Kloc)).tocsr()
    t_corr = time.perf_counter() - t0
    # the degree the default replaces on a curved Γ, for comparison (default_degree)
    Kc2 = (K0 + corrected_matrix(basis, model, gam, K=K0, K_local=Kloc, degree=2)).tocsr()
    t0 = time.perf_counter()
    Kag = (K0 + interface_matrix(basis, model, gam)).tocsr()
    t_ag = time.perf_counter() - t0
    cen = mesh.p[:, mesh.t].mean(axis=1)
    dc = np.asarray(gam.signed_distance(cen))
    free_el = np.flatnonzero(~np.isin(mesh.t, D // 3).any(axis=0))
    band = np.intersect1d(np.flatnonzero(np.abs(dc) < 2 * delta), free_el)
    ball = np.flatnonzero(np.sqrt((cen ** 2).sum(axis=0)) < 2 * rho)
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    ref_body = l2_error(basis, 0 * uI, exact, elements=ball)
    ref_band = l2_error(basis, 0 * uI, exact, elements=band)
    F = np.zeros(basis.N)
    uloc, _ = solve(Kloc, F, D, uI, method="direct")
    out = []
    for var, K, t_as in (("local FE", Kloc, 0.0), ("plain", K0, t_core),
                         ("alali-gunzburger", Kag, t_core + t_ag),
                         ("corrected", Kc, t_core + t_corr),
                         ("corrected, degree 2", Kc2, t_core + t_corr)):
        sym = var in ("local FE", "plain")
        uh = uloc if var == "local FE" else solve(K, F, D, uI, method="direct", symmetric=sym)[0]
        ug, gi = solve(K, F, D, uI, method="cg" if sym else "gmres", basis=basis, model=model,
                       symmetric=sym, tol=1e-10)
        dl = (l2_error(basis, uh - uloc, zero, elements=band)
              / l2_error(basis, uloc, zero, elements=band))
        cond, smin = cond2(K[free][:, free])
        row = dict(h=h, delta=delta, size=S, tets=int(mesh.t.shape[1]), dofs=basis.N,
                   free=int(free.size), jump_div=float(3 * (1 - A)), variant=var,
                   l2_body=l2_error(basis, uh, exact, elements=free_el) / ref_body,
                   l2_band=l2_error(basis, uh, exact, elements=band) / ref_band,
                   diff_local_band=dl, krylov=int(gi.get("iterations", -1)),
                   cond=cond, sigma_min=smin,
                   krylov_agrees=float(np.abs(ug - uh).max() / np.abs(uh).max()),
                   nan=bool(np.any(~np.isfinite(uh))), t_assemble=t_as)
        out.append(row)
        print("sphere-exact", row, flush=True)
    return out


def exact_figure(rows, path):
    """Errors against the exact sphere solution against δ: body and band, one line per variant."""
    sys.path.insert(0, str(ROOT / "examples"))
    from step6_corrected import figure

    figure(rows, path, panels=(("l2_body", "free body (÷ ‖u‖ on r < 2ρ)"),
                               ("l2_band", "band |d| < 2δ")),
           ylabel="relative L² error vs exact")


def report(bar_data, sph_data, exact_data=None):
    L = ["<!-- generated by benchmarks/corrected_study.py; edit the script, not this block -->",
         "### Measured: corrected vs plain vs published", ""]
    bar = bar_data["rows"] if bar_data else []
    sph = sph_data["rows"] if sph_data else []
    for name, dat in (("bar", bar_data), ("sphere", sph_data)):
        if dat:
            L.append(f"{name}: `{dat['command']}` ({dat['seconds']:.0f} s on 2 shared cores, "
                     f"numbers in `benchmarks/corrected_study_{name}.json`).")
            L.append("")
    if bar:
        L += ["#### Bimaterial bar (h = δ/2, bar [−0.6, 0.6] × [0, 6δ]², ν₋ = 0.45, ν₊ = 0.2)", "",
              "L² errors against the exact local solution, relative to $\\|u\\|_{L^2}$; `band` = elements "
              "with $|x| < 2\\delta$; `local FE` = scikit-fem P1 on the same mesh and layer; `res_exact` = "
              "$\\|(K\\, I u - F)_{\\mathrm{free}}\\| / \\|(K\\, I u)_{\\mathrm{constrained}}\\|$; `rate` = observed order of the L² error "
              "from the previous δ; `gmres` = GMRES(100)+ILU iterations to 1e-10.", "",
              "| field | μ₊/μ₋ | δ | dofs | variant | L² | rate | L² band | local FE L² | res_exact | "
              "res | gmres |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in bar:
            prev = [q for q in bar if q["field"] == r["field"] and q["contrast"] == r["contrast"]
                    and q["variant"] == r["variant"] and q["delta"] > r["delta"]]
            rate = ""
            if prev and r["l2"] > 1e-12:
                q = min(prev, key=lambda q: q["delta"])
                rate = f"{np.log(q['l2'] / r['l2']) / np.log(q['delta'] / r['delta']):.2f}"
            L.append(f"| {r['field']} | {r['contrast']:g} | {r['delta']:g} | {int(r['dofs'])} | "
                     f"{r['variant']} | {r['l2']:.3e} | {rate} | {r['l2_band']:.3e} | "
                     f"{r['l2_local']:.3e} | {r['res_exact']:.1e} | {r['res']:.1e} | {r['gmres']} |")
        L.append("")
    if sph:
        L += ["#### Sphere inclusion (Gmsh, tutorial 5's scene, δ = 1.5 h)", "",
              "Relative L² difference to the local P1 solution on the same mesh, whole body and "
              "in the band |d| < 2δ (elements by centroid, relative to the local solution there). "
              "The lateral faces are free; the row `plain, E₋ = E₊` is the same problem without "
              "the inclusion (one material), i.e. the nonlocal free-surface effect alone, which "
              "no interface model changes.",
              "", "| h | δ | tets | variant | whole body | band \\|d\\| < 2δ | residual | s |",
              "|---|---|---|---|---|---|---|---|"]
        for r in sph:
            L.append(f"| {r['h']:.4f} | {r['delta']:.4f} | {r['tets']} | {r['variant']} | "
                     f"{r['rel']:.3e} | {r['rel_band']:.3e} | {r['residual']:.1e} | "
                     f"{r['time']:.0f} |")
        L.append("")
        L.append("![sphere: difference to local FE against δ](img/corrected_vs_delta.png)")
        L.append("")
    ex = exact_data["rows"] if exact_data else []
    if ex:
        L += [f"sphere-exact: `{exact_data['command']}` ({exact_data['seconds']:.0f} s on 2 "
              "cores, numbers in `benchmarks/corrected_study_sphere-exact.json`).", "",
              "#### Sphere inclusion with an exact solution (Gmsh, δ = 1.5 h)", "",
              "Sphere of radius ρ = 0.25, E = 10 inside, 1 outside, ν = 0.3, centred in a box of "
              "side 2ρ + 8δ + 2h; the exact radial solution $u = A x$ inside, $(1 + C/r^3)\\, x$ outside "
              "(far field u → x, [div u] ≠ 0) is prescribed on the 2δ constraint layer, b = 0, so "
              "no free surface enters. `body` = L² error on the free elements relative to "
              "‖u‖ on the ball r < 2ρ (a fixed normaliser: the box grows with δ); `band` = L² "
              "error on the free elements with |d| < 2δ relative to ‖u‖ there; `vs local` = "
              "$\\|u_\\delta - u_{\\mathrm{local}}\\| / \\|u_{\\mathrm{local}}\\|$ in that band; `krylov` = iterations of "
              "`nlfem.solve(method=\"cg\"|\"gmres\")` (AMG from local elasticity) to 1e-10, "
              "`agrees` = its max difference to the direct solve relative to max |u|. "
              "`corrected, degree 2` forces the kinked quadratic fit that the default "
              "(`degree=None`: kinked affine on a curved Γ) avoids. `cond` = 2-norm condition "
              "number of the free block and `σ_min` its smallest singular value (ARPACK on "
              "A and A⁻¹, `cond2`).", "",
              "| h | δ | tets | [div u] | variant | body | rate | band | rate | vs local | krylov "
              "| agrees | cond | σ_min |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in ex:
            prev = [q for q in ex if q["variant"] == r["variant"] and q["delta"] > r["delta"]]
            rb = rn = ""
            if prev:
                q = min(prev, key=lambda q: q["delta"])
                lg = np.log(q["delta"] / r["delta"])
                rb = f"{np.log(q['l2_body'] / r['l2_body']) / lg:.2f}"
                rn = f"{np.log(q['l2_band'] / r['l2_band']) / lg:.2f}"
            vl = "" if r["variant"] == "local FE" else f"{r['diff_local_band']:.3e}"
            L.append(f"| {r['h']:g} | {r['delta']:.4g} | {r['tets']} | {r['jump_div']:.3f} | "
                     f"{r['variant']} | {r['l2_body']:.3e} | {rb} | {r['l2_band']:.3e} | {rn} | "
                     f"{vl} | {r['krylov']} | {r['krylov_agrees']:.0e} | "
                     f"{r.get('cond', float('nan')):.2e} | {r.get('sigma_min', float('nan')):.2e} |")
        L.append("")
        L.append("![sphere with an exact solution: error against δ](img/corrected_sphere_exact.png)")
        L.append("")
    return "\n".join(L)


def _saved(part):
    path = ROOT / "benchmarks" / f"corrected_study_{part}.json"
    return path, (json.loads(path.read_text()) if path.exists() else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--part", choices=("all", "bar", "sphere", "sphere-exact", "none"),
                    default="all",
                    help="what to run; the other parts' saved numbers "
                         "(benchmarks/corrected_study_{bar,sphere,sphere-exact}.json) enter "
                         "the report")
    ap.add_argument("--exact-h", type=float, nargs="+", default=[0.1, 0.075, 0.06])
    ap.add_argument("--write", action="store_true", help="update docs/interfaces.md")
    ap.add_argument("--sphere-h", type=float, nargs="+", default=[0.15, 0.1, 0.075, 0.06])
    args = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    parts = {}
    for part in ("bar", "sphere", "sphere-exact"):
        if args.part not in ("all", part):
            parts[part] = _saved(part)[1]
            continue
        if part == "bar":
            rows = []
            deltas = (0.2, 0.1) if args.quick else (0.2, 0.1, 0.05)
            for c in ((10,) if args.quick else (2, 10, 100)):
                for d in deltas:
                    rows += bar_case(d, c)
        elif part == "sphere":
            rows = sphere(args.sphere_h[:2] if args.quick else args.sphere_h)
        else:
            rows = [r for h in (args.exact_h[:1] if args.quick else args.exact_h)
                    for r in sphere_exact_case(h)]
        elapsed = time.perf_counter() - t0
        data = {"command": f"python benchmarks/corrected_study.py {' '.join(argv)}".strip(),
                "seconds": elapsed, "rows": rows}
        _saved(part)[0].write_text(json.dumps(data, indent=1, default=float))
        parts[part] = data
    text = report(parts.get("bar"), parts.get("sphere"), parts.get("sphere-exact"))
    print(text)
    if args.write and parts.get("sphere"):
        sys.path.insert(0, str(ROOT / "examples"))
        from step6_corrected import figure

        figure([dict(r, rel_diff=r["rel"], rel_diff_band=r["rel_band"])
                for r in parts["sphere"]["rows"]], ROOT / "docs" / "img" / "corrected_vs_delta.png")
    if args.write and parts.get("sphere-exact"):
        exact_figure(parts["sphere-exact"]["rows"], ROOT / "docs" / "img" / "corrected_sphere_exact.png")
    if args.write:
        doc = ROOT / "docs" / "interfaces.md"
        page = doc.read_text()
        if START in page and END in page:
            page = page[:page.index(START) + len(START)] + "\n" + text + "\n" + page[page.index(END):]
        else:
            page = page.rstrip("\n") + f"\n\n{START}\n{text}\n{END}\n"
        doc.write_text(page)


if __name__ == "__main__":
    os.environ.setdefault("NLFEM_NUM_THREADS", "1")
    main()
