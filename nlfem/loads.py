"""Boundary conditions: named boundary facets, loads and volume-constraint layers.

* :func:`boundary_facets` – boundary facet indices (into ``mesh.facets``) from indices, a
  boolean mask, a callable on facet midpoints or boundary names (the bounding-box faces
  ``xmin`` … ``zmax``, scikit-fem ``mesh.boundaries``, Gmsh physical surfaces read by
  :func:`nlfem.app.io.read_mesh`), several names as a list;
* :func:`boundary_names` – the names :func:`boundary_facets` accepts on a mesh;
* :func:`traction_load` – the load vector ``F_i = ∫_{Γ_N} t · φ_i ds``;
* :func:`pressure_load` – the same with ``t = −p n`` (``n`` the outward unit normal);
* :func:`body_force` – the load vector ``F_i = ∫ b · φ_i dx``;
* :func:`check_not_constrained` – refuses a traction that acts only on prescribed dofs;
* :func:`layer_dofs` – the volume-constraint layer at the whole mesh boundary;
* :func:`layer_dofs_on` – the volume-constraint layer next to given boundary facets.

The surface integrals are scikit-fem ``FacetBasis`` forms on the element of the given
basis, so P1 and P2 work and the dofs are numbered as in ``basis``.  Every bad input is a
one-line ``ValueError`` naming the problem.

Examples
--------
>>> import numpy as np, skfem
>>> from nlfem.loads import traction_load
>>> mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 3)] * 3)
>>> basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
>>> f = traction_load(basis, "xmax", [2.0, 0.0, 0.0])
>>> round(float(f.sum()), 12)                      # 2 × the area of the face x = 1
2.0
"""
from __future__ import annotations

import numpy as np

from .core.geometry import boundary_distance, distance_to_facets
from .core.mesh import element_volumes

__all__ = ["BOX_FACES", "boundary_facets", "boundary_names", "traction_load", "pressure_load",
           "body_force", "check_not_constrained", "layer_dofs", "layer_dofs_on"]

#: the faces of the bounding box that :func:`boundary_facets` knows by name
BOX_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
#: a vertex lies on a box face when it is within ``BOX_TOL · h`` of its plane (h: mesh size)
BOX_TOL = 1e-6


# --------------------------------------------------------------------------- facets by name
def _mesh_size(mesh) -> float:
    """``h = (6 · mean element volume)^(1/3)`` (as :func:`nlfem.app.meshes.mesh_size`)."""
    return float((6.0 * element_volumes(mesh).mean()) ** (1.0 / 3.0))


def _on_boundary(mesh) -> np.ndarray:
    """Boolean mask over ``mesh.facets``: facets with one element (``f2t[1] == −1``)."""
    return mesh.f2t[1] < 0


def _box_face(mesh, face: str) -> np.ndarray:
    """Boundary facets whose three vertices lie on the plane of a bounding-box face."""
    k = "xyz".index(face[0])
    c = mesh.p[k]
    plane = c.min() if face.endswith("min") else c.max()
    tol = BOX_TOL * _mesh_size(mesh)
    on = np.all(np.abs(c[mesh.facets] - plane) <= tol, axis=0)
    return np.flatnonzero(on & _on_boundary(mesh))


def _groups(mesh) -> dict:
    """``mesh.boundaries`` as ``{name: sorted facet indices}`` (``{}`` when there are none)."""
    return {str(k): np.unique(np.asarray(v, dtype=np.int64))
            for k, v in (getattr(mesh, "boundaries", None) or {}).items()}


def boundary_names(mesh) -> tuple:
    """The boundary names :func:`boundary_facets` accepts on ``mesh``.

    The faces of the bounding box (:data:`BOX_FACES`) that hold at least one boundary
    facet, in that order, then the keys of ``mesh.boundaries`` (scikit-fem facet sets,
    e.g. Gmsh physical surfaces read by :func:`nlfem.app.io.read_mesh`) that are
    non-empty and lie on the boundary.  A key of ``mesh.boundaries`` that is also a box
    face name replaces the geometric face.

    Returns
    -------
    tuple of str
    """
    groups = _groups(mesh)
    on = _on_boundary(mesh)

    def usable(v):
        return bool(v.size) and v[0] >= 0 and v[-1] < on.size and bool(np.all(on[v]))

    def has(face):
        return usable(groups[face]) if face in groups else _box_face(mesh, face).size > 0

    names = [f for f in BOX_FACES if has(f)]
    names += [k for k, v in groups.items() if k not in BOX_FACES and usable(v)]
    return tuple(names)


