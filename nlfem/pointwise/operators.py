r"""Strong-form LPS operators of Alali & Gunzburger at arbitrary points, to high accuracy.

This module evaluates, for an analytic (vectorised, callable) displacement field ``u``
and analytic materials, the operators of the paper in the whole space (no domain
boundary), with ``w = 1/|ξ|²``, ``m = |B_δ|``, ``c = λ − μ``:

=========  ================================================================================
name       formula (paper label)
=========  ================================================================================
``Ls``     ``15/m ∫_{B_δ(x)} (μ(x)+μ(y)) ξ⊗ξ/|ξ|⁴ (u(y)−u(x)) dy``              (Ldel_s_2)
``Ld``     ``3/m ∫_{B_δ(x)} ξ/|ξ|² [c(x)θ(x) + c(y)θ(y)] dy``                     (Ldel_d_2)
``L``      ``Ls + Ld``                                                           (Ldel0)
``L1``     ``−15/m ∫_{B_δ(x)} μ(x) ξ⊗ξ/|ξ|⁴ (u(y)−u(x)) dy``                     (L*decompose2)
``L2``     ``5/4 · 9/m² [∫∫ μ(y) (ξ·ζ)/(|ξ|²|ζ|²) u(z) dz dy · n] n``           (L*decompose3)
``LGamma`` ``L1 + ¼ Ld′ + L2``                                                   (L_Gamma)
``Lstar``  ``L + 1_{Γ_δ} LGamma``,  ``Γ_δ = {x : dist(x, Γ) < δ}``                  (L*)
=========  ================================================================================

with ``ξ = y − x``, ``ζ = z − y``, the dilatation ``θ_u(y) = 3/m ∫_{B_δ(y)} ζ·(u(z)−u(y))/|ζ|² dz``
and the nonlocal gradient ``𝒢_u(y) = 3/m ∫_{B_δ(y)} (u(z)−u(y)) ⊗ ζ/|ζ|² dz`` (``θ = tr 𝒢``).
In the whole space ``∫_{B_δ(x)} ξ/|ξ|² dy = 0`` (eq. sym), so the ``c(x)θ(x)`` term of
``Ld`` vanishes and ``Ld = Ld′`` (eq. Ldel_d_3); the double integrals are computed as
single integrals of ``𝒢``::

    Ld u(x) = 3/m ∫ ξ/|ξ|² c(y) tr 𝒢_u(y) dy,    L2 u(x) = 5/4 · 3/m [∫ μ(y) 𝒢_u(y) ξ/|ξ|² dy · n] n.

Quadrature
----------
Every ball is integrated in spherical coordinates about its centre with the polar
axis along the interface normal ``n`` (see :mod:`nlfem.pointwise.quadrature`).  When an
interface plane is given, the balls are split *exactly* at it, so that piecewise
smooth fields and materials are integrated at the Gauss rate; the outer ball of the
double integrals is also split at the two planes ``d(y) = ±δ`` where ``B_δ(y)`` starts
to touch Γ (``θ`` and ``𝒢`` are only piecewise smooth in ``y``, with kinks there and
an ``h³ log|h|`` singularity at Γ, which a polynomial grading map removes).  The
orders are raised level by level until two successive levels agree to ``rtol``
relative to ``max(|value|, ∫|integrand|)``, point by point.
"""
from __future__ import annotations

import warnings
from numbers import Real

import numpy as np

from .quadrature import (ball_counts, ball_rule, frame_from_normal, gradient_sum, segment_sum,
                              shift_nodes)
from .elasticity import as_points
from ..core.model import LPS
from ..reconstruction import (DEGREE, KAPPA, fit_radius, kinked_basis, navier_of_fit,
                              traction_jump_matrix, weighted_fit)

__all__ = ["OPERATORS", "evaluate", "nonlocal_gradient", "dilatation", "interface_limits",
           "GAMMA", "psi", "evaluate_corrected"]

OPERATORS = ("Ls", "Ld", "L", "L1", "L2", "LGamma", "Lstar")
#: operators evaluated on request only (not in the default set): ``Lstar_corrected`` is the
#: corrected interface operator of :mod:`nlfem.interface.corrected` (:func:`evaluate_corrected`)
EXTRA_OPERATORS = ("Lstar_corrected",)
_NEEDS_NORMAL = ("L2", "LGamma", "Lstar_corrected")

#: the defect constant γ = 9/2 ∫₀¹ η log(1/η) (1 − ψ(η)) dη = 333/2000 of the dilatation
#: next to an interface (see :func:`psi` and ``docs/verification.md``)
GAMMA = 333.0 / 2000.0

