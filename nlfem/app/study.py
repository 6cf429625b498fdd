"""Running scenes and convergence studies.

:func:`run` turns a :class:`~nlfem.app.scene.Scene` into a nonlocal solution and
the local (scikit-fem) solution on the same mesh, with errors, timings and
result files.  :func:`study` repeats it over a list of horizons and writes a
table (Markdown and CSV) and a plot (PNG).

The pipeline (each step a small function with plain inputs and outputs)::

    build_mesh → material_fields → make_basis → constrained_dofs / prescribed_values
      → nlfem.assemble + nlfem.solve.solve      (nonlocal)
      → nlfem.solve.local_stiffness + solve     (local)
      → l2_norm errors → write_results / write_summary
"""
from __future__ import annotations

import csv
import math
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import meshes
from .. import solve as _solve
from ..core.assembly import assemble as _assemble, legacy_arguments
from ..core.options import Interface, Surface
from ..loads import boundary_facets, layer_dofs_on, pressure_load, traction_load
from .io import atomic_path, check_outputs, read_mesh, vertex_values, write_results, write_summary
from .scene import MANUFACTURED, Scene, SceneError, scene_to_dict

__all__ = ["build_mesh", "material_fields", "make_basis", "constrained_dofs",
           "prescribed_values", "load_function", "l2_norm", "field_errors", "run", "RunResult", "study",
           "StudyResult", "write_study", "rates", "Progress", "scene_for_delta", "study_columns",
           "check_variants", "interface_of", "band_elements", "band_error", "Problem", "set_up", "write_outputs"]


# --------------------------------------------------------------------------- progress
class Progress:
    """Timed steps printed to stderr (silent when ``enabled`` is False).

    Use :meth:`step` as a context manager; the elapsed seconds are recorded in
    :attr:`times` under the step's key.
    """

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.times: dict[str, float] = {}

    @contextmanager
    def step(self, key: str, text: str):
        """Time a step; print ``text ... 1.23 s`` when enabled."""
        if self.enabled:
            print(f"nlfem: {text} ...", file=self.stream, flush=True)
        t0 = time.perf_counter()
        yield
        dt = time.perf_counter() - t0
        self.times[key] = self.times.get(key, 0.0) + dt
        if self.enabled:
            print(f"nlfem: {text}: {dt:.2f} s", file=self.stream, flush=True)


# --------------------------------------------------------------------------- set-up
def build_mesh(scene: Scene):
    """The mesh of a scene: a built-in generator, or a mesh file read with meshio."""
    spec = scene.mesh
    if spec.file is not None:
        return read_mesh(spec.file)
    gen = {"box": meshes.box, "box_interface": meshes.box_interface,
           "sphere_inclusion": meshes.sphere_inclusion}[spec.generator]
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


def field_errors(basis, scene, u_nl, u_loc, D):
    """L² norms of the nonlocal and local solutions, their difference and (with a
    manufactured solution) their errors, on the whole mesh and on the elements whose
    dofs are all free; returns ``(errors, free_elements)``."""
    mesh = basis.mesh
    sol = scene.load.manufactured
    eb = make_basis(mesh, scene.mesh.element, intorder=6 if scene.mesh.element == "P2" else 4)
    errors = {
        "l2_nonlocal_minus_local": l2_norm(eb, u_nl - u_loc),
        "l2_local": l2_norm(eb, u_loc),
        "l2_nonlocal": l2_norm(eb, u_nl),
    }
    errors["relative_nonlocal_minus_local"] = (errors["l2_nonlocal_minus_local"]
                                               / max(errors["l2_local"], 1e-300))
    constrained_v = np.zeros(basis.N, dtype=bool)
    constrained_v[D] = True
    free_elems = np.nonzero(~constrained_v[basis.element_dofs].any(axis=0))[0]
    if sol is not None:
        errors["l2_nonlocal_vs_exact"] = l2_norm(eb, u_nl, sol.u)
        errors["l2_local_vs_exact"] = l2_norm(eb, u_loc, sol.u)
        errors["l2_exact"] = l2_norm(eb, None, lambda xx: -sol.u(xx))
        # on the elements away from the layer (all their dofs free)
        errors["l2_nonlocal_vs_exact_free"] = l2_norm(eb, u_nl, sol.u, free_elems)
        errors["l2_local_vs_exact_free"] = l2_norm(eb, u_loc, sol.u, free_elems)
    return errors, free_elems