def _by_name(mesh, name: str) -> np.ndarray:
    groups = _groups(mesh)
    if name in groups:
        f = groups[name]
        nf = mesh.facets.shape[1]
        if f.size and (f[0] < 0 or f[-1] >= nf):
            raise ValueError(f"boundary group {name!r} holds facet indices outside [0, {nf})")
        inner = f[~_on_boundary(mesh)[f]]
        if inner.size:
            raise ValueError(f"boundary group {name!r} holds {inner.size} interior facet(s) "
                             f"(e.g. {inner[0]}): a surface load or face layer acts on the "
                             "outer boundary only")
        if not f.size:
            raise ValueError(f"boundary group {name!r} is empty")
        return f
    if name in BOX_FACES:
        f = _box_face(mesh, name)
        if not f.size:
            k = "xyz".index(name[0])
            c = mesh.p[k]
            plane = c.min() if name.endswith("min") else c.max()
            raise ValueError(f"boundary {name!r} is empty on this mesh: no boundary facet lies "
                             f"on the plane {name[0]} = {plane:g}; available: "
                             f"{', '.join(boundary_names(mesh)) or 'none'}")
        return f
    raise ValueError(f"unknown boundary name {name!r}; available: "
                     f"{', '.join(boundary_names(mesh)) or 'none'}")


def _describe(where) -> str:
    """A short name of a facet selection for messages."""
    if isinstance(where, str):
        return repr(where)
    if isinstance(where, (list, tuple)) and where and all(isinstance(w, str) for w in where):
        return repr(list(where))
    if callable(where):
        return "the callable"
    return "the given facets"


def boundary_facets(mesh, where) -> np.ndarray:
    """Sorted boundary facet indices (into ``mesh.facets``) selected by ``where``.

    Parameters
    ----------
    mesh
        A :class:`skfem.MeshTet`.
    where
        One of

        * a boundary name: a face of the bounding box, ``"xmin"``, ``"xmax"``, ``"ymin"``,
          ``"ymax"``, ``"zmin"``, ``"zmax"`` (the boundary facets whose three vertices lie
          within ``BOX_TOL · h`` of the plane ``x_k = min x_k`` or ``max x_k``, ``h`` the
          mesh size), or a key of ``mesh.boundaries`` (which takes precedence over a box
          face of the same name), e.g. a Gmsh physical surface; see :func:`boundary_names`;
        * a list or tuple of names: the union;
        * a callable ``where(x) -> bool array (nbf,)`` on the midpoints ``x`` (shape
          ``(3, nbf)``) of the ``nbf`` boundary facets;
        * a boolean mask over all facets, shape ``(mesh.facets.shape[1],)``;
        * integer facet indices (each in range and on the boundary).

    Returns
    -------
    ndarray of int64
        Sorted, unique, non-empty.

    Raises
    ------
    ValueError
        An unknown name (the message lists the available ones), an empty selection,
        indices out of range or of interior facets, a mask or callable result of the
        wrong shape or type.
    """
    nf = mesh.facets.shape[1]
    on = _on_boundary(mesh)
    if isinstance(where, str):
        return _by_name(mesh, where)
    if isinstance(where, (list, tuple)) and where and any(isinstance(w, str) for w in where):
        if not all(isinstance(w, str) for w in where):
            raise ValueError(f"a list of boundaries must hold names only, got {where!r}")
        return np.unique(np.concatenate([_by_name(mesh, w) for w in where]))
    if callable(where):
        bf = np.flatnonzero(on)
        mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)            # (3, nbf)
        sel = np.asarray(where(mid))
        if sel.dtype != bool:
            raise ValueError(f"the facet selector must return booleans, got dtype {sel.dtype}")
        try:
            sel = np.broadcast_to(sel, (bf.size,))
        except ValueError:
            raise ValueError(f"the facet selector must return shape ({bf.size},) for facet "
                             f"midpoints of shape (3, {bf.size}), got {sel.shape}") from None
        f = bf[sel]
    else:
        arr = np.asarray(where)
        if arr.dtype == bool:
            if arr.shape != (nf,):
                raise ValueError(f"a boolean facet mask must have shape ({nf},) (all facets), "
                                 f"got {arr.shape}")
            f = np.flatnonzero(arr)
        else:
            if arr.size and not np.issubdtype(arr.dtype, np.integer):
                raise ValueError("facets must be a boundary name, a callable, a boolean mask or "
                                 f"integer facet indices, got {arr.dtype} values")
            f = np.unique(arr.astype(np.int64).ravel())
            if f.size and (f[0] < 0 or f[-1] >= nf):
                bad = f[(f < 0) | (f >= nf)]
                raise ValueError(f"facet indices must lie in [0, {nf}), got {bad[0]}"
                                 + (f" and {bad.size - 1} more" if bad.size > 1 else ""))
        inner = f[~on[f]]
        if inner.size:
            raise ValueError(f"facet {inner[0]}" + (f" and {inner.size - 1} more" if inner.size > 1
                                                    else "")
                             + " not on the boundary (a surface load acts on boundary facets)")
    if not f.size:
        raise ValueError(f"no boundary facets selected by {_describe(where)}")
    return f.astype(np.int64)


