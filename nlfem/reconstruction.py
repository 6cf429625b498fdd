r"""The local reconstruction of the corrected interface model: least-squares fits onto kinked spaces.

Shared by the weak form (:func:`nlfem.interface.corrected.corrected_matrix`, fits
to nodal values) and the pointwise operator
(:func:`nlfem.pointwise.operators.evaluate_corrected`, continuous fits over balls);
the model itself is described in :mod:`nlfem.interface.corrected`.  This module
sits below both: it imports numpy and nothing of nlfem.

The space
---------
Around a point ``x`` with signed distance ``d`` to Γ, fields are fitted in the
space of **continuous piecewise polynomials kinked at Γ** (per component,
``ξ = y − x``, ``d_+ = max(d, 0)``, scaled by the fit radius ``R``)

.. math::
    V_1 = \mathrm{span}\{1,\ \xi_j/R,\ d_+/R\},\qquad
    V_2 = V_1 \oplus \mathrm{span}\{\xi_i\xi_j/R^2\ (i \le j),\ d_+\xi_j/R^2\},

5 (degree 1, "kinked affine") or 14 (degree 2, "kinked quadratic") scalar
functions per component (:func:`kinked_basis_size`, :func:`kinked_basis`).  A fit is a
coefficient array ``C`` of shape ``(3, nb)``: ``Πu(y) = C · kinked_basis(ξ, d_+, R)``.
From ``C`` the module derives what the model needs at the foot point ``p`` of
``x`` on Γ: the one-sided gradient and the kink (:func:`gradient_maps`), the
traction jump ``[σ(Πu)]n`` (:func:`traction_jump_matrix`) and the one-sided
Navier operator of a quadratic fit (:func:`navier_of_fit`).  Two fits:

* :func:`point_fit` – discrete least squares to values at points (the vertices
  of a fit ball, weak form): a pseudo-inverse, quadratic where the points
  determine it, else kinked affine;
* :func:`weighted_fit` – weighted (continuous) least squares from a quadrature
  rule of the ball (pointwise operator): the normal equations.
"""
from __future__ import annotations

import warnings

import numpy as np

__all__ = ["KAPPA", "DEGREE", "kinked_basis_size", "kinked_basis", "gradient_maps", "fit_radius",
           "traction_jump_matrix", "navier_of_fit", "point_fit", "weighted_fit"]

#: coefficient of the band-regularised traction term of the pointwise operator: (κ/δ) 1_{|d|<2δ}
#: integrates to 1 across the band, i.e. it is the band average of the surface delta δ_Γ
KAPPA = 0.25
#: degree of the reconstruction space V on a plane (and of the pointwise operator);
#: ``corrected_matrix(degree=None)`` uses :func:`nlfem.interface.corrected.default_degree`
#: (1 on a curved Γ)
DEGREE = 2

_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def kinked_basis_size(degree: int) -> int:
    """Scalar functions of V per component: 5 (degree 1) or 14 (degree 2)."""
    return 5 if degree == 1 else 14


def kinked_basis(xi, dp, R, degree: int) -> np.ndarray:
    r"""Scalar basis of V at offsets ``xi = y − x`` (3, N) with ``dp = d_+(y)``: (nb, N).

    Degree 1: ``1, ξ_j/R, d_+/R``.  Degree 2 adds ``ξ_iξ_j/R²`` (i ≤ j) and
    ``d_+ ξ_j/R²`` (continuous piecewise quadratics kinked at Γ).
    """
    xi = np.asarray(xi, dtype=float) / R
    dp = np.asarray(dp, dtype=float) / R
    rows = [np.ones(xi.shape[1]), xi[0], xi[1], xi[2], dp]
    if degree == 2:
        rows += [xi[i] * xi[j] for i, j in _PAIRS] + [dp * xi[j] for j in range(3)]
    return np.stack(rows)


