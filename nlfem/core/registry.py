"""The extension points of :func:`nlfem.assemble` and :func:`nlfem.solve.solve`: one
protocol object per kind, one :func:`register`.

Each kind is a frozen dataclass that *declares* what the model can do; the assembly, the
coupling splice and the distributed assembly read the declaration (nothing is probed):

* :class:`InterfaceVariant` – ``Interface(Γ, name)``: a form added to the LPS matrix,
  or a ``system`` that builds ``K + form`` (or the whole matrix) itself;
* :class:`SurfaceModel` – ``surface=name``: a form that rebuilds the rows near the free
  boundary from the assembled matrix, optionally with ray weights set in the one ray pass;
* :class:`RegionKind` – ``region=R``: the handler of the regions it accepts (the
  local–nonlocal splice of :mod:`nlfem.coupling` is the built-in one);
* :class:`SolverStrategy` – ``solve(..., method=name)``: a solver of the condensed system.

``register(obj)`` adds one (a name that is taken is refused unless ``replace=True``);
the built-in models are registered the same way, when their packages are imported
(:mod:`nlfem.interface`, :mod:`nlfem.interface.corrected`, :mod:`nlfem.surface`,
:mod:`nlfem.coupling`, :mod:`nlfem.solvers`; ``import nlfem`` imports them all).  A model
used where it declares it cannot work (``region=``, MPI ranks) is refused in one line.
Release 0.2's :func:`register_variant`, :func:`register_surface`, :func:`register_region`
and ``nlfem.solvers.register(name)`` still work and warn.  How to write one: docs/extending.md.
"""
from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass
from typing import Callable

from .model import LPS
from .options import Interface, Surface
from .quadrature import Quadrature
from .rayweights import PairWeights

__all__ = ["InterfaceVariant", "SurfaceModel", "RegionKind", "SolverStrategy", "register",
           "unregister",
           "interface_variant", "surface_model", "region_kind", "solver_strategy",
           "solver_names", "refuse", "check_region", "register_variant", "register_surface",
           "register_region",
           "variants", "surfaces", "variant_form", "surface_form", "interface_form",
           "interface_system", "surface_weights", "matrix_builder"]


# --------------------------------------------------------------------------- the protocol
def _check_name(kind: str, name) -> None:
    if not isinstance(name, str) or not name or name != name.strip() or " " in name:
        raise ValueError(f"{kind} names must be non-empty strings without spaces, got {name!r}")


def _check_callable(kind: str, name: str, field: str, fn, optional: bool = True) -> None:
    if (fn is not None or not optional) and not callable(fn):
        raise ValueError(f"{kind} {name!r}: {field} must be callable, got {type(fn).__name__}")


@dataclass(frozen=True)
class InterfaceVariant:
    """An interface model for ``Interface(Γ, name)``.

    ``form(basis, model, geometry, *, variant, halfwidth, quadrature, ...)`` returns the
    sparse matrix added to the LPS matrix ``K``; it also gets ``K=`` (the LPS matrix just
    assembled) when ``reuses_matrix``, ``K_local=`` (the local stiffness with the same λ, μ)
    when ``needs_local_stiffness``, and on MPI ranks ``elements=`` (``on_ranks="elements"``:
    the form is a sum over outer elements, each rank passes its own) or ``rows=`` with
    ``K=`` those rows (``on_ranks="rows"``: it rebuilds rows from the assembled ones, each
    rank its own; ``replaced_nodes(basis, model, geometry)`` names the scalar dofs it may
    rebuild, None: any).  ``on_ranks=None``: refused by :mod:`nlfem.distributed`.

    ``system(basis, model, geometry, K, K_local, *, local_rows, variant, halfwidth,
    quadrature, overwrite_k)``, optional, returns ``K + form`` as one matrix (rows
    ``local_rows`` taken from ``K_local``: the splice of ``region=``).  ``builds_matrix``:
    the system builds the whole matrix itself (called with ``K=None``, ``surface=``,
    ``options=``), so :func:`nlfem.assemble` runs no ray pass.  ``in_region=False``:
    refused with ``region=``.  A variant with neither form nor system adds nothing (the
    plain model).
    """

    name: str
    form: Callable | None = None
    system: Callable | None = None
    reuses_matrix: bool = False
    needs_local_stiffness: bool = False
    builds_matrix: bool = False
    on_ranks: str | None = None
    replaced_nodes: Callable | None = None
    in_region: bool = True

    kind = "interface variant"

    def __post_init__(self):
        _check_name(self.kind, self.name)
        for f in ("form", "system", "replaced_nodes"):
            _check_callable(self.kind, self.name, f, getattr(self, f))
        if self.builds_matrix and self.system is None:
            raise ValueError(f"{self.kind} {self.name!r}: builds_matrix=True needs the system= "
                             "that builds the matrix")
        if self.on_ranks not in (None, "elements", "rows"):
            raise ValueError(f"{self.kind} {self.name!r}: on_ranks must be None, 'elements' or "
                             f"'rows', got {self.on_ranks!r}")
        if self.on_ranks == "rows" and not (self.form is not None and self.reuses_matrix):
            raise ValueError(f"{self.kind} {self.name!r}: on_ranks='rows' needs a form that "
                             "reuses the assembled matrix (reuses_matrix=True)")
        if self.on_ranks is not None and self.builds_matrix:
            raise ValueError(f"{self.kind} {self.name!r}: a variant that builds the whole "
                             "matrix (builds_matrix=True) cannot declare on_ranks")


