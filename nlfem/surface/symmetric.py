r"""The symmetric surface model: ``assemble(basis, model, surface="symmetric")``.

The LPS energy with mirrored ray weights on the balls cut by the boundary
(:mod:`nlfem.surface.weights`):

.. math::
    K_s = K + \sum_{x:\ \text{ball cut}} \big(k_s(x) - k(x)\big),

``k(x)`` the contribution of outer point ``x`` to ``K`` (shear bonds with weights
``ω_d``, dilatation ``W (λ−μ) D(x) D(x)ᵀ``) and ``k_s(x)`` the same with ``ω_d s_d(x)``.
The energy density is exact for every affine field at every outer point, ``K_s`` is
symmetric, positive semi-definite with exactly the rigid motions in its kernel.

What it does not do: the energy is right for affine fields, its first variation is
not the local one.  ``K_s u`` for affine ``u`` is not the traction load on the rows
near the boundary, so the free-surface patch test is **not** passed; use
``surface="corrected"`` (which is built on ``K_s`` and passes it) where it matters
(measured in ``docs/surfaces.md``).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.options import Surface
from .corrected import interface_rows, keep_rows, mirrored_elements
from .weights import DEFAULT_WEIGHTS, mirrored_matrix, pair_weights

__all__ = ["symmetric_form", "symmetric_weights"]


def _resolve(surface) -> tuple:
    """``(Surface, weights)`` of a symmetric surface model; ValueError for what it cannot take."""
    if isinstance(surface, str):
        surface = Surface(surface)
    for name in ("width", "degree", "radius"):
        if getattr(surface, name) is not None:
            raise ValueError(f"surface 'symmetric' has no {name} (it changes the ray weights "
                             "of the cut balls, it fits nothing)")
    weights = surface.weights or DEFAULT_WEIGHTS
    if weights == "plain":
        raise ValueError("surface 'symmetric' with weights='plain' is the plain model; "
                         "use weights 'full' or 'shear', or surface='none'")
    return surface, weights


def symmetric_weights(basis, model, surface: Surface | str = "symmetric", *, interface=None,
                      quadrature=None):
    """The mirrored ray weights of the symmetric model for the one ray pass of
    :func:`nlfem.assemble` (:func:`nlfem.surface.weights.pair_weights`).  Every row takes
    them, the rows a corrected interface rebuilds too: that model is then built on
    ``K_s`` (on the plain rows it inherits their free-surface error, docs/surfaces.md)."""
    surface, weights = _resolve(surface)
    return pair_weights(basis, model, quadrature, weights, surface.facets)


def symmetric_form(basis, model, surface: Surface | str = "symmetric", *, K, quadrature=None,
                   options=None, interface=None, rows=None, elements=None, weighted=False):
    r"""``K_s = K + (K_s − K)``: the LPS matrix with mirrored ray weights near the free boundary.

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble`.
    surface
        :class:`nlfem.Surface` (``variant="symmetric"``; ``weights``: ``"full"``
        (default) or ``"shear"``; ``facets``: the free boundary facets whose cut balls are
        treated, default all).  ``width``, ``degree`` and ``radius`` do not apply.
    K
        The assembled LPS matrix (an interface form in it is kept as it is).
    quadrature, options
        The quadrature of the assembly (rays, antipodal directions) and its threads.
    interface
        The :class:`nlfem.Interface` of the assembly, if any: with variant ``"corrected"``
        the weights of its rows are not changed (they are the interface model's rows).
    rows
        Scalar dofs whose rows belong to the nonlocal model (``region=`` coupling);
        the other rows are kept.  Default: all.  The rows kept nonlocal are exactly
        those of the fully nonlocal ``K_s`` (a row's weights depend on the mesh only), so
        in a region the result is the splice of ``K_s`` with the local stiffness; it is
        then not symmetric.
    elements
        The outer elements whose mirrored weights are computed, if not all (as for
        :func:`nlfem.surface.corrected.corrected_form`: every outer point within δ of
        the supports of ``rows``).
    weighted
        ``K`` was assembled with :func:`symmetric_weights` (one ray pass): it is ``K_s``.

    Returns
    -------
    scipy.sparse.csr_matrix
        Symmetric when ``K`` is; ``K_s r = 0`` for the rigid motions.
    """
    surface, weights = _resolve(surface)
    if weighted:
        return sp.csr_matrix(K)
    els = None if elements is None else mirrored_elements(basis, model.horizon, surface.facets,
                                                           elements)
    M = mirrored_matrix(basis, model, quadrature, elements=els, weights=weights,
                        threads=getattr(options, "threads", None), facets=surface.facets)
    own = np.arange(basis.N // 3) if rows is None else np.unique(np.asarray(rows, np.int64))
    own = np.setdiff1d(own, interface_rows(basis, model, interface))
    if own.size < basis.N // 3:
        M = keep_rows(M, own)
    return (sp.csr_matrix(K) + M).tocsr()
