"""Quadrature rules: outer rules on tetrahedra, spherical and radial rules for the horizon.

:class:`Quadrature` is what :func:`nlfem.assemble` integrates with (strategy, outer
order, directions, radial points, dilatation rule).  The inner integrals of the LPS forms
are taken along rays from every outer quadrature point x (the "rays" strategy, see
:mod:`nlfem.core.assembly`):

.. math::
    \\int_{B_\\delta(x)\\cap\\hat\\Omega} f(y)\\,dy
      = \\int_{S^2}\\int_0^{R(e)} f(x + r e)\\, r^2\\, dr\\, de ,

with ``R(e) = min(δ, distance to the mesh boundary along e)``.  The direction
integral uses a product rule (Gauss–Legendre in ``cos ϑ``, uniform in ``φ``),
or a Lebedev rule (octahedral symmetry; fewer points for the same degree:
26 against 32 for degree 7, 86 against 128 for degree 15), the radial integral
Gauss–Legendre points on every segment where the ray crosses a tetrahedron, so
that the radial part is exact for polynomial fields on each element.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTet

from .mesh import element_volumes

__all__ = ["Quadrature", "STRATEGIES", "DILATATION_RULES", "quadrature_of", "outer_points",
           "outer_rule", "sphere_rule", "lebedev_rule", "direction_rule", "gauss_legendre_01",
           "rotation_matrix"]

#: the inner-integral strategies of :class:`Quadrature`
STRATEGIES = ("rays", "indicator")
#: where the dilatation energy is evaluated (``Quadrature(dilatation=...)``)
DILATATION_RULES = ("points", "element")


def outer_rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Reference-tetrahedron rule exact for polynomials of degree ``order``.

    Returns
    -------
    lam : (nq, 4) barycentric coordinates of the points
        (``λ0 = 1 − x − y − z``, ``λ1..3 = x, y, z`` in scikit-fem's reference tetrahedron).
    w : (nq,) weights summing to 1 (multiply by the element volume).
    """
    if int(order) != order or order < 1:
        raise ValueError(f"outer quadrature order must be an integer >= 1, got {order!r}")
    X, W = get_quadrature(RefTet, int(order))
    lam = np.vstack([1.0 - X.sum(axis=0), X]).T.copy()
    return lam, W / W.sum()


def gauss_legendre_01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre points and weights on [0, 1] (exact to degree 2n − 1)."""
    if int(n) != n or n < 1:
        raise ValueError(f"number of Gauss points must be >= 1, got {n!r}")
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


def rotation_matrix(angles=(0.4193, 0.7571, 1.1303)) -> np.ndarray:
    """A fixed generic rotation (z–y–z Euler angles).

    The direction set is rotated away from the coordinate axes so that rays
    from symmetric quadrature points do not run exactly along mesh edges of
    structured meshes; moments of the rule are rotation invariant.
    """
    a, b, c = angles

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1.0]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1.0, 0], [-np.sin(t), 0, np.cos(t)]])

    return rz(a) @ ry(b) @ rz(c)


@lru_cache(maxsize=32)
def _sphere_rule_cached(n_theta: int, n_phi: int, rotate: bool):
    z, wz = np.polynomial.legendre.leggauss(n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1.0 - Z ** 2)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), Z], axis=-1).reshape(-1, 3)
    w = (np.repeat(wz, n_phi) * (2 * np.pi / n_phi)).copy()
    if rotate:
        dirs = dirs @ rotation_matrix().T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs.setflags(write=False)
    w.setflags(write=False)
    return dirs, w


def sphere_rule(n_theta: int = 4, n_phi: int = 8, rotate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Product rule on the unit sphere: Gauss–Legendre in ``cos ϑ`` × uniform ``φ``.

    Exact for spherical polynomials of degree ``min(2 n_theta − 1, n_phi − 1)``;
    with even ``n_phi`` the rule is antipodally symmetric (``e`` and ``−e`` both
    present with equal weights), which makes odd moments vanish exactly.

    Returns
    -------
    dirs : (n_theta * n_phi, 3) unit vectors
    w : weights summing to 4π
    """
    for name, v in (("n_theta", n_theta), ("n_phi", n_phi)):
        if int(v) != v or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    return _sphere_rule_cached(int(n_theta), int(n_phi), bool(rotate))


@lru_cache(maxsize=32)
def _lebedev_cached(degree: int, rotate: bool):
    from scipy.integrate import lebedev_rule as _rule
    x, w = _rule(degree)
    dirs = np.ascontiguousarray(x.T)
    if rotate:
        dirs = dirs @ rotation_matrix().T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    w = np.asarray(w, float) * (4 * np.pi / np.sum(w))
    dirs.setflags(write=False)
    w.setflags(write=False)
    return dirs, w


