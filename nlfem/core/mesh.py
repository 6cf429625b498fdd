"""Mesh topology and point location for walking rays through a tetrahedral mesh.

Everything here is computed once per mesh and reused by every form:

* :func:`barycentric_maps` – per element the affine map ``x ↦ λ(x)``,
* :func:`face_neighbours` – the element across the face opposite each vertex,
* :func:`check_mesh` – rejects meshes nlfem cannot use (one-line message naming the fault);
* :func:`mesh_data` – all of it for one mesh (:class:`MeshData`), cached per mesh object
  and content.

The rays themselves are walked inside the JIT kernels (:mod:`nlfem.core.kernels`):
from the element holding an outer point, a ray leaves through the face whose
barycentric coordinate first reaches zero and enters the face neighbour, so
locating millions of inner points costs a few flops each (no search tree).
"""
from __future__ import annotations

import hashlib
import weakref
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["check_mesh", "folded_faces", "barycentric_maps", "face_neighbours", "element_volumes",
           "longest_edge", "MeshData", "mesh_data", "outer_elements", "element_radius",
           "outer_elements_for"]


def check_mesh(mesh, name: str = "mesh", connected: bool = False) -> None:
    """Raise a one-line ``ValueError`` naming the fault unless ``mesh`` is usable by nlfem.

    Checked, in this order: a ``skfem.MeshTet`` of linear tetrahedra with at
    least one element; finite vertex coordinates; element indices that name
    vertices; no unused vertices (a vertex no element uses would give a zero row
    and column in every matrix); no duplicate vertices (two vertices closer than
    ``1e-12`` times the bounding box, which cut the mesh into pieces rays cannot
    cross); no degenerate (zero-volume) elements; no folded elements (below);
    with ``connected``, one connected piece (elements linked through shared
    vertices).  Disconnected pieces are an error for meshes read from files
    (:func:`nlfem.app.meshes.from_meshio`): the balls of separate pieces never
    meet, so each would need its own constraints.  The assembly accepts them
    (the matrix of the union is exact, e.g. for the sub-meshes of a distributed
    assembly); solving with a piece left unconstrained is refused by
    :func:`nlfem.solve.solve` (free rigid motions).

    Inverted elements come in two kinds.  *Negatively oriented* ones (vertex
    order with ``det J < 0``) are accepted as they are -- the documented fix:
    every quantity nlfem computes depends on the vertex order only through
    ``|det J|`` (:func:`element_volumes`) and the barycentric maps
    (:func:`barycentric_maps`), which are orientation-free, and scikit-fem
    integrates with ``|det J|`` too (``MeshTet`` itself sorts the vertex
    indices of each element, so mixed orientations are the rule); a mesh and
    its re-oriented copy give the same matrices.  *Folded* ones (an element and
    its face neighbour on the same side of their shared face: the mesh overlaps
    itself, typically after moving vertices too far) are an error, found by
    :func:`folded_faces`.

    Parameters
    ----------
    mesh
        The mesh to check.
    name
        What to call it in the message (e.g. a file name).
    connected
        Also require one connected piece.
    """
    if not isinstance(mesh, skfem.MeshTet):
        raise ValueError(f"{name}: nlfem needs a tetrahedral mesh (skfem.MeshTet), "
                         f"got {type(mesh).__name__}")
    p, t = np.asarray(mesh.p), np.asarray(mesh.t)
    if t.ndim != 2 or t.shape[0] != 4:
        raise ValueError(f"{name}: nlfem supports linear tetrahedra (4 vertices per element) only")
    if p.ndim != 2 or p.shape[0] != 3:
        raise ValueError(f"{name}: vertex coordinates must have shape (3, nverts), got {p.shape}")
    if t.shape[1] == 0:
        raise ValueError(f"{name}: the mesh has no elements (at least one tetrahedron is needed)")
    bad = np.flatnonzero(~np.isfinite(p).all(axis=0))
    if bad.size:
        raise ValueError(f"{name}: {bad.size} vertices have non-finite (NaN or inf) coordinates, "
                         f"first vertex {bad[0]}")
    if t.min() < 0 or t.max() >= p.shape[1]:
        raise ValueError(f"{name}: element vertex indices must lie in [0, {p.shape[1]}), "
                         f"got {t.min()}..{t.max()}")
    used = np.zeros(p.shape[1], dtype=bool)
    used[t.ravel()] = True
    if not used.all():
        unused = np.flatnonzero(~used)
        raise ValueError(f"{name}: {unused.size} vertices are used by no element, first vertex "
                         f"{unused[0]}; remove them (e.g. skfem's mesh.remove_unused_nodes())")
    extent = float((p.max(axis=1) - p.min(axis=1)).max())
    dup = _duplicate_vertices(p, 1e-12 * extent)
    if dup is not None:
        raise ValueError(f"{name}: duplicate vertices {dup[0]} and {dup[1]} at the same point "
                         f"{np.round(p[:, dup[0]], 12).tolist()}; merge them (the duplicates "
                         "split the mesh along a crack that rays cannot cross)")
    vol = element_volumes(mesh)
    bad = np.flatnonzero(vol <= 1e-12 * longest_edge(mesh) ** 3)
    if bad.size:
        raise ValueError(f"{name}: degenerate (zero-volume) tetrahedra in the mesh: {bad.size} "
                         f"elements, first at index {bad[0]} (volume {vol[bad[0]]:.3g})")
    fold = folded_faces(mesh)
    if fold.shape[0]:
        a, b = fold[0]
        raise ValueError(f"{name}: the mesh folds over itself at {fold.shape[0]} faces: elements "
                         f"{a} and {b} lie on the same side of their shared face (inverted "
                         "elements, e.g. vertices moved too far); regenerate or untangle the mesh")
    if not connected:
        return
    ncomp, labels = _components(t, p.shape[1])
    if ncomp > 1:
        sizes = np.bincount(labels[t[0]], minlength=ncomp)
        raise ValueError(f"{name}: the mesh has {ncomp} disconnected pieces (elements per piece: "
                         f"{', '.join(str(int(s)) for s in np.sort(sizes)[::-1][:5])}"
                         f"{', ...' if ncomp > 5 else ''}); nonlocal bonds cannot cross between "
                         "pieces, so mesh and solve each piece on its own")


