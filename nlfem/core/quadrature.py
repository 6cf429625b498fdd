"""Quadrature rules: outer rules on tetrahedra, spherical and radial rules for the horizon.

The inner integrals of the LPS forms are taken along rays from every outer
quadrature point x (the "rays" strategy, see :mod:`nlfem.core.assembly`):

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

from functools import lru_cache

import numpy as np
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTet

__all__ = ["outer_rule", "sphere_rule", "lebedev_rule", "direction_rule", "gauss_legendre_01",
           "rotation_matrix"]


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
