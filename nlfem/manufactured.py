"""Exact polynomial vector fields for manufactured solutions.

A :class:`PolyField` holds three polynomials in (x, y, z) as monomial
dictionaries, evaluates them vectorised, and differentiates exactly; it gives
the Navier operator ``N u = μ Δu + (λ + μ) ∇(div u)`` of a homogeneous medium
(paper eq. N) in closed form.  For cubic fields the LPS operator equals
``N u`` exactly at points whose 2δ-neighbourhood is inside the body (the patch
test of :mod:`nlfem.core.assembly`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PolyField", "cubic_field"]


def _d(poly: dict, axis: int) -> dict:
    out = {}
    for mono, c in poly.items():
        k = mono[axis]
        if k:
            m = list(mono)
            m[axis] -= 1
            out[tuple(m)] = out.get(tuple(m), 0.0) + c * k
    return out


def _add(*polys, scale=None):
    out = {}
    for i, p in enumerate(polys):
        s = 1.0 if scale is None else scale[i]
        for m, c in p.items():
            out[m] = out.get(m, 0.0) + s * c
    return out


def _eval(poly: dict, x: np.ndarray) -> np.ndarray:
    val = np.zeros(x.shape[1:])
    for (a, b, c), coef in poly.items():
        val = val + coef * x[0] ** a * x[1] ** b * x[2] ** c
    return val


@dataclass(frozen=True)
class PolyField:
    """A polynomial vector field ``u = (p0, p1, p2)``; each ``p`` maps exponents → coefficient."""

    comps: tuple

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.stack([_eval(p, x) for p in self.comps])

    def derivative(self, axis: int) -> "PolyField":
        """Component-wise ∂/∂x_axis."""
        return PolyField(tuple(_d(p, axis) for p in self.comps))

    def laplacian(self) -> "PolyField":
        """Component-wise Laplacian Δu."""
        return PolyField(tuple(_add(*[_d(_d(p, a), a) for a in range(3)]) for p in self.comps))

    def divergence(self) -> dict:
        """div u as a scalar polynomial dictionary."""
        return _add(*[_d(self.comps[a], a) for a in range(3)])

    def grad_div(self) -> "PolyField":
        """∇(div u)."""
        dv = self.divergence()
        return PolyField(tuple(_d(dv, a) for a in range(3)))

    def navier(self, lam: float, mu: float) -> "PolyField":
        """``N u = μ Δu + (λ + μ) ∇ div u`` for constant λ, μ (eq. N)."""
        L, G = self.laplacian(), self.grad_div()
        return PolyField(tuple(_add(L.comps[i], G.comps[i], scale=(mu, lam + mu))
                               for i in range(3)))

    def scaled(self, s: float) -> "PolyField":
        """``s u``."""
        return PolyField(tuple({m: s * c for m, c in p.items()} for p in self.comps))


def cubic_field(seed: int = 0, degree: int = 3) -> PolyField:
    """A fixed pseudo-random polynomial field with all monomials up to ``degree``."""
    rng = np.random.default_rng(seed)
    monos = [(a, b, c) for a in range(degree + 1) for b in range(degree + 1)
             for c in range(degree + 1) if a + b + c <= degree]
    comps = tuple({m: float(rng.uniform(-1, 1)) for m in monos} for _ in range(3))
    return PolyField(comps)
