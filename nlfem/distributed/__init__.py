"""Distributed assembly and solve on PETSc (mpi4py + petsc4py), optional.

Imported only when used (``import nlfem.distributed``; ``nlfem`` itself never
imports it); the functions that need PETSc raise one ImportError naming the
install steps when petsc4py or mpi4py is missing.

* :mod:`.partition` – element partition (recursive coordinate bisection) and the
  contiguous PETSc dof numbering;
* :mod:`.halo` – each rank's submesh: its elements plus every element within
  the horizon reach;
* :mod:`.assembly` – :func:`assemble`: the serial kernels on each rank's
  submesh, added into a PETSc MPIAIJ matrix; ``region=`` (local–nonlocal coupling)
  and every interface variant, each rank assembling its own part;
* :mod:`.solver` – :func:`solve`: CG/GMRES + GAMG (rigid-body near-null space);
* :mod:`.run` – :func:`run`: a scene on N ranks, results written on rank 0 as
  ``nlfem run`` writes them.

Run with ``mpiexec -n 4 nlfem run scene.toml``.
"""
from .backend import available, require_petsc
from .partition import Layout, layout, rcb_partition
from .halo import Halo, halo
from .assembly import DistributedMatrix, assemble, peak_memory_mib
from .solver import gather, solve, to_petsc

__all__ = ["available", "require_petsc", "Layout", "layout", "rcb_partition", "Halo", "halo",
           "DistributedMatrix", "assemble", "peak_memory_mib", "solve", "gather", "to_petsc"]
