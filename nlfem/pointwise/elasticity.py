r"""Local (classical) linear elasticity quantities for analytic fields and materials.

The comparison targets of :mod:`nlfem.pointwise` (paper §2.2):

* :func:`gradient` — ``(∇v)_ij = ∂v_i/∂x_j``;
* :func:`sigma` — ``σ = λ (div v) I + μ (∇v + ∇vᵀ)`` (eq. sigma);
* :func:`navier` — ``N v = div σ = ∇(λ div v) + div(μ(∇v + ∇vᵀ))`` (eq. N), and its
  parts ``N_s v = ∇(μ div v) + div(μ(∇v+∇vᵀ))``, ``N_d v = ∇((λ−μ) div v)`` (eqs. Ns, Nd);
* :func:`one_sided_gradient`, :func:`interface_jumps`, :func:`traction_jump` — one-sided
  values on a plane Γ and the jumps ``[∇v]``, ``[div v]``, ``[σ]n`` (eq. sigma_jump).

Derivatives are central finite differences of 8th order (one-sided 8th order across Γ):
**exact for polynomial fields and materials of degree ≤ 8** (``navier`` nests two
first-derivative stencils, so it is exact when ``v`` has degree ≤ 9 and ``λ, μ`` such
that ``σ`` has degree ≤ 8), up to rounding.  For smooth fields varying on a length
``ℓ ≫ h`` the truncation error is ``O((h/ℓ)⁸)`` and the rounding error about
``1e-15 · max|v| / h`` per derivative; with the default ``h = 1e-2`` (unit-scale
fields) both are below ``1e-10`` relative.  Choose ``h ≈ ℓ/100`` for other scales, and
keep the stencil (width ``8h`` per derivative, ``16h`` for :func:`navier`) on one
side of a material interface.
"""
from __future__ import annotations

from math import comb
from numbers import Real

import numpy as np

from ..core.model import check_number_or_callable
from .quadrature import frame_from_normal

__all__ = ["gradient", "divergence", "sigma", "navier", "navier_parts", "one_sided_gradient",
           "one_sided_value", "interface_jumps", "traction_jump", "bimaterial_gradient"]

# 8th-order central first derivative: f'(0) ≈ Σ_k C[k] (f(k h) − f(−k h)) / h
_CENTRAL = np.array([4 / 5, -1 / 5, 4 / 105, -1 / 280])
# 8th-order one-sided first derivative from f(0), f(h), ..., f(8h)
_FORWARD = np.array([-761 / 280, 8, -14, 56 / 3, -35 / 2, 56 / 5, -14 / 3, 8 / 7, -1 / 8])
# extrapolation to 0 from f(h), ..., f(8h): weights (−1)^{k+1} C(8, k), exact for degree ≤ 7
_EXTRAP = np.array([(-1) ** (k + 1) * comb(8, k) for k in range(1, 9)], dtype=float)


def as_points(x) -> np.ndarray:
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("points x must be a real array of shape (3, M)") from None
    if x.ndim != 2 or x.shape[0] != 3:
        raise ValueError(f"points x must have shape (3, M), got shape {x.shape}")
    return x


def _field(v):
    if not callable(v):
        raise ValueError(f"the field v must be a vectorised callable (3, N) -> (3, N); got "
                         f"{type(v).__name__}")

    def call(y):
        val = np.asarray(v(y), dtype=float)
        if val.shape != y.shape:
            raise ValueError(f"the field must map points of shape {y.shape} to the same shape, "
                             f"got {val.shape}")
        return val

    return call


def _coef(c, name):
    c = check_number_or_callable(name, c)
    if callable(c):
        def call(y):
            val = np.asarray(c(y), dtype=float)
            return np.broadcast_to(val, y.shape[1:])
        return call
    return lambda y: np.full(y.shape[1:], c)


def _step(h):
    if not (isinstance(h, Real) and np.isfinite(h) and h > 0):
        raise ValueError(f"finite-difference step h must be > 0, got {h!r}")
    return float(h)


def _grad_of(fun, x: np.ndarray, h: float) -> np.ndarray:
    """Central 8th-order gradient of a tensor-valued ``fun`` (shape (..., N) → (..., 3, N))."""
    M = x.shape[1]
    k = np.arange(1, 5)
    offs = np.concatenate([k, -k]).astype(float) * h                  # (8,)
    pts = x[:, None, None, :] + (np.eye(3)[:, :, None, None] * offs[None, None, :, None])
    # pts: (3 coords, 3 directions, 8 offsets, M)
    vals = fun(pts.reshape(3, -1))
    vals = vals.reshape(vals.shape[:-1] + (3, 8, M))
    diff = vals[..., :4, :] - vals[..., 4:, :]                         # (..., 3, 4, M)
    return np.einsum("...jkm,k->...jm", diff, _CENTRAL) / h