def folded_faces(mesh) -> np.ndarray:
    """Pairs ``(T, T')`` of face neighbours on the same side of their shared face, shape ``(k, 2)``.

    In a valid mesh the vertices of ``T`` and ``T'`` opposite a shared face lie
    strictly on opposite sides of its plane, whatever the vertex orders; a pair
    on the same side means the mesh overlaps itself there (a folded, inverted
    element).
    """
    t = mesh.t
    nbr = face_neighbours(mesh)
    T, b = np.nonzero(nbr >= 0)
    T2 = nbr[T, b]
    keep = T < T2                                      # each interior face once
    T, b, T2 = T[keep], b[keep], T2[keep]
    others = np.array([[a for a in range(4) if a != c] for c in range(4)])
    f = t[others[b].T, T]                              # (3, nf) the shared face
    v1 = t[b, T]                                       # vertex of T opposite the face
    v2 = t.sum(axis=0)[T2] - f.sum(axis=0)             # vertex of T' opposite the face
    p = mesh.p
    e1, e2 = p[:, f[1]] - p[:, f[0]], p[:, f[2]] - p[:, f[0]]
    nrm = np.cross(e1, e2, axis=0)
    s1 = np.einsum("ik,ik->k", nrm, p[:, v1] - p[:, f[0]])
    s2 = np.einsum("ik,ik->k", nrm, p[:, v2] - p[:, f[0]])
    bad = np.flatnonzero(s1 * s2 >= 0)
    return np.stack([T[bad], T2[bad]], axis=1)


def _duplicate_vertices(p: np.ndarray, tol: float):
    """A pair of vertex indices closer than ``tol`` (None when there is none)."""
    pairs = cKDTree(p.T).query_pairs(max(tol, 1e-300), output_type="ndarray")
    if pairs.shape[0] == 0:
        return None
    pairs = np.sort(pairs, axis=1)
    return tuple(int(v) for v in pairs[np.lexsort(pairs.T[::-1])][0])


def _components(t: np.ndarray, nverts: int):
    """Connected pieces of the mesh (elements linked through shared vertices): count, vertex labels."""
    ne = t.shape[1]
    rows = np.repeat(np.arange(ne), 4)
    g = sp.csr_matrix((np.ones(4 * ne), (rows, t.T.ravel())), shape=(ne, nverts))
    adj = sp.bmat([[None, g], [g.T, None]], format="csr")
    n, lab = connected_components(adj, directed=False)
    return n, lab[ne:]


