"""Scenes: a declarative, validated description of one nonlocal-vs-local problem.

A scene is a TOML file (or the equivalent Python dict) with these tables::

    title = "patch test"                       # optional

    [mesh]                                      # required
    generator = "box"                           # box | box_interface | sphere_inclusion | inclusions
    n = 8                                       # generator parameters (see GENERATORS)
    pad = "auto"                                # box: room for the layer outside the body
    # file = "part.msh"                         # ... or a mesh file, relative to the scene
    element = "P1"                              # P1 | P2

    [materials.all]                             # required; one table per subdomain
    E = 1.0                                     # E and nu ...
    nu = 0.25                                   # ... or lam and mu

    [horizon]                                   # required: exactly one of
    delta_over_h = 2.0                          # δ as a multiple of the mesh size h
    # delta = 0.25                              # or an absolute δ

    [model]
    variant = "plain"                           # plain LPS, or an interface variant (corrected, alali-gunzburger)
    surface = "none"                            # free-surface model: none (the paper's) | corrected | ...
    # region = { near_interface = 0.3 }         # coupling: nonlocal only there (or "2delta");
    #   { subdomains = ["inclusion"] } | { box = [x0, y0, z0, x1, y1, z1] }; local FE elsewhere

    [constraints]                               # the volume-constraint layer
    layer = 2.0                                 # width in units of δ
    where = "boundary"                          # or boundary names ["xmin", "clamp"] (box
                                                #   faces, mesh.boundaries, Gmsh surfaces)
    # subdomain = "clamp"                       # or a volume physical group
    value = "exact"                             # exact | zero | [gx, gy, gz] | {xmax = [..]}

    [load]                                      # optional: one of
    solution = "cubic"                          # manufactured: affine | quadratic | cubic
    # body_force = [0.0, 0.0, -1.0]             # or a constant body force

    # [[load.traction]]                         # surface loads (not with load.solution):
    # on = "xmax"                               #   a boundary name or a list of names
    # value = [0.1, 0.0, 0.0]                   #   traction t (force per area)
    # [[load.pressure]]
    # on = ["ymax", "zmax"]
    # value = 0.05                              #   pressure p: t = -p n

    [quadrature]
    strategy = "rays"                           # rays (accurate) | indicator (cheap)
    options = {}                                # passed to nlfem.assemble

    [solver]
    method = "auto"                             # auto | direct | cg | gmres | nlfem.solvers.register(...)

    [output]
    directory = "."                             # relative to the working directory
    name = "<scene file stem>"
    formats = ["vtu"]                           # vtu and/or xdmf
    summary = true                              # also write NAME.json

:func:`load_scene` reads and validates a file, :func:`parse_scene` a dict;
both return a frozen :class:`Scene`.  Every error is a :class:`SceneError`
(a ``ValueError``) whose message names the field, the bad value and what is
allowed.
"""
from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..core.quadrature import STRATEGIES as ASSEMBLY_STRATEGIES
from ..core.registry import surfaces, variants as registered_variants
from ..interface.forms import VARIANTS as INTERFACE_VARIANTS
from ..solvers import methods as solver_methods

__all__ = ["Scene", "MeshSpec", "Material", "Horizon", "ModelSpec", "Constraints", "Load",
           "SurfaceLoad", "QuadratureSpec", "SolverSpec", "OutputSpec", "SceneError", "ManufacturedSolution",
           "MANUFACTURED", "GENERATORS", "load_scene", "parse_scene", "apply_overrides",
           "scene_to_dict"]


class SceneError(ValueError):
    """A scene field is missing or invalid; the message names the field."""


# --------------------------------------------------------------------------- manufactured
@dataclass(frozen=True)
class ManufacturedSolution:
    """A polynomial displacement ``u`` with its Navier operator, for homogeneous λ, μ.

    The body force is ``b = −N u`` with ``N u = μ Δu + (λ + μ) ∇(∇·u)``
    (paper, eqs. N and lin_elast at equilibrium), and for polynomials of degree
    ≤ 3 also ``L_δ u = N u`` away from the boundary (the LPS patch test).
    """

    name: str
    degree: int
    u: Callable[[np.ndarray], np.ndarray]
    navier: Callable[[np.ndarray, float, float], np.ndarray]

    def body_force(self, lam: float, mu: float) -> Callable[[np.ndarray], np.ndarray]:
        """The load ``b(x) = −(N u)(x)`` as a callable of ``x`` with shape ``(3, ...)``."""
        return lambda x: -self.navier(np.asarray(x, dtype=float), lam, mu)


def _affine(x):
    x, y, z = x
    return np.array([x / 10 + y / 5 - z / 10 + 1 / 20, 3 * x / 10 - y / 10 + z / 10,
                     -x / 10 + y / 10 + z / 5])


def _quadratic(x):
    x, y, z = x
    return np.array([x * y + z ** 2 / 2, -x ** 2 / 2 + y * z, x * z + y ** 2])


