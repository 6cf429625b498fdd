r"""Distributed assembly of the LPS form into a PETSc MPIAIJ matrix.

Every rank holds the mesh (replicated: O(N) memory, against O(N·nnz/row) for
the matrix) and

1. takes its elements from the partition (:func:`nlfem.distributed.partition.rcb_partition`
   by default) and builds its halo submesh (:mod:`nlfem.distributed.halo`);
2. assembles the contributions of its own outer points on that submesh with the
   serial kernels, ``K_r = nlfem.assemble(sub_basis, model_r, elements=own)``,
   which the partition property makes exact: ``Σ_r K_r = K``;
3. maps them to global dofs and to PETSc's contiguous numbering
   (:class:`nlfem.distributed.partition.Layout`) and adds them into an MPIAIJ
   matrix (block size 3) with ``ADD_VALUES``; PETSc moves the rows that other
   ranks own at ``assemblyEnd``.  The preallocation of each row is the sum of the
   per-rank counts of that row (exact on rows one rank touches, an upper bound
   on the rows two ranks share; ``MAT_FINAL_ASSEMBLY`` compacts the storage to
   the exact pattern).

Interface variants: the extra form (:func:`nlfem.core.assembly.variant_form`, e.g.
:func:`nlfem.interface.forms.interface_matrix`) is assembled on rank 0 on the
whole mesh and added there (it lives on a band of elements around Γ).
"""
from __future__ import annotations

import resource
import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import skfem

from ..core.assembly import element_degree, interface_form, legacy_arguments, lps_matrix, \
    variant_form, warn_legacy
from ..core.model import LPS
from ..core.options import as_surface
from ..core.threads import default_threads
from .backend import require_petsc
from .halo import Halo, check_halo_fits, dof_map, halo
from .partition import Layout, layout, rcb_partition

__all__ = ["DistributedMatrix", "assemble", "peak_memory_mib"]


