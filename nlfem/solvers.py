r"""Solver strategies for the condensed system ``A u_F = b``, and their registry.

:func:`nlfem.solve.solve` condenses the prescribed dofs, checks the system (shapes,
finite values, rigid modes, symmetry) and hands it, as a :class:`Problem`, to the
strategy named by ``method``, with the settings as :class:`SolverOptions`.  A strategy
is a function::

    def strategy(problem: Problem, options: SolverOptions) -> tuple[np.ndarray, dict]: ...

returning the solution on the free dofs and an info dict (``iterations``,
``preconditioner``, ``setup_time``, …; ``method`` and ``reason`` when it chose another
strategy, as ``"auto"`` does).  Built in:

* ``"direct"`` – SuperLU (Cholesky-like for a symmetric A);
* ``"cg"`` (alias ``"amg-cg"``) – conjugate gradients with an AMG V-cycle;
* ``"gmres"`` (alias ``"amg-gmres"``) – restarted GMRES with the same preconditioner;
* ``"auto"`` – ``"direct"`` or the Krylov method by the predicted cost
  (:data:`COST_MODEL`, :func:`factorization_estimate`, :func:`iterative_estimate`).

A user adds one as a :class:`SolverStrategy` (the same protocol as the interface
variants, surface models and region kinds of :mod:`nlfem.core.registry`) with
:func:`register`, after which ``solve(..., method="name")`` and the scene's
``[solver] method = "name"`` use it:

>>> import scipy.sparse.linalg as spla
>>> import nlfem
>>> from nlfem import solvers
>>> def bicgstab(problem, options):
...     M, name, setup = solvers.build_preconditioner(problem, options)
...     u, flag = spla.bicgstab(problem.A, problem.b, rtol=options.tol,
...                             maxiter=options.maxiter, M=M)
...     return u, {"preconditioner": name, "setup_time": setup}
>>> _ = nlfem.register(nlfem.SolverStrategy("bicgstab", bicgstab))
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._compat import renamed as _renamed
from .core.registry import SolverStrategy, register, solver_names, solver_strategy, unregister

__all__ = ["Problem", "SolverOptions", "SolverStrategy", "register", "unregister", "methods", "get", "run_strategy",
           "build_preconditioner", "amg_preconditioner", "relative_residual",
           "direct", "cg", "gmres", "auto", "COST_MODEL", "factorization_estimate",
           "iterative_estimate", "available_memory"]


# --------------------------------------------------------------------------------------------
# what a strategy receives
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Problem:
    """The condensed system ``A u_F = b`` on the free dofs, as a strategy receives it.

    Attributes
    ----------
    A : csr_matrix or LinearOperator, shape (m, m)
        The operator on the free dofs (``K_FF``).
    b : ndarray, shape (m,)
        The right-hand side ``f_F − K_FD x_D``.
    free : ndarray of int, shape (m,)
        The free dofs in the numbering of the full space.
    n : int
        Dofs of the full space.
    symmetric : bool
        Whether ``A`` is symmetric (detected or declared by the caller).
    asymmetry : float
        The measured relative asymmetry of ``A`` (0 for a symmetric one), for messages.
    basis, model
        The scikit-fem basis and the :class:`nlfem.LPS` model ``K`` came from, or ``None``.
    near_null : ndarray, shape (m, k), or None
        A near-null space of ``A`` for AMG: the six rigid motions on the free dofs when
        the basis is known.
    """

    A: Any
    b: np.ndarray
    free: np.ndarray
    n: int
    symmetric: bool = True
    asymmetry: float = 0.0
    basis: Any = None
    model: Any = None
    near_null: np.ndarray | None = None

    @property
    def sparse(self) -> bool:
        """``True`` when ``A`` is an assembled sparse matrix (something to factor)."""
        return sp.issparse(self.A)

    @property
    def nnz(self) -> int:
        """Stored nonzeros of ``A`` (0 for an operator that does not say)."""
        return int(getattr(self.A, "nnz", 0))


@dataclass(frozen=True)
class SolverOptions:
    """How to solve: the settings :func:`nlfem.solve.solve` passes to every strategy.

    Attributes
    ----------
    tol : float
        Relative residual ``‖A u − b‖ ≤ tol ‖b‖`` (iterative strategies).
    maxiter : int
        Iteration limit (iterative strategies).
    preconditioner : callable or None
        ``preconditioner(problem) -> (M, name, setup_seconds)`` builds the
        preconditioner the caller asked for (called only by strategies that use one;
        :func:`nlfem.solve.solve` passes its ``preconditioner=`` choice here).  ``None``:
        AMG on ``A`` itself for an assembled ``A``, none otherwise.
    memory_limit : float or None
        Bytes a direct factorisation may use under ``"auto"`` (``None``: half the
        available memory).
    """

    tol: float = 1e-10
    maxiter: int = 2000
    preconditioner: Callable | None = None
    memory_limit: float | None = None


# --------------------------------------------------------------------------------------------
# the registry
# --------------------------------------------------------------------------------------------

def methods(aliases: bool = False) -> tuple[str, ...]:
    """The registered method names in registration order (then the aliases, if asked)."""
    return solver_names(aliases)


def get(name: str) -> tuple[str, Callable]:
    """``(canonical name, strategy function)`` of a method name or alias.

    Raises
    ------
    ValueError
        One line naming the registered choices, for an unknown name.
    """
    s = solver_strategy(name)
    return s.name, s.run


def relative_residual(A, b, u) -> float:
    """``‖A u − b‖ / ‖b‖`` (``‖A u‖`` for ``b = 0``)."""
    r = np.linalg.norm(A @ u - b)
    nb = np.linalg.norm(b)
    return float(r / nb) if nb > 0 else float(np.linalg.norm(A @ u))


def run_strategy(method: str, problem: Problem,
                 options: SolverOptions | None = None) -> tuple[np.ndarray, dict]:
    """Solve ``problem`` with the strategy ``method`` (a name or alias).

    Returns
    -------
    u_free : ndarray, shape (m,)
    info : dict
        The strategy's info, with ``method`` (the canonical name, or the one the
        strategy chose) and ``reason`` (``"requested"`` unless the strategy says why),
        ``iterations`` and ``setup_time`` (0 unless reported) and ``residual`` (the
        relative residual of the returned solution, computed here).

    Raises
    ------
    ValueError
        An unknown method, a solution of the wrong shape, or a non-finite residual
        (a singular ``A``).
    """
    strategy = solver_strategy(method)
    canon = strategy.name
    if strategy.symmetric_only and not problem.symmetric:
        raise ValueError(f"method={canon!r} needs a symmetric K, but K is not symmetric "
                         f"(relative asymmetry {problem.asymmetry:.2g}); use method='gmres' "
                         "or 'direct'")
    if not strategy.operators and not problem.sparse:
        raise ValueError(f"method={canon!r} needs an assembled sparse K; a LinearOperator is "
                         "solved with 'cg' or 'gmres'")
    options = SolverOptions() if options is None else options
    uf, sub = strategy.run(problem, options)
    uf = np.asarray(uf, dtype=float).ravel()
    m = problem.free.size
    if uf.shape != (m,):
        raise ValueError(f"solver strategy {canon!r} returned a solution of shape {uf.shape}, "
                         f"expected ({m},) (the free dofs)")
    info = {"method": canon, "reason": "requested"}
    info.update(sub or {})
    info.setdefault("iterations", 0)
    info.setdefault("setup_time", 0.0)
    res = relative_residual(problem.A, problem.b, uf)
    if not np.isfinite(res):
        raise ValueError(f"K is singular or numerically singular on the free dofs (relative "
                         f"residual {res:.3g} after the {info['method']} solve); check the "
                         "constraints D")
    info["iterations"] = int(info["iterations"])
    info["residual"] = res
    return uf, info


# --------------------------------------------------------------------------------------------
# preconditioners
# --------------------------------------------------------------------------------------------

def amg_preconditioner(P, near_null=None, symmetric: bool = True):
    """One smoothed-aggregation V-cycle (pyamg) on the sparse matrix ``P``.

    The coarsest level is solved by sparse LU (pyamg's default dense pseudo-inverse of a
    ~600-dof level costs seconds) and has at most 500 dofs and at most 1/20 of ``P``.

    Parameters
    ----------
    P : sparse matrix, shape (m, m)
    near_null : ndarray, shape (m, k), optional
        Near-null space (e.g. the rigid motions); default pyamg's constant vector.
    symmetric : bool
        Symmetric or non-symmetric smoothed aggregation.

    Returns
    -------
    LinearOperator
        With ``levels``, the depth of the hierarchy.
    """
    import pyamg

    P = sp.csr_matrix(P)
    coarse = int(max(50, min(500, P.shape[0] // 20)))
    ml = pyamg.smoothed_aggregation_solver(P, B=near_null, max_coarse=coarse,
                                           coarse_solver="splu",
                                           symmetry="symmetric" if symmetric else "nonsymmetric")
    M = ml.aspreconditioner(cycle="V")
    M.levels = len(ml.levels)
    return M


def build_preconditioner(problem: Problem, options: SolverOptions):
    """``(M, name, setup_seconds)``: the preconditioner ``options`` asks for.

    ``options.preconditioner(problem)`` when given; otherwise AMG on ``A`` itself
    (``"amg-system"``) for an assembled ``A`` and none (``M = None``) for an operator.
    """
    if options.preconditioner is not None:
        return options.preconditioner(problem)
    if not problem.sparse:
        return None, "none", 0.0
    t0 = time.perf_counter()
    M = amg_preconditioner(problem.A, problem.near_null, problem.symmetric)
    return M, "amg-system", time.perf_counter() - t0


# --------------------------------------------------------------------------------------------
# the cost model of "auto"
# --------------------------------------------------------------------------------------------

#: Cost model of ``method="auto"``, fitted to the SuperLU factorisations
#: and the AMG-CG solves measured by ``benchmarks/bench_solve.py`` (CPU seconds, 2-core
#: machine; see docs/solvers.md, which prints the refit next to these values):
#: factor nonzeros ``nnz(L) + nnz(U) ≈ nnz(A) + FILL_C · n^(4/3) · r^(2/3)`` (n free dofs,
#: r = nnz(A)/n; the nested-dissection growth of a 3D graph whose separators are
#: ``~ n^(2/3) r^(1/3)`` wide; FILL_C is the largest measured), at most ``n²``; factor
#: time ``≈ LU_SECONDS · fill^1.5`` (the cube of the widest front); a non-symmetric A
#: (column ordering, pivoting) ``NONSYMMETRIC_FILL`` times the fill (measured 1.6 on a
#: symmetric one); AMG-CG ``≈ CG_ITERATIONS · CG_SECONDS_PER_NNZ · nnz(A)`` (measured at
#: most 75 iterations at δ = 2h) plus ``SETUP_SECONDS_PER_DOF`` per dof of the whole space
#: (the local elasticity matrix the preconditioner is built from).
COST_MODEL = {"FILL_C": 1.9, "NONSYMMETRIC_FILL": 1.6, "LU_SECONDS": 5.2e-11,
              "CG_SECONDS_PER_NNZ": 4.5e-9, "CG_ITERATIONS": 100,
              "SETUP_SECONDS_PER_DOF": 7e-5, "BYTES_PER_FACTOR_NNZ": 12.0}


def available_memory() -> int:
    """Bytes of memory available to a new allocation (``MemAvailable`` on Linux)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    try:  # pragma: no cover - other POSIX
        import os
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 4 << 30


