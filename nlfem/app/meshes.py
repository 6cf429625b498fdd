"""Built-in tetrahedral meshes, meshio conversion and mesh measures.

Every function returns a :class:`skfem.MeshTet` whose *subdomains* (element
index sets, ``mesh.subdomains``) name the material regions, and whose
*boundaries* (facet index sets) name the boundary patches read from a file.

Generators
----------
:func:`box`
    A box meshed with :meth:`skfem.MeshTet.init_tensor` (no subdomains).
:func:`box_interface`
    A box cut by a plane normal to a coordinate axis; the grid contains the
    plane, and the two halves are the subdomains ``names``.
:func:`sphere_inclusion`
    A box with a spherical inclusion meshed by Gmsh; the physical volumes
    ``"matrix"`` and ``"inclusion"`` become subdomains.

Conversion
----------
:func:`from_meshio` turns any :class:`meshio.Mesh` with ``tetra`` cells into a
``MeshTet`` (physical groups → subdomains and boundaries) and rejects other
volume cell types with a clear :class:`ValueError`.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from skfem import MeshTet

from ..interface.geometry import distance_to_facets
from ..core.mesh import check_mesh, element_volumes
from ..loads import BOX_FACES

__all__ = ["box", "box_with_layer", "perturbed", "box_interface", "sphere_inclusion", "from_meshio", "to_meshio",
           "mesh_size", "edge_lengths", "element_volumes", "radius_ratio",
           "interface_facets", "distance_to_facets", "interface_band",
           "box_face_elements", "AXES", "BOX_FACES"]

AXES = {"x": 0, "y": 1, "z": 2}
#: the largest mesh the box generators build (a guard against typos such as n = 10**6)
MAX_TETRAHEDRA = 20_000_000


# --------------------------------------------------------------------------- utilities
def _triple(value, name: str, positive: bool = True) -> np.ndarray:
    """A 3-vector from a scalar or a sequence of three numbers."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a number or 3 finite numbers, got {value!r}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return arr


def _cells(n, size: np.ndarray, name: str = "n") -> np.ndarray:
    """Cells per axis: ``n`` along the shortest side, the others in proportion."""
    if isinstance(n, (list, tuple, np.ndarray)):
        counts = np.asarray(n).reshape(-1)
        if counts.shape != (3,):
            raise ValueError(f"{name} must be an integer or 3 integers, got {n!r}")
    else:
        counts = None
    if counts is None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"{name} must be a positive integer, got {n!r}")
        h = size.min() / n
        counts = np.maximum(1, np.rint(size / h)).astype(int)
    else:
        if not all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) and c >= 1
                   for c in counts):
            raise ValueError(f"{name} must hold positive integers, got {n!r}")
        counts = counts.astype(int)
    return counts


def _check_size(axes, pad: int) -> None:
    """Refuse tensor grids of more than :data:`MAX_TETRAHEDRA` tetrahedra (one-line message)."""
    cells = [len(a) - 1 for a in axes]
    ntet = 6 * int(np.prod(cells))
    if ntet > MAX_TETRAHEDRA:
        raise ValueError(f"the box would have {ntet:,} tetrahedra ({' x '.join(map(str, cells))} "
                         f"cells{f', including {pad} cells of padding per side' if pad else ''}), "
                         f"more than the {MAX_TETRAHEDRA:,} the generators build; use fewer "
                         "cells, a smaller horizon or a thinner layer")


