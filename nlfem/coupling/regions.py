r"""Where the nonlocal model is used: regions of a mesh for ``assemble(..., region=R)``.

A region ``R`` is resolved on a mesh to a boolean mask over its elements (the
*nonlocal elements* ``Ω_n``); the *nonlocal rows* are the scalar dofs of those
elements.  Accepted forms:

* a boolean array of shape ``(nelems,)`` (e.g. ``mesh.subdomains`` turned into a mask);
* an index array of elements;
* a vectorised callable ``x ↦ bool`` on points ``x`` of shape ``(3, n)``, evaluated at
  the element centroids;
* :func:`near` (``{x : dist(x, Γ) < r}`` for an interface ``Γ``) and :func:`box_region`;
* :class:`Region`, which wraps any of the above and may carry the prescribed dofs
  (``constrained=``) so that :func:`nlfem.assemble` can check that every free
  nonlocal row is defined (see :func:`nlfem.coupling.splice.check_constraints`).
"""
from __future__ import annotations

from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

from .._compat import renamed as _renamed
from ..core.mesh import element_radius

__all__ = ["Region", "Near", "Box", "near", "box_region", "element_mask", "nonlocal_dofs",
           "element_radius", "unwrap"]


@dataclass(frozen=True)
class Near:
    """``{x : dist(x, Γ) < r}``: the shell of half-width ``r`` around an interface ``Γ``.

    An element belongs to it when one of its vertices has ``|d| < r`` (``d`` the
    interface's signed distance) or its vertices lie on both sides of ``Γ``.
    """

    interface: Any
    r: float

    def __post_init__(self):
        if not (hasattr(self.interface, "signed_distance")):
            raise ValueError("near: interface must have signed_distance(x) (nlfem.Plane, Sphere, "
                             f"LevelSet, FacetInterface), got {type(self.interface).__name__}")
        r = self.r
        if isinstance(r, bool) or not isinstance(r, (Real, np.floating, np.integer)) \
                or not np.isfinite(r) or r <= 0:
            raise ValueError(f"near: the distance r must be a finite number > 0, got {r!r}")
        object.__setattr__(self, "r", float(r))

    def mask(self, mesh) -> np.ndarray:
        """Elements of ``mesh`` in the shell."""
        d = np.asarray(self.interface.signed_distance(mesh.p), dtype=float)
        if d.shape != (mesh.p.shape[1],) or np.any(np.isnan(d)):    # ±inf: beyond a cutoff
            raise ValueError("near: interface.signed_distance returned non-finite values or "
                             "a wrong shape at the mesh vertices")
        dt = d[mesh.t]
        return (np.abs(dt).min(axis=0) < self.r) | ((dt.min(axis=0) < 0) & (dt.max(axis=0) > 0))


@dataclass(frozen=True)
class Box:
    """The axis-aligned box ``lo ≤ x ≤ hi`` (elements whose centroid lies in it)."""

    lo: tuple
    hi: tuple

    def __post_init__(self):
        lo = np.asarray(self.lo, dtype=float).ravel()
        hi = np.asarray(self.hi, dtype=float).ravel()
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo))
                                                       and np.all(np.isfinite(hi))):
            raise ValueError(f"box: lo and hi must be 3 finite numbers each, got {self.lo!r}, "
                             f"{self.hi!r}")
        if np.any(hi <= lo):
            raise ValueError(f"box: needs lo < hi in every coordinate, got lo={lo.tolist()}, "
                             f"hi={hi.tolist()} (an empty region)")
        object.__setattr__(self, "lo", tuple(lo))
        object.__setattr__(self, "hi", tuple(hi))

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        lo = np.asarray(self.lo).reshape((3,) + (1,) * (x.ndim - 1))
        hi = np.asarray(self.hi).reshape((3,) + (1,) * (x.ndim - 1))
        return np.all((x >= lo) & (x <= hi), axis=0)