def gradient(v, x, h: float = 1e-2) -> np.ndarray:
    """``(∇v)_ij = ∂v_i/∂x_j`` at points ``x`` (3, M); returns shape (3, 3, M)."""
    return _grad_of(_field(v), as_points(x), _step(h))


def divergence(v, x, h: float = 1e-2) -> np.ndarray:
    """``div v`` at points ``x`` (3, M); returns shape (M,)."""
    return np.trace(gradient(v, x, h))


def _sigma_fun(v, lam, mu, h):
    def sig(y):
        G = _grad_of(v, y, h)
        div = np.trace(G)
        lm, mm = lam(y), mu(y)
        return lm * div * np.eye(3)[:, :, None] + mm * (G + G.transpose(1, 0, 2))
    return sig


def sigma(v, x, lam, mu, h: float = 1e-2) -> np.ndarray:
    """Cauchy stress ``σ = λ (div v) I + μ (∇v + ∇vᵀ)`` (eq. sigma), shape (3, 3, M)."""
    return _sigma_fun(_field(v), _coef(lam, "lam"), _coef(mu, "mu"), _step(h))(as_points(x))


def navier(v, x, lam, mu, h: float = 1e-2) -> np.ndarray:
    """Navier operator ``N v = div σ = ∇(λ div v) + div(μ(∇v+∇vᵀ))`` (eq. N), shape (3, M).

    ``lam``, ``mu``: floats or callables ``f(x)`` (smooth near ``x``).
    """
    x = as_points(x)
    h = _step(h)
    sig = _sigma_fun(_field(v), _coef(lam, "lam"), _coef(mu, "mu"), h)
    D = _grad_of(sig, x, h)                                            # (3, 3, 3, M): ∂_k σ_ij
    return np.einsum("ijjm->im", D)


def navier_parts(v, x, lam, mu, h: float = 1e-2) -> tuple[np.ndarray, np.ndarray]:
    """``(N_s v, N_d v)`` of eqs. Ns, Nd: the limits of ``Ls`` and ``Ld`` (Props. prop1, prop2).

    ``N_s v = ∇(μ div v) + div(μ(∇v + ∇vᵀ))`` is the Navier operator with λ replaced by μ,
    and ``N_d v = N v − N_s v = ∇((λ − μ) div v)``.
    """
    Ns = navier(v, x, mu, mu, h)
    N = navier(v, x, lam, mu, h)
    return Ns, N - Ns


# ----------------------------------------------------------------------------- interfaces
def _on_plane(plane, x, h):
    d = np.asarray(plane.signed_distance(x), dtype=float)
    if np.any(np.abs(d) > 1e-9 * max(1.0, float(np.abs(x).max()))):
        raise ValueError("one-sided values are defined at points of the interface plane; "
                         f"got points at distance up to {np.abs(d).max():.3g}")
    return d


def _side_sign(side) -> float:
    if side in ("+", 1, +1):
        return 1.0
    if side in ("-", -1):
        return -1.0
    raise ValueError(f"side must be '+' or '-', got {side!r}")


def one_sided_value(f, x, plane, side, h: float = 1e-2) -> np.ndarray:
    """Limit ``f(x^±)`` of a scalar callable at points ``x`` of Γ from side ``side``.

    Polynomial extrapolation from ``f(x ± k h n)``, ``k = 1..8`` (exact for pieces of
    degree ≤ 7); use it for piecewise smooth materials.
    """
    x = as_points(x)
    h = _step(h)
    _on_plane(plane, x, h)
    sgn = _side_sign(side)
    fun = _coef(f, "f")
    n = np.asarray(plane.n, dtype=float)
    k = np.arange(1, 9, dtype=float)
    pts = x[:, None, :] + sgn * h * k[None, :, None] * n[:, None, None]   # (3, 8, M)
    vals = fun(pts.reshape(3, -1)).reshape(8, -1)
    return _EXTRAP @ vals


