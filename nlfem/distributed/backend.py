"""Access to mpi4py and petsc4py, with one clear error when they are missing."""
from __future__ import annotations

__all__ = ["require_petsc", "available", "comm_world", "INSTALL_HINT"]

INSTALL_HINT = ("install PETSc and petsc4py (docs/install.md, 'MPI and PETSc': apt-get install "
                "petsc-dev, then pip install --no-build-isolation petsc4py==3.18.5 mpi4py with "
                "PETSC_DIR set)")


def require_petsc():
    """``(MPI, PETSc)`` modules; ImportError naming the install steps when absent."""
    try:
        import petsc4py
        from petsc4py import PETSc
    except ImportError as err:
        raise ImportError(f"distributed runs need petsc4py, which is not importable ({err}); "
                          f"{INSTALL_HINT}") from None
    try:
        from mpi4py import MPI
    except ImportError as err:
        raise ImportError(f"distributed runs need mpi4py, which is not importable ({err}); "
                          f"{INSTALL_HINT}") from None
    del petsc4py
    return MPI, PETSc


def available() -> bool:
    """True when mpi4py and petsc4py import."""
    try:
        require_petsc()
    except ImportError:
        return False
    return True


def comm_world():
    """PETSc's world communicator (``PETSc.COMM_WORLD``)."""
    _, PETSc = require_petsc()
    return PETSc.COMM_WORLD
