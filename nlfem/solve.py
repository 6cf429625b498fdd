"""Volume constraints, loads, solvers and the local (classical) comparison.

* :func:`layer_dofs` – the volume-constraint layer: every dof whose basis
  function reaches within ``width`` of the mesh boundary;
* :func:`body_force` – the load vector ``∫ b·v dx``; surface loads ``∫ t·v ds`` on named
  faces, :func:`traction_load` / :func:`pressure_load`, and a constraint layer next to a
  named face, :func:`layer_dofs_on` (from :mod:`nlfem.loads`);
* :func:`local_stiffness` – scikit-fem linear elasticity with the same λ, μ;
* :func:`matrix_free_operator` – ``K(λ, μ) = K(μ, μ) + Dᵀ diag(W (λ−μ)) D`` applied from
  stored factors (:class:`MatrixFreeOperator`), for when the dilatation form does not fit;
* :func:`solve` – condensation of prescribed dofs and the checks of the condensed system,
  then the solver strategy named by ``method`` (:mod:`nlfem.solvers`: a direct
  factorisation, CG/GMRES preconditioned by pyamg smoothed aggregation (rigid-body
  near-null space) built from a cheap spectrally close operator, ``"auto"``, which
  decides by a predicted fill, memory and time, or a strategy the user registered);
* :func:`l2_error` / :func:`linf_error` – errors against a callable exact field.
"""
from __future__ import annotations

import time
from functools import partial

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .core.assembly import Quadrature, assemble
from .core.factors import gradient_map
from .core.mesh import barycentric_maps, element_volumes
from .core.model import LPS, coefficient_at_points, coefficient_per_element, validate_on_mesh
from .core.options import Options
from .interface.geometry import distance_to_facets
from .loads import (boundary_facets, boundary_names, check_not_constrained, layer_dofs_on,
                    pressure_load, traction_load)
from .solvers import COST_MODEL, available_memory, factorization_estimate, iterative_estimate
from .solvers import Problem as _Problem, SolverOptions as _SolverOptions
from .solvers import amg_preconditioner as _amg, get as _get_solver, methods as _methods
from .solvers import run as _run_solver

__all__ = ["layer_dofs", "boundary_distance", "body_force", "local_stiffness", "solve",
           "l2_error", "linf_error", "interpolate", "rigid_modes", "MatrixFreeOperator",
           "matrix_free_operator", "factorization_estimate", "iterative_estimate",
           "available_memory", "COST_MODEL", "traction_load", "pressure_load", "boundary_facets",
           "boundary_names", "layer_dofs_on", "check_not_constrained"]


def boundary_distance(mesh, x: np.ndarray) -> np.ndarray:
    """Distance from points ``x`` (3, N) to the boundary facets of ``mesh`` (exact).

    Exact point–triangle distances to the facets shortlisted by a KD-tree
    (:func:`nlfem.interface.geometry.distance_to_facets`, the package's one
    closest-point routine).  For a convex mesh this is the distance to ∂Ω̂.
    """
    return distance_to_facets(np.asarray(x, dtype=float), mesh, mesh.boundary_facets())


def layer_dofs(basis, width: float) -> np.ndarray:
    """Dofs of the volume-constraint layer of width ``width`` at the mesh boundary.

    Every dof whose basis function reaches into ``{x : dist(x, ∂Ω̂) < width}`` is
    returned, i.e. all dofs of elements that have a vertex in that layer (for a
    convex Ω̂ the distance to the boundary is concave, so an element meets the
    layer iff one of its vertices does).  ``width = 0`` gives the boundary dofs.
    """
    mesh = basis.mesh
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"layer width must be >= 0, got {width!r}")
    if width == 0:
        return basis.get_dofs().all()
    d = boundary_distance(mesh, mesh.p)
    if np.all(d < width):
        raise ValueError(f"the constraint layer (width {width:g}) covers the whole mesh: "
                         "no free dofs are left; enlarge the mesh or reduce delta")
    elems = np.flatnonzero((d[mesh.t] < width).any(axis=0))
    return np.unique(basis.element_dofs[:, elems].ravel())


