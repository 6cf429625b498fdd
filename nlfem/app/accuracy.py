"""How far a run's solutions are from each other and from the truth: L² norms and errors.

:func:`field_errors` is the ``errors`` entry of a run's summary (nonlocal −
local, and against the manufactured solution where the scene has one, on the
whole mesh and away from the constraint layer); :func:`band_error` the error on
the band around an interface that :func:`nlfem.app.convergence.study` reports.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .._compat import renamed as _renamed
from .problem import make_basis

__all__ = ["l2_norm", "field_errors", "BAND_WIDTH", "error_band_elements", "band_error"]


def l2_norm(basis, u: np.ndarray | None = None, exact: Callable | None = None,
            elements: np.ndarray | None = None) -> float:
    """``‖u_h − u_exact‖_{L²}`` over the mesh or some ``elements`` (either part may be omitted).

    ``basis`` should carry a quadrature of sufficient order (see
    :func:`nlfem.app.problem.make_basis` with ``intorder``).
    """
    x = np.asarray(basis.global_coordinates())
    val = np.zeros_like(x)
    if u is not None:
        val = val + np.asarray(basis.interpolate(u))
    if exact is not None:
        val = val - exact(x)
    e2 = np.sum(val ** 2, axis=0) * basis.dx
    if elements is not None:
        e2 = e2[elements]
    return float(np.sqrt(np.sum(e2)))


def field_errors(basis, scene, u_nl, u_loc, D):
    """L² norms of the nonlocal and local solutions, their difference and (with a
    manufactured solution) their errors, on the whole mesh and on the elements whose
    dofs are all free; returns ``(errors, free_elements)``."""
    mesh = basis.mesh
    sol = scene.load.manufactured
    eb = make_basis(mesh, scene.mesh.element, intorder=6 if scene.mesh.element == "P2" else 4)
    errors = {
        "l2_nonlocal_minus_local": l2_norm(eb, u_nl - u_loc),
        "l2_local": l2_norm(eb, u_loc),
        "l2_nonlocal": l2_norm(eb, u_nl),
    }
    errors["relative_nonlocal_minus_local"] = (errors["l2_nonlocal_minus_local"]
                                               / max(errors["l2_local"], 1e-300))
    constrained_v = np.zeros(basis.N, dtype=bool)
    constrained_v[D] = True
    free_elems = np.nonzero(~constrained_v[basis.element_dofs].any(axis=0))[0]
    if sol is not None:
        errors["l2_nonlocal_vs_exact"] = l2_norm(eb, u_nl, sol.u)
        errors["l2_local_vs_exact"] = l2_norm(eb, u_loc, sol.u)
        errors["l2_exact"] = l2_norm(eb, None, lambda xx: -sol.u(xx))
        # on the elements away from the layer (all their dofs free)
        errors["l2_nonlocal_vs_exact_free"] = l2_norm(eb, u_nl, sol.u, free_elems)
        errors["l2_local_vs_exact_free"] = l2_norm(eb, u_loc, sol.u, free_elems)
    return errors, free_elems


#: half-width of the interface band of ``err_band``, in units of δ (|d| < 2δ)
BAND_WIDTH = 2.0


def error_band_elements(gamma, mesh, delta: float, width: float = BAND_WIDTH) -> np.ndarray:
    """The elements T whose centroid c_T lies in the band ``|d(c_T)| < width · δ``,
    with d the signed distance to Γ."""
    dcen = np.asarray(gamma.signed_distance(mesh.p[:, mesh.t].mean(axis=1)))
    return np.flatnonzero(np.abs(dcen) < width * delta)


def band_error(res, elements: np.ndarray, basis=None) -> float | None:
    r"""Relative L² error of the nonlocal solution on the interface band B.

    .. math::

        \mathrm{err\_band} = \frac{\|u_\delta - u_\mathrm{ref}\|_{L^2(B)}}
                                  {\|u_\mathrm{ref}\|_{L^2(B)}},

    ``res`` is a :class:`nlfem.app.run.RunResult`, B the union of ``elements``
    (:func:`error_band_elements`), u_δ the nonlocal solution, u_ref the exact solution where the scene has one and otherwise the
    local FE solution on the same mesh and constraints.  ``basis`` is the error
    basis (default: the scene's element with ``intorder`` 4, 6 for P2).  None
    when B is empty or ‖u_ref‖_B = 0 (no relative error to report).
    """
    elements = np.asarray(elements)
    if elements.size == 0:
        return None
    el = res.scene.mesh.element
    eb = basis if basis is not None else make_basis(res.mesh, el,
                                                    intorder=6 if el == "P2" else 4)
    sol = res.scene.load.manufactured
    if sol is not None:
        err = l2_norm(eb, res.u_nonlocal, sol.u, elements)
        ref = l2_norm(eb, None, lambda xx: -sol.u(xx), elements)
    else:
        err = l2_norm(eb, res.u_nonlocal - res.u_local, None, elements)
        ref = l2_norm(eb, res.u_local, None, elements)
    return err / ref if ref > 0 else None


#: release 0.2's spelling (``band_elements`` is also the elements of the interface band
#: Γ_w, :func:`nlfem.interface.forms.band_elements`)
__getattr__ = _renamed(__name__, globals(), {"band_elements": "error_band_elements"})