def lebedev_rule(degree: int, rotate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Lebedev rule on the unit sphere, exact for spherical polynomials of ``degree``
    (odd, 3 … 131: scipy.integrate.lebedev_rule); antipodally symmetric.  Rotated by
    :func:`rotation_matrix` like the product rule, so that no direction lies along a
    structured mesh's axes or face diagonals.

    Returns ``(dirs, w)``: unit vectors ``(n, 3)`` and weights summing to 4π.
    """
    if int(degree) != degree or degree < 3 or degree % 2 == 0:
        raise ValueError(f"Lebedev degree must be an odd integer >= 3, got {degree!r}")
    try:
        return _lebedev_cached(int(degree), bool(rotate))
    except ValueError as err:
        raise ValueError(f"no Lebedev rule of degree {degree} ({err})") from None


def direction_rule(spec) -> tuple[np.ndarray, np.ndarray]:
    """The direction rule of ``Quadrature.directions``: ``(n_theta, n_phi)`` (the product rule,
    :func:`sphere_rule`) or ``("lebedev", degree)`` (:func:`lebedev_rule`)."""
    if spec[0] == "lebedev":
        return lebedev_rule(spec[1])
    return sphere_rule(*spec)


def outer_points(mesh, order: int):
    """Outer quadrature points ``X (ne, nq, 3)``, weights ``W (ne, nq)``, barycentrics ``(nq, 4)``."""
    lamq, w = outer_rule(order)
    p = mesh.p[:, mesh.t]                              # (3, 4, ne)
    X = np.einsum("qb,cbe->eqc", lamq, p)
    W = element_volumes(mesh)[:, None] * w[None, :]
    return np.ascontiguousarray(X), np.ascontiguousarray(W), np.ascontiguousarray(lamq)


@dataclass(frozen=True)
class Quadrature:
    """What to integrate with (kept separate from the model, as UFL's metadata).

    Parameters
    ----------
    strategy
        ``"rays"`` (default, accurate): inner integrals along rays from each outer
        point, split exactly where the ray crosses element faces and stopped
        exactly at δ or at the mesh boundary.  ``"indicator"`` (crude, for
        comparison): the inner points are the outer quadrature points of all
        elements, kept iff ``0 < |y − x| < δ``; its ball moments carry an
        O(h/δ) error, so it is not asymptotically compatible (δ ∝ h).
    outer_order
        Degree of the outer tetrahedron rule (default: 2 for P1, 4 for P2).
    directions
        ``(n_theta, n_phi)`` of the spherical product rule (default: (4, 8), 32 rays,
        exact for spherical polynomials of degree 7, for P1; (8, 16) for P2), or
        ``("lebedev", degree)``: a Lebedev rule of that (odd) degree (26 rays for
        degree 7, 86 for 15).
        The defaults are the cheapest rules whose quadrature error is negligible
        against the discretisation error (measured in ``docs/performance.md`` and
        ``docs/patch_test.md``).
    radial_points
        Gauss points per ray segment (default: degree + 1, exact for the
        polynomial pieces of P1/P2 fields).
    dilatation
        Where the dilatation energy ``Σ_x W(x) (λ−μ)(x) θ(x)²`` is evaluated:
        ``"points"`` (default) at every outer point; ``"element"``: with the element
        mean ``θ_T = Σ_q W_q θ(x_q) / Σ_q W_q`` (one point per element, reduced
        integration): the dense dilatation products shrink by the number of outer
        points per element (4 for P1), the matrix keeps its pattern.  The patch tests
        give the default rule's numbers (``tests/test_assembly.py``); its speed is a
        row of ``benchmarks/bench_assembly.py speed``; not the default.
    """

    strategy: str = "rays"
    outer_order: int | None = None
    directions: tuple | None = None
    radial_points: int | None = None
    dilatation: str = "points"

    def resolved(self, degree: int) -> tuple:
        """``(outer_order, directions, radial_points)`` for P``degree``, defaults filled in."""
        return (self.outer_order or (2 if degree == 1 else 4),
                self.directions or ((4, 8) if degree == 1 else (8, 16)),
                self.radial_points or (degree + 1))

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown quadrature strategy {self.strategy!r}; "
                             f"allowed: {', '.join(STRATEGIES)}")
        if self.directions is not None:
            d = tuple(self.directions)
            if len(d) == 2 and d[0] == "lebedev":
                lebedev_rule(d[1])                     # an unknown degree fails here
                object.__setattr__(self, "directions", ("lebedev", int(d[1])))
            else:
                if len(d) != 2 or any(isinstance(v, str) or int(v) != v or v < 1 for v in d):
                    raise ValueError(f"directions must be (n_theta, n_phi) positive integers or "
                                     f"('lebedev', degree), got {d!r}")
                object.__setattr__(self, "directions", (int(d[0]), int(d[1])))
        if self.outer_order is not None and (int(self.outer_order) != self.outer_order
                                             or self.outer_order < 1):
            raise ValueError(f"outer_order must be an integer >= 1, got {self.outer_order!r}")
        if self.radial_points is not None and (int(self.radial_points) != self.radial_points
                                               or self.radial_points < 1):
            raise ValueError(f"radial_points must be an integer >= 1, got {self.radial_points!r}")
        if self.dilatation not in DILATATION_RULES:
            raise ValueError(f"unknown dilatation rule {self.dilatation!r}; allowed: "
                             f"{', '.join(DILATATION_RULES)}")


def quadrature_of(quadrature) -> Quadrature:
    """``None`` → ``Quadrature()``; a strategy name (``"rays"``, ``"indicator"``) → that rule."""
    if quadrature is None:
        return Quadrature()
    if isinstance(quadrature, str):
        return Quadrature(strategy=quadrature)
    if not isinstance(quadrature, Quadrature):
        raise ValueError(f"quadrature must be a strategy name or an nlfem.Quadrature, got "
                         f"{type(quadrature).__name__}")
    return quadrature