@dataclass(frozen=True)
class SurfaceModel:
    """A free-surface model for ``surface=name`` (or ``Surface(name, ...)``).

    ``form(basis, model, surface, *, K, quadrature, options, ...)`` returns the final CSR
    matrix built from the assembled LPS matrix ``K``; with an interface it also gets
    ``interface=``, and ``weighted=`` when its ray weights were set.  ``takes_rows``: the
    form takes ``rows=`` (scalar dofs whose rows it rebuilds; the other rows are returned as
    they are), which ``region=`` and MPI ranks need; ``takes_local_stiffness``: it takes
    ``K_local=`` (the local stiffness, already assembled there); ``takes_elements``: it
    takes ``elements=`` (the outer elements those rows need).  ``in_region`` / ``on_ranks``
    (default: ``takes_rows``): whether it works inside a ``region=`` coupling / on the
    ranks of :mod:`nlfem.distributed`.  ``symmetric``: its matrix is symmetric when ``K``
    is (the distributed solve may use CG).

    ``ray_weights(basis, model, surface, *, interface, quadrature)``, optional, returns the
    :class:`nlfem.core.rayweights.PairWeights` the model puts on the ray weights of the
    cut balls (or None); :func:`nlfem.assemble` sets them in its one ray pass and calls
    ``form(..., weighted=...)`` on that matrix.
    """

    name: str
    form: Callable
    ray_weights: Callable | None = None
    takes_rows: bool = False
    takes_local_stiffness: bool = False
    takes_elements: bool = False
    in_region: bool | None = None
    on_ranks: bool | None = None
    symmetric: bool = False

    kind = "surface model"

    def __post_init__(self):
        _check_name(self.kind, self.name)
        if self.name == "none":
            raise ValueError("surface 'none' is the plain model and cannot be registered")
        _check_callable(self.kind, self.name, "form", self.form, optional=False)
        _check_callable(self.kind, self.name, "ray_weights", self.ray_weights)
        for f in ("in_region", "on_ranks"):
            v = getattr(self, f)
            if v is None:
                object.__setattr__(self, f, bool(self.takes_rows))
            elif v and not self.takes_rows:
                raise ValueError(f"{self.kind} {self.name!r}: {f}=True needs a form that "
                                 "takes rows= (takes_rows=True)")


@dataclass(frozen=True)
class RegionKind:
    """A handler of ``assemble(..., region=R)``.

    ``handler(basis, model, R, *, quadrature, interface, surface, options)`` returns the
    matrix.  ``accepts(R) -> bool`` says which regions it handles (None: every region);
    the kinds registered last are asked first, so a user's kind may take some regions
    and leave the rest to the splice of :mod:`nlfem.coupling`.  ``takes_interface`` /
    ``takes_surface``: it composes with an interface variant / a surface model (else
    refused).  ``on_ranks``: :func:`nlfem.distributed.assemble` computes this kind's
    matrix with its own splice, each rank its rows (only the splice coupling's matrix);
    False: refused there.
    """

    name: str
    handler: Callable
    accepts: Callable | None = None
    takes_interface: bool = True
    takes_surface: bool = True
    on_ranks: bool = False

    kind = "region kind"

    def __post_init__(self):
        _check_name(self.kind, self.name)
        _check_callable(self.kind, self.name, "handler", self.handler, optional=False)
        _check_callable(self.kind, self.name, "accepts", self.accepts)


