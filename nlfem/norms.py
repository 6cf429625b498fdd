"""Errors of a finite-element field against a callable exact field."""
from __future__ import annotations

import numpy as np

__all__ = ["l2_error", "linf_error"]


def l2_error(basis, uh, exact, elements=None) -> float:
    """``‖u_h − u‖_{L²}`` with ``u`` a vector callable, on all (or selected) elements."""
    diff = _diff_at_qp(basis, uh, exact)
    dx = basis.dx
    e2 = (diff ** 2).sum(axis=0) * dx
    if elements is not None:
        e2 = e2[elements]
    return float(np.sqrt(e2.sum()))


def linf_error(basis, uh, exact, elements=None) -> float:
    """Largest pointwise error at the quadrature points (a discrete L∞ norm)."""
    diff = _diff_at_qp(basis, uh, exact)
    a = np.sqrt((diff ** 2).sum(axis=0))
    if elements is not None:
        a = a[elements]
    return float(a.max())


def _diff_at_qp(basis, uh, exact):
    uq = np.asarray(basis.interpolate(uh))                   # (3, ne, nq)
    xq = basis.mapping.F(basis.X)                       # (3, ne, nq)
    return uq - np.asarray(exact(xq))