def factorization_estimate(n: int, nnz: int, symmetric: bool = True) -> dict:
    r"""Predicted fill, memory and time of the sparse direct factorisation of ``A`` (n × n).

    ``fill = min(n², nnz + C n^{4/3} r^{2/3})`` with ``r = nnz/n`` (:data:`COST_MODEL`):
    for a 3D mesh graph where each row couples the ``r`` dofs within a reach ρ, a
    nested-dissection separator is ``~ n^{2/3}`` nodes times ρ/h layers, i.e.
    ``~ n^{2/3} r^{1/3}`` dofs, and its dense front holds the square of that.  Time is
    ``LU_SECONDS · fill^{3/2}``; memory ``BYTES_PER_FACTOR_NNZ · fill`` plus the CSC copy
    of ``A``.  A non-symmetric ``A`` (column ordering, partial pivoting) takes
    ``NONSYMMETRIC_FILL`` times the fill.

    Returns
    -------
    dict with ``fill``, ``bytes`` and ``seconds``.
    """
    c = COST_MODEL
    n = max(int(n), 1)
    r = nnz / n
    fill = min(float(n) * n, nnz + c["FILL_C"] * n ** (4.0 / 3.0) * r ** (2.0 / 3.0))
    if not symmetric:
        fill = min(float(n) * n, fill * c["NONSYMMETRIC_FILL"])
    return {"fill": fill, "bytes": c["BYTES_PER_FACTOR_NNZ"] * (fill + nnz),
            "seconds": c["LU_SECONDS"] * fill ** 1.5}


