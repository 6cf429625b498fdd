"""Interface geometry: planes, level sets (and spheres), and facets between mesh subdomains.

Every interface answers the same three questions for points ``x`` of shape
``(3, N)``: the signed distance to Γ (positive on the "+" side), the unit
normal of the closest point of Γ (pointing from − to +), and membership of the
band ``Γ_δ = {x : dist(x, Γ) < δ}``.

Facet interfaces measure distances with :class:`nlfem.core.geometry.TriangleSet`, the
package's one closest-point routine (also behind :func:`nlfem.core.geometry.distance_to_facets`
and :func:`nlfem.core.geometry.boundary_distance`, which this module still re-exports).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import TriangleSet, distance_to_facets, point_triangle_distance  # noqa: F401

__all__ = ["Plane", "LevelSet", "Sphere", "FacetInterface"]


@dataclass(frozen=True)
class Plane:
    """The plane ``{x : n·(x − p) = 0}``; the "+" side is ``n·(x − p) ≥ 0``.

    Parameters
    ----------
    normal
        Any non-zero 3-vector; it is normalised on construction.
    point
        A point ``p`` of the plane (default the origin).
    """

    normal: tuple
    point: tuple = (0.0, 0.0, 0.0)
    #: the normal is the same at every point (a class attribute, not a field)
    constant_normal = True

    def __post_init__(self):
        n = np.asarray(self.normal, dtype=float).reshape(-1)
        p = np.asarray(self.point, dtype=float).reshape(-1)
        if n.shape != (3,):
            raise ValueError(f"Plane normal must have 3 components, got shape {n.shape}")
        if p.shape != (3,):
            raise ValueError(f"Plane point must have 3 components, got shape {p.shape}")
        if not (np.all(np.isfinite(n)) and np.all(np.isfinite(p))):
            raise ValueError("Plane normal and point must be finite")
        norm = np.linalg.norm(n)
        if norm == 0.0:
            raise ValueError("Plane normal must be non-zero (got the zero vector)")
        object.__setattr__(self, "normal", tuple(n / norm))
        object.__setattr__(self, "point", tuple(p))

    @property
    def n(self) -> np.ndarray:
        """The unit normal as an array of shape (3,)."""
        return np.array(self.normal)

    @property
    def p(self) -> np.ndarray:
        """The base point as an array of shape (3,)."""
        return np.array(self.point)

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """``n·(x − p)`` for points of shape ``(3, ...)``."""
        x = np.asarray(x, dtype=float)
        return np.tensordot(self.n, x - self.p.reshape((3,) + (1,) * (x.ndim - 1)), axes=1)

    def curvature_radius(self) -> float:
        """``inf``: a plane is flat."""
        return float("inf")

    def normal_at(self, x: np.ndarray) -> np.ndarray:
        """Unit normal of the closest point of Γ, shape ``(3, ...)`` like ``x``."""
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(self.n.reshape((3,) + (1,) * (x.ndim - 1)), x.shape).copy()

    def side(self, x: np.ndarray) -> np.ndarray:
        """Boolean mask of the "+" side, ``n·(x − p) ≥ 0`` (Γ belongs to +)."""
        return self.signed_distance(x) >= 0.0

    def in_band(self, x: np.ndarray, halfwidth: float) -> np.ndarray:
        """Membership of ``Γ_w = {x : dist(x, Γ) < w}``."""
        if not (np.isfinite(halfwidth) and halfwidth > 0):
            raise ValueError(f"band half-width must be > 0, got {halfwidth!r}")
        return np.abs(self.signed_distance(x)) < halfwidth


# --------------------------------------------------------------------------- shared checks
def _points(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim < 1 or x.shape[0] != 3:
        raise ValueError(f"points must have shape (3, ...), got shape {x.shape}")
    return x


def _check_halfwidth(halfwidth) -> float:
    if isinstance(halfwidth, bool) or not (np.isfinite(halfwidth) and halfwidth > 0):
        raise ValueError(f"band half-width must be > 0, got {halfwidth!r}")
    return float(halfwidth)


class _Interface:
    """Common methods: ``side`` and ``in_band`` from ``signed_distance``."""

    #: True when the normal is the same at every point (planes)
    constant_normal = False

    def side(self, x: np.ndarray) -> np.ndarray:
        """Boolean mask of the "+" side, ``d(x) ≥ 0`` (Γ belongs to +)."""
        return self.signed_distance(x) >= 0.0

    def in_band(self, x: np.ndarray, halfwidth: float) -> np.ndarray:
        """Membership of ``Γ_w = {x : dist(x, Γ) < w}``."""
        w = _check_halfwidth(halfwidth)
        return np.abs(self.signed_distance(x)) < w

    def curvature_radius(self) -> float | None:
        """A typical radius of curvature of Γ (``inf`` for a plane); None when unknown."""
        return None


# --------------------------------------------------------------------------- level sets
class LevelSet(_Interface):
    r"""The interface ``Γ = {φ = 0}`` of a level-set function; "+" is ``φ ≥ 0``.

    Signed distance ``d(x) ≈ φ(x)/|∇φ(x)|`` (first order in the distance; exact
    for affine φ and for the distance function of a surface) and normal
    ``n = ∇φ/|∇φ|`` (pointing from − to +).

    Parameters
    ----------
    phi
        Vectorised callable, points ``(3, ...)`` → values ``(...)``.
    grad
        Optional vectorised gradient, ``(3, ...)`` → ``(3, ...)``; by default central
        differences with step ``step``.
    step
        Finite-difference step (absolute length) for the default gradient.
    """

    def __init__(self, phi, grad=None, step: float = 1e-6):
        if not callable(phi):
            raise ValueError(f"level set phi must be a vectorised callable, got {type(phi).__name__}")
        if grad is not None and not callable(grad):
            raise ValueError("grad must be a vectorised callable or None")
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"finite-difference step must be > 0, got {step!r}")
        self.phi, self._grad, self.step = phi, grad, float(step)

    def _phi(self, x):
        val = np.asarray(self.phi(x), dtype=float)
        if val.shape != x.shape[1:]:
            raise ValueError(f"level set returned shape {val.shape}, expected {x.shape[1:]}")
        return val

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """``∇φ`` at points ``(3, ...)``."""
        x = _points(x)
        if self._grad is not None:
            g = np.asarray(self._grad(x), dtype=float)
            if g.shape != x.shape:
                raise ValueError(f"level-set gradient returned shape {g.shape}, expected {x.shape}")
            return g
        g = np.empty_like(x)
        for k in range(3):
            dx = np.zeros((3,) + (1,) * (x.ndim - 1))
            dx[k] = self.step
            g[k] = (self._phi(x + dx) - self._phi(x - dx)) / (2 * self.step)
        return g

    def _norm_grad(self, x):
        g = self.gradient(x)
        ng = np.sqrt((g ** 2).sum(axis=0))
        if np.any(~np.isfinite(ng)) or np.any(ng <= 1e-300):
            raise ValueError("the level-set gradient vanishes (or is not finite) at "
                             f"{int(np.sum(~(ng > 1e-300)))} point(s): no normal is defined there")
        return g, ng

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """``φ(x)/|∇φ(x)|``."""
        x = _points(x)
        _, ng = self._norm_grad(x)
        return self._phi(x) / ng

    def normal_at(self, x: np.ndarray) -> np.ndarray:
        """``∇φ/|∇φ|`` (the normal of the level set through x; on Γ the normal of Γ)."""
        x = _points(x)
        g, ng = self._norm_grad(x)
        return g / ng


class Sphere(_Interface):
    """The sphere ``|x − c| = R``; "+" is the outside unless ``inside="plus"``.

    Exact signed distance ``±(|x − c| − R)`` and closest-point normal
    ``±(x − c)/|x − c|`` (pointing from − to +).
    """

    def __init__(self, center, radius: float, inside: str = "minus"):
        c = np.asarray(center, dtype=float).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"sphere center must be 3 finite numbers, got {center!r}")
        if isinstance(radius, bool) or not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"sphere radius must be > 0, got {radius!r}")
        if inside not in ("minus", "plus"):
            raise ValueError(f"inside must be 'minus' or 'plus', got {inside!r}")
        self.center, self.radius, self.inside = c, float(radius), inside
        self._s = 1.0 if inside == "minus" else -1.0

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """``±(|x − c| − R)``."""
        x = _points(x)
        r = np.sqrt(((x - self.center.reshape((3,) + (1,) * (x.ndim - 1))) ** 2).sum(axis=0))
        return self._s * (r - self.radius)

    def curvature_radius(self) -> float:
        """The radius ``R``."""
        return self.radius

    def normal_at(self, x: np.ndarray) -> np.ndarray:
        """``±(x − c)/|x − c|`` (at the centre itself: e₃)."""
        x = _points(x)
        v = x - self.center.reshape((3,) + (1,) * (x.ndim - 1))
        r = np.sqrt((v ** 2).sum(axis=0))
        safe = np.where(r > 0, r, 1.0)
        n = np.where(r > 0, v / safe, np.array([0.0, 0.0, 1.0]).reshape((3,) + (1,) * (x.ndim - 1)))
        return self._s * n


# --------------------------------------------------------------------------- facets of a mesh
class FacetInterface(_Interface):
    r"""Γ = the facets between two groups of subdomains of a ``MeshTet``.

    Parameters
    ----------
    mesh
        ``skfem.MeshTet`` with ``mesh.subdomains`` (name → element indices).
    minus, plus
        A subdomain name or a sequence of names (the paper's Ω₋ and Ω₊); by
        default, with exactly two subdomains, the first is − and the second +.

    Notes
    -----
    Signed distance: exact point–triangle distances to the facets shortlisted by a
    KD-tree on facet centroids (the shortlist is verified with the largest facet
    radius, so the result is exact); the sign is that of ``n_f·(x − c)`` for the
    closest point ``c`` on the closest facet ``f`` (among ties the facet with the
    largest ``|n_f·(x − c)|``), with the facet normals ``n_f`` oriented from the −
    element to the + element.  Normal of the closest point: ``±(x − c)/|x − c|``
    off Γ; on Γ the P1 interpolant over the closest facet of area-weighted vertex
    normals (a continuous normal field on Γ).
    """

    def __init__(self, mesh, minus=None, plus=None, cutoff: float | None = None):
        if cutoff is not None and not (isinstance(cutoff, (int, float, np.floating, np.integer))
                                       and not isinstance(cutoff, bool) and cutoff > 0):
            raise ValueError(f"cutoff must be a number > 0 or None, got {cutoff!r}")
        self.cutoff = None if cutoff is None else float(cutoff)
        self._vertex_cache = None
        subs = getattr(mesh, "subdomains", None)
        if not subs:
            raise ValueError("FacetInterface needs a mesh with subdomains (mesh.subdomains), "
                             "e.g. nlfem.app.meshes.box_interface or sphere_inclusion")
        names = list(subs)
        if minus is None and plus is None:
            if len(names) != 2:
                raise ValueError(f"the mesh has {len(names)} subdomains {names}; name the "
                                 "minus and plus groups")
            minus, plus = names[0], names[1]
        minus = [minus] if isinstance(minus, str) else list(minus or [])
        plus = [plus] if isinstance(plus, str) else list(plus or [])
        for nm in minus + plus:
            if nm not in subs:
                raise ValueError(f"unknown subdomain {nm!r}; the mesh has {names}")
        if not minus or not plus or set(minus) & set(plus):
            raise ValueError("minus and plus must be non-empty, disjoint groups of subdomains")
        ne = mesh.t.shape[1]
        label = np.zeros(ne, dtype=np.int8)          # 0 neither, −1 minus, +1 plus
        for nm in minus:
            label[np.asarray(subs[nm], dtype=np.int64)] = -1
        for nm in plus:
            idx = np.asarray(subs[nm], dtype=np.int64)
            if np.any(label[idx] == -1):
                raise ValueError("an element belongs to both the minus and the plus subdomains")
            label[idx] = 1
        f2t = mesh.f2t
        inner = f2t[1] >= 0
        a, b = f2t[0], np.where(inner, f2t[1], 0)
        gam = inner & (label[a] * label[b] == -1)
        facets = np.flatnonzero(gam)
        if facets.size == 0:
            raise ValueError(f"the interface between {minus} and {plus} misses the mesh: no "
                             "facet separates the two groups")
        self.mesh, self.minus, self.plus, self.labels = mesh, tuple(minus), tuple(plus), label
        self.facets = facets
        tri = mesh.p[:, mesh.facets[:, facets]]          # (3, 3, nf)
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], axis=0)
        area2 = np.sqrt((nrm ** 2).sum(axis=0))
        nrm = nrm / area2
        # orient from − to +: towards the centroid of the + element
        ta, tb = f2t[0, facets], f2t[1, facets]
        tplus = np.where(label[ta] == 1, ta, tb)
        cplus = mesh.p[:, mesh.t[:, tplus]].mean(axis=1)
        sgn = np.sign(((cplus - tri.mean(axis=1)) * nrm).sum(axis=0))
        nrm = nrm * np.where(sgn == 0, 1.0, sgn)
        self._tri = np.ascontiguousarray(np.transpose(tri, (2, 1, 0)))   # (nf, 3 verts, 3)
        self._nrm = np.ascontiguousarray(nrm.T)                           # (nf, 3)
        self._set = TriangleSet(self._tri)
        self._rad = self._set.radius
        # area-weighted vertex normals on Γ
        fv = mesh.facets[:, facets]
        vn = np.zeros((3, mesh.p.shape[1]))
        for k in range(3):
            np.add.at(vn.T, fv[k], (nrm * area2).T)
        ln = np.sqrt((vn ** 2).sum(axis=0))
        self._vnorm = np.where(ln > 0, vn / np.where(ln > 0, ln, 1), 0.0)
        self._fv = fv

    def curvature_radius(self) -> float:
        r"""Median over the edges ``(i, j)`` of Γ of ``|x_i − x_j| / |n_i − n_j|``.

        ``n`` are the area-weighted vertex normals; for a sphere of radius ``R``
        every edge gives ``≈ R``, for a plane ``inf``.  Sharp edges and corners of
        Γ give small values on few edges (the median ignores them unless they are
        most of Γ).
        """
        fv = self._fv
        a = np.concatenate([fv[0], fv[1], fv[2]])
        b = np.concatenate([fv[1], fv[2], fv[0]])
        dx = np.sqrt(((self.mesh.p[:, a] - self.mesh.p[:, b]) ** 2).sum(axis=0))
        dn = np.sqrt(((self._vnorm[:, a] - self._vnorm[:, b]) ** 2).sum(axis=0))
        k = float(np.median(dn / np.maximum(dx, 1e-300)))
        return float("inf") if k <= 1e-12 / max(float(dx.max()), 1e-300) else 1.0 / k

    def element_side(self) -> np.ndarray:
        """Per element: +1 (plus group), −1 (minus group), 0 (neither)."""
        return self.labels.astype(int)

    def _closest(self, x):
        """Closest facet index, closest point (N, 3) and distance for points x (N, 3)
        (``inf`` distance, point ``x`` beyond the cutoff)."""
        return self._set.closest(x, normals=self._nrm,
                                 cutoff=np.inf if self.cutoff is None else self.cutoff)

    def _side_of_vertices(self) -> np.ndarray:
        """+1 / −1 for the mesh vertices off Γ from the labels of their elements (0: none)."""
        side = np.zeros(self.mesh.p.shape[1])
        for k in range(4):
            np.maximum.at(side, self.mesh.t[k], self.labels.astype(float))
        neg = np.zeros(self.mesh.p.shape[1])
        for k in range(4):
            np.minimum.at(neg, self.mesh.t[k], self.labels.astype(float))
        return np.where(side > 0, 1.0, np.where(neg < 0, -1.0, 0.0))

    def _query(self, x):
        """``(flat points, facet, closest point, distance, sign)``; the mesh's own vertex
        array (``x is mesh.p``) is computed once and cached."""
        own = x is self.mesh.p
        if own and self._vertex_cache is not None:
            return self._vertex_cache
        x = _points(x)
        flat = x.reshape(3, -1).T
        f, cp, d = self._closest(flat)
        s = np.sign(((flat - cp) * self._nrm[f]).sum(-1))
        far = ~np.isfinite(d)
        if far.any():           # beyond the cutoff: the side, from the elements or the nearest facet
            if own:
                s[far] = self._side_of_vertices()[far]
            else:
                _, j = self._set._tree.query(flat[far], k=1)
                s[far] = np.sign(((flat[far] - self._tri[j].mean(axis=1)) * self._nrm[j]).sum(-1))
        out = (flat, f, cp, d, s)
        if own:
            self._vertex_cache = out
        return out

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """Exact signed distance to the facets of Γ (positive on the + side).

        With ``cutoff``, distances above it are ``±inf`` (the side from the elements
        around a mesh vertex, else from the nearest facet): the interface forms read
        distances within a few δ only, and the exact far distances of an unstructured Γ
        cost most of a large assembly.  The mesh's own vertices (``x`` is ``mesh.p``)
        are measured once per interface object.
        """
        shape = np.shape(x)[1:]
        _, f, cp, d, s = self._query(x)
        return (np.where(s < 0, -d, d)).reshape(shape)

    def normal_at(self, x: np.ndarray) -> np.ndarray:
        """Unit normal of the closest point of Γ (− to +), shape like ``x`` (0 beyond the cutoff)."""
        shape = np.shape(x)
        flat, f, cp, d, s = self._query(x)
        v = flat - cp
        scale = max(self._rad, 1e-300)
        on = d <= 1e-9 * scale
        with np.errstate(invalid="ignore", divide="ignore"):
            n_off = np.where(s[:, None] < 0, -1.0, 1.0) * v / np.where(d > 0, d, 1.0)[:, None]
        # on Γ: interpolate vertex normals over the closest facet
        tri = self._tri[f]
        lam = _barycentric_on_triangle(cp, tri[:, 0], tri[:, 1], tri[:, 2])
        vn = self._vnorm[:, self._fv[:, f]]                     # (3, 3 verts, N)
        n_on = np.einsum("kvn,nv->nk", vn, lam)
        n_on /= np.maximum(np.sqrt((n_on ** 2).sum(-1, keepdims=True)), 1e-300)
        n = np.where(on[:, None], n_on, n_off)
        n[~np.isfinite(d)] = 0.0
        return n.T.reshape(shape)


def _barycentric_on_triangle(q, a, b, c):
    """Barycentric coordinates (N, 3) of points q in the planes of triangles (a, b, c)."""
    v0, v1, v2 = b - a, c - a, q - a
    d00, d01, d11 = (v0 * v0).sum(-1), (v0 * v1).sum(-1), (v1 * v1).sum(-1)
    d20, d21 = (v2 * v0).sum(-1), (v2 * v1).sum(-1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.clip(np.stack([1 - v - w, v, w], axis=-1), 0.0, 1.0)
