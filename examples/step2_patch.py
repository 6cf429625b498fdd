"""Tutorial step 2: the LPS patch test.

Two checks of the nonlocal discretisation (issue 2, "Must show" 2):

1. **Affine patch test.**  For an affine ``u`` the LPS operator vanishes,
   ``L_δ u = 0 = N u``, and ``u`` lies in the P1 space; with ``u`` prescribed
   on a layer of width 2δ the discrete solution reproduces it to round-off
   on a uniform mesh, and up to a small quadrature error on a perturbed one.
2. **Cubic manufactured solution.**  For a cubic ``u``, ``L_δ u = N u`` at
   points whose 2δ-neighbourhood lies in the mesh; with ``b = −N u`` the
   nonlocal P1 solution converges like local P1 FE when δ and h shrink
   together (δ = r·h).

The body is the unit cube; the mesh (:func:`nlfem.app.meshes.box_with_layer`)
extends it by the constraint layer, so the errors are measured on the body.

Run ``python examples/step2_patch.py --n 4 8 12 --ratio 1``.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

import nlfem
from nlfem.app import meshes
from nlfem.app.scene import MANUFACTURED
from nlfem.app.study import make_basis
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force, layer_dofs
from nlfem.norms import l2_error
from nlfem.solve import solve

LAM, MU = 1.0, 0.5


def setup(n: int, ratio: float, jitter: float = 0.0):
    """Mesh (body + layer), basis, model and the constrained dofs for δ = ratio·h."""
    h = 1.0 / n
    delta = ratio * h
    width = 2.0 * delta
    mesh = meshes.box_with_layer(n, width + h)        # room for the layer and a hat
    if jitter:
        mesh = meshes.perturbed(mesh, jitter, seed=n)
    basis = make_basis(mesh, "P1")
    model = nlfem.LPS(delta, LAM, MU)
    D = layer_dofs(basis, width)
    return mesh, basis, model, D


def solve_both(basis, model, D, solution, strategy="rays"):
    """Nonlocal and local solutions with ``u = solution`` on the layer; with times."""
    f = body_force(basis, solution.body_force(LAM, MU))
    x = interpolate(basis, solution.u)
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, model, strategy)
    t_nl = time.perf_counter() - t0
    u_nl, _ = solve(K, f, D=D, x=x)
    u_loc, _ = solve(local_stiffness(basis, LAM, MU), f, D=D, x=x)
    return u_nl, u_loc, x, t_nl, K.nnz


def affine_patch_test(n: int = 4, ratio: float = 1.5) -> dict:
    """Largest nodal errors of the nonlocal solution for an affine ``u``.

    Returns ``{"uniform": e0, "perturbed": e1}``: on the uniform mesh the
    solution is exact to round-off; on a perturbed mesh (interior vertices
    moved by up to 0.2 h) the angular quadrature of the inner integral against
    the kinked test functions leaves a small consistency error.
    """
    out = {}
    for name, jitter in (("uniform", 0.0), ("perturbed", 0.2)):
        mesh, basis, model, D = setup(n, ratio, jitter=jitter)
        u_nl, _, x, _, _ = solve_both(basis, model, D, MANUFACTURED["affine"])
        out[name] = float(np.abs(u_nl - x).max())
    return out


def cubic_study(ns=(4, 8), ratio: float = 1.0, verbose: bool = True, jitter: float = 0.0) -> dict:
    """L² errors on the body of nonlocal and local P1 for the cubic solution, δ = ratio·h."""
    sol = MANUFACTURED["cubic"]
    rows = []
    for n in ns:
        mesh, basis, model, D = setup(n, ratio, jitter)
        u_nl, u_loc, _, t_nl, nnz = solve_both(basis, model, D, sol)
        eb = make_basis(mesh, "P1", intorder=4)
        body = mesh.subdomains["body"]
        rows.append({"n": n, "h": 1.0 / n, "delta": model.horizon, "nnz": nnz, "time": t_nl,
                     "err_nonlocal": l2_error(eb, u_nl, sol.u, elements=body),
                     "err_local": l2_error(eb, u_loc, sol.u, elements=body)})
    for key in ("err_nonlocal", "err_local"):
        for i, r in enumerate(rows):
            r[f"rate_{key[4:]}"] = (None if i == 0 else
                                    math.log(rows[i - 1][key] / r[key])
                                    / math.log(r["n"] / rows[i - 1]["n"]))
    if verbose:
        print(f"cubic solution, delta = {ratio:g} h (errors on the body)")
        print(f"{'n':>4} {'delta':>8} {'nnz':>10} {'assembly':>9} {'nonlocal':>10} {'rate':>5}"
              f" {'local':>10} {'rate':>5}")
        for r in rows:
            rn = "" if r["rate_nonlocal"] is None else f"{r['rate_nonlocal']:.2f}"
            rl = "" if r["rate_local"] is None else f"{r['rate_local']:.2f}"
            print(f"{r['n']:>4} {r['delta']:>8.4f} {r['nnz']:>10} {r['time']:>8.2f}s "
                  f"{r['err_nonlocal']:>10.3e} {rn:>5} {r['err_local']:>10.3e} {rl:>5}")
    return {"rows": rows}


def main(ns=(4, 8), ratio: float = 1.0, jitter: float = 0.0, verbose: bool = True) -> dict:
    """Both checks; returns ``{"affine": {...}, "rows": [...]}``."""
    aff = affine_patch_test(ns[0])
    if verbose:
        print(f"affine patch test, max nodal error: uniform mesh {aff['uniform']:.2e}, "
              f"perturbed mesh {aff['perturbed']:.2e}")
    out = cubic_study(ns, ratio, verbose, jitter)
    out["affine"] = aff
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 8, 12], help="cells per body side")
    ap.add_argument("--ratio", type=float, default=1.0, help="delta / h")
    ap.add_argument("--jitter", type=float, default=0.0,
                    help="perturb interior vertices by up to JITTER * h in the cubic study")
    args = ap.parse_args()
    main(tuple(args.n), args.ratio, args.jitter)