def iterative_estimate(n: int, nnz: int, ndofs: int | None = None) -> dict:
    """Predicted time and extra memory of AMG-preconditioned CG on ``A`` (n × n, nnz).

    ``CG_ITERATIONS`` iterations of ``CG_SECONDS_PER_NNZ · nnz`` seconds each plus
    ``SETUP_SECONDS_PER_DOF · ndofs`` for the preconditioner (``ndofs``: dofs of the
    whole space, default n; :data:`COST_MODEL`); memory: ten work vectors and an AMG
    hierarchy on a local (P1-like, ~81 nonzeros a row) operator.
    """
    c = COST_MODEL
    return {"seconds": c["CG_ITERATIONS"] * c["CG_SECONDS_PER_NNZ"] * nnz
            + c["SETUP_SECONDS_PER_DOF"] * (n if ndofs is None else ndofs),
            "bytes": 8.0 * n * 10 + 2 * 12.0 * 81 * n}


# --------------------------------------------------------------------------------------------
# the built-in strategies
# --------------------------------------------------------------------------------------------

def auto(problem: Problem, options: SolverOptions):
    """The strategy the cost model predicts cheaper: ``"direct"`` or the Krylov method.

    ``"direct"`` when the predicted factorisation fits in ``options.memory_limit`` and
    is predicted faster than AMG-CG (:func:`factorization_estimate`,
    :func:`iterative_estimate`); the Krylov method (``"cg"``, or ``"gmres"`` for a
    non-symmetric ``A``) otherwise.  An operator ``A`` (nothing to factor) always goes
    to the Krylov method.

    Returns the chosen strategy's result with ``method`` (the choice), ``reason`` (why,
    with the predicted numbers) and ``estimate`` (``direct_fill``, ``direct_bytes``,
    ``direct_seconds``, ``iterative_seconds``, ``memory_limit``) for an assembled ``A``.
    """
    krylov = "cg" if problem.symmetric else "gmres"
    extra = {}
    if not problem.sparse:
        choice, reason = krylov, "K is a LinearOperator (nothing to factor)"
    else:
        m, nnz = problem.free.size, problem.nnz
        est = factorization_estimate(m, nnz, problem.symmetric)
        it = iterative_estimate(m, nnz, problem.n)
        limit = (float(options.memory_limit) if options.memory_limit is not None
                 else 0.5 * available_memory())
        extra["estimate"] = {"direct_fill": est["fill"], "direct_bytes": est["bytes"],
                             "direct_seconds": est["seconds"],
                             "iterative_seconds": it["seconds"], "memory_limit": limit}
        gib = 2.0 ** 30
        if est["bytes"] > limit:
            choice = krylov
            reason = (f"direct factor predicted {est['fill']:.3g} nonzeros "
                      f"({est['bytes'] / gib:.3g} GiB) > memory limit {limit / gib:.3g} GiB")
        elif est["seconds"] > it["seconds"]:
            choice = krylov
            reason = (f"direct factorisation predicted {est['seconds']:.3g} s > AMG-{krylov} "
                      f"{it['seconds']:.3g} s")
        else:
            choice = "direct"
            reason = (f"direct factorisation predicted {est['seconds']:.3g} s "
                      f"({est['bytes'] / gib:.3g} GiB) <= AMG-{krylov} {it['seconds']:.3g} s")
    uf, info = get(choice)[1](problem, options)
    info = dict(info or {})
    info.update(extra, method=choice, reason=reason)
    return uf, info


