"""The problem of a scene on a mesh: what :func:`nlfem.app.run.run` assembles and solves.

:func:`set_up` turns a :class:`~nlfem.app.scene.Scene` and a mesh into a
:class:`SceneProblem`: δ, the materials per element, the basis, the constraint
layers and their values, the load vectors (body force and surface loads) and
the keywords of :func:`nlfem.assemble`.  Each step is a small function with
plain inputs and outputs::

    build_mesh → material_fields → make_basis → constrained_dofs / prescribed_values
      → load_function (body force) + surface_loads (tractions, pressures)
      → assembly_arguments (+ interface_of, coupling_region)

Every bad input that needs the mesh to be seen (an unknown boundary or
subdomain name, a load on a constrained face, a layer that covers every dof)
is a one-line :class:`~nlfem.app.scene.SceneError` naming the field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from skfem import Basis, ElementTetP1, ElementTetP2, ElementVector

from . import meshes
from .. import coupling
from .._compat import renamed as _renamed
from ..core._legacy import legacy_arguments
from ..core.model import LPS
from ..core.options import Interface, Surface
from ..interface.forms import interface_load
from ..interface.geometry import FacetInterface
from ..loads import (body_force, boundary_facets, layer_dofs, layer_dofs_on, pressure_load,
                     traction_load)
from .io import read_mesh
from .progress import Progress
from .scene import MANUFACTURED, Scene, SceneError

__all__ = ["build_mesh", "auto_pad", "material_fields", "make_basis", "dof_components",
           "constrained_dofs", "prescribed_values", "load_function", "surface_loads",
           "facet_area", "SceneProblem", "assembly_arguments", "set_up", "interface_of",
           "coupling_region"]


def build_mesh(scene: Scene):
    """The mesh of a scene: a built-in generator, or a mesh file read with meshio."""
    spec = scene.mesh
    if spec.file is not None:
        return read_mesh(spec.file)
    gen = {"box": meshes.box, "box_interface": meshes.box_interface,
           "sphere_inclusion": meshes.sphere_inclusion,
           "inclusions": meshes.inclusions}[spec.generator]
    kwargs = spec.kwargs
    if kwargs.get("pad") == "auto":
        kwargs["pad"] = auto_pad(scene)
    try:
        return gen(**kwargs)
    except ValueError as err:
        raise SceneError(f"mesh ({spec.generator}): {err}") from None


def auto_pad(scene: Scene) -> int:
    """Cells of padding that hold the constraint layer of a ``box`` scene outside the body.

    A dof is free when its hat function stays out of the layer, so the padding
    is the layer width ``layer · δ`` rounded up to cells, plus one cell.
    """
    spec = scene.mesh
    size = np.asarray(spec.kwargs.get("size", 1.0), dtype=float) * np.ones(3)
    n = spec.kwargs.get("n", 8)
    h = float(np.min(size / np.asarray(n))) if isinstance(n, tuple) else float(size.min() / n)
    delta = scene.horizon.value(h)
    extra = 2 if spec.kwargs.get("jitter", 0.0) > 0 else 1   # jittered vertices move inwards
    return int(math.ceil(scene.constraints.layer * delta / h - 1e-9)) + extra


def material_fields(scene: Scene, mesh):
    """Per-element material ids and Lamé coefficients from the scene's materials.

    Returns
    -------
    material_id : ndarray of int, shape (nelems,)
        Index into ``scene.materials``.
    lam, mu : float or ndarray
        Floats for a homogeneous scene, otherwise per-element arrays.

    Raises
    ------
    SceneError
        When a material names no subdomain of the mesh, or elements are left
        without a material.
    """
    ne = mesh.t.shape[1]
    subs = mesh.subdomains or {}
    mid = np.full(ne, -1, dtype=np.int64)
    for i, mat in enumerate(scene.materials):
        if mat.name == "all":
            mid[:] = i
            continue
        if mat.name not in subs:
            have = ", ".join(sorted(subs)) or "none"
            raise SceneError(f"materials.{mat.name}: the mesh has no subdomain {mat.name!r}; "
                             f"its subdomains: {have}"
                             + ("; use [materials.all] for a mesh without subdomains"
                                if not subs else ""))
        mid[subs[mat.name]] = i
    if np.any(mid < 0):
        missing = [k for k, v in subs.items() if np.any(mid[v] < 0)]
        raise SceneError(f"materials: {np.count_nonzero(mid < 0)} elements have no material"
                         + (f" (subdomains without a material: {', '.join(missing)})"
                            if missing else "") + "; add a table per subdomain or "
                         "[materials.all]")
    lam_v = np.array([m.lam for m in scene.materials])
    mu_v = np.array([m.mu for m in scene.materials])
    if scene.homogeneous:
        return mid, float(lam_v[0]), float(mu_v[0])
    return mid, lam_v[mid], mu_v[mid]


def make_basis(mesh, element: str = "P1", intorder: int | None = None):
    """``skfem.Basis(mesh, ElementVector(ElementTetP1() | ElementTetP2()))``."""
    e = {"P1": ElementTetP1, "P2": ElementTetP2}[element]()
    if intorder is None:
        return Basis(mesh, ElementVector(e))
    return Basis(mesh, ElementVector(e), intorder=intorder)


def dof_components(basis) -> np.ndarray:
    """The displacement component (0, 1, 2) of every dof of a vector Lagrange basis."""
    comp = np.empty(basis.N, dtype=np.int64)
    for k in range(basis.element_dofs.shape[0]):
        comp[basis.element_dofs[k]] = k % 3
    return comp


def constrained_dofs(scene: Scene, basis, delta: float) -> dict[str, np.ndarray]:
    """The prescribed dofs: ``{group: dofs}`` with group "boundary", a boundary name, or a
    subdomain.

    A dof is prescribed when its basis function reaches into the layer, so
    each remaining equation involves only points whose neighbourhood lies in
    the meshed region (issue 2, patch test).  ``constraints.where`` names the
    layers: a bounding-box face (the elements with a vertex in the slab of
    width ``layer · δ`` along that face, :func:`nlfem.app.meshes.box_face_elements`)
    or any other boundary name of the mesh (``mesh.boundaries``, e.g. Gmsh physical
    surfaces, which take precedence over a box face of the same name: the layer of
    :func:`nlfem.loads.layer_dofs_on`).

    Raises
    ------
    SceneError
        For a name that is not a boundary of the mesh (the message lists
        :func:`nlfem.loads.boundary_names`), an empty boundary group, a layer that
        covers the whole mesh, or an unknown ``constraints.subdomain``.
    """
    c = scene.constraints
    mesh = basis.mesh
    width = c.layer * delta
    if c.subdomain is not None:
        subs = mesh.subdomains or {}
        if c.subdomain not in subs:
            raise SceneError(f"constraints.subdomain: the mesh has no subdomain "
                             f"{c.subdomain!r}; its subdomains: {', '.join(sorted(subs)) or 'none'}")
        return {c.subdomain: np.unique(basis.element_dofs[:, subs[c.subdomain]])}
    if c.where == "boundary":
        return {"boundary": np.unique(np.asarray(layer_dofs(basis, width)))}
    groups = mesh.boundaries or {}
    out = {}
    for name in c.where:
        if name in meshes.BOX_FACES and name not in groups:
            elems = meshes.box_face_elements(mesh, name, width)
            out[name] = np.unique(basis.element_dofs[:, elems])
            continue
        try:
            out[name] = np.asarray(layer_dofs_on(basis, name, width), dtype=np.int64)
        except ValueError as err:
            raise SceneError(f"constraints.where: {err}") from None
    return out


def prescribed_values(scene: Scene, basis, groups: dict[str, np.ndarray]) -> np.ndarray:
    """The full-length vector ``x`` holding the constraint data on the prescribed dofs."""
    x = np.zeros(basis.N)
    value = scene.constraints.value
    comp = dof_components(basis)
    if value == "zero":
        return x
    if value == "exact":
        sol = scene.load.manufactured
        dofs = np.unique(np.concatenate(list(groups.values())))
        vals = sol.u(basis.doflocs[:, dofs])
        x[dofs] = vals[comp[dofs], np.arange(dofs.size)]
        return x
    if isinstance(value[0], tuple):  # per boundary name (the later one wins where layers meet)
        for name, vec in value:
            dofs = groups[name]
            x[dofs] = np.asarray(vec)[comp[dofs]]
        return x
    dofs = np.unique(np.concatenate(list(groups.values())))
    x[dofs] = np.asarray(value)[comp[dofs]]
    return x


def load_function(scene: Scene) -> Callable | None:
    """The body force ``b(x)`` of a scene (``x`` of shape (3, ...)), or None for no load."""
    if scene.load.solution:
        m = scene.materials[0]
        return MANUFACTURED[scene.load.solution].body_force(m.lam, m.mu)
    if scene.load.body_force is not None:
        vec = np.asarray(scene.load.body_force, dtype=float)
        return lambda x: np.broadcast_to(
            vec.reshape((3,) + (1,) * (np.ndim(x) - 1)), np.shape(x)).copy()
    return None


def surface_loads(scene: Scene, basis, D: np.ndarray) -> tuple[np.ndarray, list]:
    """The load vector of the scene's tractions and pressures, and a record of each.

    ``F = Σ ∫_{Γ_k} t_k · φ ds`` over ``scene.load.traction`` and
    ``scene.load.pressure`` (:func:`nlfem.loads.traction_load`,
    :func:`nlfem.loads.pressure_load`, ``t = −p n`` for a pressure); the same
    vector loads the nonlocal and the local problem.

    Parameters
    ----------
    scene
        The scene.
    basis
        The vector basis of the run.
    D
        The prescribed dofs: a load acting only on them is refused
        (:func:`nlfem.loads.check_not_constrained`).

    Returns
    -------
    F : ndarray, shape (basis.N,)
        Zero when the scene has no surface loads.
    records : list of dict
        Per load, in the order tractions then pressures: ``kind``, ``on``,
        ``value``, the loaded ``area`` and the resultant ``force`` (the sums of
        ``F_k`` over the dofs of each displacement component).

    Raises
    ------
    SceneError
        Naming the load (``load.traction[k].on``): an unknown boundary name (the
        message lists :func:`nlfem.loads.boundary_names`), an empty facet set, or
        a load on a face whose dofs are all prescribed.
    """
    F = np.zeros(basis.N)
    records = []
    comp = dof_components(basis)
    counts = {}
    for s in scene.load.surface:
        k = counts[s.kind] = counts.get(s.kind, -1) + 1
        where = s.on[0] if len(s.on) == 1 else list(s.on)
        assemble_load = traction_load if s.kind == "traction" else pressure_load
        try:
            Fk = np.asarray(assemble_load(basis, where, s.value, constrained=D), dtype=float)
            facets = boundary_facets(basis.mesh, where)
        except ValueError as err:
            raise SceneError(f"load.{s.kind}[{k}].on: {err}") from None
        F += Fk
        records.append({"kind": s.kind, "on": list(s.on),
                        "value": list(s.value) if isinstance(s.value, tuple) else s.value,
                        "area": facet_area(basis.mesh, facets),
                        "force": [float(Fk[comp == i].sum()) for i in range(3)]})
    return F, records


def facet_area(mesh, facets) -> float:
    """The total area of the triangles ``mesh.facets[:, facets]``."""
    p = mesh.p[:, mesh.facets[:, np.asarray(facets, dtype=np.int64)]]   # (3, 3 verts, n)
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], axis=0),
                                      axis=0).sum())


@dataclass
class SceneProblem:
    """What a scene run assembles and solves on ``mesh``: :func:`set_up`.

    ``f`` is the load of the local model, the body force ``∫ b·φ`` plus the surface
    loads ``∫ t·φ ds`` (:func:`surface_loads`); ``f_nl`` the load of the nonlocal
    model, the same surface loads plus the body force
    (:func:`nlfem.interface.interface_load` for an interface variant); ``options`` the keywords of :func:`nlfem.assemble` (``quadrature``,
    ``options`` and, for an interface variant or a surface model, ``interface`` /
    ``surface``: :func:`assembly_arguments`), Γ also in ``interface``.
    """

    h: float
    delta: float
    mid: np.ndarray
    lam: object
    mu: object
    basis: object
    groups: dict
    D: np.ndarray
    x: np.ndarray
    f: np.ndarray
    model: object
    options: dict
    f_nl: np.ndarray
    interface: object = None
    #: the surface loads, one record per load (:func:`surface_loads`)
    loads: list = field(default_factory=list)


def assembly_arguments(scene: Scene, gamma=None) -> dict:
    """The keywords of :func:`nlfem.assemble` for ``scene``: ``quadrature``, ``options`` and
    ``interface`` (``Interface(gamma, scene.model.variant)``) / ``surface`` where the scene
    models them.  ``[quadrature] options`` may hold the quadrature's fields
    (``outer_order``, ``directions``, ``radial_points``, ``dilatation``) and the run's
    (``threads``, ``chunk``, ``group_size``)."""
    kw = dict(scene.quadrature.options)
    dilatation = kw.pop("dilatation", None)       # not one of release 0.1's flat keywords
    quad, _, opts = legacy_arguments(kw, scene.quadrature.strategy)
    if dilatation is not None:
        quad = replace(quad, dilatation=dilatation)
    out = {"quadrature": quad, "options": opts}
    if scene.model.variant != "plain":
        out["interface"] = Interface(gamma, scene.model.variant)
    if scene.model.surface != "none":
        out["surface"] = Surface(scene.model.surface)
    return out


def set_up(scene: Scene, mesh, prog: Progress) -> SceneProblem:
    """δ, materials, basis, constraints, loads and model of ``scene`` on ``mesh``.

    Shared by :func:`nlfem.app.run.run` and the distributed run
    (:func:`nlfem.distributed.run.run`).

    Raises
    ------
    SceneError
        When no dof or every dof is constrained, and for an interface variant on a
        mesh without exactly two subdomains.
    """
    h = meshes.mesh_size(mesh)
    delta = scene.horizon.value(h)
    mid, lam, mu = material_fields(scene, mesh)
    basis = make_basis(mesh, scene.mesh.element)
    with prog.step("setup", "constraints and load"):
        groups = constrained_dofs(scene, basis, delta)
        D = np.unique(np.concatenate(list(groups.values())))
        if D.size == 0:
            raise SceneError("constraints: no dof is constrained (the layer is empty); "
                             "increase constraints.layer or check constraints.where")
        if D.size >= basis.N:
            raise SceneError(f"constraints: the constraint layer (width {scene.constraints.layer:g}"
                             f" x delta = {scene.constraints.layer * delta:.4g}) covers every dof;"
                             " refine the mesh, make delta smaller, or reduce constraints.layer")
        x = prescribed_values(scene, basis, groups)
        f_surface, records = surface_loads(scene, basis, D)
        bfun = load_function(scene)
        f_body = np.zeros(basis.N) if bfun is None else np.asarray(body_force(basis, bfun))
    f_nl_body, gamma_i = f_body, None
    if scene.model.variant != "plain":
        # interface model: Γ = the facets between the mesh's two subdomains
        gamma_i = interface_of(scene.model.variant, mesh)
        if bfun is not None:
            f_nl_body = np.asarray(interface_load(basis, bfun, gamma_i, delta=delta,
                                                  variant=scene.model.variant))
    options = assembly_arguments(scene, gamma_i)
    return SceneProblem(h=h, delta=delta, mid=mid, lam=lam, mu=mu, basis=basis, groups=groups,
                        D=D, x=x, f=f_body + f_surface, model=LPS(delta, lam, mu),
                        options=options, f_nl=f_nl_body + f_surface, interface=gamma_i,
                        loads=records)


def interface_of(variant: str, mesh):
    """Γ of an interface variant: the :class:`~nlfem.interface.geometry.FacetInterface`
    between the two subdomains of ``mesh``, or between a matrix and all its inclusions
    (:func:`nlfem.app.meshes.interface_sides`).

    Raises
    ------
    SceneError
        When the mesh has neither two subdomains nor a matrix with inclusions
        (``variant`` is named).
    """
    return FacetInterface(mesh, *_sides(mesh, f"model.variant: {variant!r} needs"))


def _sides(mesh, needs: str) -> tuple:
    """:func:`nlfem.app.meshes.interface_sides`, its error a SceneError starting ``needs``."""
    n = len(mesh.subdomains or {})
    try:
        return meshes.interface_sides(mesh)
    except ValueError:
        raise SceneError(f"{needs} a mesh with exactly two subdomains (the two materials); "
                         f"this mesh has {n}" + (", not a matrix with separate inclusions"
                                                 if n > 2 else "")) from None


def coupling_region(scene: Scene, mesh, delta: float, D: np.ndarray):
    """The :class:`nlfem.coupling.Region` of ``scene.model.region`` on ``mesh`` (None if unset).

    ``near_interface`` uses Γ = the facets between the mesh's two subdomains (or a matrix
    and its inclusions: :func:`nlfem.app.meshes.interface_sides`); the
    region carries the prescribed dofs ``D`` so that assembly checks that every
    free nonlocal row has its volume constraint.
    """
    spec = scene.model.region
    if spec is None:
        return None
    kind, val = spec
    if kind == "near_interface":
        r = float(val[:-5]) * delta if isinstance(val, str) else float(val)
        where = coupling.Near(FacetInterface(mesh, *_sides(mesh, "model.region.near_interface "
                                                            "needs")), r)
    elif kind == "subdomains":
        subs = mesh.subdomains or {}
        bad = [n for n in val if n not in subs]
        if bad:
            raise SceneError(f"model.region.subdomains: unknown subdomain(s) {', '.join(bad)}; "
                             f"the mesh has: {', '.join(sorted(subs)) or 'none'}")
        where = np.zeros(mesh.t.shape[1], dtype=bool)
        for n in val:
            where[np.asarray(subs[n])] = True
    else:
        where = coupling.Box(val[:3], val[3:])
    return coupling.Region(where, constrained=D)


#: release 0.2's spelling (``Problem`` is also the condensed linear system a solver strategy
#: receives, :class:`nlfem.solvers.Problem`)
__getattr__ = _renamed(__name__, globals(), {"Problem": "SceneProblem"})