@dataclass(frozen=True)
class Region:
    """A region (any accepted form, see the module) with optional prescribed dofs.

    Parameters
    ----------
    where
        Boolean element mask, element indices, callable ``x ↦ bool``, :func:`near` or :func:`box_region`.
    constrained
        The dofs the caller will prescribe (scikit-fem vector dof numbers, as passed
        to :func:`nlfem.solve.solve` / ``skfem.condense``).  When given,
        :func:`nlfem.assemble` raises if a free nonlocal row's horizon reaches a
        prescribed boundary where the data are only a surface condition (the row
        would need ``u`` outside the mesh).
    """

    where: Any
    constrained: Any = None


def near(interface, r: float) -> Region:
    """The region ``{x : dist(x, Γ) < r}`` around an interface (shell of half-width ``r``)."""
    return Region(Near(interface, r))


def box_region(lo, hi) -> Region:
    """The region of the elements whose centroid lies in the box ``lo ≤ x ≤ hi``."""
    return Region(Box(tuple(np.ravel(lo)), tuple(np.ravel(hi))))


def unwrap(region):
    """``(where, constrained)`` of a region (``constrained`` is None unless a :class:`Region` sets it)."""
    if isinstance(region, Region):
        return region.where, region.constrained
    return region, None


def element_mask(mesh, region) -> np.ndarray:
    """The nonlocal elements of ``region`` on ``mesh`` as a boolean mask ``(nelems,)``.

    Raises a one-line ``ValueError`` for an empty region (a mask or index list
    selecting nothing) and for a region that covers nothing of the mesh (a
    callable, box or shell that no element centroid / vertex satisfies).
    """
    where, _ = unwrap(region)
    ne = mesh.t.shape[1]
    if isinstance(where, Region):
        return element_mask(mesh, where)
    if isinstance(where, Near):
        m = where.mask(mesh)
        if not m.any():
            raise ValueError(f"region near(interface, r={where.r:g}) covers nothing of the mesh: "
                             "no element lies within r of the interface")
        return m
    if callable(where):
        c = mesh.p[:, mesh.t].mean(axis=1)
        try:
            val = np.asarray(where(c))
        except Exception as exc:  # noqa: BLE001 - report the user's failure in one line
            raise ValueError(f"region callable failed on the element centroids: {exc}") from None
        if val.shape != (ne,):
            raise ValueError(f"region callable must return one bool per point, shape ({ne},), "
                             f"got {val.shape}")
        m = val.astype(bool)
        if not m.any():
            what = "box" if isinstance(where, Box) else "callable"
            raise ValueError(f"region ({what}) covers nothing of the mesh: no element centroid "
                             "satisfies it")
        return m
    if where is None:
        raise ValueError("region is empty (None); pass region=None to assemble for the fully "
                         "nonlocal model")
    arr = np.asarray(where)
    if arr.dtype == bool:
        if arr.shape != (ne,):
            raise ValueError(f"region mask must have one bool per element, shape ({ne},), "
                             f"got {arr.shape}")
        if not arr.any():
            raise ValueError("region is empty: the element mask selects no element")
        return arr.copy()
    if arr.size == 0:
        raise ValueError("region is empty: the element list selects no element")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError("region must be a boolean element mask, element indices, a callable "
                         f"x -> bool, nlfem.coupling.near(...) or box_region(...); got {arr.dtype} array")
    if arr.min() < 0 or arr.max() >= ne:
        raise ValueError(f"region element indices must lie in [0, {ne}), got "
                         f"{arr.min()}..{arr.max()}")
    m = np.zeros(ne, dtype=bool)
    m[arr.ravel()] = True
    return m


def nonlocal_dofs(edofs: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Sorted scalar dofs of the nonlocal elements (``edofs``: ``(nelems, nloc)`` scalar dofs)."""
    return np.unique(edofs[mask].ravel())


#: release 0.2's spelling (``box`` is also the box mesh of :func:`nlfem.app.meshes.box`)
__getattr__ = _renamed(__name__, globals(), {"box": "box_region"})