def direct(problem: Problem, options: SolverOptions):
    """Sparse LU (SuperLU) of the assembled ``A``.

    Minimum-degree ordering on ``A + Aᵀ`` without pivoting for a symmetric ``A`` (a
    Cholesky-like factorisation), column ordering with partial pivoting otherwise.

    Raises
    ------
    ValueError
        ``A`` is not an assembled sparse matrix, or is (numerically) singular.
    """
    if not problem.sparse:
        raise ValueError("method='direct' needs an assembled sparse K; a LinearOperator is "
                         "solved with 'cg' or 'gmres'")
    ts = time.perf_counter()
    opts = (dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                 options={"SymmetricMode": True}) if problem.symmetric else {})
    try:
        lu = spla.splu(sp.csc_matrix(problem.A), **opts)
    except RuntimeError as err:
        raise ValueError(f"K is singular on the free dofs (the factorisation failed: {err}); "
                         "check the constraints D") from None
    setup = time.perf_counter() - ts
    uf = lu.solve(problem.b)
    res = relative_residual(problem.A, problem.b, uf)
    if not np.isfinite(res) or res > 1e-6:
        raise ValueError(f"K is singular or numerically singular on the free dofs (relative "
                         f"residual {res:.3g} after the direct solve); check the constraints D")
    return uf, {"preconditioner": "none", "factor_nnz": int(lu.L.nnz + lu.U.nnz),
                "iterations": 0, "setup_time": setup}


