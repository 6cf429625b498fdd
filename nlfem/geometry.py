"""Interface geometry: planes (and, later, level sets and facet interfaces).

Every interface answers the same three questions for points ``x`` of shape
``(3, N)``: the signed distance to Γ (positive on the "+" side), the unit
normal of the closest point of Γ (pointing from − to +), and membership of the
band ``Γ_δ = {x : dist(x, Γ) < δ}``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Plane"]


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