def _quadratic_n(x, lam, mu):
    one = np.ones_like(x[0])
    return np.array([(lam + 2 * mu) * one, lam * one, (lam + 3 * mu) * one])


def _cubic(x):
    x, y, z = x
    return np.array([x ** 3 / 2 + x ** 2 * y + y * z ** 2,
                     x ** 2 * z - y ** 3 / 2 + y ** 2 * z,
                     x * y ** 2 + x * y * z + x * z ** 2])


def _cubic_n(x, lam, mu):
    x, y, z = x
    return np.array([
        3 * lam * x + 3 * lam * y + 2 * lam * z + 6 * mu * x + 7 * mu * y + 2 * mu * z,
        3 * lam * x - 3 * lam * y + 2 * lam * z + 3 * mu * x - 6 * mu * y + 6 * mu * z,
        2 * lam * x + 2 * lam * y + 6 * mu * x + 2 * mu * y])


MANUFACTURED: dict[str, ManufacturedSolution] = {
    "affine": ManufacturedSolution("affine", 1, _affine, lambda x, lam, mu: np.zeros_like(x)),
    "quadratic": ManufacturedSolution("quadratic", 2, _quadratic, _quadratic_n),
    "cubic": ManufacturedSolution("cubic", 3, _cubic, _cubic_n),
}

# generator -> {parameter: kind}; kinds: int3 (int or 3 ints), num3 (number or 3), num, str, names
GENERATORS: dict[str, dict[str, str]] = {
    "box": {"n": "int3", "size": "num3", "origin": "num3", "pad": "pad", "jitter": "num"},
    "box_interface": {"n": "int3", "size": "num3", "origin": "num3", "axis": "axis",
                      "position": "num", "names": "names"},
    "sphere_inclusion": {"h": "num", "size": "num3", "origin": "num3", "radius": "num",
                         "center": "num3", "names": "names"},
    # nlfem.app.meshes.inclusions: a box with spheres or fibres (docs/scenes.md)
    "inclusions": {"h": "num", "size": "num3", "origin": "num3", "shape": "shape",
                   "count": "count", "radius": "num", "volume_fraction": "fraction",
                   "centers": "points", "seed": "seed", "gap": "num", "wall_gap": "num",
                   "axis": "axis", "length": "num", "h_interface": "num",
                   "fine_width": "num", "names": "names", "threads": "count"},
}
#: generator parameters that must be > 0 (the other numbers: >= 0 for jitter, fine_width)
POSITIVE = ("h", "radius", "gap", "wall_gap", "length", "h_interface")
NONNEGATIVE = ("jitter", "fine_width")
SHAPES = ("sphere", "cylinder")
ELEMENTS = ("P1", "P2")
VARIANTS = ("plain",)
STRATEGIES = ("rays", "indicator")
MAX_LAYER = 10.0     # constraints.layer (units of δ): wider layers only inflate the padded mesh
FORMATS = ("vtu", "xdmf")
FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
TABLES = ("title", "mesh", "materials", "horizon", "model", "constraints", "load",
          "quadrature", "solver", "output")


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class MeshSpec:
    """Where the mesh comes from: a built-in ``generator`` with ``params``, or a ``file``."""

    generator: str | None = None
    params: tuple = ()
    file: Path | None = None
    element: str = "P1"

    @property
    def kwargs(self) -> dict:
        """The generator parameters as keyword arguments."""
        return dict(self.params)

    def with_params(self, **params) -> "MeshSpec":
        """A copy with some generator parameters replaced."""
        merged = dict(self.params)
        merged.update(params)
        return replace(self, params=tuple(sorted(merged.items())))


@dataclass(frozen=True)
class Material:
    """An isotropic material (Lamé λ, μ) assigned to the subdomain ``name`` ("all": everything)."""

    name: str
    lam: float
    mu: float

    @property
    def kappa(self) -> float:
        """Bulk modulus ``κ = λ + 2μ/3``."""
        return self.lam + 2.0 * self.mu / 3.0


@dataclass(frozen=True)
class Horizon:
    """The horizon δ: absolute (``delta``) or relative to the mesh size (``delta_over_h``)."""

    delta: float | None = None
    delta_over_h: float | None = None

    def value(self, h: float) -> float:
        """δ for a mesh of size ``h``."""
        return self.delta if self.delta is not None else self.delta_over_h * h


@dataclass(frozen=True)
class ModelSpec:
    """The nonlocal model: ``variant`` "plain" is the LPS operator of eqs. Ldel_s_2, Ldel_d_2."""

    variant: str = "plain"
    #: the free-surface model (``nlfem.assemble(surface=)``): "none" is the paper's model
    surface: str = "none"
    #: where the nonlocal model is used (:mod:`nlfem.coupling`): None (everywhere),
    #: ("near_interface", r) with r a length or "<k>delta", ("subdomains", names), ("box", 6 numbers)
    region: tuple | None = None