@dataclass(frozen=True)
class SolverStrategy:
    """A solver strategy for ``nlfem.solve.solve(..., method=name)`` and ``[solver] method``.

    ``run(problem, options) -> (u_free, info)`` solves the condensed
    :class:`nlfem.solvers.Problem` with :class:`nlfem.solvers.SolverOptions`.  ``aliases``:
    further names.  ``symmetric_only``: it needs a symmetric ``A`` (refused otherwise);
    ``operators``: it takes ``A`` as a ``LinearOperator`` (False: it needs the assembled
    matrix).  Solver strategies are serial (the ranks of :mod:`nlfem.distributed` solve
    with PETSc).
    """

    name: str
    run: Callable
    aliases: tuple = ()
    symmetric_only: bool = False
    operators: bool = True

    kind = "solver method"

    def __post_init__(self):
        object.__setattr__(self, "aliases", tuple(self.aliases))
        names = (self.name, *self.aliases)
        for nm in names:
            _check_name(self.kind, nm)
        if len(set(names)) != len(names):
            raise ValueError(f"{self.kind} {self.name!r}: repeated name in {names}")
        if not callable(self.run):
            raise ValueError(f"solver strategy {self.name!r} must be callable, got "
                             f"{type(self.run).__name__}")


# --------------------------------------------------------------------------- the tables
#: interface variants by name (:class:`InterfaceVariant`; ``"plain"`` adds nothing)
_VARIANT_FORMS: dict = {}
#: surface models by name (:class:`SurfaceModel`)
_SURFACE_FORMS: dict = {}
#: region kinds (:class:`RegionKind`), asked last registered first
_REGION_HANDLER: list = []
#: solver strategies by name (:class:`SolverStrategy`) and their aliases
_SOLVERS: dict = {}
_SOLVER_ALIASES: dict = {}


def register(obj, fn=None, *, aliases=(), replace: bool = False):
    """Register an :class:`InterfaceVariant`, :class:`SurfaceModel`, :class:`RegionKind` or
    :class:`SolverStrategy`; returns ``obj``.

    A name that is registered already (a solver name or alias) is refused unless
    ``replace=True`` (the very same object again is fine).  Release 0.2's solver decorator,
    ``register("name", fn, aliases=...)`` or ``@register("name")``, still works and warns.
    """
    if isinstance(obj, str):                                       # release 0.2: solvers
        return _register_solver_02(obj, fn, aliases, replace)
    if fn is not None or aliases:
        raise ValueError("register(obj) takes one protocol object (aliases= belong to "
                         "SolverStrategy)")
    if isinstance(obj, InterfaceVariant):
        _put(obj, _VARIANT_FORMS, replace)
    elif isinstance(obj, SurfaceModel):
        _put(obj, _SURFACE_FORMS, replace)
    elif isinstance(obj, RegionKind):
        same = [k for k in _REGION_HANDLER if k.name == obj.name]
        if same and same[0] is not obj and not replace:
            raise ValueError(f"region kind {obj.name!r} is registered already; pass "
                             "replace=True to replace it")
        if not same or same[0] is not obj:
            _REGION_HANDLER[:] = [k for k in _REGION_HANDLER if k.name != obj.name] + [obj]
    elif isinstance(obj, SolverStrategy):
        names = (obj.name, *obj.aliases)
        if not replace:
            for nm in names:
                if (nm in _SOLVERS and _SOLVERS[nm] is not obj) or \
                        (nm in _SOLVER_ALIASES and _SOLVERS.get(_SOLVER_ALIASES[nm]) is not obj):
                    raise ValueError(f"solver method {nm!r} is already registered; pass "
                                     "replace=True to replace it")
        for nm in names:
            _drop_solver(nm)
        _SOLVERS[obj.name] = obj
        for al in obj.aliases:
            _SOLVER_ALIASES[al] = obj.name
    else:
        raise ValueError("register() takes an InterfaceVariant, SurfaceModel, RegionKind or "
                         f"SolverStrategy, got {type(obj).__name__}")
    return obj