#: quadrature levels (n_u, n_φ, n_r) for the single integrals
SINGLE_LEVELS = ((8, 8, 8), (12, 12, 12), (16, 16, 16), (24, 24, 24), (32, 32, 32),
                 (48, 48, 48))
#: quadrature levels (outer, inner) for the double integrals; every order grows from
#: one level to the next, so that the level-to-level difference sees every direction
DOUBLE_LEVELS = (((6, 6, 6), (6, 5, 4)),
                 ((8, 8, 8), (8, 6, 5)),
                 ((10, 10, 10), (10, 7, 6)),
                 ((13, 12, 13), (12, 8, 7)),
                 ((16, 14, 16), (14, 10, 8)),
                 ((20, 16, 20), (16, 12, 10)),
                 ((24, 20, 24), (20, 14, 12)))

#: number of quadrature nodes processed at once (memory bound: ~100 MB)
_CHUNK_NODES = 1_500_000
#: number of outer nodes of the double integrals processed at once
_CHUNK_OUTER = 100_000


# --------------------------------------------------------------------------- input checks
def _check_points(x) -> np.ndarray:
    x = as_points(x)
    if x.shape[1] == 0:
        raise ValueError("points x must contain at least one point (shape (3, M), M >= 1)")
    if not np.all(np.isfinite(x)):
        raise ValueError("points x must be finite")
    return x


def _field_caller(u):
    if not callable(u):
        raise ValueError(f"the field u must be a vectorised callable mapping points of shape "
                         f"(3, N) to values of shape (3, N); got {type(u).__name__}")

    def call(y: np.ndarray) -> np.ndarray:
        val = np.asarray(u(y), dtype=float)
        if val.shape != y.shape:
            raise ValueError(f"the field u must map points of shape (3, N) to values of shape "
                             f"(3, N); for input shape {y.shape} it returned shape {val.shape}")
        return val

    return call


def _check_model(model) -> LPS:
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    for name in ("lam", "mu"):
        spec = getattr(model, name)
        if not (callable(spec) or isinstance(spec, float)):
            raise ValueError(f"model.{name} is a per-element array; pointwise evaluation needs "
                             "a float or a callable f(x)")
    return model


def _check_interface(interface):
    if interface is None:
        return None
    # a plane: the interface with one normal (``constant_normal``, nlfem.Plane), told by that
    # attribute so that this layer needs nothing of nlfem.interface
    if getattr(interface, "constant_normal", False) is not True:
        raise ValueError("interface must be an nlfem.Plane or None (pointwise evaluation splits "
                         f"balls exactly at planes only); got {type(interface).__name__}")
    return interface


def _check_operators(operators, interface) -> tuple:
    if isinstance(operators, str):
        operators = (operators,)
    ops = tuple(operators)
    if not ops:
        raise ValueError("operators must name at least one of " + ", ".join(OPERATORS))
    bad = [o for o in ops if o not in OPERATORS + EXTRA_OPERATORS]
    if bad:
        raise ValueError(f"unknown operator(s) {bad}; choose from {OPERATORS + EXTRA_OPERATORS}")
    if interface is None:
        if ops == OPERATORS:          # the default set: drop what needs a normal
            ops = tuple(o for o in ops if o not in _NEEDS_NORMAL)
        else:
            need = [o for o in ops if o in _NEEDS_NORMAL]
            if need:
                raise ValueError(f"operator(s) {need} need the interface normal n: pass "
                                 "interface=nlfem.Plane(...)")
    return tuple(dict.fromkeys(ops))


# --------------------------------------------------------------------------- core integrals
class _Setup:
    """Everything the integrals need: field, materials, horizon, geometry."""

    def __init__(self, u, model: LPS, interface):
        self.v = u
        self.model = model
        self.delta = model.horizon
        self.m = model.ball_volume
        self.interface = interface
        if interface is None:
            self.frame = np.eye(3)
            self.n = None
        else:
            self.n = np.asarray(interface.n, dtype=float)
            self.frame = frame_from_normal(self.n)

    def dist(self, x: np.ndarray) -> np.ndarray:
        if self.interface is None:
            return np.zeros(x.shape[1])
        return np.asarray(self.interface.signed_distance(x), dtype=float)

    @property
    def planes_single(self):
        return ((), ()) if self.interface is None else ((0.0,), (False,))

    @property
    def planes_outer(self):
        if self.interface is None:
            return (), ()
        d = self.delta
        return (-d, 0.0, d), (False, True, False)


