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
:func:`inclusions`
    A box with many spherical or cylindrical inclusions (a composite), meshed
    by Gmsh, conforming to every interface and graded towards it; the matrix
    and each inclusion are subdomains (``"matrix"``, ``"inclusion1"``, ...).
    :func:`place_inclusions` is its random non-overlapping placement.

Conversion
----------
:func:`from_meshio` turns any :class:`meshio.Mesh` with ``tetra`` cells into a
``MeshTet`` (physical groups → subdomains and boundaries) and rejects other
volume cell types with a clear :class:`ValueError`.

Interfaces
----------
:func:`subdomain_interfaces` lists the facets between each pair of subdomains,
:func:`interface_sides` splits the subdomains into the two sides of Γ (the two
subdomains, or a matrix and its inclusions), and :func:`fit_interface`
estimates the shape and curvature radius of an interface from its facets.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Sequence

import numpy as np
from skfem import MeshTet

from ..core.geometry import distance_to_facets
from ..core.mesh import check_mesh, element_volumes
from ..loads import BOX_FACES

__all__ = ["box", "box_with_layer", "perturbed", "box_interface", "sphere_inclusion", "inclusions",
           "place_inclusions", "SHAPES", "from_meshio", "to_meshio",
           "mesh_size", "edge_lengths", "element_volumes", "radius_ratio",
           "interface_facets", "distance_to_facets", "interface_band",
           "box_face_elements", "subdomain_interfaces", "interface_sides", "fit_interface",
           "AXES", "BOX_FACES"]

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
    gmsh = _import_gmsh("sphere_inclusion")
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

    with _gmsh_model(gmsh, "sphere_inclusion", verbose):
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
        p, t, sub = _gmsh_mesh(gmsh, [(names[0], mat), (names[1], [inc])], msh_file)
    return _compact(p, t).with_subdomains(sub)


@contextmanager
def _gmsh_model(gmsh, name: str, verbose: bool):
    """A Gmsh model ``name`` for the generators: Gmsh is initialised here unless the caller
    has a session open, and left as it was afterwards, errors included (the model removed
    from the caller's session, or Gmsh finalised)."""
    started = gmsh.isInitialized()
    if not started:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.model.add(name)
        yield
    finally:
        if started:
            gmsh.model.remove()
        else:
            gmsh.finalize()


def _gmsh_mesh(gmsh, groups, msh_file):
    """Generate the 3D mesh, return :func:`_gmsh_tetrahedra` of ``groups``, and write the
    ``.msh`` file (format 4.1) when ``msh_file`` is given."""
    gmsh.model.mesh.generate(3)
    out = _gmsh_tetrahedra(gmsh, groups)
    if msh_file is not None:
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(msh_file))
    return out


def _import_gmsh(generator: str):
    """The ``gmsh`` module, or an ImportError naming the generator and the install command."""
    try:
        import gmsh
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError(f"the {generator} generator needs the gmsh Python module: "
                          "pip install 'nlfem[gmsh]'") from err
    return gmsh