def interpolate(basis, f) -> np.ndarray:
    """Nodal interpolant of a vector callable ``f(x)`` (3, N) -> (3, N) as a dof vector."""
    X = basis.doflocs                                  # (3, N) location of each dof
    vals = np.asarray(f(X), dtype=float)
    comp = np.arange(basis.N) % 3
    return vals[comp, np.arange(basis.N)]


def body_force(basis, f) -> np.ndarray:
    """Load vector ``F_i = ∫ b · φ_i dx`` for a vector callable ``b(x)`` (3, ...) -> (3, ...)."""
    from skfem import LinearForm
    from skfem.helpers import dot

    @LinearForm
    def load(v, w):
        return dot(np.asarray(f(w.x)), v)

    return load.assemble(basis)


def _coef_at_qp(spec, basis, name):
    ne = basis.mesh.t.shape[1]
    arr = coefficient_per_element(spec, ne, name)
    tind = getattr(basis, "tind", None)
    if arr is not None:
        if tind is not None:
            arr = arr[tind]
        return np.repeat(arr[:, None], basis.X.shape[1], axis=1)
    X = basis.mapping.F(basis.X) if tind is None else basis.mapping.F(basis.X, tind=tind)
    return coefficient_at_points(spec, X, name)


#: elements per scikit-fem call in :func:`local_stiffness` (its COO arrays hold
#: 144 entries per P1 element, 900 per P2 one: chunks keep them small next to the result)
LOCAL_CHUNK = 250_000


