"""The registries of what :func:`nlfem.assemble` composes with the LPS form.

* interface variants (``Interface(Γ, name)``): :func:`register_variant`, :func:`variants`,
  :func:`variant_form`; :func:`interface_form` / :func:`interface_system` are the one route
  from an :class:`nlfem.Interface` to its registered form, for the serial, spliced and
  distributed assemblies;
* free-surface models (``surface=name``): :func:`register_surface`, :func:`surfaces`,
  :func:`surface_form`, :func:`surface_weights` (the ray weights a model sets in the one
  ray pass);
* the region handler (``region=R``, local–nonlocal coupling): :func:`register_region`.

The built-in models register themselves when their packages are imported
(:mod:`nlfem.interface`, :mod:`nlfem.interface.corrected`, :mod:`nlfem.surface`,
:mod:`nlfem.coupling`; ``import nlfem`` imports them all).
"""
from __future__ import annotations

from .model import LPS
from .options import Interface, Surface
from .quadrature import Quadrature
from .rayweights import PairWeights

__all__ = ["register_variant", "register_surface", "register_region", "variants", "surfaces",
           "variant_form", "surface_form", "interface_form", "interface_system", "surface_weights", "matrix_builder"]

#: extra forms that ``Interface(geometry, variant=name)`` adds; :mod:`nlfem.interface` registers its own
_VARIANT_FORMS: dict = {}
#: variants whose form reads the assembled LPS matrix (``form(..., K=K)``) instead of assembling rows again
_REUSES_MATRIX: set = set()
#: variants that also build ``K + form`` in one matrix (``register_variant(..., system=)``)
_VARIANT_SYSTEMS: dict = {}
#: variants whose ``system`` builds the whole matrix itself (no ray pass of assemble)
_BUILDS_MATRIX: set = set()
#: free-surface models for ``assemble(..., surface=name)``; :mod:`nlfem.surface` registers its own
_SURFACE_FORMS: dict = {}
#: the ray weights of a surface model, set in the one ray pass (``register_surface(ray_weights=)``)
_SURFACE_WEIGHTS: dict = {}


def register_variant(name: str, form, reuses_matrix: bool = False, system=None,
                     replace: bool = False, builds_matrix: bool = False) -> None:
    """Let ``assemble(..., interface=Interface(geometry, name))`` add ``form(basis, model,
    geometry, variant=name, halfwidth=band_halfwidth, quadrature=Quadrature)`` (a sparse
    matrix) to the LPS form.  ``reuses_matrix``: the form also takes ``K=`` (the LPS matrix
    just assembled, at least its rows near Γ) so that nothing is assembled twice.
    ``system``: optionally ``system(basis, model, geometry, K, K_local, local_rows=mask,
    variant=name, halfwidth=band_halfwidth, quadrature=Quadrature, overwrite_k=bool)``
    returning ``K + form``
    itself (rows ``local_rows`` from ``K_local``: the splice coupling), built without the
    separate matrix; :func:`add_models` and the splice use it when given.  A name that is
    registered already is refused unless ``replace=True``.  ``builds_matrix``: ``system``
    builds the whole matrix itself (called with ``K=None`` and the surface model as
    ``surface=``, ``options=``), so :func:`nlfem.assemble` runs no ray pass of its own."""
    _refuse_overwrite("interface variant", name, _VARIANT_FORMS, replace)
    if builds_matrix and system is None:
        raise ValueError("builds_matrix=True needs the system= that builds the matrix")
    if builds_matrix:
        _BUILDS_MATRIX.add(str(name))
    else:
        _BUILDS_MATRIX.discard(str(name))
    _VARIANT_FORMS[str(name)] = form
    if reuses_matrix:
        _REUSES_MATRIX.add(str(name))
    else:
        _REUSES_MATRIX.discard(str(name))
    if system is not None:
        _VARIANT_SYSTEMS[str(name)] = system
    else:
        _VARIANT_SYSTEMS.pop(str(name), None)


def register_surface(name: str, form, ray_weights=None, replace: bool = False) -> None:
    """Let ``assemble(..., surface=name)`` (or ``Surface(name, ...)``) call ``form(basis, model,
    surface, K=K, quadrature=Quadrature, options=Options)``; it returns the final CSR matrix
    built from the LPS matrix ``K`` (assembled once, by :func:`assemble`).  With an
    interface it also gets ``interface=Interface``.  Optional keywords a form may take
    (by name, or through ``**kwargs``): ``rows=`` (scalar dofs whose rows belong to the
    nonlocal model; the other rows must be returned as they are), ``K_local=`` (the local
    stiffness with the same λ, μ, already assembled) and ``elements=`` (the outer elements
    those rows need).  ``assemble(..., surface=name, region=R)`` calls the form on the
    spliced matrix with ``rows=`` its nonlocal rows and, where the form takes them, its
    local stiffness and outer elements (:func:`nlfem.coupling.splice.splice_surface`); a
    form without ``rows=`` is refused there.

    ``ray_weights``: optionally ``ray_weights(basis, model, surface, interface=Interface |
    None, quadrature=Quadrature)`` returning a :class:`nlfem.core.rayweights.PairWeights`
    (or None): the factors the model puts on the ray weights of the cut balls.
    :func:`assemble` then sets them in its one ray pass and calls ``form(...,
    weighted=True)`` with that matrix, so that the form does not weight the rays again.
    A name that is registered already is refused unless ``replace=True``."""
    if str(name) == "none":
        raise ValueError("surface 'none' is the plain model and cannot be registered")
    _refuse_overwrite("surface model", name, _SURFACE_FORMS, replace)
    _SURFACE_FORMS[str(name)] = form
    if ray_weights is not None:
        _SURFACE_WEIGHTS[str(name)] = ray_weights
    else:
        _SURFACE_WEIGHTS.pop(str(name), None)