def _gmsh_tetrahedra(gmsh, groups):
    """Vertices ``p (3, nnodes)``, tetrahedra ``t (4, ne)`` and ``{name: elements}`` of the
    meshed volumes ``groups = [(name, [volume tags]), ...]`` (elements numbered group by group)."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    p = coords.reshape(-1, 3).T
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    blocks, sub = [], {}
    offset = 0
    for group, vtags in groups:
        elems = []
        for vt in vtags:
            etypes, _, enodes = gmsh.model.mesh.getElements(3, vt)
            for et, en in zip(etypes, enodes):
                if et != 4:  # 4 = linear tetrahedron
                    raise ValueError(f"gmsh produced element type {et}, expected tetrahedra")
                elems.append(index[en.astype(np.int64)].reshape(-1, 4).T)
        t = np.hstack(elems) if elems else np.empty((4, 0), dtype=np.int64)
        blocks.append(t)
        sub[group] = np.arange(offset, offset + t.shape[1])
        offset += t.shape[1]
    return p, np.hstack(blocks), sub


def _compact(p: np.ndarray, t: np.ndarray) -> MeshTet:
    """``MeshTet(p, t)`` without the vertices no element uses (Gmsh keeps geometry points)."""
    used = np.unique(t)
    remap = np.full(p.shape[1], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return MeshTet(np.ascontiguousarray(p[:, used]), np.ascontiguousarray(remap[t]))


# --------------------------------------------------------------------------- inclusions
#: the inclusion shapes of :func:`inclusions`
SHAPES = ("sphere", "cylinder")
#: densest packing fractions (spheres: π/√18; parallel fibres: disks, π/√12), the bound
#: beyond which a volume fraction is unreachable whatever the placement
_PACKING = {"sphere": np.pi / np.sqrt(18.0), "cylinder": np.pi / np.sqrt(12.0)}
#: Gmsh (HXT) makes about this many tetrahedra per volume h³ of a region meshed at size h
#: (measured on graded inclusion meshes; used only for the MAX_TETRAHEDRA guard)
_TETS_PER_H3 = 4.5


def _positive(value, name: str, allow_zero: bool = False) -> float:
    ok = (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
          and np.isfinite(value) and (value >= 0 if allow_zero else value > 0))
    if not ok:
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} "
                         f"number, got {value!r}")
    return float(value)


def _inclusion_volume(shape: str, radius: float, length: float) -> float:
    """``4/3 π r³`` (sphere) or ``π r² L`` (cylinder of length L)."""
    return 4.0 / 3.0 * np.pi * radius ** 3 if shape == "sphere" else np.pi * radius ** 2 * length


def _surface_gaps(c: np.ndarray, others: np.ndarray, shape: str, radius: float, k: int,
                  length: float | None) -> np.ndarray:
    """Surface-to-surface distances between the inclusion at ``c`` and those at ``others``
    ``(m, 3)`` (negative where they overlap).

    Spheres: ``|c − c_j| − 2r``.  Parallel cylinders (axis ``k``, length L) are the
    product of a disk and an interval, so their distance is ``sqrt(a₊² + b₊²)`` with
    ``a = ρ − 2r`` (ρ the distance of the axes) and ``b = |Δx_k| − L`` (``b = −∞`` for
    fibres through the box), and ``max(a, b) < 0`` where they overlap.
    """
    d = others - c
    if shape == "sphere":
        return np.sqrt((d ** 2).sum(axis=1)) - 2.0 * radius
    trans = [j for j in range(3) if j != k]
    a = np.sqrt((d[:, trans] ** 2).sum(axis=1)) - 2.0 * radius
    if length is None:
        return a
    b = np.abs(d[:, k]) - length
    out = np.sqrt(np.maximum(a, 0.0) ** 2 + np.maximum(b, 0.0) ** 2)
    return np.where((a < 0) & (b < 0), np.maximum(a, b), out)


def _centre_box(size, origin, shape, radius, k, length, gap):
    """Bounds of the centres that keep every inclusion ``gap`` away from the box faces."""
    half = np.full(3, radius)
    if shape == "cylinder":
        half[k] = 0.5 * length if length is not None else 0.0
    lo, hi = origin + half + gap, origin + size - half - gap
    if shape == "cylinder" and length is None:       # fibres through the box: axis fixed
        lo[k] = hi[k] = origin[k] + 0.5 * size[k]
    return lo, hi


def place_inclusions(count, radius, size=1.0, origin=0.0, shape="sphere", gap=0.0, seed=0,
                     axis="z", length=None, wall_gap=None, max_attempts=None) -> np.ndarray:
    """Random non-overlapping centres of ``count`` inclusions in a box (random sequential addition).

    Candidates are drawn uniformly (``numpy.random.default_rng(seed)``, in batches of 256)
    in the box of admissible centres (the inclusion's surface at least ``wall_gap`` from
    every box face; for fibres through the box: from the side faces), and a candidate
    is kept when its surface lies at least ``gap`` from every inclusion kept so far
    (:func:`_surface_gaps`).  Deterministic for a
    seed.  Random sequential addition jams near a volume fraction of 0.38 for spheres
    and 0.55 for parallel fibres (less with a gap).

    Parameters
    ----------
    count
        Number of inclusions (≥ 1).
    radius
        Radius of the spheres or of the fibres.
    size, origin
        The box ``origin + [0, size]``.
    shape
        ``"sphere"`` or ``"cylinder"`` (straight fibres along ``axis``).
    gap
        The smallest distance between two inclusion surfaces (≥ 0).
    seed
        Seed of the random generator.
    axis
        ``"x"``, ``"y"`` or ``"z"``: the direction of the fibres.
    length
        Fibre length; None: the fibres run through the whole box (their centre's
        ``axis`` coordinate is then the middle of the box).
    wall_gap
        The smallest distance between an inclusion and a box face (default ``gap``).
    max_attempts
        Candidates to draw before giving up (default ``1000 · count + 10000``).

    Returns
    -------
    ndarray, shape (count, 3)
        The centres (of the spheres; of the fibres' axes, at mid-length).

    Raises
    ------
    ValueError
        A radius (or length) too large for the box, or a volume fraction that random
        placement cannot reach within ``max_attempts`` candidates.
    """
    size = _triple(size, "size")
    origin = _triple(origin, "origin", positive=False)
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    if axis not in AXES:
        raise ValueError(f"axis must be one of 'x', 'y', 'z', got {axis!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"count must be a positive integer, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    radius = _positive(radius, "radius")
    gap = _positive(gap, "gap", allow_zero=True)
    wall_gap = gap if wall_gap is None else _positive(wall_gap, "wall_gap", allow_zero=True)
    length = None if length is None else _positive(length, "length")
    k = AXES[axis]
    lo, hi = _centre_box(size, origin, shape, radius, k, length, wall_gap)
    _check_fits(lo, hi, size, shape, radius, k, length, wall_gap)
    budget = 1000 * int(count) + 10000 if max_attempts is None else int(max_attempts)
    rng = np.random.default_rng(int(seed))
    placed = np.empty((0, 3))
    attempts = 0
    while placed.shape[0] < count and attempts < budget:
        batch = min(256, budget - attempts)
        attempts += batch
        cand = lo + (hi - lo) * rng.random((batch, 3))
        if placed.shape[0]:
            ok = np.array([_surface_gaps(c, placed, shape, radius, k, length).min() >= gap
                           for c in cand])
            cand = cand[ok]
        new = []
        for c in cand:
            if not new or _surface_gaps(c, np.array(new), shape, radius, k, length).min() >= gap:
                new.append(c)
                if placed.shape[0] + len(new) == count:
                    break
        if new:
            placed = np.vstack([placed, np.array(new)])
    if placed.shape[0] < count:
        vf = count * _inclusion_volume(shape, radius, size[k] if length is None else length) \
            / float(np.prod(size))
        raise ValueError(f"random placement could not place {count} {shape}s (radius "
                         f"{radius:g}, gap {gap:g}, wall gap {wall_gap:g}): {placed.shape[0]} "
                         f"placed in {attempts} attempts; volume fraction {vf:.3g} unreachable "
                         "this way (random sequential addition jams near "
                         f"{0.38 if shape == 'sphere' else 0.55:g}, less with gaps); use fewer "
                         "or smaller inclusions, smaller gaps, another seed or explicit centers")
    return placed


def _check_fits(lo, hi, size, shape, radius, k, length, gap) -> None:
    """One-line ValueError when one inclusion plus its gaps does not fit into the box."""
    if np.all(lo <= hi):
        return
    j = int(np.argmax(lo - hi))
    if shape == "cylinder" and j == k:
        raise ValueError(f"length {length:g} too large for the box: a fibre plus the wall "
                         f"gap {gap:g} at both ends needs {length + 2 * gap:g} along "
                         f"{'xyz'[k]}, the box has {size[k]:g}")
    raise ValueError(f"radius {radius:g} too large for the box: a {shape} of diameter "
                     f"{2 * radius:g} plus the wall gap {gap:g} on both sides needs "
                     f"{2 * radius + 2 * gap:g} along {'xyz'[j]}, the box has {size[j]:g}")


def _layout(size, origin, shape, count, radius, volume_fraction, centers, seed, gap, k, length,
            wall_gap):
    """The inclusions' radius and centres ``(n, 3)`` from the ways :func:`inclusions` accepts."""
    L = size[k] if length is None else length
    vbox = float(np.prod(size))
    if centers is not None:
        if count is not None or volume_fraction is not None:
            raise ValueError("give either centers (with radius) or count / volume_fraction, "
                             "not both")
        if radius is None:
            raise ValueError("centers need a radius")
        radius = _positive(radius, "radius")
        gap, wall_gap = _gaps(gap, wall_gap, radius)
        c = np.asarray(centers, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 1 or not np.all(np.isfinite(c)):
            raise ValueError(f"centers must be a non-empty list of 3 finite numbers each, got "
                             f"{np.shape(centers)}")
        if shape == "cylinder" and length is None:
            c = c.copy()
            c[:, k] = origin[k] + 0.5 * size[k]
        lo, hi = _centre_box(size, origin, shape, radius, k, length, wall_gap)
        _check_fits(lo, hi, size, shape, radius, k, length, wall_gap)
        for i, ci in enumerate(c):
            if np.any(ci < lo - 1e-12) or np.any(ci > hi + 1e-12):
                raise ValueError(f"inclusion {i + 1} (center {ci.tolist()}) is closer than the "
                                 f"wall gap {wall_gap:g} to a box face (or outside the box)")
            if i:
                g = _surface_gaps(ci, c[:i], shape, radius, k, length)
                j = int(np.argmin(g))
                if g[j] < gap:
                    raise ValueError(f"inclusions {j + 1} and {i + 1} overlap: their surfaces "
                                     f"are {g[j]:.4g} apart, less than the gap {gap:g} (centers "
                                     f"{c[j].tolist()} and {ci.tolist()})")
        return radius, c
    given = [n for n, v in (("count", count), ("radius", radius),
                            ("volume_fraction", volume_fraction)) if v is not None]
    if len(given) != 2:
        raise ValueError("give the inclusions by two of count, radius and volume_fraction "
                         f"(or by centers and radius); got {', '.join(given) or 'none'}")
    if volume_fraction is None:
        radius = _positive(radius, "radius")
    else:
        vf = _positive(volume_fraction, "volume_fraction")
        if vf >= 1:
            raise ValueError(f"volume_fraction must lie in (0, 1), got {volume_fraction!r}")
        if radius is None:
            if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
                raise ValueError(f"count must be a positive integer, got {count!r}")
            vone = vf * vbox / count
            radius = (3 * vone / (4 * np.pi)) ** (1 / 3) if shape == "sphere" \
                else np.sqrt(vone / (np.pi * L))
        else:
            radius = _positive(radius, "radius")
            count = int(round(vf * vbox / _inclusion_volume(shape, radius, L)))
            if count < 1:
                raise ValueError(f"volume_fraction {vf:g} is less than half of one {shape} of "
                                 f"radius {radius:g} in the box; use a larger fraction or a "
                                 "smaller radius")
        gap, wall_gap = _gaps(gap, wall_gap, radius)
        # densest packing of the inclusions grown by gap/2 in the box shrunk by
        # wall_gap - gap/2 on each side
        dims = range(3) if shape == "sphere" else [j for j in range(3) if j != k]
        avail = float(np.prod([max(size[j] - 2 * wall_gap + gap, 0.0) for j in dims]))
        grown = _inclusion_volume(shape, radius + 0.5 * gap, 1.0)   # per unit length
        if shape == "cylinder" and length is not None:   # fibres end to end along the axis
            avail *= max(size[k] - 2 * wall_gap + gap, 0.0)
            grown *= length + gap
        if count * grown > _PACKING[shape] * avail:
            raise ValueError(f"volume_fraction {vf:g} unreachable: {count} {shape}s of radius "
                             f"{radius:.4g} with the gap {gap:g} exceed the densest packing "
                             f"({_PACKING[shape]:.3f} of the box)")
    gap, wall_gap = _gaps(gap, wall_gap, radius)
    return float(radius), place_inclusions(int(count), radius, size, origin, shape, gap, seed,
                                           "xyz"[k], length, wall_gap)


def _gaps(gap, wall_gap, radius: float) -> tuple:
    """``gap`` (default ``radius / 4``) and ``wall_gap`` (default ``gap``), both > 0."""
    gap = 0.25 * radius if gap is None else _positive(gap, "gap")
    return gap, gap if wall_gap is None else _positive(wall_gap, "wall_gap")


def _distance_to_inclusions(x, centers, shape, radius, k, length) -> np.ndarray:
    """Distance of points ``x (m, 3)`` to the nearest inclusion surface."""
    out = np.full(x.shape[0], np.inf)
    trans = [j for j in range(3) if j != k]
    for c in centers:
        d = x - c
        if shape == "sphere":
            dist = np.abs(np.sqrt((d ** 2).sum(axis=1)) - radius)
        else:
            a = np.sqrt((d[:, trans] ** 2).sum(axis=1)) - radius
            if length is None:
                dist = np.abs(a)
            else:
                b = np.abs(d[:, k]) - 0.5 * length
                dist = np.where((a < 0) & (b < 0), -np.maximum(a, b),
                                np.sqrt(np.maximum(a, 0) ** 2 + np.maximum(b, 0) ** 2))
        np.minimum(out, dist, out=out)
    return out


def _sampling(shape: str, radius: float, L: float, h_interface: float, fine_width: float):
    """Gmsh's ``Sampling`` of the Distance field on Γ and the distance ``slack`` it may add.

    Gmsh measures the distance to ``samples × samples`` points on each surface (per
    parametric direction, spread over the longest extent: ``2πr``, the fibre length, or
    ``πr``), at most ``s = max(h_interface, fine_width / 2)`` apart; the distance to the
    nearest sample exceeds the distance to Γ by at most ``s/√2``, which is added to the
    fine width, so that the fine shell is never thinner than ``fine_width``.
    """
    extent = max(2 * np.pi * radius, L if shape == "cylinder" else np.pi * radius)
    samples = int(np.clip(np.ceil(extent / max(h_interface, 0.5 * fine_width)) + 1, 8, 1000))
    return samples, extent / (samples - 1) / np.sqrt(2.0)


def _threshold(d, h, h_interface, fine_width, transition):
    """Gmsh's Threshold field: ``h_interface`` for ``d ≤ fine_width``, ``h`` beyond
    ``fine_width + transition``, linear in between."""
    if transition <= 0:
        return np.where(d <= fine_width, h_interface, h)
    s = np.clip((d - fine_width) / transition, 0.0, 1.0)
    return h_interface + (h - h_interface) * s


def _estimate_tetrahedra(size, origin, centers, shape, radius, k, length, sizes) -> float:
    """About how many tetrahedra Gmsh makes: ``_TETS_PER_H3 · ∫ h(x)⁻³ dx`` (midpoint rule)."""
    h, h_interface, fine_width, transition = sizes
    spacing = max(min(0.5 * fine_width, 0.5 * radius, h), float(np.prod(size) / 2e6) ** (1 / 3))
    n = np.maximum(1, np.ceil(size / spacing)).astype(int)
    axes = [origin[j] + (np.arange(n[j]) + 0.5) * size[j] / n[j] for j in range(3)]
    cell = float(np.prod(size / n))
    total = 0.0
    X, Y = np.meshgrid(axes[0], axes[1], indexing="ij")
    for z in axes[2]:
        pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
        d = _distance_to_inclusions(pts, centers, shape, radius, k, length)
        total += float((_threshold(d, h, h_interface, fine_width, transition) ** -3.0).sum())
    return _TETS_PER_H3 * cell * total


def inclusions(h=0.2, size=1.0, origin=0.0, shape="sphere", count=None, radius=None,
               volume_fraction=None, centers=None, seed=0, gap=None, wall_gap=None, axis="z",
               length=None, h_interface=None, fine_width=None, names=("matrix", "inclusion"),
               threads=1, msh_file=None, verbose=False) -> MeshTet:
    r"""A box with spherical or cylindrical inclusions, meshed by Gmsh (OpenCASCADE kernel).

    The box and the inclusions are fragmented (``occ.fragment``), so the mesh conforms
    to every interface: each facet of an inclusion surface is shared by one element of
    the inclusion and one of the matrix.  The element size is graded by a Gmsh
    ``Distance`` field on the interface surfaces and a ``Threshold`` field:

    .. math::

        h(x) = \begin{cases} h_Γ & d(x) ≤ w \\
               h_Γ + (h − h_Γ)\,(d(x) − w)/t & w < d(x) < w + t \\
               h & d(x) ≥ w + t \end{cases}

    with ``d`` the distance to the nearest interface, ``h_Γ = h_interface``,
    ``w = fine_width + s/√2`` (``s`` the spacing of Gmsh's sample points on Γ, at most
    ``max(h_interface, fine_width / 2)``: the fine shell is never thinner than
    ``fine_width``) and the transition ``t = 2 (h − h_Γ)`` (the size grows by at most
    half an element per element).  The 3D mesher is HXT (``Mesh.Algorithm3D = 10``).

    The inclusions are given in one of three ways: two of ``count``, ``radius`` and
    ``volume_fraction`` (placed at random, without overlap, by
    :func:`place_inclusions` with ``seed``; from ``volume_fraction`` and ``radius`` the
    count is ``round(φ V_box / V_incl)``, from ``volume_fraction`` and ``count`` the
    radius follows exactly), or explicit ``centers`` with ``radius``.

    Parameters
    ----------
    h
        Element size away from the interfaces.
    size, origin
        The box ``origin + [0, size]`` (numbers or 3-vectors).
    shape
        ``"sphere"`` or ``"cylinder"`` (straight fibres along ``axis``).
    count, radius, volume_fraction
        Number of inclusions, their radius, their total volume over the box volume.
    centers
        Explicit centres ``[[x, y, z], ...]`` (with ``radius``); for fibres through the
        box the ``axis`` coordinate is ignored.
    seed
        Seed of the random placement (the same seed gives the same mesh).
    gap
        Smallest distance between two inclusion surfaces (default ``radius / 4``: the
        layout depends on the geometry and the seed only, so a finer mesh keeps it).
    wall_gap
        Smallest distance between an inclusion and a box face (default ``gap``); fibres
        through the box end on two box faces.  A wall gap of a few δ keeps a nonlocal
        region near the interfaces away from the faces (and their constraint layers).
    axis
        Fibre direction, ``"x"``, ``"y"`` or ``"z"``.
    length
        Fibre length (None: through the whole box); the centre is the fibre's midpoint.
    h_interface
        Element size within ``fine_width`` of an interface (default ``h / 2``; ``h``
        gives an ungraded mesh).
    fine_width
        Width of the fine shell on each side of every interface (default
        ``4 · h_interface``; a few horizons δ for a nonlocal region near Γ).
    names
        The matrix subdomain's name and the prefix of the inclusions' names.
    threads
        Gmsh threads (``General.NumThreads``); 1 gives the same mesh on every run.
    msh_file
        If given, also write the Gmsh mesh (with its physical groups) there.
    verbose
        Let Gmsh print its log.

    Returns
    -------
    skfem.MeshTet
        Subdomains ``names[0]`` (the matrix) and ``names[1] + "1"``, ``names[1] + "2"``,
        ... (one per inclusion, in placement order, each a Gmsh physical volume);
        boundaries ``xmin`` ... ``zmax`` (the facets on each face of the box).

    Raises
    ------
    ImportError
        When the ``gmsh`` Python module is missing (``pip install "nlfem[gmsh]"``).
    ValueError
        One line for bad input: a radius or length too large for the box, overlapping
        explicit centres, an unreachable volume fraction, a mesh estimated beyond
        :data:`MAX_TETRAHEDRA` tetrahedra.

    Examples
    --------
    >>> m = inclusions(h=0.25, shape="cylinder", count=2, radius=0.15, seed=1)  # doctest: +SKIP
    >>> sorted(m.subdomains)                                                    # doctest: +SKIP
    ['inclusion1', 'inclusion2', 'matrix']
    """
    gmsh = _import_gmsh("inclusions")
    size = _triple(size, "size")
    origin = _triple(origin, "origin", positive=False)
    h = _positive(h, "h")
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    if axis not in AXES:
        raise ValueError(f"axis must be one of 'x', 'y', 'z', got {axis!r}")
    if shape == "sphere" and length is not None:
        raise ValueError("length applies to cylinders only (shape = 'cylinder')")
    k = AXES[axis]
    h_interface = 0.5 * h if h_interface is None else _positive(h_interface, "h_interface")
    if h_interface > h:
        raise ValueError(f"h_interface ({h_interface:g}) must not exceed h ({h:g})")
    fine_width = 4.0 * h_interface if fine_width is None else _positive(fine_width, "fine_width",
                                                                        allow_zero=True)
    length = None if length is None else _positive(length, "length")
    if (not isinstance(names, (list, tuple)) or len(names) != 2
            or not all(isinstance(s, str) and s for s in names) or names[0] == names[1]):
        raise ValueError(f"names must be two different non-empty strings, got {names!r}")
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    radius, centers = _layout(size, origin, shape, count, radius, volume_fraction, centers, seed,
                              gap, k, length, wall_gap)
    transition = 2.0 * (h - h_interface)
    L = size[k] if length is None else length
    samples, slack = _sampling(shape, radius, L, h_interface, fine_width)
    est = _estimate_tetrahedra(size, origin, centers, shape, radius, k, length,
                               (h, h_interface, fine_width + slack, transition))
    if est > MAX_TETRAHEDRA:
        raise ValueError(f"the mesh would have about {est:,.0f} tetrahedra (h = {h:g}, "
                         f"h_interface = {h_interface:g}, fine_width = {fine_width:g}), more than "
                         f"the {MAX_TETRAHEDRA:,} the generators build; use a larger h or "
                         "h_interface, or a thinner fine_width")
    inc_names = [f"{names[1]}{i + 1}" for i in range(centers.shape[0])]
    if names[0] in inc_names:
        raise ValueError(f"names: the matrix name {names[0]!r} is also an inclusion name")

    with _gmsh_model(gmsh, "inclusions", verbose):
        occ = gmsh.model.occ
        box_tag = occ.addBox(*origin, *size)
        tools = []
        for c in centers:
            if shape == "sphere":
                tools.append(occ.addSphere(*c, radius))
            else:
                base, d = c.copy(), np.zeros(3)
                base[k] -= 0.5 * L
                d[k] = L
                tools.append(occ.addCylinder(*base, *d, radius))
        _, children = occ.fragment([(3, box_tag)], [(3, t) for t in tools])
        occ.synchronize()
        inc = []
        for i, ch in enumerate(children[1:]):
            vols = [t for dim, t in ch if dim == 3]
            if len(vols) != 1:    # pragma: no cover - the placement keeps inclusions apart
                raise ValueError(f"inclusion {i + 1} was cut into {len(vols)} pieces by gmsh")
            inc.append(vols[0])
        mat = [t for dim, t in children[0] if dim == 3 and t not in set(inc)]
        gmsh.model.addPhysicalGroup(3, mat, 1, name=names[0])
        for i, (tag, nm) in enumerate(zip(inc, inc_names)):
            gmsh.model.addPhysicalGroup(3, [tag], i + 2, name=nm)
        # Γ: the inclusion surfaces shared with the matrix (not the fibre ends on the box)
        on_matrix = {t for _, t in gmsh.model.getBoundary([(3, v) for v in mat], combined=False,
                                                          oriented=False)}
        gamma = sorted({t for v in inc for _, t in gmsh.model.getBoundary(
            [(3, v)], combined=False, oriented=False) if t in on_matrix})
        field = gmsh.model.mesh.field
        dist = field.add("Distance")
        field.setNumbers(dist, "SurfacesList", gamma)
        field.setNumber(dist, "Sampling", samples)
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", dist)
        field.setNumber(thr, "SizeMin", h_interface)
        field.setNumber(thr, "SizeMax", h)
        field.setNumber(thr, "DistMin", fine_width + slack)
        field.setNumber(thr, "DistMax", fine_width + slack + max(transition, 1e-12 * h))
        field.setAsBackgroundMesh(thr)
        for opt in ("Mesh.MeshSizeFromPoints", "Mesh.MeshSizeFromCurvature",
                    "Mesh.MeshSizeExtendFromBoundary"):
            gmsh.option.setNumber(opt, 0)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h_interface)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.Algorithm3D", 10)       # HXT
        gmsh.option.setNumber("General.NumThreads", int(threads))
        p, t, sub = _gmsh_mesh(gmsh, [(names[0], mat)] + [(nm, [tag]) for nm, tag
                                                          in zip(inc_names, inc)], msh_file)
    mesh = _compact(p, t).with_subdomains(sub)
    return mesh.with_boundaries(_box_faces(mesh, origin, size))


def _box_faces(mesh: MeshTet, origin: np.ndarray, size: np.ndarray) -> dict:
    """``{xmin: facets, ..., zmax: facets}``: the boundary facets on each face of the box.

    Raises a ValueError when a boundary facet lies on no face (the mesh would have a
    hole or a crack, e.g. an interface meshed twice).
    """
    bf = mesh.boundary_facets()
    x = mesh.p[:, mesh.facets[:, bf]]                       # (3 coords, 3 vertices, nbf)
    tol = 1e-9 * float(size.max())
    out, covered = {}, np.zeros(bf.size, dtype=bool)
    for face in BOX_FACES:
        j = AXES[face[0]]
        plane = origin[j] + (size[j] if face.endswith("max") else 0.0)
        on = np.all(np.abs(x[j] - plane) <= tol, axis=0)
        out[face] = bf[on]
        covered |= on
    if not covered.all():     # pragma: no cover - a Gmsh failure
        raise ValueError(f"gmsh produced a non-conforming mesh: {np.count_nonzero(~covered)} "
                         "boundary facets lie inside the box")
    return out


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
    Distances come from :func:`nlfem.core.geometry.distance_to_facets`.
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


def subdomain_interfaces(mesh: MeshTet) -> dict:
    """The facets between each pair of subdomains: ``{(a, b): facet indices}``.

    A facet belongs to the pair ``(a, b)`` when its two elements lie in the subdomains
    ``a`` and ``b`` (``a`` before ``b`` in ``mesh.subdomains``); pairs that share no
    facet are left out, as are elements in no subdomain.  Empty without subdomains.
    """
    names = list(mesh.subdomains or {})
    if len(names) < 2:
        return {}
    sid = subdomain_ids(mesh, names)
    f2t = mesh.f2t
    inner = np.flatnonzero(f2t[1] >= 0)
    a, b = sid[f2t[0, inner]], sid[f2t[1, inner]]
    keep = (a != b) & (a >= 0) & (b >= 0)
    inner, a, b = inner[keep], a[keep], b[keep]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    code = lo * len(names) + hi
    order = np.argsort(code, kind="stable")
    codes, starts = np.unique(code[order], return_index=True)
    out = {}
    for c, s, e in zip(codes, starts, list(starts[1:]) + [order.size]):
        out[(names[c // len(names)], names[c % len(names)])] = np.sort(inner[order[s:e]])
    return out


def interface_sides(mesh: MeshTet) -> tuple:
    """The two sides ``(minus, plus)`` of the interface Γ of a mesh, as tuples of names.

    With two subdomains: the first and the second.  With more: the one subdomain that
    meets every other (a matrix) is ``minus`` and the others (its inclusions, which meet
    only the matrix) are ``plus``, so Γ is the union of all inclusion surfaces
    (:class:`nlfem.interface.geometry.FacetInterface` ``(mesh, minus, plus)``).

    Raises
    ------
    ValueError
        Fewer than two subdomains, or subdomains that are not a matrix with inclusions
        (e.g. three layers, or two inclusions that touch).
    """
    names = list(mesh.subdomains or {})
    if len(names) < 2:
        raise ValueError(f"the mesh has {len(names)} subdomain(s); an interface needs two")
    if len(names) == 2:
        return (names[0],), (names[1],)
    pairs = subdomain_interfaces(mesh)
    degree = {n: 0 for n in names}
    for a, b in pairs:
        degree[a] += 1
        degree[b] += 1
    hubs = [n for n in names if degree[n] == len(names) - 1]
    if len(hubs) == 1 and all(degree[n] == 1 for n in names if n != hubs[0]):
        return (hubs[0],), tuple(n for n in names if n != hubs[0])
    raise ValueError(f"the mesh's {len(names)} subdomains are not a matrix with separate "
                     "inclusions (no subdomain meets all the others, or inclusions touch); "
                     "name the two sides of the interface")


def fit_interface(mesh: MeshTet, facets) -> dict:
    """Shape and curvature radius of an interface, fitted to its facets.

    The facet normals' tensor ``N = Σ_f a_f n_f n_fᵀ / Σ_f a_f`` tells the kind: one
    eigenvalue 1 is a plane.  Otherwise two least-squares fits to the facet vertices
    ``x_i``: a sphere (the linear fit ``|x|² = 2 c·x + d``, ``R² = d + |c|²``) and a
    cylinder (axis ``a`` = the eigenvector of the smallest eigenvalue of ``N``, the
    normals of a cylinder being normal to it; the circle fit, as for the sphere, to
    the vertices of the facets with ``|n_f·a| < 1/2`` projected on the plane normal to
    ``a``, so that flat fibre ends are left out).  The better fit (smaller
    ``rms = sqrt(mean((|x − c| − R)²)) / R``; for a plane the rms distance of the
    vertices to it over ``sqrt(area)``) is returned.  For a mesh whose interface
    vertices lie on the surface (Gmsh meshes of spheres and cylinders) the radius is
    exact up to Gmsh's tolerance.

    Returns
    -------
    dict
        ``shape`` ("plane", "sphere" or "cylinder"), ``radius`` (inf for a plane),
        ``center`` (3 floats; a point of the axis for a cylinder), ``axis`` (the
        cylinder axis, the plane normal, None for a sphere), ``rms``, ``facets`` (count)
        and ``area``.
    """
    facets = np.asarray(facets, dtype=np.int64)
    tri = mesh.p[:, mesh.facets[:, facets]]                              # (3, 3 verts, nf)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], axis=0)
    a2 = np.sqrt((cross ** 2).sum(axis=0))
    n = cross / np.maximum(a2, 1e-300)
    area = 0.5 * float(a2.sum())
    out = {"facets": int(facets.size), "area": area}
    N = (n * a2) @ n.T / max(float(a2.sum()), 1e-300)
    w, v = np.linalg.eigh(N)
    verts = np.unique(mesh.facets[:, facets])
    x = mesh.p[:, verts].T
    if w[-1] > 1.0 - 1e-9:
        nrm = v[:, -1]
        rms = float(np.sqrt(np.mean(((x - x.mean(axis=0)) @ nrm) ** 2))) / np.sqrt(area)
        return {**out, "shape": "plane", "radius": float("inf"), "center": x.mean(axis=0).tolist(),
                "axis": nrm.tolist(), "rms": rms}

    def circle(y):
        A = np.column_stack([2 * y, np.ones(y.shape[0])])
        sol = np.linalg.lstsq(A, (y ** 2).sum(axis=1), rcond=None)[0]
        c = sol[:-1]
        R = float(np.sqrt(max(sol[-1] + c @ c, 0.0)))
        r = np.sqrt(((y - c) ** 2).sum(axis=1)) - R
        return c, R, float(np.sqrt(np.mean(r ** 2))) / max(R, 1e-300)

    cs, Rs, rms_s = circle(x)
    best = {**out, "shape": "sphere", "radius": Rs, "center": cs.tolist(), "axis": None,
            "rms": rms_s}
    axis = v[:, 0]
    side = np.abs(n.T @ axis) < 0.5
    if np.count_nonzero(side) >= 3:
        e1 = v[:, 1]
        e2 = np.cross(axis, e1)
        y = mesh.p[:, np.unique(mesh.facets[:, facets[side]])].T
        c2, Rc, rms_c = circle(np.column_stack([y @ e1, y @ e2]))
        if rms_c < rms_s:
            centre = c2[0] * e1 + c2[1] * e2 + (y @ axis).mean() * axis
            best = {**out, "shape": "cylinder", "radius": Rc, "center": centre.tolist(),
                    "axis": axis.tolist(), "rms": rms_c}
    return best