def element_volumes(mesh, elements=None) -> np.ndarray:
    """Unsigned volumes of all tetrahedra, or of ``elements`` (mirrored ones count positive)."""
    p = mesh.p[:, mesh.t if elements is None else mesh.t[:, elements]]
    J = p[:, 1:] - p[:, :1]
    return np.abs(np.einsum("ie,ie->e", J[:, 0], np.cross(J[:, 1], J[:, 2], axis=0))) / 6.0


def longest_edge(mesh) -> float:
    """The largest edge length of the mesh (the ``h`` of the ray-walk bounds).

    Not to be confused with :func:`nlfem.app.meshes.mesh_size`, the cell size
    ``(6 · mean element volume)^(1/3)`` that scenes measure ``delta_over_h`` in.
    """
    p, t = mesh.p, mesh.t
    if t.shape[0] != 4:
        e = p[:, mesh.edges[0]] - p[:, mesh.edges[1]]
        return float(np.sqrt((e ** 2).sum(axis=0)).max())
    best = 0.0
    for a, b in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)):   # every edge is an element's
        e = p[:, t[a]] - p[:, t[b]]
        best = max(best, float((e * e).sum(axis=0).max()))
    return float(np.sqrt(best))




def barycentric_maps(mesh, elements=None) -> np.ndarray:
    """Affine maps to barycentric coordinates, shape ``(nelems, 4, 4)`` (or of ``elements``).

    ``λ_b(x) = A[T, b, 0] + A[T, b, 1:] · x`` for vertex ``b`` of element ``T``
    (vertex order as in ``mesh.t``, so ``λ_b`` is scikit-fem's reference
    coordinate of local vertex ``b``).
    """
    t = mesh.t if elements is None else mesh.t[:, elements]
    p = mesh.p[:, t]                                   # (3, 4, ne)
    M = np.ones((t.shape[1], 4, 4))
    M[:, 1:, :] = np.transpose(p, (2, 0, 1))           # columns = [1, x_b]
    return np.linalg.inv(M)                            # rows b: λ_b = A[b] @ [1, x]


_NBR_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def face_neighbours(mesh) -> np.ndarray:
    """Neighbour across the face opposite each local vertex, shape ``(nelems, 4)``; −1 on ∂Ω.

    Cached per mesh object (:func:`check_mesh` and the assembly both need it).
    """
    try:
        return _NBR_CACHE[mesh].copy()
    except (KeyError, TypeError):
        pass
    t = mesh.t
    ne = t.shape[1]
    nv = int(t.max()) + 1 if ne else 0
    faces = []
    for b in range(4):
        others = [a for a in range(4) if a != b]
        faces.append(np.sort(t[others], axis=0))
    F = np.concatenate(faces, axis=1).astype(np.int64)    # (3, 4 ne): entry b*ne + T
    if nv ** 3 < 2 ** 62:                                  # one int64 key per face: fast sort
        key = (F[0] * nv + F[1]) * nv + F[2]
        _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    else:  # pragma: no cover - more than 1.6 million vertices
        _, inv, counts = np.unique(F.T, axis=0, return_inverse=True, return_counts=True)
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
    nbr = nbr.reshape(4, ne).T.copy()
    try:
        _NBR_CACHE[mesh] = nbr
    except TypeError:  # pragma: no cover - unhashable mesh
        pass
    return nbr.copy()


def element_radius(mesh) -> np.ndarray:
    """Per element the largest centroid-to-vertex distance."""
    p = mesh.p[:, mesh.t]
    return np.sqrt(((p - p.mean(axis=1, keepdims=True)) ** 2).sum(axis=0)).max(axis=0)


def outer_elements_for(mesh, rows_support: np.ndarray, delta: float, X: np.ndarray) -> np.ndarray:
    """Elements with an outer point within ``δ`` of the elements ``rows_support`` (a mask).

    Conservative (a superset): an outer point ``x`` is kept when the nearest
    centroid of a support element is closer than ``δ + ρ`` (``ρ`` the largest
    centroid-to-vertex distance of the support elements), which holds whenever
    ``dist(x, supp) < δ``.  ``X``: outer points ``(nelems, nq, 3)``.  These are the
    outer elements whose rays can reach the rows of the dofs supported there.
    """
    c = mesh.p[:, mesh.t].mean(axis=1).T
    rho = float(element_radius(mesh)[rows_support].max())
    tree = cKDTree(c[rows_support])
    ne, nq, _ = X.shape
    dist, _ = tree.query(X.reshape(-1, 3), k=1, distance_upper_bound=delta + rho * (1 + 1e-9))
    keep = np.isfinite(dist).reshape(ne, nq).any(axis=1)
    return np.flatnonzero(keep)