# --------------------------------------------------------------------------- generators
def box(n=8, size=1.0, origin=0.0, pad=0, jitter=0.0) -> MeshTet:
    """The box ``origin + [0, size]`` meshed by :meth:`MeshTet.init_tensor`.

    Parameters
    ----------
    n
        Cells along the shortest side (the other sides get cells in
        proportion), or three integers ``[nx, ny, nz]``.
    size
        Side lengths: a number (a cube) or three numbers.
    origin
        The lowest corner: a number or three numbers.
    pad
        Extra layers of cells around the box (room for a volume-constraint
        layer outside the body).  With ``pad > 0`` the mesh has the
        subdomains ``"body"`` (the box) and ``"layer"`` (the padding).
    jitter
        Move interior vertices randomly by up to ``jitter · h`` per coordinate
        (see :func:`perturbed`; 0 keeps the uniform mesh).  At most 0.25: from
        0.3 on, some tetrahedra of the grid fold over (``check_mesh`` rejects them).

    Returns
    -------
    skfem.MeshTet
        Its mesh size (:func:`mesh_size`) is the cell size ``size / n``.

    Examples
    --------
    >>> m = box(2)
    >>> m.t.shape[1]
    48
    """
    size = _triple(size, "size")
    origin = _triple(origin, "origin", positive=False)
    counts = _cells(n, size)
    if isinstance(pad, bool) or not isinstance(pad, (int, np.integer)) or pad < 0:
        raise ValueError(f"pad must be an integer >= 0 (cells), got {pad!r}")
    h = size / counts
    axes = [np.linspace(origin[i] - pad * h[i], origin[i] + size[i] + pad * h[i],
                        counts[i] + 2 * pad + 1) for i in range(3)]
    if not (isinstance(jitter, (int, float)) and not isinstance(jitter, bool)
            and 0.0 <= jitter <= 0.25):
        raise ValueError(f"jitter must be a number in [0, 0.25] (a fraction of h; larger moves can "
                         f"fold the tetrahedra of the grid), got {jitter!r}")
    _check_size(axes, pad)
    mesh = MeshTet.init_tensor(*axes)
    if pad > 0:
        c = mesh.p[:, mesh.t].mean(axis=1)
        inside = np.all((c > origin[:, None]) & (c < (origin + size)[:, None]), axis=0)
        mesh = mesh.with_subdomains({"body": np.nonzero(inside)[0],
                                     "layer": np.nonzero(~inside)[0]})
    if jitter > 0:
        mesh = perturbed(mesh, jitter)
    return mesh


def box_with_layer(n=8, width=0.25, size=1.0, origin=0.0) -> MeshTet:
    """The body ``origin + [0, size]`` with ``n`` cells per side, padded by a layer.

    The mesh extends ``ceil(width / h)`` cells (``h = min(size) / n``) beyond the
    body on every side, so that a volume-constraint layer of width ``width``
    lies outside the body.  The subdomains are ``"body"`` and ``"layer"``
    (elements outside the body).

    Parameters
    ----------
    n
        Cells along the shortest side of the body.
    width
        The thickness the padding must at least have.
    size, origin
        The body, as in :func:`box`.
    """
    size = _triple(size, "size")
    if not (isinstance(width, (int, float)) and np.isfinite(width) and width >= 0):
        raise ValueError(f"width must be a number >= 0, got {width!r}")
    counts = _cells(n, size)
    h = size.min() / counts.min()
    return box(n, size, origin, pad=max(1, int(np.ceil(width / h - 1e-9))))


def perturbed(mesh: MeshTet, amount=0.2, seed=0) -> MeshTet:
    """A copy of ``mesh`` with interior vertices moved randomly by up to ``amount · h``.

    Boundary vertices stay put (so the domain is unchanged); subdomains and
    boundaries (facet sets) are kept.  Useful to test that results do not rely
    on a uniform mesh.
    """
    rng = np.random.default_rng(seed)
    h = mesh_size(mesh)
    p = mesh.p.copy()
    inner = np.setdiff1d(np.arange(p.shape[1]), mesh.boundary_nodes())
    p[:, inner] += amount * h * rng.uniform(-1.0, 1.0, size=(3, inner.size))
    out = MeshTet(p, mesh.t.copy())
    if mesh.subdomains:
        out = out.with_subdomains(dict(mesh.subdomains))
    if mesh.boundaries:  # same topology, so the same facet numbering
        out = out.with_boundaries(dict(mesh.boundaries))
    return out