# --------------------------------------------------------------------------- loads
def _vector_basis(basis):
    """(mesh, vector element, scalar element degree); ValueError unless a 3-vector basis."""
    from skfem import ElementVector

    elem = getattr(basis, "elem", None)
    mesh = getattr(basis, "mesh", None)
    if mesh is None or not isinstance(elem, ElementVector):
        raise ValueError("surface loads need a vector basis, e.g. "
                         "skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1())), got "
                         f"{type(elem).__name__ if elem is not None else type(basis).__name__}")
    if mesh.p.shape[0] != 3 or getattr(elem, "dim", 3) != 3:
        raise ValueError(f"surface loads need a 3D vector basis, got dimension {mesh.p.shape[0]}")
    return mesh, elem, int(elem.elem.maxdeg)


def _facet_basis(basis, facets, data_degree: int, intorder):
    from skfem import FacetBasis

    mesh, elem, deg = _vector_basis(basis)
    if intorder is None:
        intorder = deg + data_degree
    elif isinstance(intorder, bool) or not isinstance(intorder, (int, np.integer)) or intorder < 1:
        raise ValueError(f"intorder must be a positive integer, got {intorder!r}")
    fb = FacetBasis(mesh, elem, facets=facets, intorder=int(intorder))
    if fb.N != basis.N:  # pragma: no cover - same mesh and element give the same dofs
        raise ValueError(f"the facet basis has {fb.N} dofs, the basis {basis.N}")
    return fb


def _per_facet(values, facets, nf_all, lead: tuple, what: str):
    """Per-facet data ``lead + (nsel,)`` or ``lead + (nfacets,)`` as ``lead + (nsel,)``."""
    v = np.asarray(values, dtype=float)
    if v.shape == lead + (facets.size,):
        return v
    if v.shape == lead + (nf_all,):
        return v[..., facets]
    raise ValueError(f"{what} has shape {v.shape}; expected {lead + (facets.size,)} (one value "
                     f"per selected facet) or {lead + (nf_all,)} (per mesh facet)")


def _field(spec, fb, facets, nf_all, ncomp: int, what: str):
    """The load data at the quadrature points of ``fb``, shape ``lead + (nsel, nqp)``."""
    x = np.array(fb.global_coordinates())                    # (3, nsel, nqp)
    lead = (ncomp,) if ncomp else ()
    shape = lead + x.shape[1:]
    if callable(spec):
        try:
            v = np.asarray(spec(x), dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{what}(x) must return numbers of shape {shape} for points x of "
                             f"shape {x.shape} ({err})") from None
        try:
            v = np.broadcast_to(v, shape)
        except ValueError:
            raise ValueError(f"{what}(x) returned shape {v.shape}; expected {shape} for points "
                             f"x of shape {x.shape}") from None
    else:
        v = np.asarray(spec, dtype=float)
        if v.shape == lead:
            v = np.broadcast_to(v.reshape(lead + (1, 1)), shape)
        else:
            if v.ndim != len(lead) + 1:
                raise ValueError(f"{what} has shape {v.shape}; expected {lead or 'a scalar'} "
                                 f"(constant), per-facet values {lead + (facets.size,)} or a "
                                 "callable")
            v = _per_facet(v, facets, nf_all, lead, what)
            v = np.broadcast_to(v[..., None], shape)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} contains non-finite values (NaN or inf)")
    return v


def _degree(spec) -> int:
    return 1 if callable(spec) else 0