def gradient_maps(xi_p, n, R, degree: int):
    r"""``(Bg, Ba)``: ``∇Πu_l(p⁻) = Bg c_l`` (3, nb) and ``a_l(p) = Ba c_l`` (nb,) at the foot ``p``.

    ``xi_p = p − x`` is the offset of the closest point of Γ (where ``d_+ = 0``), so
    ``∇Πu(p⁺) = ∇Πu(p⁻) + a ⊗ n``.
    """
    nb = kinked_basis_size(degree)
    Bg = np.zeros((3, nb))
    Ba = np.zeros(nb)
    Bg[:, 1:4] = np.eye(3) / R
    Ba[4] = 1.0 / R
    if degree == 2:
        z = np.asarray(xi_p, dtype=float) / R
        for s_, (i, j) in enumerate(_PAIRS):
            Bg[i, 5 + s_] += z[j] / R
            Bg[j, 5 + s_] += z[i] / R
        Ba[11:14] = z / R
    return Bg, Ba


def fit_radius(d, delta: float) -> np.ndarray:
    """Radius ``R = max(2δ, |d| + δ)`` of the reconstruction ball at signed distance ``d``.

    ``2δ`` is the reach of ``L``; beyond ``|d| = δ`` the ball is widened so that it
    always reaches at least ``δ`` across a plane Γ (the kink coefficient stays
    determined).  In the weak form a ball that still holds no vertex of one phase
    (the convex side of a curved Γ on a coarse mesh) is widened by ``h`` up to 3 times.
    """
    return np.maximum(2.0 * delta, np.abs(np.asarray(d, dtype=float)) + delta)


def traction_jump_matrix(n, R, lam_p, mu_p, lam_m, mu_m, xi_p=None, degree: int = 1):
    r"""``S`` (3 × 3nb) with ``[σ(Πu)]n = S c`` at the foot point, ``c[nb l + f]`` per component.

    With ``G = ∇Πu(p⁻)`` and ``a`` from :func:`gradient_maps`,

    .. math::
        [\sigma(\Pi u)]n = (\lambda_+ - \lambda_-)\,\mathrm{tr}\,G\,n + (\mu_+ - \mu_-)(G + G^T)n
            + \lambda_+ (a\cdot n)\,n + \mu_+ (a + (a\cdot n)\,n);

    degree 1: ``G_{lj} = c[5l+1+j]/R``, ``a_l = c[5l+4]/R``.
    """
    n = np.asarray(n, dtype=float)
    Bg, Ba = gradient_maps(np.zeros(3) if xi_p is None else xi_p, n, R, degree)
    nb = Bg.shape[1]
    S = np.zeros((3, 3, nb))                        # [k, l, f]
    I = np.eye(3)
    nBg = n @ Bg
    for k in range(3):
        for l in range(3):
            S[k, l] = ((lam_p - lam_m) * n[k] * Bg[l] + (mu_p - mu_m) * (I[l, k] * nBg + n[l] * Bg[k])
                       + lam_p * n[k] * n[l] * Ba + mu_p * (I[l, k] + n[l] * n[k]) * Ba)
    return S.reshape(3, 3 * nb)


def navier_of_fit(C, n, R, plus: bool, lam, mu) -> np.ndarray:
    r"""``N(Π u) = μ ΔΠu + (λ+μ) ∇ div Πu`` of a quadratic fit ``C (3, 14)`` on one side.

    Hessians: ``ξ_iξ_j/R²`` gives ``(e_i e_jᵀ + e_j e_iᵀ)/R²``; on the + side
    ``d_+ ξ_j/R²`` gives ``(n e_jᵀ + e_j nᵀ)/R²`` (plane Γ).
    """
    n = np.asarray(n, dtype=float)
    H = np.zeros((3, 3, 3))                              # [component, a, b]
    I = np.eye(3)
    for l in range(3):
        for s_, (i, j) in enumerate(_PAIRS):
            H[l] += C[l, 5 + s_] * (np.outer(I[i], I[j]) + np.outer(I[j], I[i])) / R ** 2
        if plus:
            for j in range(3):
                H[l] += C[l, 11 + j] * (np.outer(n, I[j]) + np.outer(I[j], n)) / R ** 2
    lap = np.einsum("laa->l", H)
    graddiv = np.einsum("mmk->k", H)
    return mu * lap + (lam + mu) * graddiv


