"""The LPS stiffness as a matrix-free operator from stored factors.

``K(λ, μ) = K(μ, μ) + Dᵀ diag(W (λ−μ)) D`` applied from the shear matrix and the
dilatation map (:class:`MatrixFreeOperator`, built by :func:`matrix_free_operator`), for
when the dilatation form (whose pattern couples dofs up to 2δ apart) does not fit in
memory; :func:`nlfem.solve.solve` takes it with its Krylov methods.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .core.assembly import assemble
from .core.factors import gradient_map
from .core.model import LPS, coefficient_at_points, coefficient_per_element, validate_on_mesh
from .core.options import Options
from .core.quadrature import Quadrature

__all__ = ["MatrixFreeOperator", "matrix_free_operator"]


class MatrixFreeOperator(spla.LinearOperator):
    r"""``K u = K_s u + Dᵀ (c ⊙ (D u))`` from stored factors, a symmetric LinearOperator.

    ``K_s = K(μ, μ)`` is the assembled LPS matrix with λ replaced by μ (shear form
    only, eq. Ldel_s_2, whose pattern reaches δ instead of 2δ), ``D`` the dilatation
    map ``D u = θ_u`` at the outer quadrature points (eq. Ldel_d_2,
    :func:`nlfem.core.factors.gradient_map`) and ``c = W (λ − μ)`` the outer weights
    times λ − μ there, so that ``K_s + Dᵀ diag(c) D`` is the matrix :func:`nlfem.assemble`
    returns for the full model (to rounding).  Build it with
    :func:`matrix_free_operator`.

    Attributes
    ----------
    Ks : csr_matrix, shape (n, n)
        The shear matrix ``K(μ, μ)``.
    D : csr_matrix, shape (m, n)
        The θ rows of the outer points with ``c ≠ 0`` (the others are not stored).
    c : ndarray, shape (m,)
        ``W (λ − μ)`` at those points.
    basis, model
        What it was built from; :func:`solve` takes the rigid modes and the
        ``"local"`` preconditioner from them (unrestricted operators only).
    dofs : ndarray or None
        The dofs of the full space this operator acts on (``None``: all; set by
        :meth:`restrict`).
    """

    def __init__(self, Ks, D, c, basis=None, model=None, dofs=None):
        Ks = sp.csr_matrix(Ks)
        D = sp.csr_matrix(D)
        c = np.asarray(c, dtype=float)
        n = Ks.shape[0]
        if Ks.shape != (n, n):
            raise ValueError(f"shear matrix Ks must be square, got shape {Ks.shape}")
        if D.shape[1] != n or c.shape != (D.shape[0],):
            raise ValueError(f"dilatation factors do not match: Ks {Ks.shape}, D {D.shape}, "
                             f"c {c.shape}")
        for name, arr in (("Ks", Ks.data), ("D", D.data), ("c", c)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"matrix-free factor {name} contains non-finite entries")
        super().__init__(dtype=np.float64, shape=(n, n))
        self.Ks, self.D, self.c = Ks, D, c
        self.basis, self.model = basis, model
        self.dofs = None if dofs is None else np.asarray(dofs, dtype=np.int64)

    def _matvec(self, u):
        u = np.asarray(u, dtype=float).ravel()
        return self.Ks @ u + self.D.T @ (self.c * (self.D @ u))

    def _matmat(self, U):
        return self.Ks @ U + self.D.T @ (self.c[:, None] * (self.D @ U))

    def _adjoint(self):
        return self

    @property
    def nbytes(self) -> int:
        """Memory of the stored factors in bytes (CSR data, indices and indptr, and c)."""
        def csr(A):
            return A.data.nbytes + A.indices.nbytes + A.indptr.nbytes
        return int(csr(self.Ks) + csr(self.D) + self.c.nbytes)

    @property
    def nnz(self) -> int:
        """Stored nonzeros ``nnz(K_s) + nnz(D)``."""
        return int(self.Ks.nnz + self.D.nnz)

    def restrict(self, dofs) -> "MatrixFreeOperator":
        """The operator on the sub-space ``dofs`` (rows and columns), as condensation does.

        ``K_s[dofs][:, dofs] + D[:, dofs]ᵀ diag(c) D[:, dofs]``; rows of ``D`` without an
        entry in ``dofs`` are dropped.
        """
        dofs = np.asarray(dofs, dtype=np.int64)
        Ks = self.Ks[dofs][:, dofs].tocsr()
        Dd = self.D[:, dofs].tocsr()
        keep = np.flatnonzero(np.diff(Dd.indptr))
        full = dofs if self.dofs is None else self.dofs[dofs]
        return MatrixFreeOperator(Ks, Dd[keep], self.c[keep], self.basis, self.model, full)

    def toarray(self) -> np.ndarray:
        """Dense matrix (for tests on small problems)."""
        return (self.Ks + self.D.T @ sp.diags(self.c) @ self.D).toarray()


def _dilatation_weights(G, model, nelems):
    """``W (λ − μ)`` at the points of a gradient map, as :func:`nlfem.assemble` evaluates it."""
    vals = {}
    for name in ("lam", "mu"):
        spec = getattr(model, name)
        arr = coefficient_per_element(spec, nelems, name)
        vals[name] = arr[G.elements] if arr is not None else coefficient_at_points(spec, G.x, name)
    validate_on_mesh(model, vals["lam"], vals["mu"])
    return G.weights * (vals["lam"] - vals["mu"])


def matrix_free_operator(basis, model, *, quadrature=None, threads=None,
                         progress: bool = False) -> MatrixFreeOperator:
    r"""The LPS stiffness as a LinearOperator from stored factors (no dilatation assembly).

    .. math::
        K(\lambda,\mu)\,u = K(\mu,\mu)\,u + D^\mathsf{T}\big(W(\lambda-\mu)\odot D u\big),

    with ``K(μ, μ) = nlfem.assemble(basis, LPS(δ, lam=μ, mu=μ))`` (the shear form
    Ldel_s_2 alone: with λ = μ the dilatation form Ldel_d_2 vanishes) and
    ``D = gradient_map(basis, model).theta_matrix()`` (``D u = θ_u`` at the outer
    points, weights ``W``).  It equals ``nlfem.assemble(basis, model) @ u`` to
    rounding, without forming ``Dᵀ diag(W (λ−μ)) D`` (whose pattern couples dofs up
    to 2δ apart).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble` (the plain LPS form; interface variants are not
        factored).
    quadrature
        :class:`nlfem.core.quadrature.Quadrature` (ray strategy only: the θ map is built
        with rays).
    threads, progress
        Passed to the assembly of ``K(μ, μ)``.

    Returns
    -------
    MatrixFreeOperator
        With ``matvec``, ``shape``, ``nbytes`` (factor memory) and ``nnz``.
    """
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    quad = quadrature or Quadrature()
    if quad.strategy != "rays":
        raise ValueError(f"matrix_free_operator needs the 'rays' quadrature strategy "
                         f"(the θ map is built with rays), got {quad.strategy!r}")
    shear = LPS(model.horizon, lam=model.mu, mu=model.mu)
    Ks = assemble(basis, shear, quad, options=Options(threads=threads, progress=progress))
    G = gradient_map(basis, model, quadrature=quad, progress=progress)
    c = _dilatation_weights(G, model, basis.mesh.t.shape[1])
    keep = np.flatnonzero(c != 0.0)
    D = G.theta_matrix()[keep]
    return MatrixFreeOperator(Ks, D, c[keep], basis=basis, model=model)
