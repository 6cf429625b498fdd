"""Tutorial step 1: local linear elasticity with scikit-fem.

The classical problem that every nonlocal result is compared against:
``−div σ(u) = b`` on the unit cube with ``u = u_exact`` on the boundary, for
the cubic manufactured solution of :data:`nlfem.app.scene.MANUFACTURED`, solved
with P1 and P2 elements on meshes of ``n`` cells per side.  The script
prints the L² errors and observed rates, and checks that
:func:`nlfem.fe.local_stiffness` builds the same matrix as the
hand-written scikit-fem form.

Run ``python examples/step1_local.py`` (``--n 2 4 8`` by default; the direct
solver makes P2 at n = 16 take minutes).
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from skfem import (Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector, LinearForm,
                   MeshTet, condense, solve)
from skfem.helpers import ddot, dot, sym_grad, trace

from nlfem import lame_from_young
from nlfem.app.scene import MANUFACTURED

LAM, MU = lame_from_young(1.0, 0.3)
SOLUTION = MANUFACTURED["cubic"]


@BilinearForm
def elasticity(u, v, w):
    """``σ(u) : ε(v)`` with ``σ = λ tr(ε) I + 2 μ ε`` (paper eq. sigma)."""
    eu, ev = sym_grad(u), sym_grad(v)
    return LAM * trace(eu) * trace(ev) + 2.0 * MU * ddot(eu, ev)


@LinearForm
def load(v, w):
    """``b · v`` with ``b = −N u_exact``."""
    return dot(SOLUTION.body_force(LAM, MU)(w.x), v)


def solve_local(n: int, element: str = "P1"):
    """Solve on the unit cube with ``n`` cells per side; return (basis, u, K)."""
    mesh = MeshTet.init_tensor(*[np.linspace(0.0, 1.0, n + 1)] * 3)
    e = ElementTetP1() if element == "P1" else ElementTetP2()
    basis = Basis(mesh, ElementVector(e))
    K = elasticity.assemble(basis)
    f = load.assemble(basis)
    D = basis.get_dofs().all()                     # all boundary dofs
    x = np.zeros(basis.N)
    comp = np.arange(basis.N) % 3                  # dof -> displacement component
    x[D] = SOLUTION.u(basis.doflocs[:, D])[comp[D], np.arange(D.size)]
    u = solve(*condense(K, f, x=x, D=D))
    return basis, u, K


def l2_error(basis, u) -> float:
    """``‖u_h − u_exact‖_{L²}`` with a high-order quadrature."""
    b = Basis(basis.mesh, basis.elem, intorder=6)
    uh = np.asarray(b.interpolate(u))
    ue = SOLUTION.u(np.asarray(b.global_coordinates()))
    return float(np.sqrt(np.sum(np.sum((uh - ue) ** 2, axis=0) * b.dx)))


def main(ns=(2, 4, 8), verbose: bool = True) -> dict:
    """Errors and rates for P1 and P2; returns ``{"P1": [...], "P2": [...], "rates": ...}``."""
    out = {"n": list(ns)}
    for element in ("P1", "P2"):
        errs = [l2_error(*solve_local(n, element)[:2]) for n in ns]
        rates = [math.log(errs[i - 1] / errs[i]) / math.log(ns[i] / ns[i - 1])
                 for i in range(1, len(ns))]
        out[element] = errs
        out[f"rates_{element}"] = rates
        if verbose:
            print(f"{element}: " + ", ".join(f"n={n}: {e:.3e}" for n, e in zip(ns, errs))
                  + "   rates " + ", ".join(f"{r:.2f}" for r in rates))
    # the library's local stiffness is the same scikit-fem form
    from nlfem.fe import local_stiffness

    basis, _, K = solve_local(ns[0], "P1")
    K2 = local_stiffness(basis, LAM, MU)
    out["local_stiffness_difference"] = float(abs(K - K2).max())
    if verbose:
        print(f"max |K_hand - nlfem.fe.local_stiffness| = "
              f"{out['local_stiffness_difference']:.2e}")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 4, 8], help="cells per side")
    args = ap.parse_args()
    main(tuple(args.n))