def one_sided_gradient(v, x, plane, side, h: float = 1e-2) -> np.ndarray:
    """``∇v(x^±)`` at points ``x`` of a plane Γ, for ``v`` continuous across Γ.

    Tangential derivatives by central differences along Γ (``v`` is continuous, so they
    agree on both sides), the normal derivative by an 8th-order one-sided stencil
    ``x ± k h n``, ``k = 0..8``.  Shape (3, 3, M).
    """
    v = _field(v)
    x = as_points(x)
    h = _step(h)
    _on_plane(plane, x, h)
    sgn = _side_sign(side)
    n = np.asarray(plane.n, dtype=float)
    e1, e2, _ = frame_from_normal(n)
    M = x.shape[1]
    k = np.arange(1, 5, dtype=float)
    offs = np.concatenate([k, -k]) * h
    tang = []
    for t in (e1, e2):
        pts = x[:, None, :] + t[:, None, None] * offs[None, :, None]       # (3, 8, M)
        vals = v(pts.reshape(3, -1)).reshape(3, 8, M)
        tang.append(np.einsum("ikm,k->im", vals[:, :4] - vals[:, 4:], _CENTRAL) / h)
    kk = np.arange(0, 9, dtype=float)
    pts = x[:, None, :] + sgn * h * kk[None, :, None] * n[:, None, None]    # (3, 9, M)
    vals = v(pts.reshape(3, -1)).reshape(3, 9, M)
    dn = sgn * np.einsum("ikm,k->im", vals, _FORWARD) / h
    # ∇v = Σ_a (∂_{e_a} v) ⊗ e_a
    return (tang[0][:, None, :] * e1[None, :, None] + tang[1][:, None, :] * e2[None, :, None]
            + dn[:, None, :] * n[None, :, None])


def interface_jumps(v, x, plane, lam, mu, h: float = 1e-2) -> dict:
    """One-sided data and jumps at points ``x`` of a plane Γ.

    Returns a dict with ``grad_plus``, ``grad_minus`` (3, 3, M), ``lam_plus``,
    ``lam_minus``, ``mu_plus``, ``mu_minus`` (M,), ``jump_grad`` ``[∇v]`` (3, 3, M),
    ``jump_div`` ``[div v]`` (M,), ``sigma_plus``, ``sigma_minus`` (3, 3, M) and
    ``traction_jump`` ``[σ]n = [λ div v]n + [μ(∇v+∇vᵀ)]n`` (eq. sigma_jump), (3, M).
    """
    x = as_points(x)
    n = np.asarray(plane.n, dtype=float)
    Gp = one_sided_gradient(v, x, plane, "+", h)
    Gm = one_sided_gradient(v, x, plane, "-", h)
    lp, lm = one_sided_value(lam, x, plane, "+", h), one_sided_value(lam, x, plane, "-", h)
    mp, mm = one_sided_value(mu, x, plane, "+", h), one_sided_value(mu, x, plane, "-", h)
    I = np.eye(3)[:, :, None]
    Sp = lp * np.trace(Gp) * I + mp * (Gp + Gp.transpose(1, 0, 2))
    Sm = lm * np.trace(Gm) * I + mm * (Gm + Gm.transpose(1, 0, 2))
    return {"grad_plus": Gp, "grad_minus": Gm, "lam_plus": lp, "lam_minus": lm,
            "mu_plus": mp, "mu_minus": mm, "jump_grad": Gp - Gm,
            "jump_div": np.trace(Gp) - np.trace(Gm), "sigma_plus": Sp, "sigma_minus": Sm,
            "traction_jump": np.einsum("ijm,j->im", Sp - Sm, n)}


def traction_jump(v, x, plane, lam, mu, h: float = 1e-2) -> np.ndarray:
    """``[σ]n = σ(x⁺)n − σ(x⁻)n`` at points ``x`` of a plane Γ (eq. sigma_jump), (3, M)."""
    return interface_jumps(v, x, plane, lam, mu, h)["traction_jump"]


def bimaterial_gradient(grad_minus, normal, lam_plus, mu_plus, lam_minus, mu_minus) -> np.ndarray:
    """``∇u₊`` of the piecewise-linear bimaterial solution with given ``∇u₋``.

    The field ``u = ∇u± (x − p)`` is continuous across the plane (``∇u₊ = ∇u₋ + a ⊗ n``)
    and has continuous traction (``[σ]n = 0``, eq. interface_pde0_3): with
    ``b = σ₋n − λ₊ (tr∇u₋) n − μ₊ (∇u₋ + ∇u₋ᵀ) n``,
    ``a·n = b·n / (λ₊ + 2μ₊)`` and ``a = (b − (λ₊ + μ₊)(a·n) n) / μ₊``.
    Then ``[div u] = a·n``, non-zero in general (e.g. uniaxial tension across Γ).
    """
    Am = np.asarray(grad_minus, dtype=float)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if Am.shape != (3, 3) or n.shape != (3,) or np.linalg.norm(n) == 0:
        raise ValueError("grad_minus must be 3x3 and normal a non-zero 3-vector")
    n = n / np.linalg.norm(n)
    lp, mp, lm, mm = (float(t) for t in (lam_plus, mu_plus, lam_minus, mu_minus))
    sig_m_n = lm * np.trace(Am) * n + mm * (Am + Am.T) @ n
    b = sig_m_n - lp * np.trace(Am) * n - mp * (Am + Am.T) @ n
    an = (b @ n) / (lp + 2 * mp)
    a = (b - (lp + mp) * an * n) / mp
    return Am + np.outer(a, n)
