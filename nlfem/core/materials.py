"""Material helpers: piecewise (two-phase) Lamé coefficients across a plane.

The convention of the paper (eq. lambda) is used throughout: the "+" values hold on
``Ω₊ ∪ Γ``, i.e. where ``n·(x − p) ≥ 0``.
"""
from __future__ import annotations

import numpy as np

from .model import check_number_or_callable

__all__ = ["two_phase", "TwoPhase"]


def _eval(value, x: np.ndarray) -> np.ndarray:
    if callable(value):
        return np.broadcast_to(np.asarray(value(x), dtype=float), x.shape[1:])
    return np.full(x.shape[1:], value)


class TwoPhase:
    """A coefficient equal to ``plus`` where ``n·(x − p) ≥ 0`` and ``minus`` elsewhere.

    Callable on points of shape ``(3, ...)``, returning shape ``x.shape[1:]``.  Each
    phase value may itself be a float or a smooth callable ``f(x)``.
    """

    def __init__(self, plane, plus, minus, name: str = "coefficient"):
        if not (hasattr(plane, "side") and hasattr(plane, "n")):
            raise ValueError("plane must be an nlfem.Plane")
        self.plane = plane
        self.plus = check_number_or_callable(f"{name}_plus", plus)
        self.minus = check_number_or_callable(f"{name}_minus", minus)
        self.name = name

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim < 1 or x.shape[0] != 3:
            raise ValueError(f"points must have shape (3, ...), got {x.shape}")
        side = self.plane.side(x)
        return np.where(side, _eval(self.plus, x), _eval(self.minus, x))

    def __repr__(self):
        return f"TwoPhase({self.name}: plus={self.plus!r}, minus={self.minus!r}, plane={self.plane!r})"


def two_phase(plane, lam_plus, mu_plus, lam_minus, mu_minus):
    """Two-phase Lamé coefficients on a plane interface (eq. lambda of the paper).

    Parameters
    ----------
    plane : nlfem.Plane
        The interface Γ; "+" is the side ``n·(x − p) ≥ 0`` (Γ belongs to it).
    lam_plus, mu_plus, lam_minus, mu_minus : float or callable
        Phase values (floats, or smooth callables ``f(x)`` for graded phases).

    Returns
    -------
    (lam, mu) : tuple of callables
        Vectorised callables ``f(x)``, ``x`` of shape ``(3, ...)``, for
        ``nlfem.LPS(horizon, lam, mu)``.

    Raises
    ------
    ValueError
        For a non-plane interface, non-finite values, or constant values with
        ``μ ≤ 0`` or bulk modulus ``λ + 2μ/3 ≤ 0``.

    Examples
    --------
    >>> import numpy as np, nlfem
    >>> from nlfem.core.materials import two_phase
    >>> lam, mu = two_phase(nlfem.Plane((0, 0, 1)), 2.0, 1.0, 4.0, 3.0)
    >>> mu(np.array([[0, 0], [0, 0], [0.0, -1.0]]))
    array([1., 3.])
    """
    for side, lam_v, mu_v in (("plus", lam_plus, mu_plus), ("minus", lam_minus, mu_minus)):
        if not callable(mu_v) and check_number_or_callable(f"mu_{side}", mu_v) <= 0:
            raise ValueError(f"mu_{side} must be > 0, got {mu_v!r}")
        if not callable(mu_v) and not callable(lam_v):
            if check_number_or_callable(f"lam_{side}", lam_v) + 2.0 * float(mu_v) / 3.0 <= 0:
                raise ValueError(f"bulk modulus lam_{side} + 2 mu_{side}/3 must be > 0")
    return (TwoPhase(plane, lam_plus, lam_minus, "lam"),
            TwoPhase(plane, mu_plus, mu_minus, "mu"))