def _chunks(counts: np.ndarray, budget: int):
    """Split ball indices into consecutive chunks of about ``budget`` nodes."""
    M = counts.size
    start = 0
    csum = np.cumsum(counts)
    while start < M:
        base = csum[start - 1] if start else 0
        stop = int(np.searchsorted(csum, base + budget, side="right"))
        stop = max(stop, start + 1)
        yield start, min(stop, M)
        start = stop


def _single_integrals(S: _Setup, x, vx, mux, orders):
    """``Ia = ∫ ξ⊗ξ/|ξ|⁴ Δu``, ``Ib = ∫ μ(y) ξ⊗ξ/|ξ|⁴ Δu`` and their absolute scales.

    Processed in chunks of points of about ``_CHUNK_NODES`` quadrature nodes.
    """
    planes, graded = S.planes_single
    counts = ball_counts(S.dist(x), S.delta, S.frame, planes, graded, orders)
    parts = [_single_chunk(S, x[:, a:b], vx[:, a:b], mux[a:b], orders)
             for a, b in _chunks(counts, _CHUNK_NODES)]
    return tuple(np.concatenate([p[i] for p in parts], axis=-1) for i in range(4))


def _single_chunk(S: _Setup, x, vx, mux, orders):
    planes, graded = S.planes_single
    R = ball_rule(S.dist(x), S.delta, S.frame, planes, graded, orders)
    own = R.owner
    y = x[:, own] + R.xi
    du = S.v(y) - vx[:, own]
    k = R.w / R.r ** 2 * np.einsum("in,in->n", R.omega, du)           # w (ω·Δu)/r²
    muy = S.model.mu_at(y)
    Ia = segment_sum(R.omega * k, R.starts)
    Ib = segment_sum(R.omega * (k * muy), R.starts)
    scale_s = segment_sum(np.abs(k) * (np.abs(mux[own]) + np.abs(muy)), R.starts)
    scale_1 = segment_sum(np.abs(k), R.starts) * np.abs(mux)
    return Ia, Ib, scale_s, scale_1


def _gradient_at(S: _Setup, y: np.ndarray, orders) -> np.ndarray:
    """Nonlocal gradient ``𝒢_u(y)`` (3, 3, N), balls split at Γ when given."""
    planes, graded = S.planes_single
    dy = S.dist(y)
    N = y.shape[1]
    G = np.empty((3, 3, N))
    counts = ball_counts(dy, S.delta, S.frame, planes, graded, orders)
    vy = S.v(y)
    for a, b in _chunks(counts, _CHUNK_NODES):
        R = ball_rule(dy[a:b], S.delta, S.frame, planes, graded, orders)
        yc = np.ascontiguousarray(y[:, a:b])
        vz = S.v(shift_nodes(yc, R.xi, R.starts))
        G[:, :, a:b] = gradient_sum(vz, np.ascontiguousarray(vy[:, a:b]), R.omega, R.w, R.r,
                                    R.starts)
    return G * (3.0 / S.m)


def _double_integrals(S: _Setup, x, orders_out, orders_in, need_d: bool, need_2: bool):
    """``Jd = ∫ ξ/|ξ|² c(y) tr𝒢(y) dy`` and ``J2 = ∫ μ(y) 𝒢(y) ξ/|ξ|² dy`` with scales.

    Processed in chunks of points of about ``_CHUNK_OUTER`` outer nodes (the inner
    balls are chunked again in :func:`_gradient_at`).
    """
    planes, graded = S.planes_outer
    counts = ball_counts(S.dist(x), S.delta, S.frame, planes, graded, orders_out)
    parts = [_double_chunk(S, x[:, a:b], orders_out, orders_in, need_d, need_2)
             for a, b in _chunks(counts, _CHUNK_OUTER)]
    return {k: np.concatenate([p[k] for p in parts], axis=-1) for k in parts[0]}