@dataclass(frozen=True)
class MeshData:
    """Per-mesh data computed once and reused by every assembly on that mesh."""

    A: np.ndarray          # (ne, 4, 4) barycentric maps
    nbr: np.ndarray        # (ne, 4) face neighbours
    vol: np.ndarray        # (ne,) volumes
    h: float               # largest edge
    inradius: float        # smallest inradius
    extent: float          # largest side of the bounding box
    hmin: float            # smallest element diameter (longest edge of an element)


#: id(mesh) -> (weak reference, fingerprint of p and t, MeshData); scikit-fem meshes are
#: unhashable dataclasses, so a WeakKeyDictionary cannot hold them
_MESH_CACHE: dict = {}
_MESH_CACHE_SIZE = 8


def _fingerprint(mesh) -> bytes:
    """A digest of the vertex coordinates and the element table (a mesh changed in place
    gets a new one)."""
    h = hashlib.blake2b(digest_size=16)
    for a in (mesh.p, mesh.t):
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype, a.shape)).encode())
        h.update(memoryview(a).cast("B"))
    return h.digest()


def mesh_data(mesh) -> MeshData:
    """Topology and geometry of ``mesh`` for ray walking (cached per mesh object and content)."""
    key = id(mesh)
    hit = _MESH_CACHE.get(key)
    fp = None
    if hit is not None and hit[0]() is mesh:
        fp = _fingerprint(mesh)
        if hit[1] == fp:
            return hit[2]
    check_mesh(mesh)
    vol = element_volumes(mesh)
    p = mesh.p[:, mesh.t]
    area = np.zeros(mesh.t.shape[1])
    for b in range(4):
        o = [a for a in range(4) if a != b]
        area += 0.5 * np.linalg.norm(np.cross(p[:, o[1]] - p[:, o[0]], p[:, o[2]] - p[:, o[0]],
                                              axis=0), axis=0)
    diam = np.max([np.sqrt(((p[:, a] - p[:, b]) ** 2).sum(axis=0))
                   for a in range(4) for b in range(a + 1, 4)], axis=0)
    data = MeshData(A=np.ascontiguousarray(barycentric_maps(mesh)), nbr=face_neighbours(mesh),
                    vol=vol, h=longest_edge(mesh), inradius=float((3 * vol / area).min()),
                    extent=float((mesh.p.max(axis=1) - mesh.p.min(axis=1)).max()),
                    hmin=float(diam.min()))
    try:
        ref = weakref.ref(mesh)
    except TypeError:  # pragma: no cover - an object without weak references: no caching
        return data
    for k in [k for k, v in _MESH_CACHE.items() if v[0]() is None]:
        del _MESH_CACHE[k]
    while len(_MESH_CACHE) >= _MESH_CACHE_SIZE:
        del _MESH_CACHE[next(iter(_MESH_CACHE))]
    _MESH_CACHE[key] = (ref, fp if fp is not None else _fingerprint(mesh), data)
    return data


def outer_elements(mesh, elements=None):
    """Sorted outer element indices from ``None`` (all), an index array or a boolean mask."""
    ne = mesh.t.shape[1]
    if elements is None:
        return None
    e = np.asarray(elements)
    if e.dtype == bool:
        if e.shape != (ne,):
            raise ValueError(f"elements mask must have shape ({ne},), got {e.shape}")
        e = np.flatnonzero(e)
    elif e.size and not np.issubdtype(e.dtype, np.integer):
        raise ValueError("elements must be element indices or a boolean mask")
    e = np.unique(e.astype(np.int64).ravel())
    if e.size == 0:
        raise ValueError("elements selects no element")
    if e[0] < 0 or e[-1] >= ne:
        raise ValueError(f"elements must lie in [0, {ne}), got {e[0]}..{e[-1]}")
    return e