def traction_load(basis, where, t, *, intorder: int | None = None, constrained=None) -> np.ndarray:
    r"""Load vector of a surface traction, ``F_i = ∫_{Γ_N} t · φ_i ds``.

    ``Γ_N`` is the union of the boundary facets ``boundary_facets(basis.mesh, where)``;
    the integral is a scikit-fem ``FacetBasis`` form on ``basis``'s element, with
    quadrature order ``intorder = k + d`` (``k`` the element degree, ``d = 0`` for
    constant or per-facet ``t``, ``d = 1`` for a callable), so that constant and affine
    tractions are integrated exactly on P1 and P2.

    Parameters
    ----------
    basis
        A vector basis on a :class:`skfem.MeshTet`
        (``skfem.Basis(mesh, ElementVector(ElementTetP1()))`` or ``ElementTetP2``).
    where
        The loaded facets: anything :func:`boundary_facets` accepts (a name such as
        ``"xmax"``, a list of names, a callable on facet midpoints, a mask, indices).
    t
        The traction (force per area): a 3-vector (constant); a callable ``t(x)`` on
        points of shape ``(3, ...)`` returning ``(3, ...)``; or per-facet constants of
        shape ``(3, nsel)`` (in the order of :func:`boundary_facets`, i.e. sorted facet
        index) or ``(3, mesh.facets.shape[1])``.
    intorder
        Quadrature order on the facets (default ``k + d`` above; raise it for a callable of
        higher polynomial degree).
    constrained
        Prescribed dofs ``D`` (indices or a boolean mask): refuse a traction that acts only
        on them (:func:`check_not_constrained`).

    Returns
    -------
    ndarray, shape (basis.N,)

    Raises
    ------
    ValueError
        A non-vector basis, a bad ``where`` (:func:`boundary_facets`), ``t`` of the wrong
        shape or not finite, or a traction only on constrained dofs.
    """
    return _surface_load(basis, where, t, 3, "the traction t", intorder, constrained,
                         lambda T, v, w: T[0] * v[0] + T[1] * v[1] + T[2] * v[2])


def pressure_load(basis, where, p, *, intorder: int | None = None,
                  constrained=None) -> np.ndarray:
    r"""Load vector of a pressure, ``F_i = −∫_{Γ_N} p n · φ_i ds``.

    The traction ``t = −p n`` with ``n`` the outward unit normal of the boundary facets
    (scikit-fem's ``FacetBasis.normals``, which point out of the element of a boundary
    facet, i.e. out of the body), so ``p > 0`` pushes on the body.  Quadrature as in
    :func:`traction_load`: exact for constant and affine ``p`` on P1 and P2 (flat facets).

    Parameters
    ----------
    basis, where, intorder, constrained
        As for :func:`traction_load`.
    p
        The pressure: a number; a callable ``p(x)`` on points ``(3, ...)`` returning
        ``(...)``; or per-facet constants of shape ``(nsel,)`` (sorted facet order) or
        ``(mesh.facets.shape[1],)``.

    Returns
    -------
    ndarray, shape (basis.N,)
    """
    return _surface_load(basis, where, p, 0, "the pressure p", intorder, constrained,
                         lambda P, v, w: -P * (w.n[0] * v[0] + w.n[1] * v[1] + w.n[2] * v[2]))


def _surface_load(basis, where, data, ncomp, name, intorder, constrained, integrand):
    """``∫ integrand(data, v, w) ds`` over the facets of ``where`` (the traction and pressure loads)."""
    from skfem import LinearForm

    _vector_basis(basis)
    mesh = basis.mesh
    facets = boundary_facets(mesh, where)
    fb = _facet_basis(basis, facets, _degree(data), intorder)
    values = _field(data, fb, facets, mesh.facets.shape[1], ncomp, name)
    f = LinearForm(lambda v, w: integrand(values, v, w)).assemble(fb)
    if constrained is not None:
        check_not_constrained(basis, facets, constrained, load=f, what=_describe(where))
    return f


def body_force(basis, f) -> np.ndarray:
    """Load vector ``F_i = ∫ b · φ_i dx`` for a vector callable ``b(x)`` (3, ...) -> (3, ...)."""
    from skfem import LinearForm
    from skfem.helpers import dot

    @LinearForm
    def load(v, w):
        return dot(np.asarray(f(w.x)), v)

    return load.assemble(basis)


def _dof_set(D, n: int) -> np.ndarray:
    """Sorted unique dof indices from indices or a boolean mask of length ``n``."""
    D = np.asarray(D)
    if D.dtype == bool:
        if D.shape != (n,):
            raise ValueError(f"boolean D must have shape ({n},), got {D.shape}")
        return np.flatnonzero(D)
    if D.size and not np.issubdtype(D.dtype, np.integer):
        raise ValueError(f"D must hold integer dof indices (or be a boolean mask), got {D.dtype}")
    D = np.unique(D.astype(np.int64).ravel())
    if D.size and (D[0] < 0 or D[-1] >= n):
        raise ValueError(f"prescribed dofs D must lie in [0, {n}), got {D[0]}..{D[-1]}")
    return D


