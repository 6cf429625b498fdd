"""Tutorial step 3: horizon and quadrature choices — speed against error.

The cubic patch test of step 2 on a perturbed mesh with ``n`` cells per body
side, for several horizons δ = r·h and each quadrature strategy of
:func:`nlfem.assemble` (``"rays"``: accurate, ``"indicator"``: cheap).  For
each it prints nnz(K), the assembly time, the L² error on the body and the
ratio to the local P1 error on the same mesh (the local limit of a
conforming discretisation is local P1 FE, so a good strategy keeps the ratio
near 1 even for δ ≤ h).

Run ``python examples/step3_horizon.py --n 8 --ratios 0.5 1 2``.
"""
from __future__ import annotations

import argparse
import time

import nlfem
from nlfem.app import meshes
from nlfem.app.scene import MANUFACTURED
from nlfem.app.study import make_basis
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force, layer_dofs
from nlfem.norms import l2_error
from nlfem.solve import solve

LAM, MU = 1.0, 0.5
STRATEGIES = ("rays", "indicator")


def run_case(n: int, ratio: float, strategy: str, jitter: float = 0.2) -> dict:
    """One (δ/h, strategy) case: errors, time and nnz."""
    sol = MANUFACTURED["cubic"]
    h = 1.0 / n
    delta = ratio * h
    mesh = meshes.perturbed(meshes.box_with_layer(n, 2 * delta + h), jitter, seed=1)
    basis = make_basis(mesh, "P1")
    D = layer_dofs(basis, 2 * delta)
    f = body_force(basis, sol.body_force(LAM, MU))
    x = interpolate(basis, sol.u)
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, nlfem.LPS(delta, LAM, MU), strategy)
    t_nl = time.perf_counter() - t0
    t0 = time.perf_counter()
    K_loc = local_stiffness(basis, LAM, MU)
    t_loc = time.perf_counter() - t0
    u_nl, _ = solve(K, f, D=D, x=x)
    u_loc, _ = solve(K_loc, f, D=D, x=x)
    eb = make_basis(mesh, "P1", intorder=4)
    body = mesh.subdomains["body"]
    e_nl = l2_error(eb, u_nl, sol.u, elements=body)
    e_loc = l2_error(eb, u_loc, sol.u, elements=body)
    return {"strategy": strategy, "ratio": ratio, "delta": delta, "nnz": int(K.nnz),
            "t_assemble": t_nl, "t_local": t_loc, "err": e_nl, "err_local": e_loc,
            "err_over_local": e_nl / e_loc}


def main(n: int = 8, ratios=(0.5, 1.0, 2.0), strategies=STRATEGIES, verbose: bool = True) -> dict:
    """All cases; returns ``{"rows": [...], "unavailable": [...]}``."""
    rows, unavailable = [], []
    for strategy in strategies:
        for r in ratios:
            try:
                rows.append(run_case(n, r, strategy))
            except ValueError as err:
                if "strategy" not in str(err):
                    raise
                unavailable.append(strategy)
                break
    if verbose:
        print(f"cubic patch test, perturbed mesh, n = {n} cells per body side")
        print(f"{'strategy':>10} {'delta/h':>8} {'nnz':>10} {'assembly':>9} {'local asm':>9} "
              f"{'L2 error':>10} {'/ local':>8}")
        for c in rows:
            print(f"{c['strategy']:>10} {c['ratio']:>8.2f} {c['nnz']:>10} "
                  f"{c['t_assemble']:>8.2f}s {c['t_local']:>8.2f}s {c['err']:>10.3e} "
                  f"{c['err_over_local']:>8.3f}")
        for s in unavailable:
            print(f"{s:>10}: not available in this nlfem build")
    return {"rows": rows, "unavailable": unavailable}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=8, help="cells per body side")
    ap.add_argument("--ratios", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="delta / h")
    args = ap.parse_args()
    main(args.n, tuple(args.ratios))
