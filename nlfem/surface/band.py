"""Where the surface models act: the free boundary, distances to it, the rows and the outer elements.

* :func:`free_facets` – the boundary facets treated as free surfaces (default: all);
* :func:`surface_distance` – exact distance of the scalar dof locations to them;
* :func:`surface_dofs` – the scalar dofs whose rows a row-replacing model rebuilds
  (distance ``< 2δ + h`` by default: the rows whose nonlocal stencil reaches the boundary);
* :func:`surface_band_elements` – the outer elements with a point whose horizon ball can be
  cut by the boundary (the only ones whose ray weights the mirrored rule changes).
"""
from __future__ import annotations

import numpy as np

from .._compat import renamed as _renamed
from ..core.geometry import distance_to_facets
from ..core.mesh import mesh_data

__all__ = ["free_facets", "surface_distance", "surface_dofs", "surface_band_elements"]


def free_facets(mesh, facets=None) -> np.ndarray:
    """The boundary facets treated as free: ``facets`` (indices into ``mesh.facets``) or all.

    ValueError when ``facets`` is empty or holds an index that is not a boundary facet.
    """
    bnd = np.asarray(mesh.boundary_facets(), dtype=np.int64)
    if facets is None:
        return bnd
    f = np.unique(np.asarray(facets, dtype=np.int64).ravel())
    if f.size == 0:
        raise ValueError("Surface facets: the set of free boundary facets is empty")
    if not np.all(np.isin(f, bnd)):
        bad = f[~np.isin(f, bnd)][0]
        raise ValueError(f"Surface facets must be boundary facets of the mesh "
                         f"(mesh.boundary_facets()); facet {bad} is not")
    return f


def surface_distance(basis, facets=None, cutoff: float | None = None) -> np.ndarray:
    """Exact distance of every scalar dof location (``basis.doflocs[:, ::3]``) to the free facets.

    With ``cutoff``, distances beyond it are returned as ``inf`` (faster).
    """
    X = basis.doflocs[:, ::3]
    return distance_to_facets(X, basis.mesh, free_facets(basis.mesh, facets), cutoff)


def surface_dofs(basis, delta: float, width=None, facets=None) -> np.ndarray:
    """Scalar dofs whose rows are replaced: distance to the free boundary ``< width``.

    ``width=None``: ``2δ + h`` (``h`` the longest edge), every row whose nonlocal
    stencil reaches the boundary (the dilatation at a point of ``supp φ_g`` sees
    ``2δ`` further); ``width=inf``: every dof.
    """
    n = basis.N // 3
    w = 2.0 * delta + mesh_data(basis.mesh).h if width is None else float(width)
    if not np.isfinite(w):
        return np.arange(n, dtype=np.int64)
    d = surface_distance(basis, facets, cutoff=w)
    return np.flatnonzero(d < w).astype(np.int64)


def surface_band_elements(mesh, delta: float, facets=None) -> np.ndarray:
    """Elements that may hold an outer point within ``δ`` of the free boundary.

    The distance is 1-Lipschitz, so a point of element ``T`` (centroid ``c``, vertices at
    most ``ρ_T`` from it) is at least ``dist(c) − ρ_T`` from the boundary: ``T`` is kept
    when ``dist(c) < δ + ρ_T``.
    """
    cen = mesh.p[:, mesh.t].mean(axis=1)
    rho = np.sqrt(((mesh.p[:, mesh.t] - cen[:, None, :]) ** 2).sum(axis=0)).max(axis=0)
    cut = delta + float(rho.max())
    d = distance_to_facets(cen, mesh, free_facets(mesh, facets), cut)
    return np.flatnonzero(d < delta + rho).astype(np.int64)


#: release 0.2's spellings (``boundary_distance`` was also the distance of points to the whole
#: boundary, :func:`nlfem.core.geometry.boundary_distance`; ``band_elements`` also the elements
#: of an interface band, :func:`nlfem.interface.forms.band_elements`)
__getattr__ = _renamed(__name__, globals(), {"boundary_distance": "surface_distance",
                                             "band_elements": "surface_band_elements"})
