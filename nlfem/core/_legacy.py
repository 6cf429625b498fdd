"""Release 0.1's flat keywords of :func:`nlfem.assemble`, mapped onto the 0.2 objects.

Internal: :func:`nlfem.assemble`, the distributed assembly and the scene layer (its
``[quadrature] options`` table) read the flat keywords through :func:`legacy_arguments`
and warn with :func:`warn_legacy`.
"""
from __future__ import annotations

import warnings

from .options import Interface, Options, as_interface, as_options
from .quadrature import Quadrature, quadrature_of

__all__ = ["legacy_arguments", "warn_legacy"]

#: assemble's keywords of release 0.1 and the object that now carries each
_LEGACY = {"strategy": "quadrature", "outer_order": "quadrature", "directions": "quadrature",
           "radial_points": "quadrature", "threads": "options", "progress": "options",
           "chunk": "options", "group_size": "options", "variant": "interface",
           "band_halfwidth": "interface"}


def legacy_arguments(kw: dict, quadrature=None, interface=None, options=None):
    """``(Quadrature, Interface | None, Options)`` from release 0.1's flat keywords.

    ``kw`` holds any of ``strategy, outer_order, directions, radial_points`` (→
    :class:`Quadrature`), ``threads, progress, chunk, group_size`` (→ :class:`Options`)
    and ``variant, band_halfwidth`` (→ :class:`Interface` with ``interface`` as its
    geometry).  Mixing a flat keyword with the object that now carries it is an error.
    The scene layer uses this for its ``[quadrature] options`` table.
    """
    unknown = sorted(set(kw) - set(_LEGACY))
    if unknown:
        raise TypeError(f"assemble() got an unexpected keyword argument {unknown[0]!r}")
    groups = {g: {k: v for k, v in kw.items() if _LEGACY[k] == g} for g in set(_LEGACY.values())}
    q, i, o = groups["quadrature"], groups["interface"], groups["options"]
    if q:
        if quadrature is not None and not isinstance(quadrature, str):
            raise ValueError(f"pass {', '.join(sorted(q))} inside quadrature=Quadrature(...), "
                             "not beside it")
        if isinstance(quadrature, str):
            q.setdefault("strategy", quadrature)
        quadrature = Quadrature(**q)
    quadrature = quadrature_of(quadrature)
    if o:
        if options is not None:
            raise ValueError(f"pass {', '.join(sorted(o))} inside options=Options(...), not beside it")
        options = Options(**o)
    options = as_options(options)
    if i:
        if isinstance(interface, Interface):
            raise ValueError(f"pass {', '.join(sorted(i))} inside interface=Interface(...), "
                             "not beside it")
        interface = Interface(interface, i.get("variant", "plain"), i.get("band_halfwidth"))
    return quadrature, as_interface(interface), options


def warn_legacy(kw: dict, stacklevel: int = 3) -> None:
    """The ``DeprecationWarning`` for release 0.1's flat keywords ``kw``, naming the new spelling."""
    kw = {k: v for k, v in kw.items() if k in _LEGACY}     # others: TypeError in legacy_arguments
    if not kw:
        return
    spell = {"quadrature": "quadrature=nlfem.Quadrature({})", "options": "options=nlfem.Options({})",
             "interface": "interface=nlfem.Interface(geometry, {})"}
    new = []
    for g in ("quadrature", "options", "interface"):
        ks = [k for k in kw if _LEGACY[k] == g]
        if ks:
            new.append(spell[g].format(", ".join(f"{k}=..." for k in ks)))
    warnings.warn(f"assemble({', '.join(f'{k}=' for k in kw)}) is deprecated since nlfem 0.2 and "
                  f"will be removed in 0.3; write {'; '.join(new)} (CHANGELOG.md)",
                  DeprecationWarning, stacklevel=stacklevel)