def _put(obj, table: dict, replace: bool) -> None:
    old = table.get(obj.name)
    if old is not None and old is not obj and not replace:
        raise ValueError(f"{obj.kind} {obj.name!r} is registered already; pass replace=True "
                         "to replace it")
    table[obj.name] = obj


def _drop_solver(name) -> None:
    """Remove ``name`` as a solver strategy (with its aliases) or as an alias."""
    _SOLVER_ALIASES.pop(name, None)
    if _SOLVERS.pop(name, None) is not None:
        for al in [a for a, target in _SOLVER_ALIASES.items() if target == name]:
            del _SOLVER_ALIASES[al]


def unregister(name: str, kind: type | None = None) -> None:
    """Remove the registered model ``name`` of ``kind`` (one of the four protocol classes;
    default :class:`SolverStrategy`, as ``nlfem.solvers.unregister(name)``: the strategy
    with its aliases, or the alias ``name``).  ValueError when it is not registered."""
    kind = SolverStrategy if kind is None else kind
    if kind is SolverStrategy:
        if name not in _SOLVERS and name not in _SOLVER_ALIASES:
            raise ValueError(f"solver method {name!r} is not registered")
        _drop_solver(name)
        return
    if kind is RegionKind:
        if not any(k.name == name for k in _REGION_HANDLER):
            raise ValueError(f"region kind {name!r} is not registered")
        _REGION_HANDLER[:] = [k for k in _REGION_HANDLER if k.name != name]
        return
    table = {InterfaceVariant: _VARIANT_FORMS, SurfaceModel: _SURFACE_FORMS}.get(kind)
    if table is None:
        raise ValueError("unregister: kind must be InterfaceVariant, SurfaceModel, RegionKind "
                         f"or SolverStrategy, got {kind!r}")
    if name not in table:
        raise ValueError(f"{kind.kind} {name!r} is not registered")
    del table[name]


def refuse(obj, capability: str, what: str) -> None:
    """ValueError naming ``obj`` unless it declares ``capability`` (a true field): "surface
    model 'exact' cannot be combined with region= (it declares in_region=False)"."""
    value = getattr(obj, capability)
    if not value:
        raise ValueError(f"{obj.kind} {obj.name!r} cannot {what} (it declares "
                         f"{capability}={value!r})")


def check_region(kind, variant=None, surface=None) -> None:
    """ValueError unless the region kind, the interface variant and the surface model (the
    registry's objects; None: not used, or no kind to check) declare that they work
    together in a region."""
    if variant is not None and variant.name != "plain":
        if kind is not None:
            refuse(kind, "takes_interface", "take an interface variant")
        refuse(variant, "in_region", "be used inside a region= coupling")
    if surface is not None:
        if kind is not None:
            refuse(kind, "takes_surface", "take a surface model")
        if not surface.takes_rows:
            raise ValueError(f"surface model {surface.name!r} takes no rows= (the rows it "
                             "rebuilds), so it cannot be combined with region=")
        refuse(surface, "in_region", "be combined with region=")


# --------------------------------------------------------------------------- look-ups
def interface_variant(name: str) -> InterfaceVariant:
    """The registered :class:`InterfaceVariant` ``name``; ValueError naming the choices."""
    try:
        return _VARIANT_FORMS[name]
    except (KeyError, TypeError):
        if name == "plain":
            return _PLAIN
        raise ValueError(f"unknown variant {name!r}; allowed: {', '.join(variants())}") from None


def surface_model(name: str) -> SurfaceModel:
    """The registered :class:`SurfaceModel` ``name``; ValueError naming the choices."""
    try:
        return _SURFACE_FORMS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown surface model {name!r}; allowed: {', '.join(surfaces())}") \
            from None


def region_kind(region) -> RegionKind:
    """The :class:`RegionKind` that handles ``region`` (the last registered that accepts it)."""
    if not _REGION_HANDLER:
        raise ValueError("region= needs the coupling layer (import nlfem.coupling)")
    for k in reversed(_REGION_HANDLER):
        if k.accepts is None or k.accepts(region):
            return k
    raise ValueError(f"no region kind accepts region={type(region).__name__}; registered: "
                     f"{', '.join(k.name for k in _REGION_HANDLER)}")