def peak_memory_mib() -> float:
    """Peak resident memory of this process in MiB (``getrusage`` ``ru_maxrss``)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@dataclass
class DistributedMatrix:
    """A PETSc matrix assembled by :func:`assemble`, with its numbering.

    Attributes
    ----------
    mat
        ``petsc4py.PETSc.Mat`` (MPIAIJ, block size 3) in PETSc's numbering
        ``layout.perm``: scikit-fem dof ``i`` is PETSc row ``layout.perm[i]``.
    layout, halo
        The dof ownership and this rank's submesh.
    basis
        The global basis (scikit-fem numbering).
    stats
        This rank's figures: ``owned_elements``, ``halo_elements``,
        ``halo_fraction``, ``local_nnz`` (entries it contributed), ``offrank_nnz``
        (those in rows other ranks own, sent by PETSc at assembly),
        ``rows`` (rows it owns), times ``t_halo``, ``t_assemble``, ``t_insert``
        (wall seconds), ``cpu_assemble`` (CPU seconds of the kernels), ``threads`` and
        ``peak_mib``.
    symmetric
        False for the interface variants.
    """

    mat: object
    layout: Layout
    halo: Halo
    basis: object
    stats: dict = field(default_factory=dict)
    symmetric: bool = True

    @property
    def comm(self):
        return self.mat.getComm()

    def to_scipy(self, root: int = 0):
        """The whole matrix as ``scipy.sparse.csr_matrix`` in scikit-fem numbering on ``root``.

        Collective; returns None on the other ranks.  For tests and small problems.
        """
        MPI, _ = require_petsc()
        comm = self.comm.tompi4py()
        ip, ix, v = self.mat.getValuesCSR()
        lo, hi = self.mat.getOwnershipRange()
        parts = comm.gather((lo, hi, ip, ix, v), root=root)
        if comm.rank != root:
            return None
        N = self.basis.N
        parts.sort(key=lambda q: q[0])
        indptr = [np.zeros(1, np.int64)]
        off = 0
        for lo_, hi_, ip_, _, _ in parts:
            indptr.append(off + ip_[1:].astype(np.int64))
            off += int(ip_[-1])
        K = sp.csr_matrix((np.concatenate([q[4] for q in parts]),
                           np.concatenate([q[3] for q in parts]).astype(np.int64),
                           np.concatenate(indptr)), shape=(N, N))
        perm = self.layout.perm
        return K[perm][:, perm].tocsr()


def _restrict(spec, elements):
    """A coefficient spec restricted to the submesh elements (arrays are per element)."""
    if isinstance(spec, np.ndarray):
        return spec[elements]
    return spec


def assemble(basis, model, quadrature=None, *, comm=None, partition=None, interface=None,
             surface=None, region=None, options=None, **deprecated) -> DistributedMatrix:
    r"""The matrix of :func:`nlfem.assemble` as a distributed PETSc matrix (collective).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble`, the same on every rank (the whole mesh).
    comm
        ``petsc4py.PETSc.Comm`` (default ``PETSc.COMM_WORLD``).
    partition
        Rank of every element (default: recursive coordinate bisection,
        :func:`nlfem.distributed.partition.rcb_partition`).  ValueError when a
        rank gets no element.
    quadrature
        The quadrature (see :func:`nlfem.assemble`).
    interface
        :class:`nlfem.Interface` (non-symmetric variants); the extra form is assembled
        on rank 0.
    surface, region
        Not supported yet (ValueError).
    options
        :class:`nlfem.Options`; ``threads`` are per rank (default: the node's CPUs
        divided by the ranks on it).
    **deprecated
        Release 0.1's flat keywords, with a ``DeprecationWarning`` (as :func:`nlfem.assemble`).

    Returns
    -------
    DistributedMatrix
        ``mat`` equals ``K = Σ_r K_r``, ``K_r`` the serial form restricted to the
        outer points of rank r's elements (the serial :func:`nlfem.assemble` up to
        round-off in the order of the sums).
    """
    MPI, PETSc = require_petsc()

    if deprecated:
        warn_legacy(deprecated)
    quad, iface, opts = legacy_arguments(deprecated, quadrature, interface, options)
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    if region is not None:
        raise ValueError("region= (local-nonlocal coupling) is not supported by "
                         "nlfem.distributed yet; run it serially")
    if as_surface(surface) is not None:
        raise ValueError("surface= is not supported by nlfem.distributed yet; run it serially")
    if iface is not None:
        variant_form(iface.variant)                    # unknown names fail before any work
    element_degree(basis)
    threads = opts.threads
    comm = comm or PETSc.COMM_WORLD
    rank, size = comm.getRank(), comm.getSize()
    mesh = basis.mesh
    delta = model.horizon
    check_halo_fits(mesh, delta)
    if threads is None:     # share the node's CPUs among the ranks running on it
        node = comm.tompi4py().Split_type(MPI.COMM_TYPE_SHARED)
        threads = max(1, default_threads() // node.Get_size())
        node.Free()
    t0 = time.perf_counter()
    part = rcb_partition(mesh, size) if partition is None else partition
    lay = layout(basis, part, size)
    hl = halo(mesh, np.flatnonzero(lay.part == rank), delta)
    sub_basis = skfem.Basis(hl.submesh, basis.elem)
    rowmap = lay.perm[dof_map(sub_basis, basis, hl.elements)]
    sub_model = LPS(delta, _restrict(model.lam, hl.elements), _restrict(model.mu, hl.elements))
    t1, c1 = time.perf_counter(), time.process_time()
    Ks = lps_matrix(sub_basis, sub_model, quad, hl.owned_local,
                    replace(opts, threads=threads)).tocsr()
    pieces = [_piece(Ks, rowmap, PETSc.IntType)]
    local_nnz = int(Ks.nnz)
    del Ks
    Kf = interface_form(basis, model, iface, quad) if iface is not None and rank == 0 else None
    if Kf is not None:
        Kf = Kf.tocsr()
        pieces.append(_piece(Kf, lay.perm, PETSc.IntType))
        local_nnz += int(Kf.nnz)
        del Kf
    lo, hi = lay.row_range(rank)
    offrank = sum(int(np.diff(ptr)[(rows < lo) | (rows >= hi)].sum())
                  for rows, ptr, _, _ in pieces)
    t2, c2 = time.perf_counter(), time.process_time()
    A = _insert(PETSc, comm, pieces, lay, rank, basis.N)
    del pieces
    t3 = time.perf_counter()
    stats = {"rank": rank, "ranks": size, "owned_elements": int(hl.owned_local.size),
             "halo_elements": int(hl.elements.size - hl.owned_local.size),
             "halo_fraction": float(hl.halo_fraction), "local_nnz": local_nnz,
             "offrank_nnz": offrank, "rows": int(hi - lo), "threads": int(threads),
             "t_halo": t1 - t0, "t_assemble": t2 - t1, "cpu_assemble": c2 - c1,
             "t_insert": t3 - t2,
             "peak_mib": peak_memory_mib()}
    return DistributedMatrix(mat=A, layout=lay, halo=hl, basis=basis, stats=stats,
                             symmetric=iface is None or iface.variant == "plain")


def _piece(K, rowmap, itype):
    """CSR ``K`` as ``(rows, indptr, cols, values)``, rows and columns renumbered by ``rowmap``.

    The columns are built in PETSc's integer type (4 bytes per entry for 32-bit PETSc).
    """
    return rowmap, K.indptr, rowmap.astype(itype)[K.indices], K.data


def _row_counts(rows, ptr, cols, bounds, chunk=1 << 20):
    """Entries per row in the row owner's diagonal block and off it (row blocks of ~chunk)."""
    dcount = np.zeros(rows.size)
    row_owner = np.searchsorted(bounds, rows, side="right") - 1
    r0 = 0
    while r0 < rows.size:
        r1 = int(np.searchsorted(ptr, ptr[r0] + chunk, side="right"))
        r1 = min(max(r1, r0 + 1), rows.size)
        seg = slice(ptr[r0], ptr[r1])
        row_of = np.repeat(np.arange(r0, r1), np.diff(ptr[r0:r1 + 1]))
        diag = (np.searchsorted(bounds, cols[seg], side="right") - 1) == row_owner[row_of]
        dcount[r0:r1] = np.bincount(row_of - r0, weights=diag, minlength=r1 - r0)
        r0 = r1
    return dcount, np.diff(ptr) - dcount


def _insert(PETSc, comm, pieces, lay: Layout, rank: int, N: int):
    """An MPIAIJ matrix (bs 3) with this rank's contributions added (PETSc numbering).

    ``pieces``: ``(rows, indptr, cols, values)`` in PETSc numbering (rows may be any
    rank's).  Row ``i`` is preallocated with the sum over ranks and pieces of the
    entries they add to it, split into the owner's diagonal and off-diagonal block.
    """
    lo, hi = lay.row_range(rank)
    nloc = hi - lo
    bounds = 3 * lay.start
    pint = PETSc.IntType
    vecs = [PETSc.Vec().createMPI((nloc, N), comm=comm) for _ in range(2)]
    for v in vecs:
        v.set(0.0)
    for rows, ptr, cols, _ in pieces:
        if rows.size == 0:
            continue
        dcount, ocount = _row_counts(rows, ptr, cols, bounds)
        vecs[0].setValues(rows.astype(pint), dcount, addv=PETSc.InsertMode.ADD_VALUES)
        vecs[1].setValues(rows.astype(pint), ocount, addv=PETSc.InsertMode.ADD_VALUES)
    counts = []
    for v in vecs:
        v.assemblyBegin()
        v.assemblyEnd()
        counts.append(np.rint(v.getArray()).astype(pint))
        v.destroy()
    d = np.minimum(counts[0], nloc).astype(pint)
    o = np.minimum(counts[1], N - nloc).astype(pint)
    A = PETSc.Mat().create(comm=comm)
    A.setSizes(((nloc, N), (nloc, N)), bsize=3)
    A.setType(PETSc.Mat.Type.AIJ)
    A.setPreallocationNNZ((d, o))
    A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
    for rows, ptr, cols, vals in pieces:
        if rows.size:
            A.setValuesIJV(ptr.astype(pint), cols, vals,
                           addv=PETSc.InsertMode.ADD_VALUES, rowmap=rows.astype(pint))
    A.assemblyBegin()
    A.assemblyEnd()
    return A
