"""Distances to triangles: the package's one closest-point routine.

:class:`TriangleSet` (a KD-tree on triangle centroids plus exact point–triangle
distances) answers every distance question of nlfem: facet interfaces
(:class:`nlfem.interface.FacetInterface`), distances to mesh facets
(:func:`distance_to_facets`: interface bands, constraint layers on named faces, the
free-surface band) and to the whole mesh boundary (:func:`boundary_distance`: the
volume-constraint layer).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import _geometry_kernels as _kernels

__all__ = ["TriangleSet", "distance_to_facets", "boundary_distance", "point_triangle_distance"]


def point_triangle_distance(p, a, b, c):
    """Exact distances from points ``p`` to triangles ``(a, b, c)``, all shape ``(N, 3)``."""
    p = np.ascontiguousarray(np.asarray(p, dtype=float).reshape(-1, 3))
    tri = np.ascontiguousarray(np.stack([np.asarray(v, dtype=float).reshape(-1, 3)
                                         for v in (a, b, c)], axis=1))
    cp = np.empty_like(p)
    _kernels.closest_on_each(p, tri, cp)
    return np.sqrt(((p - cp) ** 2).sum(-1))


class TriangleSet:
    """Exact closest points on a set of triangles, shortlisted by a KD-tree on their centroids.

    Parameters
    ----------
    tri
        Triangle vertices, shape ``(nf, 3 vertices, 3 coordinates)``.

    Notes
    -----
    For each point the ``k`` triangles with the nearest centroids are measured
    exactly (:func:`point_triangle_distance`); any other triangle is at least
    ``(k-th centroid distance) − radius`` away (``radius`` = the largest
    vertex–centroid distance), so the points where that bound is below the best
    distance so far are queried again with ``4k`` triangles, until the answer is
    certain.  The result is exact, and costs ``O(k)`` triangles per point.
    """

    def __init__(self, tri):
        tri = np.asarray(tri, dtype=float)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"triangles must have shape (n, 3, 3), got {tri.shape}")
        self.tri = np.ascontiguousarray(tri)
        self.n = tri.shape[0]
        cent = tri.mean(axis=1)
        self.radius = float(np.sqrt(((tri - cent[:, None]) ** 2).sum(-1)).max()) if self.n else 0.0
        self._tree = cKDTree(cent) if self.n else None

    def closest(self, x, normals=None, cutoff: float = np.inf):
        """Closest triangle, closest point and distance for points ``x`` of shape ``(N, 3)``.

        Parameters
        ----------
        x
            The points, shape ``(N, 3)``.
        normals
            Optional unit normals ``(nf, 3)``: among triangles at the same distance
            (within ``1e-12`` of the radius) the one with the largest
            ``|n·(x − c)|`` wins (the facet "facing" the point, for signs).
        cutoff
            Distances above ``cutoff`` are only known to be larger; they are
            returned as ``inf`` (the search stops early for them).

        Returns
        -------
        (index (N,), closest point (N, 3), distance (N,))
            Index 0, point ``x`` and distance ``inf`` where nothing is within ``cutoff``
            (or the set is empty).
        """
        x = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 3))
        N = x.shape[0]
        best = np.full(N, np.inf)
        bidx = np.zeros(N, np.int64)
        bcp = x.copy()
        if self.n == 0 or N == 0:
            return bidx, bcp, best
        bdot = np.zeros(N)
        tol = 1e-12 * max(self.radius, 1e-300)
        tri = self.tri

        nrm = np.zeros((1, 3)) if normals is None else np.ascontiguousarray(normals, dtype=float)
        todo = np.arange(N)
        k = min(16, self.n)
        while todo.size:
            dc, idx = self._tree.query(x[todo], k=k)
            dc, idx = dc.reshape(todo.size, k), idx.reshape(todo.size, k)
            _kernels.closest_candidates(x, tri, nrm, normals is not None, todo,
                                        np.ascontiguousarray(idx, dtype=np.int64), tol, best,
                                        bidx, bcp, bdot)
            if k == self.n:
                break
            bound = dc[:, -1] - self.radius      # no triangle left out is closer than this
            todo = todo[(bound < best[todo]) & (bound <= cutoff)]
            k = min(self.n, 4 * k)
        far = best > cutoff
        best[far], bidx[far], bcp[far] = np.inf, 0, x[far]
        return bidx, bcp, best

    def distance(self, x, cutoff: float = np.inf) -> np.ndarray:
        """Exact distances from points ``x`` (N, 3) to the union of the triangles."""
        return self.closest(x, cutoff=cutoff)[2]


def distance_to_facets(points: np.ndarray, mesh, facets: np.ndarray,
                       cutoff: float | None = None) -> np.ndarray:
    """Exact distance of ``points`` (shape ``(3, N)``) to the union of mesh ``facets``.

    With ``cutoff``, distances larger than it are only known to be larger and
    are returned as ``inf`` (faster: the search stops early for them).
    """
    points = np.asarray(points, dtype=float)
    facets = np.asarray(facets, dtype=np.int64)
    tri = np.transpose(mesh.p[:, mesh.facets[:, facets]], (2, 1, 0))   # (nf, 3 verts, 3)
    return TriangleSet(tri).distance(points.reshape(3, -1).T,
                                     np.inf if cutoff is None else float(cutoff))


def boundary_distance(mesh, x: np.ndarray) -> np.ndarray:
    """Distance from points ``x`` (3, N) to the boundary facets of ``mesh`` (exact).

    Exact point–triangle distances to the facets shortlisted by a KD-tree
    (:func:`distance_to_facets`).  For a convex mesh this is the distance to ∂Ω̂.
    """
    return distance_to_facets(np.asarray(x, dtype=float), mesh, mesh.boundary_facets())
