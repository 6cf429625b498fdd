"""Quadrature on horizon balls cut by parallel planes (private helper of :mod:`nlfem.pointwise`).

A ball ``B_δ(x)`` is integrated in spherical coordinates centred at ``x`` whose polar
axis is the unit normal ``n`` of a family of parallel planes ``{y : d(y) = d_k}``
(``d`` the signed distance along ``n``)::

    ξ = r (√(1−u²) cos φ e₁ + √(1−u²) sin φ e₂ + u n),   dξ = r² dr du dφ,

so that a plane at offset ``s = d_k − d(x)`` from the centre is the curve
``r u = s``.  The rule is a product rule on pieces on which the integrand is smooth:

* ``u ∈ [−1, 1]`` is split at ``u = s_k/δ`` (where the plane meets the sphere
  ``r = δ``); on each ``u``-interval the set of planes a ray crosses inside the ball
  is fixed;
* along each ray, ``r ∈ [0, δ]`` is split at the crossings ``r = s_k/u``;
* ``φ`` uses the periodic trapezoidal rule (exponentially convergent, exact for
  trigonometric polynomials of degree < ``n_φ``).

Gauss–Legendre is used on every piece (numba kernels generate the nodes).  A
``u``-interval that does not contain 0 (``a b > 0``) is cut into geometric panels
``[c, ρc]``, ``ρ ≤ PANEL_RATIO``, counted from its end nearest to 0: the crossing
radius ``s/u`` makes the ``u``-integrand contain terms ``(s/u)^k``, with a pole at
``u = 0`` that comes arbitrarily close when the plane nearly passes through the centre;
on every geometric panel the pole sits at the same relative distance, so Gauss
converges at a fixed rate (≈ 3.7^(−2n)) however close the plane is, at a cost
growing like ``log(δ/|s|)``.

Pieces ending on a "graded" plane (the interface, in the outer ball of the double
integrals, where the dilatation θ(y) has an ``h³ log|h|`` singularity) use the
grading map ``t ↦ t²`` at that end — in ``r`` on the whole piece, in ``u`` on a
short panel (``GRADED_FRACTION``) split off at the end, so that the map never pulls
the pole at ``u = 0`` towards a long panel; for a graded plane through the centre the
rays are graded at ``r = 0`` as well.

Everything is vectorised over centres; the result is a flat list of nodes grouped
by centre (``starts``), to be reduced with :func:`segment_sum` /
:func:`gradient_sum`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

__all__ = ["BallRule", "ball_rule", "ball_counts", "segment_sum", "gradient_sum", "shift_nodes",
           "frame_from_normal", "gauss01"]

#: plane offsets with |s| below this fraction of δ are snapped to 0 (the plane then
#: passes through the centre); the induced error is O(|s|/δ) relative.
SNAP = 1e-13
#: largest ratio b/a of a geometric panel [a, b] of a u-interval not containing 0
PANEL_RATIO = 3.0
#: relative width of the short panel split off at a graded end of a u-interval
GRADED_FRACTION = 0.25


@lru_cache(maxsize=None)
def gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on ``[0, 1]`` (``n`` points)."""
    t, w = np.polynomial.legendre.leggauss(int(n))
    t = 0.5 * (t + 1.0)
    w = 0.5 * w
    t.setflags(write=False)
    w.setflags(write=False)
    return t, w


