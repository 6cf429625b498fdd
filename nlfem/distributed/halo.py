r"""The halo submesh of one rank: its elements plus every element its horizons can reach.

A ray from an outer point ``x`` of an owned element ``S`` stays in the ball
``B_δ(x)``, so it only crosses elements ``T`` with a point ``z``, ``|z − x| ≤ δ``.
With ``ρ`` the largest centroid–vertex distance of the mesh, ``|c_T − c_S| ≤
|c_T − z| + |z − x| + |x − c_S| ≤ δ + 2ρ``; the halo is every element whose
centroid lies within ``δ + 2ρ`` of an owned centroid.  On that submesh the ray
walks, the exact boundary stops (the artificial halo boundary lies beyond δ)
and so the assembled contributions of the owned outer points are the serial
ones; the submesh keeps the vertex order of every element (vertices renumbered
monotonically), so barycentric maps and local dof order are unchanged and
:func:`dof_map` maps submesh dofs to global dofs position by position.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from skfem import MeshTet

from ..core.mesh import longest_edge

__all__ = ["Halo", "halo_elements", "halo", "submesh", "dof_map", "check_halo_fits"]


def _centroid_radius(mesh):
    pv = mesh.p[:, mesh.t]                                  # (3, 4, ne)
    c = pv.mean(axis=1)
    rho = float(np.sqrt(((pv - c[:, None, :]) ** 2).sum(axis=0)).max())
    return c, rho


def check_halo_fits(mesh, delta: float) -> None:
    """ValueError when the halo width ``δ + h`` is not smaller than the mesh."""
    h = longest_edge(mesh)
    extent = float((mesh.p.max(axis=1) - mesh.p.min(axis=1)).max())
    if delta + h >= extent:
        raise ValueError(f"the halo (delta + h = {delta:g} + {h:g} = {delta + h:g}) is larger "
                         f"than the mesh (largest bounding-box side {extent:g}): every rank "
                         "would hold the whole mesh; use a smaller delta or a larger mesh")


def halo_elements(mesh, owned, delta: float) -> np.ndarray:
    """Sorted ids of the owned elements and every element within ``δ + 2ρ`` (centroids)."""
    c, rho = _centroid_radius(mesh)
    owned = np.asarray(owned, dtype=np.int64)
    tree = cKDTree(c[:, owned].T)
    dist, _ = tree.query(c.T, k=1, distance_upper_bound=delta + 2.0 * rho * (1 + 1e-12))
    keep = np.isfinite(dist)
    keep[owned] = True
    return np.flatnonzero(keep).astype(np.int64)


@dataclass(frozen=True)
class Halo:
    """One rank's submesh.

    Attributes
    ----------
    elements
        Global ids of the submesh elements (sorted); ``submesh.t[:, j]`` is
        element ``elements[j]`` with renumbered vertices.
    owned_local
        Positions (in ``elements``) of the owned elements.
    vertices
        Global ids of the submesh vertices.
    submesh
        The ``skfem.MeshTet``.
    """

    elements: np.ndarray
    owned_local: np.ndarray
    vertices: np.ndarray
    submesh: object

    @property
    def halo_fraction(self) -> float:
        """Halo elements over owned elements (0 when the submesh is just the owned part)."""
        n_own = self.owned_local.size
        return (self.elements.size - n_own) / n_own


def submesh(mesh, elements) -> tuple:
    """``(MeshTet, vertices)`` of the sorted ``elements``, vertices renumbered monotonically.

    Element ``j`` of the submesh is ``elements[j]`` with the same local vertex order
    (what :func:`dof_map` relies on); ``vertices`` are the global ids of its vertices.
    """
    t = mesh.t[:, np.asarray(elements, dtype=np.int64)]
    verts, inv = np.unique(t, return_inverse=True)          # monotone renumbering
    sub = MeshTet(np.ascontiguousarray(mesh.p[:, verts]), inv.reshape(t.shape).astype(np.int64))
    return sub, verts


def halo(mesh, owned, delta: float) -> Halo:
    """The submesh of ``owned`` elements plus their halo (see the module notes)."""
    owned = np.unique(np.asarray(owned, dtype=np.int64))
    if owned.size == 0:
        raise ValueError("this rank owns no elements")
    els = halo_elements(mesh, owned, delta)
    sub, verts = submesh(mesh, els)
    return Halo(elements=els, owned_local=np.searchsorted(els, owned).astype(np.int64),
                vertices=verts, submesh=sub)


def dof_map(sub_basis, basis, elements) -> np.ndarray:
    """Global vector dof of every submesh dof, ``(sub_basis.N,)``.

    Element ``j`` of the submesh is element ``elements[j]`` of the global mesh
    with the same local vertex order, so their local dofs correspond one to one.
    Checked: every submesh dof maps to one global dof at the same location.
    """
    m = np.full(sub_basis.N, -1, dtype=np.int64)
    se = sub_basis.element_dofs                             # (nloc, nsub)
    ge = basis.element_dofs[:, elements]
    m[se.ravel()] = ge.ravel()
    ok = (m >= 0).all() and np.array_equal(m[se], ge) and np.allclose(
        sub_basis.doflocs, basis.doflocs[:, np.maximum(m, 0)], rtol=0, atol=1e-12)
    if not ok:  # pragma: no cover - a layout scikit-fem does not use
        raise RuntimeError("internal error: the submesh dofs do not map onto the mesh dofs")
    return m
