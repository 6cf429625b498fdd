r"""Element partition and dof ownership for distributed assembly.

* :func:`rcb_partition` – recursive coordinate bisection of the element centroids:
  the cloud is split across its longest side at the weighted median, so part
  ``r`` of ``P`` gets ``⌊ne (r+1)/P⌋ − ⌊ne r/P⌋`` elements (sizes differ by at most
  one) and each part is a box-like cluster;
* :func:`layout` – the owner rank of every scalar dof (the lowest rank among the
  elements that hold it) and the permutation that makes each rank's dofs a
  contiguous block of rows, as PETSc's MPIAIJ matrices need.  Vector dofs keep
  their component triples together (``3 g + k → 3 π(g) + k``), so the matrix has
  block size 3.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.dofs import scalar_dofs

__all__ = ["rcb_partition", "check_partition", "Layout", "layout"]


def rcb_partition(mesh, nparts: int) -> np.ndarray:
    """Rank of every element, shape ``(ne,)``, by recursive coordinate bisection.

    The elements are split along the longest side of their centroid cloud into
    ``⌊P/2⌋`` and ``⌈P/2⌉`` parts holding ``⌊ne ⌊P/2⌋ / P⌋`` elements and the rest,
    recursively.
    Deterministic: every rank computes the same partition from the same mesh.
    """
    nparts = int(nparts)
    if nparts < 1:
        raise ValueError(f"number of parts must be >= 1, got {nparts}")
    c = mesh.p[:, mesh.t].mean(axis=1)                      # (3, ne)
    ne = c.shape[1]
    part = np.zeros(ne, dtype=np.int64)

    def split(idx, first, n):
        if n == 1 or idx.size == 0:
            part[idx] = first
            return
        n0 = n // 2
        k = (idx.size * n0) // n
        pts = c[:, idx]
        axis = int(np.argmax(pts.max(axis=1) - pts.min(axis=1)))
        # stable order along the axis (ties broken by the other coordinates, then by index)
        order = np.lexsort((idx, pts[(axis + 2) % 3], pts[(axis + 1) % 3], pts[axis]))
        split(idx[order[:k]], first, n0)
        split(idx[order[k:]], first + n0, n - n0)

    split(np.arange(ne, dtype=np.int64), 0, nparts)
    return part


def check_partition(part, nelems: int, nranks: int) -> np.ndarray:
    """Validate an element→rank array; ValueError for a rank with no elements."""
    part = np.asarray(part)
    if part.shape != (nelems,):
        raise ValueError(f"partition must give one rank per element, shape ({nelems},), "
                         f"got {part.shape}")
    if not np.issubdtype(part.dtype, np.integer):
        raise ValueError("partition must hold integer ranks")
    if part.size and (part.min() < 0 or part.max() >= nranks):
        raise ValueError(f"partition ranks must lie in [0, {nranks}), got "
                         f"{part.min()}..{part.max()}")
    counts = np.bincount(part, minlength=nranks)
    empty = np.flatnonzero(counts == 0)
    if empty.size:
        raise ValueError(f"rank {int(empty[0])} of {nranks} owns no elements "
                         f"({nelems} elements for {nranks} ranks); run on fewer ranks "
                         "or give every rank at least one element")
    return part.astype(np.int64)


@dataclass(frozen=True)
class Layout:
    """Dof ownership of a partition (identical on every rank).

    Attributes
    ----------
    part
        Rank of every element.
    owner
        Rank of every scalar dof (``(N/3,)``).
    new_of
        PETSc node index of every scikit-fem scalar dof: rank ``r`` owns the
        nodes ``start[r] .. start[r+1]-1`` (rows ``3 start[r] .. 3 start[r+1]-1``).
    start
        Node offsets per rank, ``(P+1,)``.
    """

    part: np.ndarray
    owner: np.ndarray
    new_of: np.ndarray
    start: np.ndarray

    def petsc_dofs(self, dofs) -> np.ndarray:
        """PETSc row numbers of scikit-fem vector dofs (``3 g + k → 3 π(g) + k``)."""
        dofs = np.asarray(dofs, dtype=np.int64)
        return 3 * self.new_of[dofs // 3] + dofs % 3

    @property
    def perm(self) -> np.ndarray:
        """PETSc row of every scikit-fem vector dof, ``(N,)``."""
        return self.petsc_dofs(np.arange(3 * self.owner.size))

    def row_range(self, rank: int) -> tuple[int, int]:
        """PETSc rows ``[lo, hi)`` owned by ``rank``."""
        return 3 * int(self.start[rank]), 3 * int(self.start[rank + 1])


def layout(basis, part, nranks: int) -> Layout:
    """Owners and the contiguous PETSc numbering of the dofs of ``basis`` for ``part``."""
    edofs = scalar_dofs(basis)                              # (ne, nloc)
    ns = basis.N // 3
    part = check_partition(part, edofs.shape[0], nranks)
    owner = np.full(ns, nranks, dtype=np.int64)
    np.minimum.at(owner, edofs.ravel(), np.repeat(part, edofs.shape[1]))
    if np.any(owner == nranks):  # pragma: no cover - every dof lies in some element
        raise ValueError("some dofs belong to no element")
    order = np.argsort(owner, kind="stable")
    new_of = np.empty(ns, dtype=np.int64)
    new_of[order] = np.arange(ns)
    start = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=nranks))])
    return Layout(part=part, owner=owner, new_of=new_of, start=start.astype(np.int64))