def frame_from_normal(n: np.ndarray) -> np.ndarray:
    """Orthonormal frame ``(e₁, e₂, n)`` as the rows of a 3×3 array."""
    n = np.asarray(n, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.zeros(3)
    a[np.argmin(np.abs(n))] = 1.0
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.array([e1, e2, n])


@dataclass(frozen=True)
class BallRule:
    """Flat quadrature nodes for ``M`` balls.

    Attributes
    ----------
    xi : (3, N) offsets ``ξ = y − x`` of the nodes from their centre.
    r : (N,) ``|ξ|``.
    omega : (3, N) unit directions ``ξ/|ξ|``.
    w : (N,) weights, including the Jacobian ``r²`` (``Σ w f(ξ) ≈ ∫_{B_δ} f``).
    starts : (M,) index of the first node of every ball (nodes are grouped by ball).
    """

    xi: np.ndarray
    r: np.ndarray
    omega: np.ndarray
    w: np.ndarray
    starts: np.ndarray

    @property
    def owner(self) -> np.ndarray:
        """Ball index of every node, shape (N,)."""
        counts = np.diff(np.append(self.starts, self.w.size))
        return np.repeat(np.arange(self.starts.size), counts)


def segment_sum(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Sum ``values[..., N]`` over the node groups of a :class:`BallRule` (last axis)."""
    return np.add.reduceat(values, starts, axis=-1)


@nb.njit(cache=True, inline="always")
def _gmap(t, ga, gb):
    """Grading map ``t ∈ [0,1] → g`` and ``g'``, ``g'`` vanishing at the graded ends.

    ``ga``/``gb`` ask for grading at ``t = 0`` / ``t = 1``: none ``g = t``; start
    ``g = t²``; end ``g = 1 − (1−t)²``; both ``g = 3t² − 2t³``.
    """
    if ga and gb:
        return 3.0 * t * t - 2.0 * t * t * t, 6.0 * t * (1.0 - t)
    if ga:
        return t * t, 2.0 * t
    if gb:
        return 1.0 - (1.0 - t) * (1.0 - t), 2.0 * (1.0 - t)
    return t, 1.0


@nb.njit(cache=True)
def _sort_breaks(vals, flags, n):
    """Insertion sort of the first ``n`` entries of ``vals`` (with ``flags``)."""
    for i in range(1, n):
        v = vals[i]
        f = flags[i]
        j = i - 1
        while j >= 0 and vals[j] > v:
            vals[j + 1] = vals[j]
            flags[j + 1] = flags[j]
            j -= 1
        vals[j + 1] = v
        flags[j + 1] = f


@nb.njit(cache=True)
def _u_panels(s, delta, gflag, ratio):
    """Panels ``(lo, hi, graded_lo, graded_hi)`` of ``u ∈ [−1, 1]`` for plane offsets ``s``.

    Breakpoints at ``s_k/δ``; an interval not containing 0 is cut into geometric panels
    of ratio ≤ ``ratio`` (counted from its end nearest to 0); an end on a graded plane
    gets its own short panel (``GRADED_FRACTION`` of the adjacent panel) with the
    grading map, so that the map never acts on the long panels (where it would pull
    the pole of ``(s/u)^k`` at ``u = 0`` towards the interval).
    """
    K = s.shape[0]
    ub = np.empty(K + 2)
    ug = np.zeros(K + 2, dtype=np.bool_)
    ub[0] = -1.0
    nb_ = 1
    for k in range(K):
        if abs(s[k]) < delta:
            ub[nb_] = s[k] / delta
            ug[nb_] = gflag[k]
            nb_ += 1
    ub[nb_] = 1.0
    nb_ += 1
    _sort_breaks(ub, ug, nb_)
    # upper bound of the number of panels
    cap = 0
    for j in range(nb_ - 1):
        a, b = ub[j], ub[j + 1]
        if a * b > 0.0:
            cap += int(np.ceil(np.log(max(abs(a), abs(b)) / min(abs(a), abs(b)))
                               / np.log(ratio))) + 3
        else:
            cap += 3
    pan = np.empty((cap, 2))
    pg = np.zeros((cap, 2), dtype=np.bool_)
    npn = 0
    for j in range(nb_ - 1):
        a, b = ub[j], ub[j + 1]
        if not (b > a):
            continue
        first = npn
        if a * b > 0.0:
            near = min(abs(a), abs(b))
            far = max(abs(a), abs(b))
            lr = np.log(far / near)
            m = max(1, int(np.ceil(lr / np.log(ratio) - 1e-9)))
            for i in range(m):
                e0 = near * np.exp(lr * i / m)
                e1 = far if i + 1 == m else near * np.exp(lr * (i + 1) / m)
                if a > 0:
                    pan[npn, 0], pan[npn, 1] = e0, e1
                    npn += 1
                else:
                    # negative side: store in increasing u; fill backwards below
                    pan[npn, 0], pan[npn, 1] = -e1, -e0
                    npn += 1
            if a < 0:   # reverse so that panels increase in u
                i0, i1 = first, npn - 1
                while i0 < i1:
                    t0, t1 = pan[i0, 0], pan[i0, 1]
                    pan[i0, 0], pan[i0, 1] = pan[i1, 0], pan[i1, 1]
                    pan[i1, 0], pan[i1, 1] = t0, t1
                    i0 += 1
                    i1 -= 1
        else:
            pan[npn, 0], pan[npn, 1] = a, b
            npn += 1
        for q in range(first, npn):
            pg[q, 0] = False
            pg[q, 1] = False
        # split off graded end panels
        if ug[j]:
            lo, hi = pan[first, 0], pan[first, 1]
            cut = lo + GRADED_FRACTION * (hi - lo)
            for q in range(npn, first + 1, -1):
                pan[q, 0], pan[q, 1] = pan[q - 1, 0], pan[q - 1, 1]
                pg[q, 0], pg[q, 1] = pg[q - 1, 0], pg[q - 1, 1]
            npn += 1
            pan[first, 0], pan[first, 1] = lo, cut
            pg[first, 0], pg[first, 1] = True, False
            pan[first + 1, 0], pan[first + 1, 1] = cut, hi
            pg[first + 1, 0], pg[first + 1, 1] = False, False
        if ug[j + 1]:
            lo, hi = pan[npn - 1, 0], pan[npn - 1, 1]
            cut = hi - GRADED_FRACTION * (hi - lo)
            pan[npn - 1, 1] = cut
            pan[npn, 0], pan[npn, 1] = cut, hi
            pg[npn, 0], pg[npn, 1] = False, True
            npn += 1
    return pan[:npn], pg[:npn]


@nb.njit(cache=True)
def _one_ball(s, delta, gflag, tu, wu_, tr, wr_, nphi, ratio, fill, xi, rr, om, ww, pos,
              frame, cph, sph):
    """Nodes of one ball (plane offsets ``s``); returns the node count.

    With ``fill`` the nodes are written from index ``pos`` on.
    """
    K = s.shape[0]
    n_u = tu.shape[0]
    n_r = tr.shape[0]
    pan, pg = _u_panels(s, delta, gflag, ratio)
    # a graded plane through the centre: the singular layer starts at r = 0
    g0 = False
    for k in range(K):
        if gflag[k] and s[k] == 0.0:
            g0 = True
    rb = np.empty(K + 2)
    rg = np.zeros(K + 2, dtype=np.bool_)
    wphi = 2.0 * np.pi / nphi
    count = 0
    for ip in range(pan.shape[0]):
        lo, hi = pan[ip, 0], pan[ip, 1]
        if not (hi > lo):
            continue
        for iu in range(n_u):
            g, dg = _gmap(tu[iu], pg[ip, 0], pg[ip, 1])
            u = lo + (hi - lo) * g
            wu = (hi - lo) * dg * wu_[iu]
            if u > 1.0:
                u = 1.0
            elif u < -1.0:
                u = -1.0
            # crossings of this ray with the planes, inside (0, delta)
            rb[0] = 0.0
            rg[0] = g0
            nr = 1
            for k in range(K):
                if abs(s[k]) < delta and u != 0.0:
                    q = s[k] / u
                    if q > 0.0 and q < delta:
                        rb[nr] = q
                        rg[nr] = gflag[k]
                        nr += 1
            rb[nr] = delta
            rg[nr] = False
            nr += 1
            _sort_breaks(rb, rg, nr)
            st = np.sqrt(max(0.0, 1.0 - u * u))
            for jr in range(nr - 1):
                ra = rb[jr]
                rbb = rb[jr + 1]
                if not (rbb > ra):
                    continue
                for ir in range(n_r):
                    g2, dg2 = _gmap(tr[ir], rg[jr], rg[jr + 1])
                    r = ra + (rbb - ra) * g2
                    w = wu * (rbb - ra) * dg2 * wr_[ir] * r * r * wphi
                    if fill:
                        for ip2 in range(nphi):
                            l0 = st * cph[ip2]
                            l1 = st * sph[ip2]
                            idx = pos + count + ip2
                            for c in range(3):
                                o = frame[0, c] * l0 + frame[1, c] * l1 + frame[2, c] * u
                                om[c, idx] = o
                                xi[c, idx] = r * o
                            rr[idx] = r
                            ww[idx] = w
                    count += nphi
    return count


@nb.njit(cache=True)
def _count_all(S, delta, gflag, tu, wu_, tr, wr_, nphi, ratio, frame, cph, sph):
    M = S.shape[0]
    counts = np.empty(M, dtype=np.int64)
    dummy2 = np.empty((3, 1))
    dummy1 = np.empty(1)
    for i in range(M):
        counts[i] = _one_ball(S[i], delta, gflag, tu, wu_, tr, wr_, nphi, ratio, False,
                              dummy2, dummy1, dummy2, dummy1, 0, frame, cph, sph)
    return counts


@nb.njit(cache=True, parallel=False)
def _fill_all(S, delta, gflag, tu, wu_, tr, wr_, nphi, ratio, frame, cph, sph, starts, N):
    M = S.shape[0]
    xi = np.empty((3, N))
    om = np.empty((3, N))
    rr = np.empty(N)
    ww = np.empty(N)
    for i in range(M):
        _one_ball(S[i], delta, gflag, tu, wu_, tr, wr_, nphi, ratio, True,
                  xi, rr, om, ww, starts[i], frame, cph, sph)
    return xi, rr, om, ww


def _prepare(dc, delta, frame, planes, graded, orders):
    dc = np.atleast_1d(np.asarray(dc, dtype=float))
    n_u, n_phi, n_r = (int(o) for o in orders)
    planes = np.asarray(planes, dtype=float).reshape(-1)
    gflag = np.zeros(planes.size, dtype=np.bool_)
    if len(graded):
        gflag[:] = np.asarray(graded, dtype=bool)
    s = planes[None, :] - dc[:, None]
    s = np.ascontiguousarray(np.where(np.abs(s) < SNAP * delta, 0.0, s))
    tu, wu = gauss01(n_u)
    tr, wr = gauss01(n_r)
    phi = 2.0 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    cph, sph = np.cos(phi), np.sin(phi)
    frame = np.ascontiguousarray(frame, dtype=float)
    return (s, float(delta), gflag, tu, wu, tr, wr, n_phi, PANEL_RATIO, frame, cph, sph)


def ball_counts(dc, delta: float, frame: np.ndarray, planes=(), graded=(),
                orders=(8, 8, 8)) -> np.ndarray:
    """Number of nodes :func:`ball_rule` produces for each ball (cheap, for chunking)."""
    return _count_all(*_prepare(dc, delta, frame, planes, graded, orders))


def ball_rule(dc, delta: float, frame: np.ndarray, planes=(), graded=(),
              orders=(8, 8, 8)) -> BallRule:
    """Product rule for ``∫_{B_δ(x)} f(ξ) dξ`` split at planes ``d = d_k``.

    Parameters
    ----------
    dc : array (M,)
        Signed distances ``d(x)`` of the centres along ``frame[2]`` (any reference;
        only the offsets ``d_k − d(x)`` matter).
    delta : float
        Ball radius δ.
    frame : (3, 3)
        Rows ``e₁, e₂, n``.
    planes : sequence of float
        Levels ``d_k`` of the cutting planes (same reference as ``dc``).
    graded : sequence of bool
        Per plane: grade the pieces that end on it (for ``h³ log h`` singularities).
    orders : (n_u, n_φ, n_r)
        Gauss points per ``u``-panel, trapezoid points in ``φ``, Gauss points per
        ``r``-piece.

    Returns
    -------
    BallRule
    """
    args = _prepare(dc, delta, frame, planes, graded, orders)
    counts = _count_all(*args)
    starts = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    N = int(counts.sum())
    xi, r, om, w = _fill_all(*args, starts, N)
    return BallRule(xi=xi, r=r, omega=om, w=w, starts=starts.astype(np.intp))


@nb.njit(cache=True)
def shift_nodes(y, xi, starts):
    """Absolute node positions ``y[:, b] + ξ`` for the nodes of every ball ``b``."""
    M = starts.shape[0]
    N = xi.shape[1]
    z = np.empty((3, N))
    for b in range(M):
        e = starts[b + 1] if b + 1 < M else N
        for k in range(starts[b], e):
            for c in range(3):
                z[c, k] = y[c, b] + xi[c, k]
    return z


@nb.njit(cache=True)
def gradient_sum(vz, vy, om, w, r, starts):
    """``G[:, :, b] = Σ_{nodes of ball b} (w/r) (v(z) − v(y_b)) ⊗ ω``."""
    M = starts.shape[0]
    N = w.shape[0]
    G = np.zeros((3, 3, M))
    for b in range(M):
        e = starts[b + 1] if b + 1 < M else N
        acc = np.zeros((3, 3))
        for k in range(starts[b], e):
            wk = w[k] / r[k]
            for i in range(3):
                di = (vz[i, k] - vy[i, b]) * wk
                for j in range(3):
                    acc[i, j] += di * om[j, k]
        G[:, :, b] = acc
    return G
