r"""Distributed solves with PETSc KSP, volume constraints as in :func:`nlfem.solve.solve`.

With ``D`` the prescribed dofs, ``F`` the free ones and ``x_D`` their values,
the system ``K_FF u_F = f_F − K_FD x_D`` is the serial one; it is extracted
with ``MatCreateSubMatrix`` and solved by

* CG + GAMG (symmetric models), the six rigid-body modes of the free nodes as
  GAMG's near-null space (``MatNullSpaceCreateRigidBody`` from the dof
  coordinates);
* GMRES(100) + GAMG, right-preconditioned (non-symmetric interface variants).

Both stop on the unpreconditioned relative residual
``‖f − K u‖ / ‖f‖ ≤ tol`` (the serial criterion); PETSc options
(``-ksp_*``, ``-pc_*``) override the choices.
"""
from __future__ import annotations

import time

import numpy as np

from .backend import require_petsc

__all__ = ["solve", "to_petsc", "gather"]


def _local_dofs(dA):
    lo, hi = dA.mat.getOwnershipRange()
    sk_of = np.argsort(dA.layout.perm)                     # scikit-fem dof of each PETSc row
    return sk_of[lo:hi]


def to_petsc(dA, f):
    """A PETSc vector in the matrix's row layout holding ``f`` (full, scikit-fem numbering)."""
    v = dA.mat.createVecLeft()
    v.setArray(np.asarray(f, dtype=float)[_local_dofs(dA)])
    return v


def gather(dA, v) -> np.ndarray:
    """The full vector (scikit-fem numbering) of a PETSc vector, on every rank (collective)."""
    _, PETSc = require_petsc()
    sc, full = PETSc.Scatter.toAll(v)
    sc.scatter(v, full, addv=PETSc.InsertMode.INSERT_VALUES, mode=PETSc.ScatterMode.FORWARD)
    out = full.getArray()[dA.layout.perm].copy()
    sc.destroy()
    full.destroy()
    return out


def solve(dA, f, D=None, x=None, tol: float = 1e-10, maxiter: int = 2000,
          symmetric: bool | None = None, near_null: bool = True):
    """Solve ``K u = f`` with dofs ``D`` prescribed to ``x[D]`` (collective).

    Parameters
    ----------
    dA
        :class:`nlfem.distributed.assembly.DistributedMatrix`.
    f, D, x
        Load, prescribed dofs and a full vector holding their values (scikit-fem
        numbering, the same on every rank), as for :func:`nlfem.solve.solve`.
    tol, maxiter
        Relative residual and iteration limit.
    symmetric
        CG (True) or GMRES (False); default ``dA.symmetric``.
    near_null
        Give GAMG the rigid-body modes.

    Returns
    -------
    u : the full solution (scikit-fem numbering) on every rank
    info : dict with ``method``, ``iterations``, ``residual`` (relative, true),
        ``time`` and ``free_dofs``.
    """
    _, PETSc = require_petsc()
    t0 = time.perf_counter()
    basis = dA.basis
    N = basis.N
    f = np.asarray(f, dtype=float)
    if f.shape != (N,):
        raise ValueError(f"load vector has shape {f.shape}, expected ({N},)")
    xs = np.zeros(N) if x is None else np.asarray(x, dtype=float)
    if xs.shape != (N,):
        raise ValueError(f"prescribed values have shape {xs.shape}, expected ({N},)")
    D = np.unique(np.asarray([] if D is None else D, dtype=np.int64))
    if D.size and (D[0] < 0 or D[-1] >= N):
        raise ValueError(f"prescribed dofs must lie in [0, {N})")
    if D.size >= N:
        raise ValueError("all dofs are prescribed: nothing to solve")
    symmetric = dA.symmetric if symmetric is None else bool(symmetric)
    A = dA.mat
    comm = A.getComm()
    lo, hi = A.getOwnershipRange()
    sk = _local_dofs(dA)
    fixed = np.zeros(N, dtype=bool)
    fixed[D] = True
    xD = np.where(fixed, xs, 0.0)
    # r = f − K x_D, then restricted to the free rows
    b = to_petsc(dA, f)
    xv = to_petsc(dA, xD)
    Kx = A.createVecLeft()
    A.mult(xv, Kx)
    b.axpy(-1.0, Kx)
    free_loc = np.flatnonzero(~fixed[sk])
    # node-complete free sets keep block size 3 (what GAMG wants for elasticity)
    nodes = (free_loc.size % 3 == 0 and not np.any(free_loc[0::3] % 3)
             and np.array_equal(free_loc[1::3], free_loc[0::3] + 1)
             and np.array_equal(free_loc[2::3], free_loc[0::3] + 2))
    blocked = comm.tompi4py().allreduce(bool(nodes), op=_mpi_land())
    pint = PETSc.IntType
    if blocked:
        isf = PETSc.IS().createBlock(3, ((lo + free_loc[0::3]) // 3).astype(pint), comm=comm)
    else:
        isf = PETSc.IS().createGeneral((lo + free_loc).astype(pint), comm=comm)
    Af = A.createSubMatrix(isf, isf)
    bs_ = b.getSubVector(isf)
    rhs = bs_.copy()
    b.restoreSubVector(isf, bs_)
    if near_null and blocked:
        coords = Af.createVecLeft()
        coords.setBlockSize(3)
        dl = sk[free_loc]
        coords.setArray(basis.doflocs[dl % 3, dl])
        ns = PETSc.NullSpace().createRigidBody(coords)
        Af.setNearNullSpace(ns)
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOperators(Af)
    ksp.setType("cg" if symmetric else "gmres")
    ksp.getPC().setType("gamg")
    if symmetric:
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    else:
        ksp.setGMRESRestart(100)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setTolerances(rtol=tol, atol=0.0, max_it=maxiter)
    ksp.setFromOptions()
    uf = Af.createVecRight()
    ksp.solve(rhs, uf)
    reason = ksp.getConvergedReason()
    its = ksp.getIterationNumber()
    if reason < 0:
        raise RuntimeError(f"{ksp.getType()} + {ksp.getPC().getType()} did not converge "
                           f"(PETSc reason {reason}) in {its} iterations")
    res_v = rhs.duplicate()
    Af.mult(uf, res_v)
    res_v.aypx(-1.0, rhs)
    rn, bn = res_v.norm(), rhs.norm()
    # the full solution: x_D on D, u_F on F
    uv = xv.copy()
    sub = uv.getSubVector(isf)
    uf.copy(sub)
    uv.restoreSubVector(isf, sub)
    u = gather(dA, uv)
    info = {"method": f"{ksp.getType()}+{ksp.getPC().getType()}", "iterations": int(its),
            "residual": float(rn / max(bn, 1e-300)), "time": time.perf_counter() - t0,
            "free_dofs": int(Af.getSize()[0])}
    for obj in (ksp, Af, isf, rhs, uf, res_v, b, xv, Kx, uv):
        obj.destroy()
    return u, info


def _mpi_land():
    MPI, _ = require_petsc()
    return MPI.LAND