def check_not_constrained(basis, where, D, load=None, what: str | None = None) -> None:
    """Raise when a traction face lies entirely inside the prescribed dofs ``D``.

    With ``load`` (a load vector), the test is that every nonzero entry of ``load`` is a
    prescribed dof (condensation drops those rows, so the load has no effect); without
    it, that every dof of the facets (all components, :meth:`skfem.Basis.get_dofs`) is
    prescribed.

    Parameters
    ----------
    basis
        The vector basis.
    where
        The loaded facets (anything :func:`boundary_facets` accepts).
    D
        Prescribed dofs: indices or a boolean mask of length ``basis.N``.
    load
        Optional load vector of length ``basis.N``.
    what
        The name of the face in the message (default: from ``where``).

    Raises
    ------
    ValueError
        "a traction on a constrained face has no effect".
    """
    facets = boundary_facets(basis.mesh, where)
    Dset = _dof_set(D, basis.N)
    what = what or _describe(where)
    if load is not None:
        load = np.asarray(load, dtype=float)
        if load.shape != (basis.N,):
            raise ValueError(f"load vector has shape {load.shape}, expected ({basis.N},)")
        acting = np.flatnonzero(load)
    else:
        acting = np.asarray(basis.get_dofs(facets).all(), dtype=np.int64)
    if acting.size and np.all(np.isin(acting, Dset)):
        raise ValueError(f"the load on {what} acts only on prescribed dofs: a traction on a "
                         "constrained face has no effect (free that face or move the load)")


# --------------------------------------------------------------------------- layers
def layer_dofs(basis, width: float) -> np.ndarray:
    """Dofs of the volume-constraint layer of width ``width`` at the mesh boundary.

    Every dof whose basis function reaches into ``{x : dist(x, ∂Ω̂) < width}`` is
    returned, i.e. all dofs of elements that have a vertex in that layer (for a
    convex Ω̂ the distance to the boundary is concave, so an element meets the
    layer iff one of its vertices does).  ``width = 0`` gives the boundary dofs.
    """
    mesh = basis.mesh
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"layer width must be >= 0, got {width!r}")
    if width == 0:
        return basis.get_dofs().all()
    d = boundary_distance(mesh, mesh.p)
    if np.all(d < width):
        raise ValueError(f"the constraint layer (width {width:g}) covers the whole mesh: "
                         "no free dofs are left; enlarge the mesh or reduce delta")
    elems = np.flatnonzero((d[mesh.t] < width).any(axis=0))
    return np.unique(basis.element_dofs[:, elems].ravel())


def layer_dofs_on(basis, where, width: float) -> np.ndarray:
    """Dofs of the volume-constraint layer of width ``width`` next to given boundary facets.

    With ``Γ = boundary_facets(basis.mesh, where)``, every dof whose basis function
    reaches into ``{x : dist(x, Γ) < width}`` is returned: all dofs of the elements that
    have a vertex closer than ``width`` to Γ (exact point–triangle distances,
    :func:`nlfem.core.geometry.distance_to_facets`) — the rule of
    :func:`layer_dofs`, which is the case Γ = the whole boundary.
    ``width = 0`` gives the dofs on Γ (``basis.get_dofs(Γ)``, all components).

    Parameters
    ----------
    basis
        A scikit-fem basis (vector or scalar).
    where
        Anything :func:`boundary_facets` accepts, e.g. ``"xmin"`` or ``["xmin", "xmax"]``.
    width
        The layer thickness (≥ 0).

    Returns
    -------
    ndarray of int
        Sorted unique dof indices.

    Raises
    ------
    ValueError
        A negative or non-finite width, a bad ``where``, or a layer that covers the whole
        mesh (no free dofs left).
    """
    mesh = basis.mesh
    if not (isinstance(width, (int, float, np.integer, np.floating)) and np.isfinite(width)
            and width >= 0):
        raise ValueError(f"layer width must be >= 0, got {width!r}")
    facets = boundary_facets(mesh, where)
    if width == 0:
        return np.unique(np.asarray(basis.get_dofs(facets).all(), dtype=np.int64))
    d = distance_to_facets(mesh.p, mesh, facets, cutoff=float(width))
    if np.all(d < width):
        raise ValueError(f"the constraint layer on {_describe(where)} (width {width:g}) covers "
                         "the whole mesh: no free dofs are left; reduce the width")
    elems = np.flatnonzero((d[mesh.t] < width).any(axis=0))
    return np.unique(basis.element_dofs[:, elems].ravel())