def solver_strategy(name: str) -> SolverStrategy:
    """The registered :class:`SolverStrategy` of a method name or alias; ValueError naming
    the choices."""
    canon = _SOLVER_ALIASES.get(name, name) if isinstance(name, str) else None
    if canon not in _SOLVERS:
        raise ValueError(f"unknown solver method {name!r}; allowed: "
                         f"{', '.join(solver_names(aliases=True))}")
    return _SOLVERS[canon]


def solver_names(aliases: bool = False) -> tuple:
    """The registered solver method names in registration order (then the aliases, if asked)."""
    return tuple(_SOLVERS) + (tuple(_SOLVER_ALIASES) if aliases else ())


def variants() -> tuple:
    """The variant names :func:`assemble` accepts (``"plain"`` first)."""
    return ("plain",) + tuple(n for n in _VARIANT_FORMS if n != "plain")


def surfaces() -> tuple:
    """The surface models :func:`assemble` accepts (``"none"`` first)."""
    return ("none",) + tuple(_SURFACE_FORMS)


def variant_form(variant: str):
    """The form of ``variant`` (None for ``"plain"``); ValueError naming the choices."""
    return interface_variant(variant).form if variant != "plain" else None


def surface_form(name: str):
    """The form of surface model ``name``; ValueError naming the choices."""
    return surface_model(name).form


def matrix_builder(variant: str):
    """The ``system`` of a variant that builds the whole matrix (``builds_matrix``), else None."""
    v = _VARIANT_FORMS.get(variant)
    return v.system if v is not None and v.builds_matrix else None


def interface_system(basis, model, interface: Interface, quadrature, K, K_local=None,
                     local_rows=None, overwrite: bool = False):
    """``K`` plus the variant's form as one matrix, or None when the variant has no
    ``system`` (then ``K + interface_form(...)``).  ``local_rows``: vector-dof mask of the
    rows taken from ``K_local`` instead (the splice coupling).  ``overwrite``: the
    caller hands ``K`` over (its memory may become the result's; K is not used again)."""
    v = _VARIANT_FORMS.get(interface.variant)
    if v is None or v.system is None:
        return None
    return v.system(basis, model, interface.geometry, K, K_local, local_rows=local_rows,
                    variant=interface.variant, halfwidth=interface.band_halfwidth,
                    quadrature=quadrature, overwrite_k=bool(overwrite))


def interface_form(basis, model, interface: Interface, quadrature, K=None, K_local=None):
    """The extra matrix of ``interface.variant`` (None for ``"plain"`` or no form).

    One route for every caller (:func:`assemble`, the coupling splice, the distributed
    assembly): ``K`` (the LPS matrix already assembled) and ``K_local`` (the local
    stiffness) are handed to the variants that declare they reuse them
    (``reuses_matrix``, ``needs_local_stiffness``; nothing assembled twice).
    """
    v = interface_variant(interface.variant)
    if v.form is None:
        return None
    kw = dict(variant=interface.variant, halfwidth=interface.band_halfwidth, quadrature=quadrature)
    if v.reuses_matrix and K is not None:
        kw["K"] = K
    if v.needs_local_stiffness and K_local is not None:
        kw["K_local"] = K_local
    return v.form(basis, model, interface.geometry, **kw)


def surface_weights(basis, model: LPS, surface: Surface | None, interface: Interface | None,
                    quadrature: Quadrature) -> PairWeights | None:
    """The ray weights the surface model sets in the one ray pass (None: it sets none)."""
    if surface is None or quadrature.strategy != "rays":
        return None
    hook = surface_model(surface.variant).ray_weights
    return None if hook is None else hook(basis, model, surface, interface=interface,
                                          quadrature=quadrature)


#: the plain model (what ``"plain"`` means before :mod:`nlfem.interface` registers it)
_PLAIN = InterfaceVariant("plain", on_ranks="elements")


# --------------------------------------------------------------------------- release 0.2
def _deprecated(old: str, new: str, stacklevel: int = 3) -> None:
    warnings.warn(f"{old} is deprecated; use {new} (nlfem 0.3, docs/extending.md)",
                  DeprecationWarning, stacklevel=stacklevel)