def make_basis(mesh, element: str = "P1", intorder: int | None = None):
    """``skfem.Basis(mesh, ElementVector(ElementTetP1() | ElementTetP2()))``."""
    from skfem import Basis, ElementTetP1, ElementTetP2, ElementVector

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
        return {"boundary": np.unique(np.asarray(_solve.layer_dofs(basis, width)))}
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


def l2_norm(basis, u: np.ndarray | None = None, exact: Callable | None = None,
            elements: np.ndarray | None = None) -> float:
    """``‖u_h − u_exact‖_{L²}`` over the mesh or some ``elements`` (either part may be omitted).

    ``basis`` should carry a quadrature of sufficient order (see
    :func:`make_basis` with ``intorder``).
    """
    x = np.asarray(basis.global_coordinates())
    val = np.zeros_like(x)
    if u is not None:
        val = val + np.asarray(basis.interpolate(u))
    if exact is not None:
        val = val - exact(x)
    e2 = np.sum(val ** 2, axis=0) * basis.dx
    if elements is not None:
        e2 = e2[elements]
    return float(np.sqrt(np.sum(e2)))


# --------------------------------------------------------------------------- run
@dataclass
class RunResult:
    """Everything :func:`run` computed: the fields, numbers and files."""

    scene: Scene
    mesh: object
    basis: object
    delta: float
    h: float
    u_nonlocal: np.ndarray
    u_local: np.ndarray
    material_id: np.ndarray
    gamma_delta: np.ndarray | None
    constrained: np.ndarray
    summary: dict
    files: list = field(default_factory=list)
    nonlocal_region: np.ndarray | None = None   # element mask of the coupling region (if any)


def coupling_region(scene: Scene, mesh, delta: float, D: np.ndarray):
    """The :class:`nlfem.coupling.Region` of ``scene.model.region`` on ``mesh`` (None if unset).

    ``near_interface`` uses Γ = the facets between the mesh's two subdomains; the
    region carries the prescribed dofs ``D`` so that assembly checks that every
    free nonlocal row has its volume constraint.
    """
    spec = scene.model.region
    if spec is None:
        return None
    from .. import coupling

    kind, val = spec
    if kind == "near_interface":
        if len(mesh.subdomains or {}) != 2:
            raise SceneError("model.region.near_interface needs a mesh with exactly two "
                             f"subdomains (Γ between them); this mesh has "
                             f"{len(mesh.subdomains or {})}")
        from ..interface.geometry import FacetInterface

        r = float(val[:-5]) * delta if isinstance(val, str) else float(val)
        where = coupling.Near(FacetInterface(mesh), r)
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


