r"""What :func:`nlfem.assemble` models and how it runs, as small frozen objects.

``assemble(basis, model, *, quadrature=, interface=, surface=, region=, elements=, options=)``
keeps three kinds of thing apart (as UFL keeps the form apart from its metadata):

* **what to model**: the material :class:`nlfem.LPS`; an :class:`Interface` (the
  geometry of Γ, the interface ``variant`` and its band); a :class:`Surface` (the
  free-face model); a region (where the nonlocal model is used, :mod:`nlfem.coupling`);
* **how to integrate**: one :class:`nlfem.core.quadrature.Quadrature`;
* **how to run**: one :class:`Options` (threads, progress bars, work-unit sizes).

Short strings stay valid where they read well: ``quadrature="indicator"``,
``surface="corrected"``, ``Interface(plane, "corrected")``.  The core reads only
the fields below; the geometry of Γ is opaque to it (any object the registered
variant forms understand, :mod:`nlfem.interface.geometry`).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

__all__ = ["Interface", "Surface", "Options", "as_interface", "as_surface", "as_options"]


@dataclass(frozen=True)
class Interface:
    """A material interface Γ and the model used on it.

    Parameters
    ----------
    geometry
        The interface Γ: ``nlfem.Plane``, ``nlfem.interface.Sphere``, ``LevelSet`` or
        ``FacetInterface`` (:mod:`nlfem.interface.geometry`); the mesh must conform to it.
    variant
        ``"plain"`` (the LPS form alone: Γ is then only described, not modelled),
        ``"corrected"`` (nonlocal fluctuation + local reconstruction near Γ,
        ``docs/interfaces.md``), ``"alali-gunzburger"`` (the published ``L*``, eq. Lstar)
        or any other name registered as a :class:`nlfem.core.registry.InterfaceVariant`.
    band_halfwidth
        Half-width ``w`` of the band ``Γ_w`` the published variants act on: a length, or
        ``"delta"`` / ``"2delta"`` (default δ; :func:`nlfem.interface.resolve_halfwidth`).

    Examples
    --------
    >>> import nlfem
    >>> Interface(nlfem.Plane((1, 0, 0), (0.5, 0, 0)), "corrected").variant
    'corrected'
    """

    geometry: Any
    variant: str = "corrected"
    band_halfwidth: float | None = None

    def __post_init__(self):
        if not isinstance(self.variant, str):
            raise ValueError(f"Interface variant must be a name (str), got {self.variant!r}")
        if self.geometry is None and self.variant != "plain":
            raise ValueError(f"Interface variant {self.variant!r} needs the geometry of Γ")
        w = self.band_halfwidth             # a length, or "delta" / "2delta" (resolved against δ)
        if w is not None and not isinstance(w, str) and not (float(w) > 0):
            raise ValueError(f"band_halfwidth must be a positive length, got {w!r}")


@dataclass(frozen=True)
class Surface:
    """The model used on the rows near the free boundary of the mesh.

    Parameters
    ----------
    variant
        ``"none"`` (default: the paper's model, balls truncated by the boundary), or a
        name registered as a :class:`nlfem.core.registry.SurfaceModel`
        (:mod:`nlfem.surface`: ``"corrected"``, ``"symmetric"``).
    width
        Rows within this distance of the free boundary are treated (default: the
        variant's own choice, ``2δ + h`` for ``"corrected"``); ``float("inf")``: every row.
    degree
        Degree of the reconstruction the variant fits (1, 2 or 3; default: the variant's
        own).
    radius
        Radius of the reconstruction ball in units of δ (default: the variant's own).
    facets
        The boundary facets (indices into ``mesh.facets``) that are free surfaces
        (default: every boundary facet of the mesh); stored as a sorted tuple.
    weights
        The ray weights of the LPS part on the balls cut by the boundary: ``"plain"``
        (the paper's), ``"shear"`` or ``"full"`` (mirrored weights on the shear form, or
        on shear and dilatation, :mod:`nlfem.surface.weights`); default: the variant's own.
    """

    variant: str = "none"
    width: float | None = None
    degree: int | None = None
    radius: float | None = None
    facets: Any = None
    weights: str | None = None

    def __post_init__(self):
        if not isinstance(self.variant, str):
            raise ValueError(f"Surface variant must be a name (str), got {self.variant!r}")
        if self.width is not None and not (float(self.width) > 0):
            raise ValueError(f"Surface width must be a positive length, got {self.width!r}")
        if self.degree is not None and self.degree not in (1, 2, 3):
            raise ValueError(f"Surface degree must be 1, 2 or 3, got {self.degree!r}")
        if self.radius is not None and not (0 < float(self.radius) < float("inf")):
            raise ValueError(f"Surface radius must be a positive multiple of δ, got {self.radius!r}")
        if self.weights is not None and self.weights not in ("plain", "shear", "full"):
            raise ValueError(f"Surface weights must be 'plain', 'shear' or 'full', got "
                             f"{self.weights!r}")
        if self.facets is not None:
            raw = self.facets.ravel().tolist() if hasattr(self.facets, "ravel") else self.facets
            try:
                f = tuple(sorted({int(i) for i in raw}))
            except (TypeError, ValueError):
                raise ValueError("Surface facets must be facet indices (integers)") from None
            if not f:
                raise ValueError("Surface facets: the set of free boundary facets is empty")
            object.__setattr__(self, "facets", f)


@dataclass(frozen=True)
class Options:
    """How an assembly runs: nothing here changes the result beyond round-off.

    Parameters
    ----------
    threads
        Worker threads (default: the CPUs available; env ``NLFEM_NUM_THREADS``).
    progress
        Show tqdm progress bars for the long passes.
    chunk
        Groups per work unit (progress granularity).
    group_size
        Neighbouring outer elements whose dilatation is formed as one dense product and
        written once per group (default ``nlfem.core.assembly.DEFAULT_GROUP_SIZE`` = 8);
        the pattern and the matrix, to round-off, do not depend on it.
    """

    threads: int | None = None
    progress: bool = False
    chunk: int | None = None
    group_size: int | None = None

    def __post_init__(self):
        for name in ("threads", "chunk", "group_size"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"Options.{name} must be a positive integer, got {v!r}")


def as_interface(interface) -> Interface | None:
    """``None``, an :class:`Interface`, or a bare geometry (→ ``Interface(geometry, "plain")``,
    with a warning: ``Interface(geometry)`` alone means the corrected variant)."""
    if interface is None or isinstance(interface, Interface):
        return interface
    warnings.warn(f"interface={type(interface).__name__}(...) without nlfem.Interface is the "
                  "plain LPS model (the interface is described, no interface form is added); "
                  "write interface=nlfem.Interface(geometry, 'plain') for that, or "
                  "nlfem.Interface(geometry) for the corrected interface model", UserWarning,
                  stacklevel=4)
    return Interface(interface, "plain")


def as_surface(surface) -> Surface | None:
    """``None``/``"none"`` → None; a name → ``Surface(name)``; a :class:`Surface` as it is."""
    if surface is None:
        return None
    if isinstance(surface, str):
        surface = Surface(surface)
    if not isinstance(surface, Surface):
        raise ValueError(f"surface must be a name or an nlfem.Surface, got {type(surface).__name__}")
    return None if surface.variant == "none" else surface


def as_options(options) -> Options:
    """``None`` → ``Options()``; an :class:`Options` as it is."""
    if options is None:
        return Options()
    if not isinstance(options, Options):
        raise ValueError(f"options must be an nlfem.Options, got {type(options).__name__}")
    return options