def point_fit(xi, dp, R, degree: int, rcond: float = 1e-8):
    r"""Least-squares fit onto V to values at points: ``P`` with ``c_l = P u_l``.

    Parameters
    ----------
    xi : array (3, J)
        Offsets ``y_j − x`` of the points (e.g. the mesh vertices of a fit ball).
    dp : array (J,)
        ``d_+(y_j)``.
    R : float
        Fit radius (scales the basis, :func:`kinked_basis`).
    degree : int
        Highest degree tried: the quadratic fit where the points determine it
        (smallest singular value ≥ ``rcond`` × the largest), else the kinked affine one.
    rcond : float
        Relative singular-value threshold.

    Returns
    -------
    P : ndarray (kinked_basis_size(degree), J)
        The pseudo-inverse of the basis matrix of the degree used (rows beyond its
        size are zero); all zeros when not even the affine fit is determined.
    used : int
        The degree used: 2, 1, or 0 (undetermined).
    sv : tuple of float
        ``(s_min, s_max)`` of the last basis matrix tried (for error messages).
    """
    J = np.asarray(xi).shape[1]
    P = np.zeros((kinked_basis_size(degree), J))
    s = np.zeros(1)
    for deg in range(degree, 0, -1):     # quadratic where determined, else kinked affine
        F = kinked_basis(xi, dp, R, deg).T
        U, s, Vt = np.linalg.svd(F, full_matrices=False)
        if s[-1] >= rcond * s[0]:
            P[:F.shape[1]] = (Vt.T / s) @ U.T           # pseudo-inverse
            return P, deg, (float(s[-1]), float(s[0]))
    return P, 0, (float(s[-1]), float(s[0]))


def weighted_fit(xi, dp, w, values, R, degree: int) -> np.ndarray:
    r"""Weighted least-squares projection onto V: the coefficients ``C`` (3, nb).

    Minimises ``Σ_q w_q |values_q − C · kinked_basis(ξ_q, d_+(y_q), R)|²`` (a
    quadrature rule of the fit ball: the continuous projection over the ball).

    Parameters
    ----------
    xi : array (3, Q)
        Offsets of the quadrature points from the centre.
    dp : array (Q,)
        ``d_+`` at the quadrature points.
    w : array (Q,)
        Quadrature weights.
    values : array (3, Q)
        The field at the quadrature points.
    R : float
        Fit radius.
    degree : int
        1 or 2.
    """
    F = kinked_basis(xi, dp, R, degree)                                 # (nb, Q)
    Fw = F * np.asarray(w, dtype=float)
    return np.linalg.solve(Fw @ F.T, Fw @ np.asarray(values, dtype=float).T).T


#: release 0.2's spellings (``basis_values`` and ``basis_size`` also named the P1/P2 shape
#: functions of the kernels and the monomial count of :mod:`nlfem.surface.corrected`)
_RENAMED = {"basis_values": "kinked_basis", "basis_size": "kinked_basis_size"}


def __getattr__(name):
    """The old spellings of :data:`_RENAMED`, with a DeprecationWarning naming the new one
    (as :func:`nlfem._compat.renamed`, written out: this module imports nothing of nlfem)."""
    new = _RENAMED.get(name)
    if new is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"{__name__}.{name} is deprecated since nlfem 0.3 and will be removed in 0.4: "
                  f"it is now {__name__}.{new} (CHANGELOG.md)", DeprecationWarning, stacklevel=2)
    return globals()[new]
