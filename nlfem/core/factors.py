r"""Sparse factors of the nonlocal forms at outer quadrature points.

The nonlocal gradient (paper §5, used by the interface operator ``L_Γδ``)

.. math::
    \mathcal G u(x) = \frac{3}{|B_\delta|}\int_{\hat\Omega\cap B_\delta(x)}
        (u(y)-u(x))\otimes\frac{y-x}{|y-x|^2}\,dy ,\qquad
    \theta_u(x) = \operatorname{tr}\mathcal G u(x)

(θ is the dilatation of eq. Ldel_d_2) is a sparse linear map from dofs to
values at the outer quadrature points.  :func:`gradient_map` builds it once
with the same ray quadrature as :func:`nlfem.assemble`, for all elements or
only for those that need it (e.g. the elements meeting an interface band), so
that double integrals such as ``∫ c θ_u θ_v`` become products of sparse
matrices (``Dᵀ diag(W c) D``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import kernels as _kernels
from .assembly import Quadrature, check_walks, setup
from .model import LPS, ball_volume
from .threads import default_threads

__all__ = ["GradientMap", "gradient_map"]


@dataclass(frozen=True)
class GradientMap:
    """The nonlocal gradient 𝒢 at the outer points of selected elements.

    Attributes
    ----------
    x : (3, M) outer quadrature points
    weights : (M,) their quadrature weights (``Σ weights = `` volume of the elements)
    elements : (M,) the element holding each point
    W : csr_matrix (3M, N/3)
        ``𝒢u(x_p)_{ij} = Σ_g W[3p + j, g] u_{g,i}`` (scalar basis functions g, vector
        dofs ``3 g + i`` in scikit-fem's numbering).
    """

    x: np.ndarray
    weights: np.ndarray
    elements: np.ndarray
    W: sp.csr_matrix

    @property
    def npoints(self) -> int:
        """Number of outer points M."""
        return self.x.shape[1]

    def gradient(self, u: np.ndarray) -> np.ndarray:
        """``𝒢u`` at every point, shape ``(3, 3, M)`` (``[i, j, p]`` = ∂-like u_i/x_j)."""
        U = np.asarray(u, dtype=float).reshape(-1, 3)          # (N/3, 3): U[g, i]
        G = (self.W @ U).reshape(self.npoints, 3, 3)         # [p, j, i]
        return np.transpose(G, (2, 1, 0)).copy()

    def theta(self, u: np.ndarray) -> np.ndarray:
        """Dilatation ``θ_u = tr 𝒢u`` at every point, shape ``(M,)``."""
        return np.einsum("iip->p", self.gradient(u))

    def theta_matrix(self) -> sp.csr_matrix:
        """``D`` with ``D @ u = θ_u`` at the points, shape ``(M, N)``."""
        W = self.W.tocoo()
        p, j = np.divmod(W.row, 3)
        return sp.csr_matrix((W.data, (p, 3 * W.col + j)),
                             shape=(self.npoints, 3 * self.W.shape[1]))

    def gradient_matrix(self) -> sp.csr_matrix:
        """``G`` with ``(G @ u)[9 p + 3 i + j] = 𝒢u(x_p)_{ij}``, shape ``(9M, N)``."""
        W = self.W.tocoo()
        p, j = np.divmod(W.row, 3)
        rows = np.concatenate([9 * p + 3 * i + j for i in range(3)])
        cols = np.concatenate([3 * W.col + i for i in range(3)])
        vals = np.tile(W.data, 3)
        return sp.csr_matrix((vals, (rows, cols)), shape=(9 * self.npoints, 3 * self.W.shape[1]))


def gradient_map(basis, model: LPS, elements=None, *, quadrature: Quadrature | None = None,
                 progress: bool = False) -> GradientMap:
    """Nonlocal gradient map 𝒢 at the outer points of ``elements`` (default: all).

    Same quadrature as :func:`nlfem.assemble` (rays split at element faces,
    truncated exactly at δ and at the mesh boundary), so
    ``Dᵀ diag(W (λ−μ)) D`` with ``D = gradient_map(...).theta_matrix()`` over
    all elements reproduces the dilatation part of the assembled matrix.
    """
    mesh = basis.mesh
    els = np.arange(mesh.t.shape[1]) if elements is None else np.unique(np.asarray(elements))
    els = els.astype(np.int64)
    if els.size == 0:
        raise ValueError("gradient_map needs at least one element")
    su = setup(basis, model.horizon, quadrature, els, threads=default_threads(),
               progress=progress, morton=False)
    r, (lptr, lsets) = su.rays(), (su.groups.lptr, su.groups.lsets)
    nq = su.bary.shape[0]
    sizes = np.repeat(np.diff(lptr), nq)
    optr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    ocol = np.empty(optr[-1], np.int64)
    oval = np.empty(3 * optr[-1])
    loc_of = -np.ones(su.nsdofs, np.int64)
    check_walks(*_kernels.gradient_weights(els, r.A, r.nbr, r.edofs, r.deg, r.lamq, r.X, r.dirs,
                                           r.dw, r.gx, r.gw, r.delta,
                                           3.0 / ball_volume(r.delta), lptr, lsets, optr, ocol,
                                           oval, loc_of, r.maxseg))
    X, Wq, nsdofs = su.X, su.W, su.nsdofs
    M = els.size * nq
    # CSR straight from the kernel's layout (oval reordered in place): memory ~ the result
    itype = np.int32 if max(oval.size, nsdofs) < 2 ** 31 - 1 else np.int64
    indptr = np.empty(3 * M + 1, itype)
    indices = np.empty(oval.size, itype)
    _kernels.gradient_csr(optr, ocol, oval, indptr, indices)
    del ocol
    W = sp.csr_matrix((oval, indices, indptr), shape=(3 * M, nsdofs))
    W.eliminate_zeros()
    return GradientMap(x=X[els].reshape(-1, 3).T.copy(), weights=Wq[els].ravel().copy(),
                       elements=np.repeat(els, nq), W=W)