def box_interface(n=8, size=(2.0, 1.0, 1.0), origin=0.0, axis="x", position=None,
                  names=("minus", "plus")) -> MeshTet:
    """A box cut by the plane ``x[axis] = position`` into two subdomains.

    The grid lines contain the plane, so no element straddles it.

    Parameters
    ----------
    n, size, origin
        As in :func:`box`.
    axis
        ``"x"``, ``"y"`` or ``"z"``: the normal of the interface plane.
    position
        Coordinate of the plane along ``axis`` (default: the middle); it must
        lie strictly inside the box.
    names
        Subdomain names of the side below and the side above the plane
        (the paper's Ω₋ and Ω₊).

    Returns
    -------
    skfem.MeshTet
        With subdomains ``names[0]`` and ``names[1]``.
    """
    size = _triple(size, "size")
    origin = _triple(origin, "origin", positive=False)
    if axis not in AXES:
        raise ValueError(f"axis must be one of 'x', 'y', 'z', got {axis!r}")
    k = AXES[axis]
    lo, hi = origin[k], origin[k] + size[k]
    if position is None:
        position = 0.5 * (lo + hi)
    if isinstance(position, bool) or not isinstance(position, (int, float, np.floating, np.integer)):
        raise ValueError(f"position must be a number, got {position!r}")
    if not lo < position < hi:
        raise ValueError(f"position must lie strictly inside the box along {axis}, "
                         f"i.e. in ({lo:g}, {hi:g}), got {position!r}")
    if (not isinstance(names, (list, tuple)) or len(names) != 2
            or not all(isinstance(s, str) and s for s in names) or names[0] == names[1]):
        raise ValueError(f"names must be two different non-empty strings, got {names!r}")
    counts = _cells(n, size)
    h = size[k] / counts[k]
    axes = [np.linspace(origin[i], origin[i] + size[i], counts[i] + 1) for i in range(3)]
    n_lo = max(1, int(round((position - lo) / h)))
    n_hi = max(1, int(round((hi - position) / h)))
    axes[k] = np.concatenate([np.linspace(lo, position, n_lo + 1),
                              np.linspace(position, hi, n_hi + 1)[1:]])
    _check_size(axes, 0)
    mesh = MeshTet.init_tensor(*axes)
    centroid = mesh.p[:, mesh.t].mean(axis=1)
    below = np.nonzero(centroid[k] < position)[0]
    above = np.nonzero(centroid[k] >= position)[0]
    return mesh.with_subdomains({names[0]: below, names[1]: above})