@dataclass
class Problem:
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
    (``outer_order``, ``directions``, ``radial_points``) and the run's (``threads``,
    ``chunk``, ``group_size``)."""
    quad, _, opts = legacy_arguments(dict(scene.quadrature.options), scene.quadrature.strategy)
    out = {"quadrature": quad, "options": opts}
    if scene.model.variant != "plain":
        out["interface"] = Interface(gamma, scene.model.variant)
    if scene.model.surface != "none":
        out["surface"] = Surface(scene.model.surface)
    return out


def set_up(scene: Scene, mesh, prog: "Progress") -> Problem:
    """δ, materials, basis, constraints, loads and model of ``scene`` on ``mesh``.

    Shared by :func:`run` and the distributed run (``nlfem.distributed.run``).

    Raises
    ------
    SceneError
        When no dof or every dof is constrained, and for an interface variant on a
        mesh without exactly two subdomains.
    """
    from ..core.model import LPS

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
        f_body = np.zeros(basis.N) if bfun is None else np.asarray(_solve.body_force(basis, bfun))
    f_nl_body, gamma_i = f_body, None
    if scene.model.variant != "plain":
        # interface model: Γ = the facets between the mesh's two subdomains
        from ..interface.forms import interface_load

        gamma_i = interface_of(scene.model.variant, mesh)
        if bfun is not None:
            f_nl_body = np.asarray(interface_load(basis, bfun, gamma_i, delta=delta,
                                                  variant=scene.model.variant))
    options = assembly_arguments(scene, gamma_i)
    return Problem(h=h, delta=delta, mid=mid, lam=lam, mu=mu, basis=basis, groups=groups, D=D,
                   x=x, f=f_body + f_surface, model=LPS(delta, lam, mu), options=options,
                   f_nl=f_nl_body + f_surface, interface=gamma_i, loads=records)


def write_outputs(result: "RunResult", out_dir, prog: "Progress") -> None:
    """Write the fields (:func:`write_run`) and the JSON summary of a run; sets ``result.files``
    and ``result.summary["files"]``."""
    scene = result.scene
    out = Path(out_dir if out_dir is not None else scene.output.directory)
    with prog.step("write", "writing results"):
        result.files = write_run(result, out)
    result.summary["files"] = [str(p) for p in result.files]
    if scene.output.summary:
        result.files.append(write_summary(out / f"{scene.output.name}.json", result.summary))


def interface_of(variant: str, mesh):
    """Γ of an interface variant: the :class:`~nlfem.interface.geometry.FacetInterface`
    between the two subdomains of ``mesh``.

    Raises
    ------
    SceneError
        When the mesh does not have exactly two subdomains (``variant`` is named).
    """
    from ..interface.geometry import FacetInterface

    if len(mesh.subdomains or {}) != 2:
        raise SceneError(f"model.variant: {variant!r} needs a mesh with exactly two "
                         f"subdomains (the two materials); this mesh has "
                         f"{len(mesh.subdomains or {})}")
    return FacetInterface(mesh)


def _nnz(A) -> int:
    return int(A.nnz)


def _info_dict(info) -> dict:
    out = {}
    for k, v in dict(info or {}).items():
        if isinstance(v, (int, float, str, bool, np.integer, np.floating)) or v is None:
            out[k] = v
    return out


def run(scene: Scene, out_dir=None, progress: bool = True, write: bool = True,
        mesh=None, force: bool = True) -> RunResult:
    """Solve a scene: nonlocal (LPS) and local elasticity on the same mesh and constraints.

    Parameters
    ----------
    scene
        The validated scene.
    out_dir
        Output folder (default ``scene.output.directory``).
    progress
        Print the steps and show the assembler's progress bar.
    write
        Write the result files (``scene.output.formats``) and the JSON summary.
    mesh
        Use this mesh instead of building it from the scene.
    force
        Overwrite existing result files; with ``force=False`` an existing output
        is a ``FileExistsError`` raised *before* anything is computed.  Files are
        written atomically (:func:`nlfem.app.io.atomic_path`), so an interrupted
        run leaves no half-written file.

    Returns
    -------
    RunResult
        With ``summary`` holding errors (L² against the exact solution where
        there is one, and nonlocal − local), nnz, dofs, iterations and times.
    """
    assemble = _assemble
    local_stiffness, solve = _solve.local_stiffness, _solve.solve
    if write:
        check_outputs(output_paths(scene, out_dir), force)
    prog = Progress(progress)
    if mesh is None:
        with prog.step("mesh", "building the mesh"):
            mesh = build_mesh(scene)
    pb = set_up(scene, mesh, prog)
    h, delta, mid, lam, mu, basis = pb.h, pb.delta, pb.mid, pb.lam, pb.mu, pb.basis
    D, x, f, model, options, f_nl = pb.D, pb.x, pb.f, pb.model, pb.options, pb.f_nl
    symmetric = scene.model.variant == "plain" and scene.model.surface == "none"
    region = coupling_region(scene, mesh, delta, D)
    coupling_info = None
    if region is not None:           # local–nonlocal coupling (splice): non-symmetric
        from ..coupling import plan

        pl = plan(basis, model, region)
        coupling_info = {"region": scene_to_dict(scene)["model"]["region"],
                         "nonlocal_share": pl.share, "assembled_share": pl.outer_share,
                         "nonlocal_rows": int(pl.nonlocal_rows.size)}
        options.update(region=region)
        symmetric = False
    with prog.step("assemble", f"assembling the nonlocal matrix (delta = {delta:.4g}, "
                   f"{scene.quadrature.strategy})"):
        options["options"] = replace(options["options"], progress=progress)
        K = assemble(basis, model, **options)
    with prog.step("solve", "solving the nonlocal system"):
        u_nl, info_nl = solve(K, f_nl, D=D, x=x, method=scene.solver.method, basis=basis,
                              symmetric=symmetric)
    with prog.step("assemble_local", "assembling the local stiffness"):
        K_loc = local_stiffness(basis, lam, mu)
    with prog.step("solve_local", "solving the local system"):
        u_loc, info_loc = solve(K_loc, f, D=D, x=x, method=scene.solver.method,
                              basis=basis)

    errors, free_elems = field_errors(basis, scene, u_nl, u_loc, D)
    constrained_v = np.zeros(basis.N, dtype=bool)
    constrained_v[D] = True
    n_mat = len(np.unique(mid))
    gamma = meshes.interface_band(mesh, mid, delta) if n_mat > 1 else None
    summary = {
        "scene": scene_to_dict(scene),
        "mesh": {"nverts": int(mesh.p.shape[1]), "nelems": int(mesh.t.shape[1]), "h": h,
                 "subdomains": {k: int(len(v)) for k, v in (mesh.subdomains or {}).items()}},
        "delta": delta,
        "delta_over_h": delta / h,
        "element": scene.mesh.element,
        "ndofs": int(basis.N),
        "nconstrained": int(D.size),
        "free_elements": int(free_elems.size),
        "nnz": _nnz(K),
        "nnz_local": _nnz(K_loc),
        "solver": {"nonlocal": _info_dict(info_nl), "local": _info_dict(info_loc)},
        "errors": errors,
        "gamma_delta_elements": int(gamma.sum()) if gamma is not None else 0,
        "loads": pb.loads,
        "coupling": coupling_info,
        "times": dict(prog.times),
        "files": [],
    }
    result = RunResult(scene=scene, mesh=mesh, basis=basis, delta=delta, h=h, u_nonlocal=u_nl,
                       u_local=u_loc, material_id=mid, gamma_delta=gamma,
                       constrained=constrained_v, summary=summary,
                       nonlocal_region=None if region is None else pl.region_elements)
    if write:
        write_outputs(result, out_dir, prog)
    return result


def output_paths(scene: Scene, out_dir=None) -> list[Path]:
    """The files :func:`run` writes for ``scene`` (results per format, then the JSON summary)."""
    out = Path(out_dir if out_dir is not None else scene.output.directory)
    paths = [out / f"{scene.output.name}.{fmt}" for fmt in scene.output.formats]
    if scene.output.summary:
        paths.append(out / f"{scene.output.name}.json")
    return paths


def result_fields(result: RunResult) -> tuple[dict, dict]:
    """Point data and cell data of a run, as written to VTU/XDMF."""
    b, mesh = result.basis, result.mesh
    pdata = {
        "u_nonlocal": vertex_values(b, result.u_nonlocal),
        "u_local": vertex_values(b, result.u_local),
        "u_difference": vertex_values(b, result.u_nonlocal - result.u_local),
        "constrained": result.constrained[b.nodal_dofs].any(axis=0).astype(np.int32),
    }
    sol = result.scene.load.manufactured
    if sol is not None:
        pdata["u_exact"] = sol.u(mesh.p).T.copy()
    cdata = {"material_id": result.material_id.astype(np.int32)}
    if result.gamma_delta is not None:
        cdata["gamma_delta"] = result.gamma_delta.astype(np.int32)
    if result.nonlocal_region is not None:
        cdata["nonlocal_region"] = result.nonlocal_region.astype(np.int32)
    return pdata, cdata


def write_run(result: RunResult, out_dir) -> list[Path]:
    """Write the result files of a run (one per format in ``scene.output.formats``)."""
    out = Path(out_dir)
    pdata, cdata = result_fields(result)
    files = []
    for fmt in result.scene.output.formats:
        path = out / f"{result.scene.output.name}.{fmt}"
        files.append(write_results(path, result.mesh, pdata, cdata))
    return files


# --------------------------------------------------------------------------- studies
def scene_for_delta(scene: Scene, delta: float, refine: bool) -> Scene:
    """The scene of one study point.

    With ``refine`` (``horizon.delta_over_h = r`` on a built-in mesh) the mesh
    is refined so that ``h = δ / r`` (δ and h shrink together); otherwise the
    mesh is kept and only δ changes.
    """
    if not (isinstance(delta, (int, float)) and math.isfinite(delta) and delta > 0):
        raise SceneError(f"--delta: every horizon must be > 0, got {delta!r}")
    if refine:
        r = scene.horizon.delta_over_h
        h = delta / r
        spec = scene.mesh
        if spec.generator == "sphere_inclusion":
            spec = spec.with_params(h=h)
        else:
            size = np.asarray(spec.kwargs.get("size", 1.0 if spec.generator == "box"
                                              else (2.0, 1.0, 1.0)), dtype=float)
            spec = spec.with_params(n=max(1, int(round(float(np.min(size)) / h))))
        return replace(scene, mesh=spec)
    return replace(scene, horizon=replace(scene.horizon, delta=float(delta), delta_over_h=None))


def rates(x: Sequence[float], e: Sequence[float], floor: float = 0.0) -> list[float | None]:
    """Observed orders ``log(e_i/e_{i−1}) / log(x_i/x_{i−1})``.

    None for the first row and where either value is at most ``floor`` (e.g.
    differences at round-off level, whose "rate" means nothing).
    """
    out: list[float | None] = [None]
    for i in range(1, len(e)):
        if e[i] > floor and e[i - 1] > floor and e[i] > 0 and e[i - 1] > 0 and x[i] != x[i - 1]:
            out.append(math.log(e[i] / e[i - 1]) / math.log(x[i] / x[i - 1]))
        else:
            out.append(None)
    return out


COLUMNS = ("delta", "h", "delta_over_h", "nelems", "ndofs", "nnz", "err_nonlocal", "rate",
           "err_local", "rate_local", "diff_nonlocal_local", "rate_diff", "t_assemble",
           "t_solve", "iterations")

#: half-width of the interface band of ``err_band``, in units of δ (|d| < 2δ)
BAND_WIDTH = 2.0


def study_columns(variants: bool = False, band: bool = False) -> tuple:
    """The columns of a study table: :data:`COLUMNS`, plus ``variant`` (after ``delta``)
    for a study over several variants and ``err_band``, ``rate_band`` (after
    ``rate_diff``) when the scene has an interface."""
    cols = list(COLUMNS)
    if band:
        i = cols.index("rate_diff") + 1
        cols[i:i] = ["err_band", "rate_band"]
    if variants:
        cols.insert(1, "variant")
    return tuple(cols)


@dataclass
class StudyResult:
    """The rows of a convergence study and the files written.

    ``columns`` are the keys of the rows written to the table (see
    :func:`study_columns`); ``variants`` the model variants compared (None: the
    scene's own variant, no ``variant`` column).
    """

    scene: Scene
    mode: str
    rows: list
    files: list = field(default_factory=list)
    columns: tuple = COLUMNS
    variants: tuple | None = None


def check_variants(variants) -> tuple:
    """``variants`` as a tuple of names this installation can assemble.

    Raises
    ------
    SceneError
        For a string instead of a list, an empty list, an unknown name (named in
        the message, with the allowed ones) or a name given twice.
    """
    from .scene import available_variants

    allowed = available_variants()
    if isinstance(variants, (str, bytes)):
        raise SceneError(f"--variants: give a list of variant names, not the string "
                         f"{variants!r}; choose from {', '.join(allowed)}")
    names = tuple(variants)
    if not names:
        raise SceneError(f"--variants: give at least one variant; choose from {', '.join(allowed)}")
    for v in names:
        if not isinstance(v, str) or v not in allowed:
            raise SceneError(f"--variants: unknown variant {v!r}; choose from {', '.join(allowed)}")
        if names.count(v) > 1:
            raise SceneError(f"--variants: {v!r} is given twice")
    return names


def band_elements(gamma, mesh, delta: float, width: float = BAND_WIDTH) -> np.ndarray:
    """The elements T whose centroid c_T lies in the band ``|d(c_T)| < width · δ``,
    with d the signed distance to Γ."""
    dcen = np.asarray(gamma.signed_distance(mesh.p[:, mesh.t].mean(axis=1)))
    return np.flatnonzero(np.abs(dcen) < width * delta)


def band_error(res: RunResult, elements: np.ndarray, basis=None) -> float | None:
    r"""Relative L² error of the nonlocal solution on the interface band B.

    .. math::

        \mathrm{err\_band} = \frac{\|u_\delta - u_\mathrm{ref}\|_{L^2(B)}}
                                  {\|u_\mathrm{ref}\|_{L^2(B)}},

    B the union of ``elements`` (:func:`band_elements`), u_δ the nonlocal
    solution, u_ref the exact solution where the scene has one and otherwise the
    local FE solution on the same mesh and constraints.  ``basis`` is the error
    basis (default: the scene's element with ``intorder`` 4, 6 for P2).  None
    when B is empty or ‖u_ref‖_B = 0 (no relative error to report).
    """
    elements = np.asarray(elements)
    if elements.size == 0:
        return None
    el = res.scene.mesh.element
    eb = basis if basis is not None else make_basis(res.mesh, el,
                                                    intorder=6 if el == "P2" else 4)
    sol = res.scene.load.manufactured
    if sol is not None:
        err = l2_norm(eb, res.u_nonlocal, sol.u, elements)
        ref = l2_norm(eb, None, lambda xx: -sol.u(xx), elements)
    else:
        err = l2_norm(eb, res.u_nonlocal - res.u_local, None, elements)
        ref = l2_norm(eb, res.u_local, None, elements)
    return err / ref if ref > 0 else None


def _study_row(res: RunResult) -> dict:
    """The row of one solve (``_norm``: ‖u_local‖, popped for the round-off floor)."""
    s = res.summary
    e = s["errors"]
    exact = "l2_nonlocal_vs_exact" in e
    return {
        "delta": res.delta, "h": res.h, "delta_over_h": res.delta / res.h,
        "nelems": s["mesh"]["nelems"], "ndofs": s["ndofs"], "nnz": s["nnz"],
        "err_nonlocal": (e["l2_nonlocal_vs_exact_free"] if exact
                         else e["l2_nonlocal_minus_local"]),
        "err_local": e["l2_local_vs_exact_free"] if exact else None,
        "diff_nonlocal_local": e["l2_nonlocal_minus_local"],
        "t_assemble": s["times"].get("assemble"), "t_solve": s["times"].get("solve"),
        "iterations": s["solver"]["nonlocal"].get("iterations"),
        "_norm": e["l2_local"],
    }


def study(scene: Scene, deltas: Sequence[float], out_dir=None, progress: bool = True,
          refine: bool | None = None, write: bool = True, force: bool = True,
          variants: Sequence[str] | None = None) -> StudyResult:
    """A convergence study over horizons ``deltas``.

    Parameters
    ----------
    scene
        The scene (its horizon sets how δ and h are tied, see
        :func:`scene_for_delta`).
    deltas
        The horizons, typically decreasing (``--delta 0.2 0.1 0.05``).
    out_dir
        Output folder (default ``scene.output.directory``).
    progress
        Show a progress bar over the study points and the steps of each.
    refine
        Refine the mesh with δ (default: when the scene gives
        ``delta_over_h`` and a built-in mesh).
    write
        Write ``NAME_study.md``, ``NAME_study.csv`` and ``NAME_study.png``.
    force
        Overwrite existing study files (otherwise ``FileExistsError`` before any
        point is solved).
    variants
        Model variants to compare (e.g. ``["plain", "alali-gunzburger",
        "corrected"]``, names from :func:`nlfem.app.scene.available_variants`):
        every δ is solved once per variant on one mesh built per δ, and each
        row gets a ``variant`` column; rates are computed over the rows of each
        variant.  None (default): the scene's ``model.variant``, one row per δ.

    Returns
    -------
    StudyResult
        ``rows`` holds one dict per δ (and variant) with the keys of
        ``result.columns`` (:data:`COLUMNS`, see :func:`study_columns`), in the
        order of ``deltas``, then of ``variants``; ``err_nonlocal`` is measured
        against the exact solution where the scene has one and against the local
        solution otherwise.  When the scene has an interface (``variants`` given
        or ``model.variant`` not "plain"), ``err_band`` is :func:`band_error` on
        the elements with ``|d(centroid)| < 2δ`` (d the signed distance to Γ,
        the facets between the mesh's two subdomains).

    Raises
    ------
    SceneError
        For a bad horizon or variant name, and when a variant other than
        "plain" meets a mesh without exactly two subdomains (before that δ is
        solved).
    """
    from tqdm.auto import tqdm

    if not deltas:
        raise SceneError("--delta: give at least one horizon")
    for d in deltas:
        if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
            raise SceneError(f"--delta: every horizon must be > 0, got {d!r}")
    names = check_variants(variants) if variants is not None else (scene.model.variant,)
    band = variants is not None or scene.model.variant != "plain"
    can_refine = scene.horizon.delta_over_h is not None and scene.mesh.generator is not None
    if refine is None:
        refine = can_refine
    if refine and not can_refine:
        raise SceneError("study: refining the mesh with delta needs horizon.delta_over_h and a "
                         "built-in mesh generator")
    if write:
        out = Path(out_dir if out_dir is not None else scene.output.directory)
        stem = f"{scene.output.name}_study"
        check_outputs([out / f"{stem}.{ext}" for ext in ("md", "csv", "png")], force)
    interface_variant = next((v for v in names if v != "plain"), None)
    rows, row_variant = [], []
    with tqdm(total=len(deltas) * len(names), desc="study", disable=not progress,
              file=sys.stderr) as bar:
        for d in deltas:
            sc = scene_for_delta(scene, d, refine)
            mesh = build_mesh(sc)                    # one mesh per δ, shared by the variants
            gamma = None
            if interface_variant is not None:   # the one-line error before any solve
                gamma = interface_of(interface_variant, mesh)
            elif band and len(mesh.subdomains or {}) == 2:
                gamma = interface_of("plain", mesh)
            eb = elems = None
            for v in names:
                bar.set_postfix_str(f"delta={d:g}" + (f", {v}" if variants is not None else ""))
                sv = sc if v == sc.model.variant else replace(
                    sc, model=replace(sc.model, variant=v))
                res = run(sv, progress=False, write=False, mesh=mesh)
                row = _study_row(res)
                if variants is not None:
                    row["variant"] = v
                if band:
                    if gamma is not None and elems is None:
                        el = sc.mesh.element
                        eb = make_basis(mesh, el, intorder=6 if el == "P2" else 4)
                        elems = band_elements(gamma, mesh, res.delta)
                    row["err_band"] = band_error(res, elems, eb) if gamma is not None else None
                rows.append(row)
                row_variant.append(v)
                bar.update()
    floor = 1e-10 * max(r.pop("_norm") for r in rows)   # round-off level
    keys = [("err_nonlocal", "rate", floor), ("err_local", "rate_local", floor),
            ("diff_nonlocal_local", "rate_diff", floor)]
    if band:
        keys.append(("err_band", "rate_band", 1e-10))      # a relative error
    for v in names:                                          # rates per variant
        grp = [r for r, rv in zip(rows, row_variant) if rv == v]
        x = [r["delta"] for r in grp]
        for key, rkey, fl in keys:
            vals = [r[key] for r in grp]
            rr = rates(x, vals, fl) if all(val is not None for val in vals) else [None] * len(grp)
            for r, val in zip(grp, rr):
                r[rkey] = val
    mode = "h proportional to delta" if refine else "fixed mesh"
    result = StudyResult(scene=scene, mode=mode, rows=rows,
                         columns=study_columns(variants is not None, band),
                         variants=None if variants is None else names)
    if write:
        out = Path(out_dir if out_dir is not None else scene.output.directory)
        result.files = write_study(result, out)
    return result


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        if v == 0 or 1e-3 <= abs(v) < 1e4:
            return f"{v:.4g}"
        return f"{v:.3e}"
    return str(v)


def study_markdown(result: StudyResult) -> str:
    """The study table as Markdown."""
    exact = result.scene.load.solution is not None
    title = result.scene.title or result.scene.output.name
    cols = result.columns
    header = (f"Mode: {result.mode}; element {result.scene.mesh.element}; strategy "
              f"{result.scene.quadrature.strategy}; err_nonlocal is the L2 error against "
              + ("the exact solution on the elements away from the constraint layer"
                 if exact else "the local FE solution") + ".")
    if "variant" in cols:
        header += (f" Variants: {', '.join(result.variants)}; one row per delta and variant "
                   "(in the order of the horizons, then of the variants), the same mesh for "
                   "every variant of a delta; rates over the rows of each variant.")
    if "err_band" in cols:
        ref = "the exact solution" if exact else "the local FE solution on the same mesh"
        header += (" err_band = ||u_nonlocal - u_ref||_L2(B) / ||u_ref||_L2(B), relative to the "
                   f"same norm of u_ref = {ref}, on the band B of the elements whose centroid "
                   f"has |d| < {BAND_WIDTH:g} delta (d the signed distance to the interface "
                   "between the two subdomains); rate_band is its observed order.")
    lines = [f"# Convergence study: {title}", "", header, "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in result.rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def write_study(result: StudyResult, out_dir) -> list[Path]:
    """Write ``NAME_study.md``, ``NAME_study.csv`` and ``NAME_study.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{result.scene.output.name}_study"
    md = out / f"{stem}.md"
    with atomic_path(md) as tmp:
        tmp.write_text(study_markdown(result))
    cs = out / f"{stem}.csv"
    with atomic_path(cs) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(result.columns)
        for r in result.rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in result.columns])
    png = out / f"{stem}.png"
    with atomic_path(png) as tmp:
        plot_study(result, tmp)
    return [md, cs, png]


def plot_study(result: StudyResult, path) -> Path:
    """Errors against δ (log-log, one line per variant), the band error (when the
    table has ``err_band``) and assembly/solve time against δ, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.rows
    multi = "variant" in result.columns
    has_band = "err_band" in result.columns
    if multi:
        groups = [(v, [r for r in rows if r["variant"] == v]) for v in result.variants]
    else:
        groups = [(None, rows)]
    exact = result.scene.load.solution is not None
    if has_band:
        fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(13, 3.6))
    else:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    nan = lambda vals: [np.nan if v is None else v for v in vals]  # noqa: E731
    style = lambda i: {"color": f"C{i}"} if multi else {}  # noqa: E731  (a colour per variant)
    for i, (v, rs) in enumerate(groups):
        d = [r["delta"] for r in rs]
        ax1.loglog(d, [r["err_nonlocal"] for r in rs], "o-", **style(i),
                   label=v if multi else ("nonlocal vs exact" if exact else "nonlocal vs local"))
        if has_band:
            ax3.loglog(d, nan([r["err_band"] for r in rs]), "o-", **style(i),
                       label=v or "nonlocal")
    rs = groups[0][1]
    d = [r["delta"] for r in rs]
    if exact:
        ax1.loglog(d, [r["err_local"] for r in rs], "s--", label="local vs exact",
                   **({"color": "k"} if multi else {}))
    if len(d) > 1 and rs[0]["err_nonlocal"] > 0:
        ref = [rs[0]["err_nonlocal"] * (x / d[0]) ** 2 for x in d]
        ax1.loglog(d, ref, ":", color="gray", label="slope 2")
    ax1.set_xlabel("horizon δ")
    ax1.set_ylabel("L² error")
    ax1.set_title(f"errors ({result.mode})", fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    if has_band:
        ax3.set_xlabel("horizon δ")
        ax3.set_ylabel("relative L² error")
        ax3.set_title(f"band |d| < {BAND_WIDTH:g}δ vs "
                      + ("exact" if exact else "local"), fontsize=9)
        ax3.legend(fontsize=8)
        ax3.grid(True, which="both", alpha=0.3)
    for i, (v, rs) in enumerate(groups):
        d = [r["delta"] for r in rs]
        ta = [r["t_assemble"] or 0.0 for r in rs]
        ts = [r["t_solve"] or 0.0 for r in rs]
        tag = f" ({v})" if multi else ""
        ax2.loglog(d, [max(t, 1e-4) for t in ta], "o-", label="assembly" + tag, **style(i))
        ax2.loglog(d, [max(t, 1e-4) for t in ts], "s--", label="solve" + tag, **style(i))
    ax2.set_xlabel("horizon δ")
    ax2.set_ylabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