def _double_chunk(S: _Setup, x, orders_out, orders_in, need_d: bool, need_2: bool):
    planes, graded = S.planes_outer
    R = ball_rule(S.dist(x), S.delta, S.frame, planes, graded, orders_out)
    own = R.owner
    y = x[:, own] + R.xi
    G = _gradient_at(S, y, orders_in)
    wr = R.w / R.r
    # magnitude of the integrands, for the relative error test: |𝒢| rather than |tr 𝒢|
    # so that an exactly vanishing dilatation is not measured against round-off
    gnorm = wr * np.sqrt(np.einsum("ijn,ijn->n", G, G))
    out = {}
    if need_d:
        cy = S.model.lam_at(y) - S.model.mu_at(y)
        f = wr * cy * np.trace(G)
        out["Jd"] = segment_sum(R.omega * f, R.starts)
        out["Jd_scale"] = segment_sum(np.abs(cy) * gnorm, R.starts)
    if need_2:
        muy = S.model.mu_at(y)
        g = np.einsum("ijn,jn->in", G, R.omega) * (wr * muy)
        out["J2"] = segment_sum(g, R.starts)
        out["J2_scale"] = segment_sum(np.abs(muy) * gnorm, R.starts)
    return out


# --------------------------------------------------------------------------- adaptivity
def _adapt(compute, M: int, levels, rtol: float, what: str, max_level):
    """Raise the quadrature level until two successive levels agree (point by point).

    ``compute(idx, level) -> dict name -> (value (3, k), scale (k,))``.
    Returns (values dict of (3, M) arrays, err (M,) relative estimates, level (M,)).
    """
    nlev = len(levels) if max_level is None else min(len(levels), int(max_level) + 1)
    if nlev < 2:
        raise ValueError("max_level must be >= 1 (two levels are needed for an error estimate)")
    idx = np.arange(M)
    prev = compute(idx, levels[0])
    vals = {k: v[0].copy() for k, v in prev.items()}
    err = np.full(M, np.inf)
    lev = np.zeros(M, dtype=int)
    for ell in range(1, nlev):
        cur = compute(idx, levels[ell])
        e = np.zeros(idx.size)
        for k, (v, sc) in cur.items():
            pv = prev[k][0]
            tol = np.maximum(np.max(np.abs(v), axis=0), sc)
            tol = np.where(tol > 0, tol, 1.0)
            e = np.maximum(e, np.max(np.abs(v - pv), axis=0) / tol)
            vals[k][:, idx] = v
        err[idx] = e
        lev[idx] = ell
        ok = e <= rtol
        if np.all(ok):
            break
        keep = ~ok
        idx = idx[keep]
        prev = {k: (v[:, keep], sc[keep]) for k, (v, sc) in cur.items()}
    else:
        bad = err > rtol
        if np.any(bad):
            warnings.warn(f"pointwise {what} integrals did not reach rtol={rtol:g} at "
                          f"{int(bad.sum())} point(s) (estimated relative error up to "
                          f"{err.max():.2e}); raise max_level or loosen rtol",
                          RuntimeWarning, stacklevel=3)
    return vals, err, lev