@dataclass(frozen=True)
class Constraints:
    """The volume-constraint layer and its data.

    ``where`` is "boundary" (a layer of width ``layer · δ`` around the whole
    mesh boundary) or a tuple of boundary names — bounding-box faces
    (:data:`FACES`), keys of ``mesh.boundaries`` such as Gmsh physical surfaces;
    one layer per name, the rest of the boundary is a free surface.  The names
    are checked against the mesh when the problem is set up
    (:func:`nlfem.app.problem.constrained_dofs`).  ``subdomain`` instead
    constrains every dof of a named subdomain.  ``value`` is "exact", "zero", a
    3-tuple, or a tuple of ``(name, 3-tuple)`` pairs (one value per name of
    ``where``; names left out are held at zero).
    """

    layer: float = 2.0
    where: Any = "boundary"
    subdomain: str | None = None
    value: Any = "zero"


@dataclass(frozen=True)
class SurfaceLoad:
    """A traction or a pressure on named boundaries (``[[load.traction]]``, ``[[load.pressure]]``).

    ``kind`` is "traction" (``value`` a 3-tuple t, force per area) or "pressure"
    (``value`` a float p, the traction ``t = −p n`` with n the outward normal);
    ``on`` a tuple of boundary names (:func:`nlfem.loads.boundary_names`), the
    load acting on their union.  Assembled by :func:`nlfem.loads.traction_load`
    and :func:`nlfem.loads.pressure_load`.
    """

    kind: str
    on: tuple
    value: Any


@dataclass(frozen=True)
class Load:
    """The loads: a body force and surface loads.

    The body force is a manufactured ``solution`` (b = −N u) or a constant
    ``body_force`` (or none); ``traction`` and ``pressure`` are tuples of
    :class:`SurfaceLoad`, summed with the body force.  Surface loads cannot be
    combined with a manufactured solution (its loads are fixed by u).
    """

    solution: str | None = None
    body_force: tuple | None = None
    traction: tuple = ()
    pressure: tuple = ()

    @property
    def manufactured(self) -> ManufacturedSolution | None:
        """The manufactured solution, if any."""
        return MANUFACTURED[self.solution] if self.solution else None

    @property
    def surface(self) -> tuple:
        """All surface loads: the tractions, then the pressures (:class:`SurfaceLoad`)."""
        return tuple(self.traction) + tuple(self.pressure)


@dataclass(frozen=True)
class QuadratureSpec:
    """The quadrature ``strategy`` of :func:`nlfem.assemble` and further ``options``."""

    strategy: str = "rays"
    options: tuple = ()


@dataclass(frozen=True)
class SolverSpec:
    """The linear solver: ``method``, a strategy registered in :mod:`nlfem.solvers`."""

    method: str = "auto"


@dataclass(frozen=True)
class OutputSpec:
    """What to write and where (``directory`` is relative to the working directory)."""

    directory: str = "."
    name: str = "nlfem"
    formats: tuple = ("vtu",)
    summary: bool = True