def local_stiffness(basis, lam, mu) -> sp.csr_matrix:
    """Classical linear elasticity ``∫ σ(u) : ε(v) dx`` (scikit-fem) with the same λ, μ.

    ``lam``, ``mu`` accept the same kinds as :class:`nlfem.LPS` (float,
    per-element array, callable).  On large meshes the elements are assembled in
    chunks of :data:`LOCAL_CHUNK` (``basis.with_elements``) and summed, so the peak
    memory stays near the result's instead of scikit-fem's per-entry COO arrays
    (11 GiB for 2·10⁶ P1 elements in one call).  For ``ElementVector(ElementTetP1())`` on
    a whole ``MeshTet`` with λ, μ constant per element (numbers or per-element arrays) the
    element matrices are formed in closed form (constant strains: the one-point rule is
    exact) and summed the same way, without scikit-fem's per-form evaluations; the test
    suite checks the two against each other.
    """
    from skfem import BilinearForm
    from skfem.helpers import ddot, sym_grad, trace

    @BilinearForm
    def elasticity(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return w["lam"] * trace(eu) * trace(ev) + 2.0 * w["mu"] * ddot(eu, ev)

    def part(b):
        return elasticity.assemble(b, lam=_coef_at_qp(lam, b, "lam"),
                                   mu=_coef_at_qp(mu, b, "mu")).tocsr()

    fast = _p1_elasticity(basis, lam, mu)
    if fast is not None:
        return fast
    ne = basis.nelems
    if ne <= LOCAL_CHUNK or getattr(basis, "tind", None) is not None \
            or not hasattr(basis, "with_elements"):
        return part(basis)
    K = None
    for start in range(0, ne, LOCAL_CHUNK):
        Kc = part(basis.with_elements(np.arange(start, min(ne, start + LOCAL_CHUNK))))
        K = Kc if K is None else K + Kc
        del Kc
    K.sort_indices()
    return K


def _p1_elasticity(basis, lam, mu):
    """The P1 elasticity matrix in closed form, or None where the closed form does not apply."""
    import skfem

    mesh = basis.mesh
    el = basis.elem
    if not (isinstance(el, skfem.ElementVector) and type(el.elem) is skfem.ElementTetP1
            and el.dim == 3 and isinstance(mesh, skfem.MeshTet) and mesh.t.shape[0] == 4
            and getattr(basis, "tind", None) is None):
        return None
    t = mesh.t
    ne, nv = t.shape[1], mesh.p.shape[1]
    if basis.N != 3 * nv or not np.array_equal(basis.nodal_dofs,
                                               3 * np.arange(nv) + np.arange(3)[:, None]):
        return None
    def per_element(spec, name):
        if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
            return np.full(ne, float(spec))
        return coefficient_per_element(spec, ne, name)

    lam_e, mu_e = per_element(lam, "lam"), per_element(mu, "mu")
    if lam_e is None or mu_e is None:                   # callables: scikit-fem's quadrature
        return None
    N = 3 * nv
    K = None
    eye = np.eye(3)
    for s in range(0, ne, LOCAL_CHUNK):
        part = slice(s, s + LOCAL_CHUNK)
        tc = t[:, part]
        G = barycentric_maps(mesh, part)[:, :, 1:]              # (nc, 4, 3): ∇φ_a
        vol = element_volumes(mesh, part)
        lc, mc = lam_e[s:s + LOCAL_CHUNK] * vol, mu_e[s:s + LOCAL_CHUNK] * vol
        GG = np.einsum("eai,ebi->eab", G, G)                    # ∇φ_a · ∇φ_b
        Ke = (lc[:, None, None, None, None] * np.einsum("eai,ebj->eaibj", G, G)
              + mc[:, None, None, None, None] * (np.einsum("eab,ij->eaibj", GG, eye)
                                                 + np.einsum("eaj,ebi->eaibj", G, G)))
        dof = (3 * tc.T[:, :, None] + np.arange(3)).reshape(-1, 12)   # (nc, 12): 3 v_a + i
        r = np.broadcast_to(dof[:, :, None], (dof.shape[0], 12, 12)).ravel()
        c = np.broadcast_to(dof[:, None, :], (dof.shape[0], 12, 12)).ravel()
        Kc = sp.csr_matrix((Ke.reshape(-1), (r, c)), shape=(N, N))
        del Ke, r, c
        K = Kc if K is None else K + Kc
        del Kc
    K.sum_duplicates()
    # entries that vanish exactly (scikit-fem stores none) come out as 0 or as products of
    # round-off (~1e-34 of the largest): not stored
    K.data[np.abs(K.data) <= 1e-14 * np.abs(K.data).max()] = 0.0
    K.eliminate_zeros()
    K.sort_indices()
    return K


def rigid_modes(basis) -> np.ndarray:
    """The six rigid motions as dof vectors, shape ``(N, 6)``."""
    X = basis.doflocs
    comp = np.arange(basis.N) % 3
    idx = np.arange(basis.N)
    B = np.zeros((basis.N, 6))
    for k in range(3):
        B[comp == k, k] = 1.0
    x, y, z = X[0, idx], X[1, idx], X[2, idx]
    # rotations about z, x, y: (-y, x, 0), (0, -z, y), (z, 0, -x)
    B[:, 3] = np.where(comp == 0, -y, np.where(comp == 1, x, 0.0))
    B[:, 4] = np.where(comp == 1, -z, np.where(comp == 2, y, 0.0))
    B[:, 5] = np.where(comp == 0, z, np.where(comp == 2, -x, 0.0))
    return B


# --------------------------------------------------------------------------------------------
# Matrix-free operator: K(λ, μ) = K(μ, μ) + Dᵀ diag(W (λ − μ)) D from stored factors
# --------------------------------------------------------------------------------------------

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
        :class:`nlfem.core.assembly.Quadrature` (ray strategy only: the θ map is built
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


# --------------------------------------------------------------------------------------------
# solve: condensation and checks, then the registered strategy (nlfem.solvers)
# --------------------------------------------------------------------------------------------

#: The named ``preconditioner=`` choices of :func:`solve` (AMG on which matrix, or none).
PRECONDITIONERS = ("local", "shear", "system", "none")


def __getattr__(name):
    """``METHODS``: the registered solver strategies, read at each access."""
    if name == "METHODS":
        return _methods()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    """The module's names, with ``METHODS``."""
    return sorted([*globals(), "METHODS"])


class _Condensed(spla.LinearOperator):
    """``v ↦ (K [0; v])[free]`` for a LinearOperator K on the full space."""

    def __init__(self, K, free, n):
        super().__init__(dtype=np.float64, shape=(free.size, free.size))
        self.K, self.free, self.n = K, free, n

    def _matvec(self, v):
        z = np.zeros(self.n)
        z[self.free] = np.asarray(v, dtype=float).ravel()
        return np.asarray(self.K @ z).ravel()[self.free]


def _as_matrix(K):
    """(K, is_sparse) with K a csr_matrix or a LinearOperator; ValueError otherwise."""
    if sp.issparse(K):
        K = sp.csr_matrix(K, dtype=float)
        if not np.all(np.isfinite(K.data)):
            raise ValueError("K contains non-finite entries (NaN or inf)")
        return K, True
    if isinstance(K, spla.LinearOperator):
        return K, False
    if isinstance(K, np.ndarray):
        if K.ndim != 2:
            raise ValueError(f"K must be a 2-D matrix, got an array of shape {K.shape}")
        if not np.all(np.isfinite(K)):
            raise ValueError("K contains non-finite entries (NaN or inf)")
        return sp.csr_matrix(K, dtype=float), True
    raise ValueError(f"K must be a scipy sparse matrix, a dense array or a LinearOperator, "
                     f"got {type(K).__name__}")


def _prescribed(D, n):
    """Sorted unique prescribed dofs from indices or a boolean mask; ValueError when invalid."""
    if D is None:
        return np.array([], dtype=np.int64)
    D = np.asarray(D)
    if D.dtype == bool:
        if D.shape != (n,):
            raise ValueError(f"boolean D must have shape ({n},), got {D.shape}")
        return np.flatnonzero(D).astype(np.int64)
    if D.size and not np.issubdtype(D.dtype, np.integer):
        raise ValueError("D must hold integer dof indices (or be a boolean mask), "
                         f"got dtype {D.dtype}")
    D = np.unique(D.astype(np.int64).ravel())
    if D.size and (D[0] < 0 or D[-1] >= n):
        raise ValueError(f"prescribed dofs D must lie in [0, {n}), got {D[0]}..{D[-1]}")
    return D


def _operator_scale(A):
    """A norm-like scale of A: ``‖A v‖ / ‖v‖`` for a random v (no copy of A)."""
    v = np.random.default_rng(1).standard_normal(A.shape[1])
    return float(np.linalg.norm(A @ v) / np.linalg.norm(v))


def _check_constrained(A, free, D, n, basis):
    """ValueError when a rigid motion (or, without a basis, a translation) vanishing on D is
    a null vector of K: the free body of a nonlocal or local solid has six zero modes."""
    cands = []
    if basis is not None and getattr(basis, "N", None) == n and n % 3 == 0:
        R = rigid_modes(basis)
        R = R / np.linalg.norm(R, axis=0)
        # rigid motions c with (R c)[D] = 0: right singular vectors of R[D] (padded to 6 rows)
        _, s, Vt = np.linalg.svd(np.vstack([R[D], np.zeros((6, 6))]), full_matrices=False)
        null = Vt[s <= 1e-10]
        cands = [R[free] @ c for c in null]
    elif n % 3 == 0:
        comp_d = set(np.unique(D % 3).tolist())
        cands = [(free % 3 == k).astype(float) for k in range(3) if k not in comp_d]
    elif D.size == 0:
        cands = [np.ones(free.size)]
    if not cands:
        return
    scale = _operator_scale(A)
    zero = 0
    for r in cands:
        nr = np.linalg.norm(r)
        if nr > 0 and np.linalg.norm(A @ r) <= 1e-8 * scale * nr:
            zero += 1
    if zero:
        raise ValueError(
            f"K is singular on the free dofs: the prescribed dofs D leave {zero} rigid-body "
            f"mode(s) free ({'no dofs prescribed' if D.size == 0 else f'{D.size} prescribed'}"
            "); prescribe dofs that fix all translations and rotations, e.g. "
            "D = layer_dofs(basis, width)")


def _asymmetry(A) -> float:
    """``|wᵀAv − vᵀAw| / (‖w‖‖Av‖ + ‖v‖‖Aw‖)`` for two random vectors (0 for symmetric A)."""
    rng = np.random.default_rng(12345)
    v, w = rng.standard_normal((2, A.shape[0]))
    Av, Aw = A @ v, A @ w
    den = np.linalg.norm(w) * np.linalg.norm(Av) + np.linalg.norm(v) * np.linalg.norm(Aw)
    return float(abs(w @ Av - v @ Aw) / den) if den > 0 else 0.0


def _default_preconditioner(spec, operator: bool, model, basis):
    """``spec``, or the default choice of :func:`solve` when it is None: ``"shear"`` for an
    operator, ``"local"`` with ``model`` and ``basis``, else ``"system"``."""
    if spec is not None:
        return spec
    return "shear" if operator else ("local" if (model is not None and basis is not None)
                                     else "system")


def _preconditioner(spec, problem):
    """(M, name, setup seconds) for the ``preconditioner=`` choice ``spec`` of :func:`solve`.

    Bound to ``spec`` as :attr:`nlfem.solvers.SolverOptions.preconditioner`; the Krylov
    strategies call it with the condensed :class:`nlfem.solvers.Problem`.
    """
    t0 = time.perf_counter()
    A, free, n = problem.A, problem.free, problem.n
    basis, model = problem.basis, problem.model
    mf = isinstance(A, MatrixFreeOperator)
    spec = _default_preconditioner(spec, mf, model, basis)
    if isinstance(spec, str):
        if spec not in PRECONDITIONERS:
            raise ValueError(f"unknown preconditioner {spec!r}; allowed: "
                             f"{', '.join(PRECONDITIONERS)}, a sparse matrix or a LinearOperator")
        if spec == "none":
            return None, "none", 0.0
        name = f"amg-{spec}"
        if spec == "system":
            if not sp.issparse(A):
                raise ValueError("preconditioner='system' needs an assembled sparse K; "
                                 "use 'shear' or 'local' for a LinearOperator")
            P = A
        elif spec == "shear" and mf:
            P = A.Ks
        else:
            if basis is None or model is None:
                raise ValueError(f"preconditioner={spec!r} needs basis= and model= (the LPS "
                                 "model K was assembled from)")
            if spec == "local":
                P = local_stiffness(basis, model.lam, model.mu)[free][:, free]
            else:
                P = assemble(basis, LPS(model.horizon, lam=model.mu, mu=model.mu))[free][:, free]
    elif sp.issparse(spec) or isinstance(spec, np.ndarray):
        P = sp.csr_matrix(spec, dtype=float)
        if P.shape == (n, n):
            P = P[free][:, free]
        elif P.shape != (free.size, free.size):
            raise ValueError(f"preconditioner matrix has shape {P.shape}, expected ({n}, {n}) "
                             f"(full space) or ({free.size}, {free.size}) (free dofs)")
        if not np.all(np.isfinite(P.data)):
            raise ValueError("preconditioner matrix contains non-finite entries (NaN or inf)")
        name = "amg-user"
    elif isinstance(spec, spla.LinearOperator):
        if spec.shape != (free.size, free.size):
            raise ValueError(f"preconditioner operator has shape {spec.shape}, expected "
                             f"({free.size}, {free.size}) (the free dofs)")
        return spec, "user", 0.0
    else:
        raise ValueError(f"preconditioner must be one of {', '.join(PRECONDITIONERS)}, a sparse "
                         f"matrix or a LinearOperator, got {type(spec).__name__}")
    M = _amg(P, problem.near_null, problem.symmetric)
    return M, name, time.perf_counter() - t0


def solve(K, f, D=None, x=None, method: str = "auto", tol: float = 1e-10, maxiter: int = 2000,
          basis=None, symmetric: bool | None = None, *, model=None, preconditioner=None,
          memory_limit: float | None = None):
    r"""Solve ``K u = f`` with the dofs ``D`` prescribed to ``x[D]`` (condensation).

    The free dofs ``F`` solve ``K_FF u_F = f_F − K_FD x_D``; after the checks below the
    condensed system goes, as a :class:`nlfem.solvers.Problem`, to the solver strategy
    registered under ``method`` (:mod:`nlfem.solvers`; add one with
    :func:`nlfem.solvers.register`).

    Parameters
    ----------
    K
        The matrix (scipy sparse or dense, scikit-fem numbering) or a
        :class:`scipy.sparse.linalg.LinearOperator` such as
        :func:`matrix_free_operator` (Krylov methods only).
    f
        Load vector, shape ``(n,)``.
    D, x
        Prescribed dofs (indices or a boolean mask) and a full-length vector holding
        their values (default 0).
    method
        A registered strategy (:func:`nlfem.solvers.methods`); built in:
        ``"direct"``: SuperLU (minimum-degree ordering on ``A + Aᵀ`` without pivoting for
        a symmetric K, i.e. a Cholesky-like factorisation; column ordering with
        pivoting otherwise).
        ``"cg"`` (alias ``"amg-cg"``): conjugate gradients preconditioned by one
        smoothed-aggregation V-cycle (pyamg) with the six rigid motions as near-null
        space (``basis`` given), restricted to the free dofs.
        ``"gmres"`` (alias ``"amg-gmres"``): the same preconditioner with restarted
        GMRES (non-symmetric K).
        ``"auto"``: ``"direct"`` when the predicted factorisation
        (:func:`factorization_estimate`) fits in ``memory_limit`` and is predicted
        faster than AMG-CG (:func:`iterative_estimate`); the reason is returned.
    tol, maxiter
        Relative residual ``‖A u_F − b‖ ≤ tol ‖b‖`` and iteration limit (Krylov).
    basis
        The vector basis of K: rigid modes for AMG and for the free-body check.
    symmetric
        ``None`` (default): detected (two random probes); ``True`` checks it;
        ``False`` declares K non-symmetric (``"cg"`` is then refused).
    model
        The :class:`nlfem.LPS` K was assembled from, for ``preconditioner="local"``
        / ``"shear"``.
    preconditioner
        ``"local"`` (AMG on scikit-fem's local elasticity with the same λ, μ: cheap,
        spectrally equivalent for δ ∝ h; default when ``model`` and ``basis`` are
        given), ``"shear"`` (AMG on the nonlocal shear matrix ``K(μ, μ)``: default for a
        :class:`MatrixFreeOperator`, which stores it; assembled on demand otherwise),
        ``"system"`` (AMG on K itself; default otherwise), ``"none"``, a sparse
        matrix on the full or free space (AMG on it) or a LinearOperator on the free
        dofs (used as is).
    memory_limit
        Bytes the direct factorisation may use under ``"auto"`` (default: half the
        available memory).

    Returns
    -------
    u : ndarray
        The full solution vector (``u[D] = x[D]``).
    info : dict
        ``method``, ``reason`` (why this method), ``preconditioner``, ``iterations``
        (0 for direct), ``residual`` (relative, on the free dofs), ``time`` and
        ``setup_time`` (seconds), ``free_dofs``, ``nnz`` (of the condensed matrix, or
        of the stored factors; of K when condensed as an operator), ``condensed``
        (``"copy"``: ``K_FF`` formed; ``"operator"``: products ``(K [0; v])_F``, for
        ``"cg"``/``"gmres"`` on a K with at least :data:`CONDENSE_COPY_NNZ` entries and a
        preconditioner other than ``"system"``, so that the peak memory is K's),
        ``symmetric``, ``factor_nnz`` (direct), ``amg_levels``
        (AMG) and ``estimate`` (``"auto"``), and what a user strategy adds.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite K, f or x[D], invalid D, a free body (rigid modes not
        fixed by D), a non-symmetric K with ``"cg"``, unknown method or
        preconditioner, or a singular condensed matrix.
    RuntimeError
        A Krylov method did not reach ``tol`` in ``maxiter`` iterations.
    """
    t0 = time.perf_counter()
    resolved, _ = _get_solver(method)             # an unknown method fails before any work
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise ValueError(f"tol must lie in (0, 1), got {tol!r}")
    if int(maxiter) != maxiter or maxiter < 1:
        raise ValueError(f"maxiter must be a positive integer, got {maxiter!r}")
    K, sparse = _as_matrix(K)
    n = K.shape[0]
    if K.shape != (n, n):
        raise ValueError(f"K must be square, got shape {K.shape}")
    f = np.asarray(f, dtype=float)
    if f.shape != (n,):
        raise ValueError(f"load vector has shape {f.shape}, expected ({n},)")
    if not np.all(np.isfinite(f)):
        raise ValueError("load vector f contains non-finite entries (NaN or inf)")
    D = _prescribed(D, n)
    if x is None:
        u = np.zeros(n)
    else:
        u = np.array(x, dtype=float)
        if u.shape != (n,):
            raise ValueError(f"prescribed-value vector x has shape {u.shape}, expected ({n},)")
        if not np.all(np.isfinite(u[D])):
            raise ValueError("prescribed values x[D] contain non-finite entries (NaN or inf)")
    free = np.setdiff1d(np.arange(n), D)
    if free.size == 0:
        raise ValueError("all dofs are prescribed: nothing to solve")
    if isinstance(K, MatrixFreeOperator) and K.dofs is None:
        basis = K.basis if basis is None else basis
        model = K.model if model is None else model
    if memory_limit is not None and not (np.isfinite(memory_limit) and memory_limit > 0):
        raise ValueError(f"memory_limit must be a positive number of bytes, got {memory_limit!r}")

    # Krylov methods need only products: a large K is condensed as an operator on the
    # free dofs instead of a copy of K_FF (which, with K, doubles the peak memory)
    spec = _default_preconditioner(preconditioner, isinstance(K, MatrixFreeOperator), model, basis)
    as_operator = (sparse and resolved in ("cg", "gmres") and K.nnz >= CONDENSE_COPY_NNZ
                   and not (isinstance(spec, str) and spec == "system"))
    A, rhs = _condense(K, sparse and not as_operator, f, u, D, free, n)
    _check_constrained(A, free, D, n, basis)
    symmetric, asym = _symmetry(A, symmetric)

    problem = _Problem(
        A=A, b=rhs, free=free, n=n, symmetric=symmetric, asymmetry=asym, basis=basis,
        model=model,
        near_null=rigid_modes(basis)[free] if basis is not None and basis.N == n else None)
    options = _SolverOptions(tol=float(tol), maxiter=int(maxiter),
                             preconditioner=partial(_preconditioner, preconditioner),
                             memory_limit=memory_limit)
    uf, sinfo = _run_solver(method, problem, options)
    u[free] = uf
    info = {"free_dofs": int(free.size), "nnz": problem.nnz or (int(K.nnz) if sparse else 0),
            "symmetric": symmetric, "condensed": "operator" if as_operator or not sparse
            else "copy"}
    info.update(sinfo)
    info["time"] = time.perf_counter() - t0
    return u, info


#: stored entries of a sparse K above which the Krylov methods condense it as an operator
#: (``v ↦ (K [0; v])_F``) instead of copying ``K_FF`` (:func:`solve`)
CONDENSE_COPY_NNZ = 50_000_000


def _condense(K, sparse, f, u, D, free, n):
    """The condensed system ``(A, rhs)``: ``A = K_FF``, ``rhs = f_F − K_FD x_D``."""
    uD = np.zeros(n)
    uD[D] = u[D]
    if sparse:
        KF = K[free]
        return KF[:, free].tocsr(), f[free] - KF @ uD
    A = K.restrict(free) if isinstance(K, MatrixFreeOperator) else _Condensed(K, free, n)
    return A, f[free] - np.asarray(K @ uD).ravel()[free]


def _symmetry(A, symmetric):
    """``(symmetric, asymmetry)``: detected when ``symmetric`` is None, checked when True."""
    asym = 0.0 if isinstance(A, MatrixFreeOperator) else _asymmetry(A)  # MF: by construction
    detected = asym <= 1e-10
    if symmetric is None:
        return detected, asym
    if symmetric and not detected:
        raise ValueError(f"symmetric=True but K is not symmetric on the free dofs (relative "
                         f"asymmetry {asym:.2g}); pass symmetric=False and use method='gmres' "
                         "or 'direct'")
    return bool(symmetric), asym


def l2_error(basis, uh, exact, elements=None) -> float:
    """``‖u_h − u‖_{L²}`` with ``u`` a vector callable, on all (or selected) elements."""
    diff = _diff_at_qp(basis, uh, exact)
    dx = basis.dx
    e2 = (diff ** 2).sum(axis=0) * dx
    if elements is not None:
        e2 = e2[elements]
    return float(np.sqrt(e2.sum()))


def linf_error(basis, uh, exact, elements=None) -> float:
    """Largest pointwise error at the quadrature points (a discrete L∞ norm)."""
    diff = _diff_at_qp(basis, uh, exact)
    a = np.sqrt((diff ** 2).sum(axis=0))
    if elements is not None:
        a = a[elements]
    return float(a.max())


def _diff_at_qp(basis, uh, exact):
    uq = np.asarray(basis.interpolate(uh))                   # (3, ne, nq)
    xq = basis.mapping.F(basis.X)                       # (3, ne, nq)
    return uq - np.asarray(exact(xq))