def _refuse_overwrite(kind: str, name, table: dict, replace: bool) -> None:
    """ValueError when ``name`` is in ``table`` with another object and ``replace`` is False."""
    if not replace and str(name) in table:
        raise ValueError(f"{kind} {str(name)!r} is registered already; pass replace=True to "
                         "replace it")


def surfaces() -> tuple:
    """The surface models :func:`assemble` accepts (``"none"`` first)."""
    return ("none",) + tuple(_SURFACE_FORMS)


def surface_form(name: str):
    """The registered form of surface model ``name``; ValueError naming the choices."""
    try:
        return _SURFACE_FORMS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown surface model {name!r}; allowed: {', '.join(surfaces())}") from None


_REGION_HANDLER: list = [None]


def register_region(handler, replace: bool = False) -> None:
    """Let ``assemble(..., region=R)`` call ``handler(basis, model, R, quadrature=Quadrature,
    interface=Interface | None, surface=Surface | None, options=Options)``.  There is one
    handler; a second one is refused unless ``replace=True`` (or it is the same one)."""
    if _REGION_HANDLER[0] is not None and _REGION_HANDLER[0] is not handler and not replace:
        raise ValueError("a region handler is registered already "
                         f"({getattr(_REGION_HANDLER[0], '__qualname__', _REGION_HANDLER[0])}); "
                         "pass replace=True to replace it")
    _REGION_HANDLER[0] = handler


def variants() -> tuple:
    """The variant names :func:`assemble` accepts (``"plain"`` first)."""
    return ("plain",) + tuple(_VARIANT_FORMS)


def variant_form(variant: str):
    """The registered form of ``variant`` (None for ``"plain"``); ValueError naming the choices."""
    if variant == "plain":
        return None
    try:
        return _VARIANT_FORMS[variant]
    except (KeyError, TypeError):
        raise ValueError(f"unknown variant {variant!r}; allowed: {', '.join(variants())}") from None


def matrix_builder(variant: str):
    """The ``system`` of a variant registered with ``builds_matrix=True``, else None."""
    return _VARIANT_SYSTEMS.get(variant) if variant in _BUILDS_MATRIX else None


def interface_system(basis, model, interface: Interface, quadrature, K, K_local=None,
                     local_rows=None, overwrite: bool = False):
    """``K`` plus the variant's form as one matrix, or None when the variant registered no
    ``system`` (then ``K + interface_form(...)``).  ``local_rows``: vector-dof mask of the
    rows taken from ``K_local`` instead (the splice coupling).  ``overwrite``: the
    caller hands ``K`` over (its memory may become the result's; K is not used again)."""
    system = _VARIANT_SYSTEMS.get(interface.variant)
    if system is None:
        return None
    return system(basis, model, interface.geometry, K, K_local, local_rows=local_rows,
                  variant=interface.variant, halfwidth=interface.band_halfwidth,
                  quadrature=quadrature, overwrite_k=bool(overwrite))


def interface_form(basis, model, interface: Interface, quadrature, K=None, K_local=None):
    """The extra matrix of ``interface.variant`` (None for ``"plain"``), from the registry.

    One route for every caller (:func:`assemble`, the coupling splice, the distributed
    assembly): ``K`` is the LPS matrix already assembled and ``K_local`` the local
    stiffness when the caller has it, handed to the variants that reuse them
    (``register_variant(..., reuses_matrix=True)``; nothing assembled twice).
    """
    form = variant_form(interface.variant)
    if form is None:
        return None
    kw = dict(variant=interface.variant, halfwidth=interface.band_halfwidth, quadrature=quadrature)
    if interface.variant in _REUSES_MATRIX and K is not None:
        kw["K"] = K
    if interface.variant in _REUSES_MATRIX and K_local is not None:
        kw["K_local"] = K_local
    return form(basis, model, interface.geometry, **kw)


def surface_weights(basis, model: LPS, surface: Surface | None, interface: Interface | None,
                    quadrature: Quadrature) -> PairWeights | None:
    """The ray weights the surface model sets in the one ray pass (None: it sets none)."""
    if surface is None or quadrature.strategy != "rays":
        return None
    hook = _SURFACE_WEIGHTS.get(surface.variant)
    return None if hook is None else hook(basis, model, surface, interface=interface,
                                          quadrature=quadrature)