@dataclass(frozen=True)
class Scene:
    """A validated problem description (see the module docstring for the schema)."""

    mesh: MeshSpec
    materials: tuple
    horizon: Horizon
    model: ModelSpec = field(default_factory=ModelSpec)
    constraints: Constraints = field(default_factory=Constraints)
    load: Load = field(default_factory=Load)
    quadrature: QuadratureSpec = field(default_factory=QuadratureSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    output: OutputSpec = field(default_factory=OutputSpec)
    title: str = ""
    source: Path | None = None

    @property
    def homogeneous(self) -> bool:
        """True when all materials have the same λ and μ."""
        return len({(m.lam, m.mu) for m in self.materials}) == 1

    def material(self, name: str) -> Material:
        """The material of subdomain ``name``."""
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(name)


# --------------------------------------------------------------------------- checks
def _fail(fieldname: str, value, allowed: str, problem: str = "invalid value") -> SceneError:
    return SceneError(f"{fieldname}: {problem} {_show(value)}; {allowed}")


def _show(value) -> str:
    s = repr(value)
    return s if len(s) <= 60 else s[:57] + "..."


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _table(data: Mapping, key: str, where: str, required: bool = False) -> dict:
    if key not in data:
        if required:
            raise SceneError(f"{where}{key}: missing required table [{where}{key}]")
        return {}
    val = data[key]
    if not isinstance(val, Mapping):
        raise _fail(f"{where}{key}", val, f"expected a table [{where}{key}]", "wrong type")
    return dict(val)


def _no_extra(tbl: Mapping, allowed, where: str) -> None:
    extra = [k for k in tbl if k not in allowed]
    if extra:
        raise SceneError(f"{where}.{extra[0]}: unknown key; allowed keys in [{where}]: "
                         f"{', '.join(allowed)}")


def _number(tbl, key, where, *, positive=False, nonneg=False, default=None, required=False):
    if key not in tbl:
        if required:
            raise SceneError(f"{where}.{key}: missing required key")
        return default
    v = tbl[key]
    f = f"{where}.{key}"
    if not _is_number(v):
        raise _fail(f, v, "expected a number", "wrong type")
    if not math.isfinite(v):
        raise _fail(f, v, "expected a finite number")
    if positive and not v > 0:
        raise _fail(f, v, "must be > 0")
    if nonneg and not v >= 0:
        raise _fail(f, v, "must be >= 0")
    return float(v)


def _string(tbl, key, where, choices=None, default=None, required=False):
    if key not in tbl:
        if required:
            raise SceneError(f"{where}.{key}: missing required key"
                             + (f"; allowed: {', '.join(choices)}" if choices else ""))
        return default
    v = tbl[key]
    f = f"{where}.{key}"
    if not isinstance(v, str):
        raise _fail(f, v, "expected a string" + (f", one of {', '.join(choices)}"
                                                  if choices else ""), "wrong type")
    if choices is not None and v not in choices:
        raise _fail(f, v, f"allowed: {', '.join(choices)}", "unknown value")
    return v


def _vector3(v, f) -> tuple:
    if (not isinstance(v, (list, tuple)) or len(v) != 3
            or not all(_is_number(c) and math.isfinite(c) for c in v)):
        raise _fail(f, v, "expected a list of 3 finite numbers", "wrong type")
    return tuple(float(c) for c in v)


# --------------------------------------------------------------------------- sections
def _parse_mesh(tbl: dict, base: Path | None) -> MeshSpec:
    w = "mesh"
    element = _string(tbl, "element", w, ELEMENTS, default="P1")
    has_gen, has_file = "generator" in tbl, "file" in tbl
    if has_gen == has_file:
        raise SceneError("mesh: give exactly one of mesh.generator (one of "
                         f"{', '.join(GENERATORS)}) or mesh.file (a mesh file path)"
                         + (", not both" if has_gen else ""))
    if has_file:
        _no_extra(tbl, ("file", "element"), w)
        v = tbl["file"]
        if not isinstance(v, str) or not v:
            raise _fail("mesh.file", v, "expected a file path (string)", "wrong type")
        path = Path(v)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise FileNotFoundError(f"mesh.file: file not found: {path}")
        return MeshSpec(file=path, element=element)
    gen = _string(tbl, "generator", w, tuple(GENERATORS), required=True)
    schema = GENERATORS[gen]
    _no_extra(tbl, ("generator", "element") + tuple(schema), w)
    params = {}
    for key, kind in schema.items():
        if key not in tbl:
            continue
        v, f = tbl[key], f"mesh.{key}"
        if kind == "int3":
            if isinstance(v, list):
                if (len(v) != 3 or not all(isinstance(c, int) and not isinstance(c, bool)
                                           and c >= 1 for c in v)):
                    raise _fail(f, v, "expected a positive integer or 3 positive integers")
                v = tuple(v)
            elif isinstance(v, bool) or not isinstance(v, int):
                raise _fail(f, v, "expected a positive integer (cells per side)", "wrong type")
            elif v < 1:
                raise _fail(f, v, "must be a positive integer (cells per side)")
        elif kind == "num3":
            if isinstance(v, list):
                v = _vector3(v, f)
                if key == "size" and min(v) <= 0:
                    raise _fail(f, list(v), "all side lengths must be > 0")
            elif not (_is_number(v) and math.isfinite(v)):
                raise _fail(f, v, "expected a number or a list of 3 numbers", "wrong type")
            elif key == "size" and v <= 0:
                raise _fail(f, v, "must be > 0")
        elif kind == "num":
            v = _number(tbl, key, w, positive=key in POSITIVE, nonneg=key in NONNEGATIVE)
        elif kind == "fraction":
            v = _number(tbl, key, w, positive=True)
            if not v < 1:
                raise _fail(f, tbl[key], "must lie in (0, 1) (inclusion volume / box volume)")
        elif kind in ("count", "seed"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise _fail(f, v, "expected an integer", "wrong type")
            if v < (1 if kind == "count" else 0):
                raise _fail(f, v, "must be >= 1" if kind == "count" else "must be >= 0")
        elif kind == "shape":
            v = _string(tbl, key, w, SHAPES)
        elif kind == "points":
            if not isinstance(v, list) or not v:
                raise _fail(f, v, "expected a non-empty list of points [[x, y, z], ...]",
                            "wrong type")
            v = tuple(_vector3(c, f"{f}[{i}]") for i, c in enumerate(v))
        elif kind == "pad":
            if not (v == "auto" or (isinstance(v, int) and not isinstance(v, bool) and v >= 0)):
                raise _fail(f, v, "expected an integer >= 0 (cells around the box) or 'auto' "
                            "(room for the constraint layer)")
        elif kind == "axis":
            v = _string(tbl, key, w, ("x", "y", "z"))
        elif kind == "names":
            if (not isinstance(v, list) or len(v) != 2
                    or not all(isinstance(s, str) and s for s in v) or v[0] == v[1]):
                raise _fail(f, v, "expected two different subdomain names")
            v = tuple(v)
        params[key] = v
    return MeshSpec(generator=gen, params=tuple(sorted(params.items())), element=element)


def _parse_materials(tbl: dict) -> tuple:
    if not tbl:
        raise SceneError("materials: no material given; add e.g. [materials.all] with "
                         "E and nu (or lam and mu)")
    out = []
    for name, mat in tbl.items():
        w = f"materials.{name}"
        if not isinstance(mat, Mapping):
            raise _fail(w, mat, f"expected a table [{w}] with E, nu or lam, mu",
                        "wrong type")
        _no_extra(mat, ("E", "nu", "lam", "mu"), w)
        keys = set(mat)
        if keys == {"E", "nu"}:
            E = _number(mat, "E", w, positive=True)
            nu = _number(mat, "nu", w)
            if not -1.0 < nu < 0.5:
                raise _fail(f"{w}.nu", mat["nu"], "the Poisson ratio must lie in (-1, 0.5)")
            lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
        elif keys == {"lam", "mu"}:
            lam = _number(mat, "lam", w)
            mu = _number(mat, "mu", w, positive=True)
            if not lam + 2 * mu / 3 > 0:
                raise SceneError(f"{w}: bulk modulus kappa = lam + 2 mu/3 must be > 0, got "
                                 f"lam={lam!r}, mu={mu!r} (kappa={lam + 2 * mu / 3:.6g})")
        else:
            raise SceneError(f"{w}: give either E and nu, or lam and mu; got keys "
                             f"{sorted(keys) or 'none'}")
        out.append(Material(name=str(name), lam=float(lam), mu=float(mu)))
    names = [m.name for m in out]
    if "all" in names and len(names) > 1:
        raise SceneError("materials.all: 'all' covers the whole mesh and cannot be combined "
                         f"with other materials ({', '.join(n for n in names if n != 'all')})")
    return tuple(out)


def _parse_horizon(tbl: dict) -> Horizon:
    w = "horizon"
    _no_extra(tbl, ("delta", "delta_over_h"), w)
    if ("delta" in tbl) == ("delta_over_h" in tbl):
        raise SceneError("horizon: give exactly one of horizon.delta (absolute, > 0) or "
                         "horizon.delta_over_h (a multiple of the mesh size, > 0)")
    if "delta" in tbl:
        return Horizon(delta=_number(tbl, "delta", w, positive=True))
    return Horizon(delta_over_h=_number(tbl, "delta_over_h", w, positive=True))


def available_variants() -> tuple:
    """Model variants this installation can assemble: "plain", the interface variants
    (``nlfem.interface.VARIANTS``) and those registered with the assembler (e.g.
    "corrected", registered when :mod:`nlfem.interface.corrected` is imported)."""
    return tuple(dict.fromkeys(VARIANTS + tuple(INTERFACE_VARIANTS) + tuple(registered_variants())))


def _parse_model(tbl: dict) -> ModelSpec:
    w = "model"
    _no_extra(tbl, ("variant", "surface", "region"), w)
    allowed = available_variants()
    return ModelSpec(variant=_string(tbl, "variant", w, allowed, default="plain"),
                     surface=_string(tbl, "surface", w, available_surfaces(), default="none"),
                     region=_parse_region(tbl["region"]) if "region" in tbl else None)


def available_surfaces() -> tuple:
    """Free-surface models this installation can assemble (``"none"`` first)."""
    return surfaces()


REGION_KINDS = ("near_interface", "subdomains", "box")


def _parse_region(v) -> tuple:
    """``model.region``: one of ``near_interface``, ``subdomains``, ``box`` (see ModelSpec)."""
    f = "model.region"
    if not isinstance(v, Mapping) or len(v) != 1 or next(iter(v)) not in REGION_KINDS:
        raise _fail(f, v, "expected a table with one key: near_interface = r (a length or "
                    "'2delta'), subdomains = [names] or box = [x0, y0, z0, x1, y1, z1]")
    kind, val = next(iter(v.items()))
    if kind == "near_interface":
        if isinstance(val, str):
            k = val.strip()[:-5] if val.strip().endswith("delta") else None
            try:
                kv = float(k) if k not in (None, "") else (1.0 if k == "" else None)
            except ValueError:
                kv = None
            if kv is None or not math.isfinite(kv) or kv <= 0:
                raise _fail(f"{f}.near_interface", val, "expected a length > 0 or '<k>delta' "
                            "with k > 0, e.g. '2delta'")
            return (kind, f"{kv:g}delta")
        if not _is_number(val) or not math.isfinite(val) or val <= 0:
            raise _fail(f"{f}.near_interface", val, "expected a length > 0 or '<k>delta'")
        return (kind, float(val))
    if kind == "subdomains":
        if not isinstance(val, list) or not val or not all(isinstance(n, str) for n in val):
            raise _fail(f"{f}.subdomains", val, "expected a non-empty list of subdomain names")
        return (kind, tuple(dict.fromkeys(val)))
    if (not isinstance(val, list) or len(val) != 6 or not all(_is_number(x) for x in val)
            or not all(math.isfinite(x) for x in val)):
        raise _fail(f"{f}.box", val, "expected 6 finite numbers [x0, y0, z0, x1, y1, z1]")
    if not all(val[i] < val[i + 3] for i in range(3)):
        raise _fail(f"{f}.box", val, "expected x0 < x1, y0 < y1, z0 < z1", "empty box")
    return (kind, tuple(float(x) for x in val))


SURFACE_LOADS = ("traction", "pressure")
NAMES_HINT = "boundary names: box faces xmin .. zmax, mesh.boundaries / Gmsh physical surfaces"


def _names(v, f: str) -> tuple:
    """A boundary name or a non-empty list of names, as a tuple without repeats."""
    if isinstance(v, str):
        v = [v]
    if (not isinstance(v, list) or not v
            or not all(isinstance(n, str) and n.strip() for n in v)):
        raise _fail(f, v, f"expected a boundary name or a non-empty list of names ({NAMES_HINT})",
                    "wrong type")
    return tuple(dict.fromkeys(v))


def _parse_surface_loads(tbl: dict, kind: str) -> tuple:
    """``[[load.traction]]`` / ``[[load.pressure]]``: a tuple of :class:`SurfaceLoad`."""
    f = f"load.{kind}"
    items = tbl.get(kind, [])
    what = "[tx, ty, tz]" if kind == "traction" else "p"
    if not isinstance(items, list) or not all(isinstance(i, Mapping) for i in items):
        raise _fail(f, items, f"expected an array of tables [[{f}]], each with on = a boundary "
                    f"name (or a list) and value = {what}", "wrong type")
    out = []
    for k, item in enumerate(items):
        w = f"{f}[{k}]"
        _no_extra(item, ("on", "value"), w)
        for key in ("on", "value"):
            if key not in item:
                raise SceneError(f"{w}.{key}: missing required key (each [[{f}]] needs on = "
                                 f"a boundary name and value = {what})")
        on = _names(item["on"], f"{w}.on")
        if kind == "traction":
            value = _vector3(item["value"], f"{w}.value")
        else:
            value = _number(item, "value", w)
        out.append(SurfaceLoad(kind=kind, on=on, value=value))
    return tuple(out)


def _parse_load(tbl: dict) -> Load:
    w = "load"
    _no_extra(tbl, ("solution", "body_force") + SURFACE_LOADS, w)
    if "solution" in tbl and "body_force" in tbl:
        raise SceneError("load: give either load.solution (a manufactured solution) or "
                         "load.body_force (a constant vector), not both")
    surface = {kind: _parse_surface_loads(tbl, kind) for kind in SURFACE_LOADS}
    if "solution" in tbl:
        given = [k for k in SURFACE_LOADS if surface[k]]
        if given:
            raise SceneError(f"load.{given[0]}: surface loads cannot be combined with the "
                             "manufactured solution load.solution (it fixes the loads); use "
                             "load.body_force or no body force with them")
        return Load(solution=_string(tbl, "solution", w, tuple(MANUFACTURED)))
    body = _vector3(tbl["body_force"], "load.body_force") if "body_force" in tbl else None
    return Load(body_force=body, **surface)


def _parse_constraints(tbl: dict, load: Load) -> Constraints:
    w = "constraints"
    _no_extra(tbl, ("layer", "where", "subdomain", "value"), w)
    layer = _number(tbl, "layer", w, positive=True, default=2.0)
    if layer > MAX_LAYER:
        raise _fail("constraints.layer", tbl["layer"], f"must be <= {MAX_LAYER:g} (in units of "
                    "delta; 2 is enough for the patch test)")
    if "where" in tbl and "subdomain" in tbl:
        raise SceneError("constraints: give either constraints.where (boundary or box faces) "
                         "or constraints.subdomain (a subdomain name), not both")
    where = tbl.get("where", "boundary")
    if isinstance(where, str):
        if where != "boundary":
            raise _fail("constraints.where", where,
                        f"allowed: 'boundary' or a list of {NAMES_HINT} (e.g. ['xmin'])")
    elif isinstance(where, list):
        if not where or not all(isinstance(n, str) and n.strip() for n in where):
            raise _fail("constraints.where", where,
                        f"expected a non-empty list of {NAMES_HINT}")
        where = tuple(dict.fromkeys(where))
    else:
        raise _fail("constraints.where", where,
                    f"expected 'boundary' or a list of {NAMES_HINT}", "wrong type")
    subdomain = _string(tbl, "subdomain", w)
    default = "exact" if load.solution else "zero"
    value = tbl.get("value", default)
    if isinstance(value, str):
        if value not in ("exact", "zero"):
            raise _fail("constraints.value", value,
                        "allowed: 'exact', 'zero', [gx, gy, gz] or a table {name = [gx, gy, gz]}")
        if value == "exact" and not load.solution:
            raise SceneError("constraints.value: 'exact' needs a manufactured solution "
                             "(load.solution); use 'zero' or a vector instead")
    elif isinstance(value, list):
        value = _vector3(value, "constraints.value")
    elif isinstance(value, Mapping):
        if not isinstance(where, tuple):
            raise SceneError("constraints.value: a table of values per boundary name needs "
                             "constraints.where to be a list of boundary names")
        if not value:
            raise SceneError("constraints.value: empty table; give {name = [gx, gy, gz]} for "
                             f"names in constraints.where ({', '.join(where)})")
        items = []
        for name, vec in value.items():
            if name not in where:
                raise _fail(f"constraints.value.{name}", name,
                            f"names in constraints.where: {', '.join(where)}", "unknown name")
            items.append((name, _vector3(vec, f"constraints.value.{name}")))
        value = tuple(items)
    else:
        raise _fail("constraints.value", value,
                    "expected 'exact', 'zero', [gx, gy, gz] or a table {name = [gx, gy, gz]}",
                    "wrong type")
    return Constraints(layer=layer, where=where, subdomain=subdomain, value=value)


def _option_value(v, f):
    if isinstance(v, (bool, int, float, str)):
        if isinstance(v, float) and not math.isfinite(v):
            raise _fail(f, v, "expected a finite number")
        return v
    if isinstance(v, list) and all(isinstance(c, (bool, int, float, str)) for c in v):
        return tuple(v)
    raise _fail(f, v, "options must be numbers, booleans, strings or lists of them",
                "wrong type")


def _strategies() -> tuple:
    """The quadrature strategies the assembler offers (:data:`nlfem.core.quadrature.STRATEGIES`)."""
    return tuple(ASSEMBLY_STRATEGIES)


#: keys of ``[quadrature] options``: the fields of nlfem.Quadrature and of nlfem.Options
QUADRATURE_OPTIONS = ("outer_order", "directions", "radial_points", "dilatation", "threads",
                      "chunk", "group_size")


def _parse_quadrature(tbl: dict) -> QuadratureSpec:
    w = "quadrature"
    _no_extra(tbl, ("strategy", "options"), w)
    strategy = _string(tbl, "strategy", w, _strategies(), default="rays")
    opts = tbl.get("options", {})
    if not isinstance(opts, Mapping):
        raise _fail("quadrature.options", opts, "expected a table of keyword options",
                    "wrong type")
    reserved = {"strategy", "progress", "basis", "model"}
    for k in opts:
        if k in reserved:
            raise SceneError(f"quadrature.options.{k}: set by nlfem itself; not allowed "
                             "as an option")
        if k not in QUADRATURE_OPTIONS:
            raise SceneError(f"quadrature.options.{k}: unknown option; allowed: "
                             f"{', '.join(QUADRATURE_OPTIONS)}")
    items = tuple(sorted((k, _option_value(v, f"quadrature.options.{k}"))
                         for k, v in opts.items()))
    return QuadratureSpec(strategy=strategy, options=items)


def _parse_output(tbl: dict, stem: str) -> OutputSpec:
    w = "output"
    _no_extra(tbl, ("directory", "name", "formats", "summary"), w)
    directory = _string(tbl, "directory", w, default=".")
    name = _string(tbl, "name", w, default=stem)
    if not name or "/" in name or "\\" in name:
        raise _fail("output.name", name, "expected a plain file stem without '/'")
    formats = tbl.get("formats", ["vtu"])
    if isinstance(formats, str):
        formats = [formats]
    if (not isinstance(formats, list) or not formats
            or not all(isinstance(f, str) and f in FORMATS for f in formats)):
        raise _fail("output.formats", tbl.get("formats"),
                    f"expected a list from {', '.join(FORMATS)}")
    summary = tbl.get("summary", True)
    if not isinstance(summary, bool):
        raise _fail("output.summary", summary, "expected true or false", "wrong type")
    return OutputSpec(directory=directory, name=name, formats=tuple(dict.fromkeys(formats)),
                      summary=summary)


# --------------------------------------------------------------------------- entry points
def parse_scene(data: Mapping, base_dir=None, source=None) -> Scene:
    """Validate a scene given as a dict (the parsed TOML) and return a :class:`Scene`.

    Parameters
    ----------
    data
        The scene tables (see the module docstring).
    base_dir
        Folder that relative mesh file paths refer to (the scene file's folder).
    source
        The scene file, for the record.

    Raises
    ------
    SceneError
        For any missing or invalid field (the message names it).
    FileNotFoundError
        When ``mesh.file`` does not exist.
    """
    if not isinstance(data, Mapping):
        raise SceneError(f"scene: expected a table of tables, got {type(data).__name__}")
    if "loads" in data:
        raise SceneError("loads: unknown table; surface loads belong to the [load] table: write "
                         "[[load.traction]] or [[load.pressure]] (with on = and value =)")
    extra = [k for k in data if k not in TABLES]
    if extra:
        raise SceneError(f"{extra[0]}: unknown table or key; allowed: {', '.join(TABLES)}")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise _fail("title", title, "expected a string", "wrong type")
    base = Path(base_dir) if base_dir is not None else None
    stem = Path(source).stem if source is not None else "nlfem"
    mesh = _parse_mesh(_table(data, "mesh", "", required=True), base)
    materials = _parse_materials(_table(data, "materials", "", required=True))
    horizon = _parse_horizon(_table(data, "horizon", "", required=True))
    model = _parse_model(_table(data, "model", ""))
    load = _parse_load(_table(data, "load", ""))
    constraints = _parse_constraints(_table(data, "constraints", ""), load)
    quadrature = _parse_quadrature(_table(data, "quadrature", ""))
    solver_tbl = _table(data, "solver", "")
    _no_extra(solver_tbl, ("method",), "solver")
    solver = SolverSpec(method=_string(solver_tbl, "method", "solver",
                                       solver_methods(aliases=True), default="auto"))
    output = _parse_output(_table(data, "output", ""), stem)
    scene = Scene(mesh=mesh, materials=materials, horizon=horizon, model=model,
                  constraints=constraints, load=load, quadrature=quadrature, solver=solver,
                  output=output, title=title, source=Path(source) if source else None)
    if load.solution and not scene.homogeneous:
        raise SceneError(f"load.solution: the manufactured solution {load.solution!r} needs one "
                         "homogeneous material (all materials with equal lam, mu); "
                         "use load.body_force for heterogeneous scenes")
    return scene


def apply_overrides(data: dict, overrides) -> dict:
    """Apply ``KEY=VALUE`` overrides (dotted keys, TOML values) to a scene dict.

    ``"mesh.n=4"`` sets ``data["mesh"]["n"] = 4``; a value that is not valid
    TOML is taken as a string (``"mesh.generator=box"``).  Returns a new dict.
    """
    data = copy.deepcopy(dict(data))
    for item in overrides or ():
        if "=" not in item:
            raise SceneError(f"--set: expected KEY=VALUE (e.g. mesh.n=4), got {item!r}")
        key, text = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        if not key or not all(parts):
            raise SceneError(f"--set: bad key {key!r} in {item!r}")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        node = data
        for p in parts[:-1]:
            if p not in node or not isinstance(node[p], dict):
                node[p] = {}
            node = node[p]
        node[parts[-1]] = value
    return data


def read_scene_dict(path) -> dict:
    """Read a TOML scene file into a dict (syntax errors become :class:`SceneError`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene file not found: {path}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML ({err})") from None
    except UnicodeDecodeError as err:
        raise SceneError(f"{path}: not a UTF-8 text file ({err.reason})") from None


def load_scene(path, overrides=()) -> Scene:
    """Read, override (see :func:`apply_overrides`) and validate a TOML scene file."""
    path = Path(path)
    data = apply_overrides(read_scene_dict(path), overrides)
    return parse_scene(data, base_dir=path.parent, source=path)


def scene_to_dict(scene: Scene) -> dict:
    """A plain-dict view of a scene (for the JSON summary)."""
    c = scene.constraints
    return {
        "title": scene.title,
        "source": str(scene.source) if scene.source else None,
        "mesh": {"generator": scene.mesh.generator, "file": str(scene.mesh.file)
                 if scene.mesh.file else None, "element": scene.mesh.element,
                 **{k: list(v) if isinstance(v, tuple) else v for k, v in scene.mesh.params}},
        "materials": {m.name: {"lam": m.lam, "mu": m.mu} for m in scene.materials},
        "horizon": {"delta": scene.horizon.delta, "delta_over_h": scene.horizon.delta_over_h},
        "model": {"variant": scene.model.variant, "surface": scene.model.surface, "region": None if scene.model.region is None
                  else {scene.model.region[0]: list(scene.model.region[1])
                        if isinstance(scene.model.region[1], tuple) else scene.model.region[1]}},
        "constraints": {"layer": c.layer, "where": list(c.where) if isinstance(c.where, tuple)
                        else c.where, "subdomain": c.subdomain,
                        "value": dict(c.value) if (isinstance(c.value, tuple) and c.value
                                                   and isinstance(c.value[0], tuple))
                        else c.value},
        "load": {"solution": scene.load.solution, "body_force": None
                 if scene.load.body_force is None else list(scene.load.body_force),
                 **{kind: [{"on": list(s.on), "value": list(s.value) if isinstance(s.value, tuple)
                            else s.value} for s in getattr(scene.load, kind)]
                    for kind in SURFACE_LOADS}},
        "quadrature": {"strategy": scene.quadrature.strategy,
                       "options": dict(scene.quadrature.options)},
        "solver": {"method": scene.solver.method},
    }