def sphere_inclusion(h=0.15, size=1.0, radius=0.25, center=None, origin=0.0,
                     names=("matrix", "inclusion"), msh_file=None, verbose=False) -> MeshTet:
    """A box with a spherical inclusion, meshed by Gmsh (OpenCASCADE kernel).

    Parameters
    ----------
    h
        Target element size.
    size, origin
        The box ``origin + [0, size]`` (numbers or 3-vectors).
    radius
        Radius of the inclusion; the sphere must lie strictly inside the box.
    center
        Centre of the sphere (default: the centre of the box).
    names
        Names of the physical volumes (matrix, inclusion); they become the
        subdomains of the returned mesh.
    msh_file
        If given, also write the Gmsh mesh (with its physical groups) there.
    verbose
        Let Gmsh print its log.

    Returns
    -------
    skfem.MeshTet
        With subdomains ``names[0]`` (matrix) and ``names[1]`` (inclusion).

    Raises
    ------
    ImportError
        When the ``gmsh`` Python module is missing (``pip install "nlfem[gmsh]"``).
    """
    try:
        import gmsh
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("the sphere_inclusion generator needs the gmsh Python module: "
                          "pip install 'nlfem[gmsh]'") from err
    size = _triple(size, "size")
    origin = _triple(origin, "origin", positive=False)
    center = origin + 0.5 * size if center is None else _triple(center, "center", positive=False)
    if not (isinstance(h, (int, float)) and not isinstance(h, bool) and np.isfinite(h) and h > 0):
        raise ValueError(f"h must be a positive number, got {h!r}")
    if not (isinstance(radius, (int, float)) and not isinstance(radius, bool) and radius > 0):
        raise ValueError(f"radius must be a positive number, got {radius!r}")
    if np.any(center - radius <= origin) or np.any(center + radius >= origin + size):
        raise ValueError(f"the sphere (center {center.tolist()}, radius {radius}) must lie "
                         f"strictly inside the box {origin.tolist()} + {size.tolist()}")
    if (not isinstance(names, (list, tuple)) or len(names) != 2
            or not all(isinstance(s, str) and s for s in names) or names[0] == names[1]):
        raise ValueError(f"names must be two different non-empty strings, got {names!r}")

    started = gmsh.isInitialized()
    if not started:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.model.add("sphere_inclusion")
        occ = gmsh.model.occ
        b = occ.addBox(*origin, *size)
        s = occ.addSphere(*center, radius)
        out, _ = occ.fragment([(3, b)], [(3, s)])
        occ.synchronize()
        vols = [tag for dim, tag in out if dim == 3]
        # the inclusion is the volume whose centre of mass is the sphere centre and
        # whose volume is that of the sphere
        vball = 4.0 / 3.0 * np.pi * radius ** 3
        inc = min(vols, key=lambda t: abs(occ.getMass(3, t) - vball))
        mat = [t for t in vols if t != inc]
        gmsh.model.addPhysicalGroup(3, mat, 1, name=names[0])
        gmsh.model.addPhysicalGroup(3, [inc], 2, name=names[1])
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.5 * h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        p = coords.reshape(-1, 3).T
        index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        index[tags.astype(np.int64)] = np.arange(tags.size)
        blocks, sub = [], {}
        offset = 0
        for group, vtags in ((names[0], mat), (names[1], [inc])):
            elems = []
            for vt in vtags:
                etypes, _, enodes = gmsh.model.mesh.getElements(3, vt)
                for et, en in zip(etypes, enodes):
                    if et != 4:  # 4 = linear tetrahedron
                        raise ValueError(f"gmsh produced element type {et}, expected tetrahedra")
                    elems.append(index[en.astype(np.int64)].reshape(-1, 4).T)
            t = np.hstack(elems)
            blocks.append(t)
            sub[group] = np.arange(offset, offset + t.shape[1])
            offset += t.shape[1]
        if msh_file is not None:
            gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
            gmsh.write(str(msh_file))
        gmsh.model.remove()
    finally:
        if not started:
            gmsh.finalize()
    t = np.hstack(blocks)
    used = np.unique(t)
    remap = np.full(p.shape[1], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    mesh = MeshTet(np.ascontiguousarray(p[:, used]), np.ascontiguousarray(remap[t]))
    return mesh.with_subdomains(sub)


# --------------------------------------------------------------------------- meshio
_VOLUME_TYPES = {"tetra", "tetra10", "hexahedron", "hexahedron20", "hexahedron27", "wedge",
                 "wedge15", "pyramid", "pyramid13", "polyhedron"}
_TAG_KEYS = ("gmsh:physical", "material_id", "medit:ref", "cell_tags", "CellEntityIds")


def from_meshio(m, name: str = "mesh") -> MeshTet:
    """Convert a :class:`meshio.Mesh` with linear tetrahedra into a ``MeshTet``.

    Integer cell data (Gmsh's ``gmsh:physical``, or ``material_id``,
    ``medit:ref``, ``cell_tags``) on the tetrahedra become subdomains, named by
    ``field_data`` (Gmsh physical names) where available and by the tag number
    otherwise; meshio ``cell_sets`` become subdomains too.  Tagged triangles
    become boundaries (facet sets) of the same names.

    Parameters
    ----------
    m
        The meshio mesh.
    name
        What to call it in error messages (e.g. the file name).

    Raises
    ------
    ValueError
        When the mesh has no linear tetrahedra, or has other volume cells
        (hexahedra, wedges, quadratic tetrahedra, ...).
    """
    types = [c.type for c in m.cells]
    others = sorted({t for t in types if t in _VOLUME_TYPES and t != "tetra"})
    if others:
        raise ValueError(f"{name}: unsupported cell type(s) {', '.join(others)}; nlfem needs a "
                         "mesh of linear tetrahedra ('tetra' cells) only")
    if "tetra" not in types:
        raise ValueError(f"{name}: no tetrahedra ('tetra' cells) found, only "
                         f"{', '.join(sorted(set(types))) or 'no cells'}; nlfem needs a 3D "
                         "tetrahedral mesh")
    p = np.asarray(m.points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: points must be 3D, got shape {p.shape}")
    tet_blocks = [i for i, c in enumerate(m.cells) if c.type == "tetra"]
    t = np.vstack([m.cells[i].data for i in tet_blocks]).T.astype(np.int64)

    # physical names: tag -> name, per dimension
    names3, names2 = {}, {}
    for key, val in (m.field_data or {}).items():
        arr = np.asarray(val).reshape(-1)
        if arr.size >= 2:
            (names3 if int(arr[1]) == 3 else names2 if int(arr[1]) == 2 else {})[int(arr[0])] = key
        elif arr.size == 1:
            names3[int(arr[0])] = key

    subdomains: dict[str, np.ndarray] = {}
    tri_tags = None
    for key in _TAG_KEYS:
        if key in (m.cell_data or {}):
            data = m.cell_data[key]
            tags = np.concatenate([np.asarray(data[i]).reshape(-1) for i in tet_blocks])
            if tags.size and np.issubdtype(tags.dtype, np.integer):
                for tag in np.unique(tags):
                    label = names3.get(int(tag), str(int(tag)))
                    subdomains[label] = np.nonzero(tags == tag)[0]
                tri = [i for i, c in enumerate(m.cells) if c.type == "triangle"]
                if tri:
                    tri_tags = (np.vstack([m.cells[i].data for i in tri]),
                                np.concatenate([np.asarray(data[i]).reshape(-1) for i in tri]))
            break
    for key, sets in (getattr(m, "cell_sets", None) or {}).items():
        if key.startswith("gmsh:"):
            continue
        parts, offset = [], 0
        for i, c in enumerate(m.cells):
            if c.type == "tetra" and i < len(sets) and sets[i] is not None:
                parts.append(np.asarray(sets[i], dtype=np.int64) + offset)
            if c.type == "tetra":
                offset += len(c.data)
        if parts and np.concatenate(parts).size:
            subdomains[key] = np.concatenate(parts)

    used = np.unique(t)
    remap = np.full(p.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    mesh = MeshTet(np.ascontiguousarray(p[used].T), np.ascontiguousarray(remap[t]))
    check_mesh(mesh, name, connected=True)
    if subdomains:
        mesh = mesh.with_subdomains(subdomains)
    if tri_tags is not None:
        tri, tags = tri_tags
        boundaries = _facet_sets(mesh, remap[tri.astype(np.int64)], tags, names2)
        if boundaries:
            mesh = mesh.with_boundaries(boundaries)
    return mesh


def _facet_sets(mesh: MeshTet, tri: np.ndarray, tags: np.ndarray, names: dict) -> dict:
    """Facet index sets of tagged triangles (vertex triples matched to mesh facets)."""
    if np.any(tri < 0):
        return {}
    nv = mesh.p.shape[1]
    key_mesh = _facet_keys(np.sort(mesh.facets, axis=0), nv)
    order = np.argsort(key_mesh)
    key_tri = _facet_keys(np.sort(tri.T, axis=0), nv)
    pos = np.searchsorted(key_mesh[order], key_tri)
    pos = np.clip(pos, 0, order.size - 1)
    ok = key_mesh[order][pos] == key_tri
    out = {}
    for tag in np.unique(tags):
        sel = (tags == tag) & ok
        if np.any(sel):
            out[names.get(int(tag), str(int(tag)))] = np.sort(order[pos[sel]])
    return out


def _facet_keys(f: np.ndarray, nv: int) -> np.ndarray:
    f = f.astype(np.int64)
    return (f[0] * nv + f[1]) * nv + f[2]


def to_meshio(mesh: MeshTet, point_data=None, cell_data=None, field_data=None):
    """A :class:`meshio.Mesh` of the tetrahedra of ``mesh`` with the given data.

    Parameters
    ----------
    mesh
        The mesh (its vertices and elements are written; P2 data must be
        reduced to vertex values first).
    point_data
        ``{name: array of shape (nverts,) or (nverts, k)}``.
    cell_data
        ``{name: array of shape (nelems,) or (nelems, k)}``.
    field_data
        meshio field data, e.g. Gmsh-style ``{name: [tag, dim]}``.
    """
    import meshio

    return meshio.Mesh(mesh.p.T.copy(), [("tetra", mesh.t.T.copy())],
                       point_data=dict(point_data or {}),
                       cell_data={k: [np.asarray(v)] for k, v in (cell_data or {}).items()},
                       field_data=dict(field_data or {}))


# --------------------------------------------------------------------------- measures
def edge_lengths(mesh: MeshTet) -> np.ndarray:
    """Lengths of the unique edges of the mesh."""
    e = mesh.edges
    return np.linalg.norm(mesh.p[:, e[1]] - mesh.p[:, e[0]], axis=0)


def mesh_size(mesh: MeshTet) -> float:
    """The mesh size ``h = (6 · mean element volume)^(1/3)``.

    For :func:`box` (``init_tensor`` splits each cube cell into six
    tetrahedra) this is exactly the cell size, so ``delta_over_h = 2`` means
    δ = two cells.
    """
    return float((6.0 * element_volumes(mesh).mean()) ** (1.0 / 3.0))


def radius_ratio(mesh: MeshTet) -> np.ndarray:
    """Element quality ``3 r_in / r_circ`` (1 for the regular tetrahedron, 0 if flat)."""
    x = mesh.p[:, mesh.t]  # (3, 4, ne)
    vol = element_volumes(mesh)
    faces = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    area = sum(0.5 * np.linalg.norm(np.cross(x[:, j] - x[:, i], x[:, k] - x[:, i], axis=0), axis=0)
               for i, j, k in faces)
    r_in = 3.0 * vol / area

    def d(i, j):
        return np.linalg.norm(x[:, i] - x[:, j], axis=0)

    aA, bB, cC = d(0, 1) * d(2, 3), d(0, 2) * d(1, 3), d(0, 3) * d(1, 2)
    prod = (aA + bB + cC) * (aA + bB - cC) * (aA - bB + cC) * (-aA + bB + cC)
    r_circ = np.sqrt(np.maximum(prod, 0.0)) / (24.0 * np.maximum(vol, 1e-300))
    return 3.0 * r_in / np.maximum(r_circ, 1e-300)


# --------------------------------------------------------------------------- interfaces
def interface_facets(mesh: MeshTet, material_id: np.ndarray) -> np.ndarray:
    """Interior facets whose two elements carry different material ids (the interface Γ)."""
    material_id = np.asarray(material_id)
    f2t = mesh.f2t
    inner = f2t[1] >= 0
    diff = np.zeros(f2t.shape[1], dtype=bool)
    diff[inner] = material_id[f2t[0, inner]] != material_id[f2t[1, inner]]
    return np.nonzero(diff)[0]


def interface_band(mesh: MeshTet, material_id: np.ndarray, delta: float) -> np.ndarray:
    """Γ_δ membership of elements: the elements that meet ``Γ_δ = {x : dist(x, Γ) < δ}``.

    The interface Γ is the set of facets between elements of different
    material ids (:func:`interface_facets`; paper §5.2).  An element meets Γ_δ
    when one of its vertices is closer than δ to Γ; on a mesh that conforms to
    Γ this is exactly :func:`nlfem.interface.forms.band_elements` (the one
    definition of the band's elements, used by the interface forms).  Returns a
    boolean array of shape ``(nelems,)``; all False when there is no interface.
    Distances come from :func:`nlfem.interface.geometry.distance_to_facets`.
    """
    facets = interface_facets(mesh, material_id)
    d = distance_to_facets(mesh.p, mesh, facets, cutoff=delta)
    return d[mesh.t].min(axis=0) < delta


def box_face_elements(mesh: MeshTet, face: str, width: float) -> np.ndarray:
    """Elements that reach within ``width`` of a face of the bounding box.

    ``face`` is one of ``xmin, xmax, ymin, ymax, zmin, zmax``.  An element
    reaches the slab ``x_k < min_k + width`` (or ``> max_k − width``) when one of
    its vertices does.
    """
    if face not in BOX_FACES:
        raise ValueError(f"face must be one of {', '.join(BOX_FACES)}, got {face!r}")
    k = AXES[face[0]]
    coord = mesh.p[k, mesh.t]  # (4, ne)
    if face.endswith("min"):
        return np.nonzero(coord.min(axis=0) < mesh.p[k].min() + width)[0]
    return np.nonzero(coord.max(axis=0) > mesh.p[k].max() - width)[0]


def subdomain_ids(mesh: MeshTet, names: Sequence[str]) -> np.ndarray:
    """Per-element index into ``names`` (−1 where an element is in none of them)."""
    out = np.full(mesh.t.shape[1], -1, dtype=np.int64)
    for i, name in enumerate(names):
        out[mesh.subdomains[name]] = i
    return out