# --------------------------------------------------------------------------- public API
def evaluate(u, x, model, interface=None, operators=OPERATORS, rtol: float = 1e-8, *,
             max_level=None, full_output: bool = False):
    r"""Evaluate the paper's operators at points ``x``.

    Parameters
    ----------
    u : callable
        Vectorised field: points of shape ``(3, N)`` → values of shape ``(3, N)``.
        Piecewise smooth fields must be smooth on each side of ``interface``.
    x : array (3, M)
        Evaluation points.
    model : nlfem.LPS
        Horizon δ and Lamé coefficients (floats or callables ``f(x)``; for a two-phase
        material see :func:`nlfem.core.materials.two_phase`).
    interface : nlfem.Plane, optional
        Material interface Γ.  Balls are split exactly at Γ (and the outer balls of
        the double integrals also at ``d = ±δ``).  Needed for ``L2``, ``LGamma`` and
        a non-trivial ``Lstar`` (without it, ``Γ_δ`` is empty and ``Lstar = L``; the
        default operator set then omits ``L2`` and ``LGamma``).
    operators : sequence of str
        Any of ``"Ls", "Ld", "L", "L1", "L2", "LGamma", "Lstar"`` (module docstring
        gives the formulas: eqs. Ldel_s_2, Ldel_d_2/Ldel_d_3, L*decompose2,
        L*decompose3, L_Gamma, L*), or ``"Lstar_corrected"`` (the corrected
        interface operator ``L*_c`` of :mod:`nlfem.interface.corrected`,
        :func:`evaluate_corrected`; not in the
        default set, needs ``interface``).
    rtol : float
        Target relative accuracy.  Quadrature orders are raised until two successive
        levels differ by at most ``rtol · max(|value|, ∫|integrand|)`` at every point
        (the second term keeps the test meaningful when the value cancels to ~0).
    max_level : int, optional
        Highest quadrature level (default: all of :data:`SINGLE_LEVELS` /
        :data:`DOUBLE_LEVELS`).  A :class:`RuntimeWarning` is issued if ``rtol`` is not
        reached.
    full_output : bool
        Also return an ``info`` dict with the error estimates and levels used.

    Returns
    -------
    dict
        Operator name → array of shape ``(3, M)``; with ``full_output`` a tuple
        ``(values, info)``.

    Examples
    --------
    >>> import numpy as np, nlfem
    >>> from nlfem.pointwise import evaluate
    >>> u = lambda y: np.stack([y[0] ** 2, 0 * y[1], 0 * y[2]])
    >>> out = evaluate(u, np.zeros((3, 1)), nlfem.LPS(0.1, 1.0, 1.0), operators=("L",))
    >>> np.round(out["L"][:, 0], 10) + 0.0    # N u = (λ+μ)∇div u + μΔu = (6, 0, 0)
    array([6., 0., 0.])
    """
    v = _field_caller(u)
    x = _check_points(x)
    model = _check_model(model)
    interface = _check_interface(interface)
    ops = _check_operators(operators, interface)
    if not (isinstance(rtol, Real) and np.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol must be a positive number, got {rtol!r}")
    rtol = max(float(rtol), 1e-14)
    if "Lstar_corrected" in ops:
        # L*_c u = L(u − Π_x u) + κ/δ [σ(Π_x u)]n on |d| < 2δ (nlfem.interface.corrected)
        rest = tuple(o for o in ops if o != "Lstar_corrected")
        res = evaluate(u, x, model, interface, rest, rtol, max_level=max_level,
                       full_output=True) if rest else ({}, {})
        vals = dict(res[0])
        vals["Lstar_corrected"] = evaluate_corrected(v, x, model, interface, rtol=rtol,
                                                     max_level=max_level)
        vals = {o: vals[o] for o in ops}
        return (vals, res[1]) if full_output else vals
    S = _Setup(v, model, interface)
    M = x.shape[1]
    vx = v(x)
    if not np.all(np.isfinite(vx)):
        raise ValueError("the field u returned non-finite values at the points x")
    mux = model.mu_at(x)
    in_band = (np.abs(S.dist(x)) < S.delta) if interface is not None else np.zeros(M, bool)
    # which pieces are needed where
    gam_pts = np.ones(M, bool) if "LGamma" in ops else in_band & ("Lstar" in ops)
    need_s = any(o in ops for o in ("Ls", "L", "Lstar"))
    need_1 = "L1" in ops or bool(gam_pts.any())
    need_d = any(o in ops for o in ("Ld", "L", "Lstar", "LGamma"))
    need_2 = "L2" in ops or bool(gam_pts.any())
    c15, c3 = 15.0 / S.m, 3.0 / S.m
    info = {}
    out = {}
    if need_s or need_1:
        def comp_single(idx, orders):
            Ia, Ib, sc_s, sc_1 = _single_integrals(S, x[:, idx], vx[:, idx], mux[idx], orders)
            res = {}
            if need_s:
                res["Ls"] = (c15 * (mux[idx] * Ia + Ib), c15 * sc_s)
            if need_1:
                res["L1"] = (-c15 * mux[idx] * Ia, c15 * sc_1)
            return res
        sv, serr, slev = _adapt(comp_single, M, SINGLE_LEVELS, rtol, "single", max_level)
        out.update(sv)
        info["single_error"], info["single_level"] = serr, slev
    if need_d or need_2:
        pts_2 = np.ones(M, bool) if "L2" in ops else gam_pts
        idx_all = np.arange(M)
        if need_2 and not need_d:
            idx_all = np.nonzero(pts_2)[0]
        sub = x[:, idx_all]

        def comp_double(idx, lv):
            oo, oi = lv
            want2 = need_2 and bool(pts_2[idx_all[idx]].any())
            J = _double_integrals(S, sub[:, idx], oo, oi, need_d, want2)
            res = {}
            if need_d:
                res["Ld"] = (c3 * J["Jd"], c3 * J["Jd_scale"])
            if want2:
                nn = S.n[:, None]
                val = 1.25 * c3 * (nn.T @ J["J2"]) * nn
                res["L2"] = (val, 1.25 * c3 * J["J2_scale"])
            elif need_2:
                res["L2"] = (np.zeros((3, idx.size)), np.zeros(idx.size))
            return res
        dv, derr, dlev = _adapt(comp_double, idx_all.size, DOUBLE_LEVELS, rtol, "double",
                                max_level)
        for k, val in dv.items():
            full = np.zeros((3, M))
            full[:, idx_all] = val
            out[k] = full
        info["double_error"] = np.full(M, np.nan)
        info["double_error"][idx_all] = derr
        info["double_level"] = np.full(M, -1)
        info["double_level"][idx_all] = dlev
    result = {}
    for o in ops:
        if o == "Ls":
            result[o] = out["Ls"]
        elif o == "Ld":
            result[o] = out["Ld"]
        elif o == "L":
            result[o] = out["Ls"] + out["Ld"]
        elif o == "L1":
            result[o] = out["L1"]
        elif o == "L2":
            result[o] = out["L2"]
        elif o == "LGamma":
            result[o] = out["L1"] + 0.25 * out["Ld"] + out["L2"]
        elif o == "Lstar":
            val = out["Ls"] + out["Ld"]
            if interface is not None and in_band.any():
                gam = out["L1"] + 0.25 * out["Ld"] + out["L2"]
                val = val + np.where(in_band[None, :], gam, 0.0)
            result[o] = val
    info["in_band"] = in_band
    info["levels"] = {"single": SINGLE_LEVELS, "double": DOUBLE_LEVELS}
    return (result, info) if full_output else result


def nonlocal_gradient(u, y, model, interface=None, orders=(16, 16, 16)) -> np.ndarray:
    r"""Nonlocal gradient ``𝒢_u(y) = 3/|B_δ| ∫_{B_δ(y)} (u(z)−u(y)) ⊗ (z−y)/|z−y|² dz``.

    Shape ``(3, 3, N)`` with ``[i, j] ↔ u_i ⊗ (z−y)_j`` (so ``𝒢 = ∇u`` for linear ``u``,
    by eq. identity_identity).  The balls are split at ``interface`` when given.
    Fixed ``orders`` ``(n_u, n_φ, n_r)`` (no adaptivity).
    """
    v = _field_caller(u)
    y = _check_points(y)
    S = _Setup(v, _check_model(model), _check_interface(interface))
    return _gradient_at(S, y, orders)


def dilatation(u, y, model, interface=None, orders=(16, 16, 16)) -> np.ndarray:
    r"""Nonlocal dilatation ``θ_u(y) = tr 𝒢_u(y) = 3/|B_δ| ∫ (z−y)·(u(z)−u(y))/|z−y|² dz``."""
    return np.trace(nonlocal_gradient(u, y, model, interface, orders))


def psi(eta) -> np.ndarray:
    r"""Dilatation profile next to a plane kink: ``θ(y) = tr ∇u₋ + [div u] ψ(d(y)/δ)``.

    For a continuous piecewise-linear ``u`` with gradient jump ``a ⊗ n`` across a plane,
    ``𝒢_u(y) = ∇u₋ + ψ(η) a ⊗ n`` exactly, ``η = d(y)/δ``, with

    ``ψ(η) = 1/2 + 9η/8 − 5η³/8 + (3/4) η³ log η`` for ``0 ≤ η ≤ 1``,
    ``ψ(−η) = 1 − ψ(η)``, ``ψ = 0`` for ``η ≤ −1`` and ``1`` for ``η ≥ 1``.

    The paper's Taylor argument (proofs of eq. Ld_7 and Lemma nnn_lemma) replaces ψ by
    the step function ``H(η)``; the difference is what produces ``γ``.
    """
    eta = np.asarray(eta, dtype=float)
    a = np.minimum(np.abs(eta), 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.where(a > 0, a ** 3 * np.log(np.where(a > 0, a, 1.0)), 0.0)
    p = 0.5 + 9 * a / 8 - 5 * a ** 3 / 8 + 0.75 * lg
    return np.where(eta >= 0, p, 1.0 - p)


def interface_limits(grad_plus, grad_minus, lam_plus, mu_plus, lam_minus, mu_minus, normal,
                     corrected: bool = True) -> dict:
    r"""Limits ``lim_{δ→0} δ·(Op u)(x)`` at a point ``x`` of a plane interface Γ.

    For a field continuous across Γ with one-sided gradients ``∇u(x^±)`` (so that
    ``[∇u] = a ⊗ n``) and piecewise-constant materials ("+" where ``n·(x−p) ≥ 0``).

    ``corrected=False`` returns the formulas *as printed* in the paper: eqs. L_s_6,
    Ld_7, L_1_2, nnn (Lemma nnn_lemma), local_of_perid_natural (Prop.
    prop_wrong_interface_conditions), L_sd1 and limdL*2.  ``corrected=True`` returns the
    true limits (measured in ``docs/verification.md``; exact for piecewise-linear u):

    * ``Ls`` as printed (L_s_6 holds); ``L1 = −45/32 μ₊([∇u+∇uᵀ]n + [div u]n −
      [∇u]n·n n)``: eq. L_1_2 is printed with the wrong sign (eq. Ldel_1_1 before it,
      and eq. L_sd1 after it, have the right one);
    * ``Ld = 9/8 [c div u] n − γ (c₊ + c₋) [div u] n``;
    * ``L2 = 45/32 [μ∇u]n·n n − 5/4 γ (μ₊ + μ₋) [div u] n``;
    * ``L = Ls + Ld``, ``Ls + 5/4 Ld + L1`` (key ``"L_sd1"``), ``Lstar = 45/32 [σ]n −
      5/4 γ (λ₊ + λ₋) [div u] n``,

    with ``γ = 333/2000`` (:data:`GAMMA`), ``c = λ − μ``, ``[div u] = [∇u]n·n``.

    Parameters
    ----------
    grad_plus, grad_minus : (3, 3) arrays
        ``∇u(x⁺)``, ``∇u(x⁻)`` with ``(∇u)_ij = ∂u_i/∂x_j`` (e.g. from
        :func:`nlfem.pointwise.elasticity.interface_jumps`).
    lam_plus, mu_plus, lam_minus, mu_minus : float
        Phase Lamé coefficients at ``x``.
    normal : 3-vector
        Normal of Γ, pointing from − to + (normalised here).
    corrected : bool
        True limits (default) or the paper's printed formulas.

    Returns
    -------
    dict
        Keys ``"Ls", "Ld", "L", "L1", "L2", "L_sd1", "Lstar"``; values arrays (3,).
    """
    Ap = np.asarray(grad_plus, dtype=float)
    Am = np.asarray(grad_minus, dtype=float)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if Ap.shape != (3, 3) or Am.shape != (3, 3):
        raise ValueError("grad_plus and grad_minus must be 3x3 arrays (∂u_i/∂x_j)")
    if n.shape != (3,) or np.linalg.norm(n) == 0:
        raise ValueError("normal must be a non-zero 3-vector")
    n = n / np.linalg.norm(n)
    J = Ap - Am
    P = np.eye(3) - np.outer(n, n)
    if np.linalg.norm(J @ P) > 1e-10 * max(1.0, np.linalg.norm(J)):
        raise ValueError("the gradient jump must be of the form a ⊗ n (u continuous across Γ)")
    lp, mp, lm, mm = (float(t) for t in (lam_plus, mu_plus, lam_minus, mu_minus))
    cp, cm = lp - mp, lm - mm
    divp, divm = np.trace(Ap), np.trace(Am)
    jdiv = divp - divm

    def bracket_s(Xp, Xm):   # [(μ₊ + μ) X] with X± the one-sided values
        return 2 * mp * Xp - (mp + mm) * Xm

    Sp, Sm = Ap + Ap.T, Am + Am.T
    k = 45.0 / 32.0
    Ls = k * (bracket_s(Sp, Sm) @ n + bracket_s(divp, divm) * n
              - (bracket_s(Ap, Am) @ n @ n) * n)
    L1 = -k * mp * ((Sp - Sm) @ n + jdiv * n - ((J @ n) @ n) * n)   # sign: eq. Ldel_1_1
    Ld = 9.0 / 8.0 * (cp * divp - cm * divm) * n
    sig_jump = (lp * divp - lm * divm) * n + (mp * Sp - mm * Sm) @ n
    if corrected:
        Ld = Ld - GAMMA * (cp + cm) * jdiv * n
        L2 = k * ((mp * Ap - mm * Am) @ n @ n) * n - 1.25 * GAMMA * (mp + mm) * jdiv * n
        Lsd = Ls + 1.25 * Ld + L1
        Lstar = Lsd + L2
    else:
        L1 = -L1                                                       # eq. L_1_2 as printed
        L2 = k * ((J @ n) @ n) * n                                     # eq. nnn as printed
        Lsd = k * ((lp * divp - lm * divm) * n + (mp * Sp - mm * Sm) @ n
                   - ((J @ n) @ n) * n)                                # eq. L_sd1 as printed
        Lstar = k * sig_jump                                           # eq. limdL*2
    return {"Ls": Ls, "Ld": Ld, "L": Ls + Ld, "L1": L1, "L2": L2, "L_sd1": Lsd, "Lstar": Lstar}


# --------------------------------------------------------------------------- corrected operator
def _ball_fit(u, x, d, interface, R, degree, orders=(24, 24, 24)):
    """Continuous least-squares projection of ``u`` onto V over ``B_R(x)`` (ball split at Γ).

    Returns the coefficients ``(3, nb)`` of :func:`nlfem.reconstruction.kinked_basis`
    for every component (:func:`nlfem.reconstruction.weighted_fit` on a ball rule).
    """
    n = np.asarray(interface.n, dtype=float)
    rule = ball_rule(np.array([d]), R, frame_from_normal(n), (0.0,), (False,), orders)
    y = x[:, None] + rule.xi
    dy = np.asarray(interface.signed_distance(y), dtype=float)
    return weighted_fit(rule.xi, np.maximum(dy, 0.0), rule.w, u(y), R, degree)


def evaluate_corrected(u, x, model: LPS, interface, rtol: float = 1e-10, kappa: float = KAPPA,
                       degree: int = DEGREE, max_level=None):
    r"""``L*_c u`` at points ``x`` (3, M) for a plane interface (:mod:`nlfem.interface.corrected`).

    ``L*_c u = L(u − Π_x u) + N_x(Π_x u) + (κ/δ)[σ(Π_x u)]n`` where ``|d(x)| < 2δ``,
    ``L u`` elsewhere.  ``Π_x u`` is the continuous least-squares projection over
    ``B_R(x)`` (``R`` from :func:`nlfem.reconstruction.fit_radius`; uniform weight,
    ball split exactly at Γ) onto the kinked space of :mod:`nlfem.reconstruction`, and
    ``L(u − Π_x u)(x) = L u(x) − L(Π_x u)(x)`` with both terms from :func:`evaluate`
    (one call for ``L u``, one per point with ``|d| < 2δ`` for ``L(Π_x u)``).

    Parameters
    ----------
    u : callable
        Vectorised field, as for :func:`evaluate`.
    x : array (3, M)
        Evaluation points.
    model : nlfem.LPS
        Horizon and Lamé coefficients (floats or callables).
    interface : nlfem.Plane
        The interface (balls are split at planes only).
    rtol, max_level
        Accuracy of the :func:`evaluate` calls.
    kappa : float
        Coefficient of the band-regularised traction term (default
        :data:`nlfem.reconstruction.KAPPA`).
    degree : int
        Degree of the reconstruction space (1 or 2, default
        :data:`nlfem.reconstruction.DEGREE`).

    Returns
    -------
    ndarray (3, M)
    """
    # a plane: the interface with one normal (``constant_normal``, nlfem.Plane), told by that
    # attribute so that this layer needs nothing of nlfem.interface
    if getattr(interface, "constant_normal", False) is not True:
        raise ValueError("Lstar_corrected needs interface=nlfem.Plane(...) (pointwise balls "
                         "are split at planes only)")
    if degree not in (1, 2):
        raise ValueError(f"degree must be 1 or 2, got {degree!r}")
    x = np.asarray(x, dtype=float)
    delta = model.horizon
    n = np.asarray(interface.n, dtype=float)
    d = np.asarray(interface.signed_distance(x), dtype=float)
    kw = dict(rtol=rtol, max_level=max_level)
    Lu = evaluate(u, x, model, interface, operators=("L",), **kw)["L"]
    out = Lu.copy()
    for k in np.flatnonzero(np.abs(d) < 2.0 * delta):
        xk = x[:, k]
        R = float(fit_radius(d[k], delta))
        C = _ball_fit(u, xk, d[k], interface, R, degree)

        def pi(y, C=C, xk=xk, R=R):
            dp = np.maximum(interface.signed_distance(y), 0.0)
            return C @ kinked_basis(y - xk[:, None], dp, R, degree)

        LPi = evaluate(pi, xk[:, None], model, interface, operators=("L",), **kw)["L"][:, 0]
        eps = 1e-7 * delta
        foot = (xk - d[k] * n)[:, None]
        mats = [float(f(foot + sgn * eps * n[:, None])[0]) for sgn in (1, -1)
                for f in (model.lam_at, model.mu_at)]
        S = traction_jump_matrix(n, R, *mats, xi_p=-d[k] * n, degree=degree)
        lam_x, mu_x = (mats[0], mats[1]) if d[k] >= 0 else (mats[2], mats[3])
        Nvol = navier_of_fit(C, n, R, d[k] >= 0, lam_x, mu_x) if degree == 2 else 0.0
        out[:, k] = Lu[:, k] - LPi + Nvol + (kappa / delta) * (S @ C.ravel())
    return out