def _krylov(kind, problem, options):
    """CG or restarted GMRES preconditioned as ``options`` asks; RuntimeError if unconverged."""
    M, pname, setup = build_preconditioner(problem, options)
    count = [0]

    def cb(_):
        count[0] += 1

    tol, maxiter = options.tol, int(options.maxiter)
    if kind == "cg":
        uf, flag = spla.cg(problem.A, problem.b, rtol=tol, maxiter=maxiter, M=M, callback=cb)
    else:
        # scipy counts restart cycles in maxiter: cap the inner iterations at maxiter
        restart = int(min(100, maxiter))
        uf, flag = spla.gmres(problem.A, problem.b, rtol=tol, maxiter=-(-maxiter // restart),
                              M=M, callback=cb, restart=restart, callback_type="pr_norm")
    if flag != 0:
        raise RuntimeError(f"{kind} did not converge to tol={tol:g} in {maxiter} "
                           f"iterations (preconditioner {pname})")
    return uf, {"preconditioner": pname, "amg_levels": int(getattr(M, "levels", 0)),
                "iterations": count[0], "setup_time": setup}


def cg(problem: Problem, options: SolverOptions):
    """Conjugate gradients with the preconditioner of ``options`` (symmetric ``A``).

    :func:`build_preconditioner`: by default one smoothed-aggregation V-cycle.

    Raises
    ------
    ValueError
        A non-symmetric ``A``.
    RuntimeError
        Not converged to ``options.tol`` in ``options.maxiter`` iterations.
    """
    if not problem.symmetric:
        raise ValueError("method='cg' needs a symmetric K, but K is not symmetric (relative "
                         f"asymmetry {problem.asymmetry:.2g}); use method='gmres' or 'direct'")
    return _krylov("cg", problem, options)


def gmres(problem: Problem, options: SolverOptions):
    """Restarted GMRES with the preconditioner of ``options`` (non-symmetric ``A``).

    At most 100 inner iterations a cycle and ``options.maxiter`` in all.

    Raises
    ------
    RuntimeError
        Not converged to ``options.tol`` in ``options.maxiter`` iterations.
    """
    return _krylov("gmres", problem, options)


register(SolverStrategy("auto", auto))
register(SolverStrategy("direct", direct, operators=False))
register(SolverStrategy("cg", cg, aliases=("amg-cg",), symmetric_only=True))
register(SolverStrategy("gmres", gmres, aliases=("amg-gmres",)))

#: release 0.2's spellings (``run`` was also the name of :func:`nlfem.app.run.run`)
__getattr__ = _renamed(__name__, globals(), {"run": "run_strategy"})
