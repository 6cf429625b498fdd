"""Mesh topology and point location for walking rays through a tetrahedral mesh.

Everything here is computed once per mesh and reused by every form:

* :func:`barycentric_maps` – per element the affine map ``x ↦ λ(x)``,
* :func:`face_neighbours` – the element across the face opposite each vertex,
* :func:`check_mesh` – rejects non-tetrahedral and degenerate meshes.

The rays themselves are walked inside the JIT kernels (:mod:`nlfem.core.kernels`):
from the element holding an outer point, a ray leaves through the face whose
barycentric coordinate first reaches zero and enters the face neighbour, so
locating millions of inner points costs a few flops each (no search tree).
"""
from __future__ import annotations

import numpy as np

__all__ = ["check_mesh", "barycentric_maps", "face_neighbours", "element_volumes", "mesh_size"]


def check_mesh(mesh) -> None:
    """Raise ``ValueError`` unless ``mesh`` is a non-degenerate ``skfem.MeshTet``."""
    import skfem

    if not isinstance(mesh, skfem.MeshTet):
        raise ValueError(f"nlfem needs a tetrahedral mesh (skfem.MeshTet), got {type(mesh).__name__}")
    if mesh.t.shape[0] != 4:
        raise ValueError("nlfem supports linear tetrahedra (4 vertices per element) only")
    vol = element_volumes(mesh)
    scale = mesh_size(mesh) ** 3
    bad = np.flatnonzero(vol <= 1e-12 * scale)
    if bad.size:
        raise ValueError(f"degenerate (zero-volume) tetrahedra in the mesh: {bad.size} elements, "
                         f"first at index {bad[0]} (volume {vol[bad[0]]:.3g})")


def element_volumes(mesh) -> np.ndarray:
    """Unsigned volumes of all tetrahedra (mirrored elements count positive)."""
    p = mesh.p[:, mesh.t]
    J = p[:, 1:] - p[:, :1]
    return np.abs(np.einsum("ie,ie->e", J[:, 0], np.cross(J[:, 1], J[:, 2], axis=0))) / 6.0


def mesh_size(mesh) -> float:
    """The largest edge length ``h`` of the mesh."""
    e = mesh.p[:, mesh.edges[0]] - mesh.p[:, mesh.edges[1]]
    return float(np.sqrt((e ** 2).sum(axis=0)).max())


def barycentric_maps(mesh) -> np.ndarray:
    """Affine maps to barycentric coordinates, shape ``(nelems, 4, 4)``.

    ``λ_b(x) = A[T, b, 0] + A[T, b, 1:] · x`` for vertex ``b`` of element ``T``
    (vertex order as in ``mesh.t``, so ``λ_b`` is scikit-fem's reference
    coordinate of local vertex ``b``).
    """
    p = mesh.p[:, mesh.t]                              # (3, 4, ne)
    M = np.ones((mesh.t.shape[1], 4, 4))
    M[:, 1:, :] = np.transpose(p, (2, 0, 1))           # columns = [1, x_b]
    return np.linalg.inv(M)                            # rows b: λ_b = A[b] @ [1, x]


def face_neighbours(mesh) -> np.ndarray:
    """Neighbour across the face opposite each local vertex, shape ``(nelems, 4)``; −1 on ∂Ω."""
    t = mesh.t
    ne = t.shape[1]
    faces = []
    for b in range(4):
        others = [a for a in range(4) if a != b]
        faces.append(np.sort(t[others], axis=0))
    F = np.concatenate(faces, axis=1).T                # (4 ne, 3): entry b*ne + T
    _, inv, counts = np.unique(F, axis=0, return_inverse=True, return_counts=True)
    if np.any(counts > 2):
        raise ValueError("non-manifold mesh: a face is shared by more than two tetrahedra")
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    sinv = inv[order]
    same = np.flatnonzero(sinv[1:] == sinv[:-1])
    a, c = order[same], order[same + 1]
    nbr = -np.ones(4 * ne, dtype=np.int64)
    nbr[a] = c % ne
    nbr[c] = a % ne
    return nbr.reshape(4, ne).T.copy()
