"""Independent reference values for the pointwise tests (not part of the package).

Everything here is computed without :mod:`nlfem.pointwise.quadrature`: closed forms, and
for piecewise-linear fields across a plane, 2-D integrals in ``(u, r)`` (the azimuth
integrated analytically) done by adaptive Gauss–Kronrod (``scipy.integrate.quad``).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import quad


def psi_closed(eta):
    """ψ(η) = 1/2 + 9η/8 − 5η³/8 + (3/4)η³ log η on [0, 1], ψ(−η) = 1 − ψ(η)."""
    a = min(abs(eta), 1.0)
    p = 0.5 + 9 * a / 8 - 5 * a ** 3 / 8 + (0.75 * a ** 3 * np.log(a) if a > 0 else 0.0)
    return p if eta >= 0 else 1.0 - p


def one_minus_psi_bruteforce(eta):
    """1 − ψ(η) = 3/|B_1| ∫_{t > η} t (t − η)/|w|² dw (δ = 1, 0 ≤ η ≤ 1), by quad in (t, ρ)."""
    def inner(t):
        # ∫_0^R t (t−η)/(t²+ρ²) 2π ρ dρ = π t (t−η) log((t²+R²)/t²), R² = 1 − t²
        return np.pi * t * (t - eta) * np.log(1.0 / (t * t))
    val, _ = quad(inner, eta, 1.0, epsabs=1e-14, epsrel=1e-13, limit=200)
    return 3.0 / (4.0 * np.pi / 3.0) * val


def _T2(u, n):
    P = np.eye(3) - np.outer(n, n)
    return 2 * np.pi * (u * u * np.outer(n, n) + 0.5 * (1 - u * u) * P)


def _T3(u, n):
    P = np.eye(3) - np.outer(n, n)
    sym = (np.einsum("i,jk->ijk", n, P) + np.einsum("j,ik->ijk", n, P)
           + np.einsum("k,ij->ijk", n, P))
    return 2 * np.pi * (u ** 3 * np.einsum("i,j,k->ijk", n, n, n) + 0.5 * u * (1 - u * u) * sym)


def _qv(f, a, b, pts, dim):
    """Integrate a vector-valued f on [a, b] with break points (component-wise quad)."""
    pts = sorted(p for p in pts if a < p < b)
    edges = [a] + pts + [b]
    out = np.zeros(dim)
    for lo, hi in zip(edges[:-1], edges[1:]):
        for c in range(dim):
            out[c] += quad(lambda t: f(t)[c], lo, hi, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    return out


def piecewise_linear_limits(eta, n, Am, a, lam_p, mu_p, lam_m, mu_m):
    """δ·(Op u)(x) at x = p + ηδ n for u(y) = Am (y−p) + a (n·(y−p))₊ (any δ).

    Returns dict with keys Ls, L1, Ld, L2 (arrays (3,)).  Materials are "+" for
    n·(y−p) ≥ 0.
    """
    n = np.asarray(n, float)
    n = n / np.linalg.norm(n)
    Am = np.asarray(Am, float)
    a = np.asarray(a, float)
    m = 4 * np.pi / 3
    mu = lambda d: mu_p if d >= 0 else mu_m
    c = lambda d: (lam_p - mu_p) if d >= 0 else (lam_m - mu_m)
    mux = mu(eta)
    fpos = lambda d: max(d, 0.0)

    def rbreaks(u):
        if u == 0:
            return []
        return [(-eta) / u, (1 - eta) / u, (-1 - eta) / u]

    ubreaks = [0.0, -eta, 1 - eta, -1 - eta, eta, 1 + eta, -1 + eta]

    def single(weight_y):
        def fu(u):
            T3, T2 = _T3(u, n), _T2(u, n)
            A3 = np.einsum("ijk,jk->i", T3, Am)
            T2a = T2 @ a

            def fr(r):
                d = eta + r * u
                return weight_y(d) * (r * A3 + T2a * (fpos(d) - fpos(eta)))
            return _qv(fr, 0.0, 1.0, rbreaks(u), 3)
        return _qv(fu, -1.0, 1.0, ubreaks, 3)

    Ls = 15 / m * single(lambda d: mux + mu(d))
    L1 = -15 / m * mux * single(lambda d: 1.0)
    jd = float(a @ n)

    def double(coef, base):
        def fu(u):
            def fr(r):
                d = eta + r * u
                return np.array([u * coef(d) * (base + psi_closed(d) * jd) * r])
            return _qv(fr, 0.0, 1.0, rbreaks(u), 1)
        return 4.5 * _qv(fu, -1.0, 1.0, ubreaks, 1)[0]

    Ld = double(c, np.trace(Am)) * n
    L2 = 1.25 * double(mu, float(n @ Am @ n)) * n
    return {"Ls": Ls, "L1": L1, "Ld": Ld, "L2": L2}