def _accepts(fn, name: str) -> bool:
    """Whether ``fn`` takes the keyword ``name`` (by name or through ``**kwargs``): how a
    0.2 registration's capabilities are read, once, when it is registered."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.kind is p.VAR_KEYWORD
               or (p.name == name and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))
               for p in params)


def _declared(fn, name: str) -> bool:
    """Whether ``fn`` names the parameter ``name`` itself (not through ``**kwargs``)."""
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def register_variant(name: str, form, reuses_matrix: bool = False, system=None,
                     replace: bool = False, builds_matrix: bool = False) -> None:
    """Release 0.2: ``register(InterfaceVariant(name, form, ...))``, with a DeprecationWarning.

    The capabilities 0.2 read from the form's signature are read here, once: ``K_local=``
    (``needs_local_stiffness``), ``elements=`` or ``rows=`` with ``K=`` (``on_ranks``)."""
    _deprecated("register_variant(name, form, ...)",
                "nlfem.register(nlfem.InterfaceVariant(name, form, reuses_matrix=..., "
                "system=..., on_ranks=...))")
    if builds_matrix and system is None:
        raise ValueError("builds_matrix=True needs the system= that builds the matrix")
    on_ranks = None
    if form is not None and not builds_matrix:
        if _declared(form, "rows") and _declared(form, "K") and reuses_matrix:
            on_ranks = "rows"
        elif _declared(form, "elements"):
            on_ranks = "elements"
    register(InterfaceVariant(str(name), form=form, system=system,
                              reuses_matrix=bool(reuses_matrix),
                              needs_local_stiffness=bool(reuses_matrix)
                              and _accepts(form, "K_local"),
                              builds_matrix=bool(builds_matrix), on_ranks=on_ranks,
                              in_region=not builds_matrix),
             replace=replace)


def register_surface(name: str, form, ray_weights=None, replace: bool = False) -> None:
    """Release 0.2: ``register(SurfaceModel(name, form, ray_weights=...))``, with a
    DeprecationWarning.  The keywords 0.2 probed on each call (``rows=``, ``K_local=``,
    ``elements=``, by name or through ``**kwargs``) are read here, once."""
    _deprecated("register_surface(name, form, ...)",
                "nlfem.register(nlfem.SurfaceModel(name, form, ray_weights=..., "
                "takes_rows=...))")
    if str(name) == "none":
        raise ValueError("surface 'none' is the plain model and cannot be registered")
    register(SurfaceModel(str(name), form, ray_weights=ray_weights,
                          takes_rows=_accepts(form, "rows"),
                          takes_local_stiffness=_accepts(form, "K_local"),
                          takes_elements=_accepts(form, "elements")),
             replace=replace)


def register_region(handler, replace: bool = False) -> None:
    """Release 0.2: ``register(RegionKind(name, handler, ...))``, with a DeprecationWarning.

    0.2 had one handler, for every region: ``handler`` replaces the splice (as the region
    kind ``"splice"``; a second, other handler is refused unless ``replace=True``)."""
    _deprecated("register_region(handler)",
                "nlfem.register(nlfem.RegionKind(name, handler, accepts=...))")
    if isinstance(handler, RegionKind):
        register(handler, replace=replace)
        return
    current = next((k for k in _REGION_HANDLER if k.name == "splice"), None)
    if current is not None and current.handler is handler:
        return
    if current is not None and not replace:
        raise ValueError("a region handler is registered already "
                         f"({getattr(current.handler, '__qualname__', current.handler)}); "
                         "pass replace=True to replace it")
    register(RegionKind("splice", handler), replace=True)


def _register_solver_02(name, fn, aliases, replace):
    """``nlfem.solvers.register(name, fn, aliases=...)`` / ``@register(name)`` of release 0.2."""
    _deprecated(f"nlfem.solvers.register({name!r}, fn)",
                "nlfem.register(nlfem.SolverStrategy(name, fn, aliases=...))", stacklevel=4)
    names = (name, *aliases)
    for nm in names:
        _check_name("solver method", nm)

    def deco(func):
        register(SolverStrategy(name, func, aliases=tuple(aliases)), replace=replace)
        return func

    return deco if fn is None else deco(fn)
