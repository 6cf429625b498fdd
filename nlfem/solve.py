"""Solve ``K u = f`` with prescribed dofs: condensation, checks, then a solver strategy.

:func:`solve` condenses the prescribed dofs, checks the condensed system (shapes, finite
values, a free body, symmetry) and hands it to the strategy named by ``method``
(:mod:`nlfem.solvers`: a direct factorisation, CG/GMRES preconditioned by pyamg
smoothed aggregation (rigid-body near-null space) built from a cheap spectrally close
operator, ``"auto"``, which decides by a predicted fill, memory and time, or a strategy
the user registered).

What this module held in release 0.2 lives below it now and is still importable from
here (CHANGELOG.md): the constraint layers and loads in :mod:`nlfem.loads`
(:func:`~nlfem.loads.layer_dofs`, :func:`~nlfem.loads.body_force`, ...), the distance to
the boundary in :mod:`nlfem.core.geometry`, the local FE in :mod:`nlfem.fe`
(:func:`~nlfem.fe.local_stiffness`, :func:`~nlfem.fe.rigid_modes`,
:func:`~nlfem.fe.interpolate`), the matrix-free operator in :mod:`nlfem.matrix_free` and the
error norms in :mod:`nlfem.norms`.
"""
from __future__ import annotations

import time
from functools import partial

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .core.assembly import assemble
from .core.model import LPS
from .fe import local_stiffness, rigid_modes
from .matrix_free import MatrixFreeOperator
from .solvers import Problem as _Problem, SolverOptions as _SolverOptions
from .solvers import amg_preconditioner as _amg, get as _get_solver, methods as _methods
from .solvers import run_strategy as _run_solver

# release 0.2 kept these here; they moved below this module and mean the same things
from .core.geometry import boundary_distance  # noqa: F401
from .fe import interpolate  # noqa: F401
from .loads import (body_force, boundary_facets, boundary_names,  # noqa: F401
                    check_not_constrained, layer_dofs, layer_dofs_on, pressure_load,
                    traction_load)
from .matrix_free import matrix_free_operator  # noqa: F401
from .norms import l2_error, linf_error  # noqa: F401
from .solvers import (COST_MODEL, available_memory, factorization_estimate,  # noqa: F401
                      iterative_estimate)

__all__ = ["solve", "PRECONDITIONERS", "CONDENSE_COPY_NNZ"]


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
    :func:`nlfem.register` with a :class:`nlfem.SolverStrategy`).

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
