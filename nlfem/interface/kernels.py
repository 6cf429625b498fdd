"""JIT kernels (numba) for the interface forms of :mod:`nlfem.interface`.

Nothing here is public.  The kernel walks the same rays as the core assembly
(:func:`nlfem.core.kernels.walk_ray`) from the outer quadrature points ``y`` of the
elements near Γ, clips every ray segment to the band ``Γ_w = {|d| < w}`` (``d``
is the P1 interpolant of the signed distance on each element, linear along
the segment, so the clip is exact for planes), and accumulates, per outer
point ``y`` and reached scalar basis function ``g`` (``x = y + r e`` the inner
point, ``γ`` the radial Gauss weight, ``ω`` the direction weight, ``1`` the band
indicator):

* ``TW[g, s] = Σ ω γ 1 μ(x) φ_g(x) (e⊗e)_s``            (L1 cross term, 6 sym. components)
* ``TH[g, j] = Σ ω γ 1 r φ_g(x) e_j``                    (θ̃ and the L2 test map)
* ``TN[g, s, j] = Σ ω γ 1 r φ_g(x) (n⊗n)_s(x) e_j``      (L2 test map, curved Γ)

and per element ``T'`` of the inner points the pair sums
``YY[T', (a, b), s] += W(y) ω γ 1 μ(x) φ_a(x) φ_b(x) (e⊗e)_s`` (L1 inner–inner term).
Symmetric components ``s``: ``(00, 11, 22, 01, 02, 12)``.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..core.kernels import WALK_FULL, WALK_OK, basis_values, sym_outer, walk_ray


@njit(cache=True, nogil=True)
def band_weights(els, A, nbr, edofs, deg, lamq, X, Wq, dirs, dw, gx, gw, delta, halfwidth,
                 dv, nv, muv, lptr, lsets, optr, ocol, oTW, oTH, oTN, YY, loc_of, maxseg):
    """Band-clipped ray sums from the outer points of ``els`` (see module docstring).

    Row ``p = k nq + q`` (element ``els[k]``, point ``q``) owns the entries
    ``optr[p] .. optr[p] + |reach(k)|`` with columns ``ocol`` (scalar dofs) and
    values ``oTW[6 i + s]``, ``oTH[3 i + j]``, ``oTN[18 i + 3 s + j]``.
    Returns the numbers of lost walks and of walks that filled the segment buffers.
    """
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    nd = dirs.shape[0]
    ng = gx.shape[0]
    segT = np.empty(maxseg, np.int64)
    segr0 = np.empty(maxseg)
    segr1 = np.empty(maxseg)
    alpha = np.empty((maxseg, 4))
    beta = np.empty((maxseg, 4))
    x = np.empty(3)
    e = np.empty(3)
    ee = np.empty(6)
    NN = np.empty(6)
    nx = np.empty(3)
    lam = np.empty(4)
    phi = np.empty(nloc)
    maxl = 0
    for k in range(els.shape[0]):
        n = lptr[k + 1] - lptr[k]
        if n > maxl:
            maxl = n
    TW = np.zeros((maxl, 6))
    TH = np.zeros((maxl, 3))
    TN = np.zeros((maxl, 6, 3))
    fails = 0
    full = 0
    w = halfwidth
    for k in range(els.shape[0]):
        T = els[k]
        l0 = lptr[k]
        n = lptr[k + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        for q in range(nq):
            p = k * nq + q
            Wy = Wq[T, q]
            TW[:n, :] = 0.0
            TH[:n, :] = 0.0
            TN[:n, :, :] = 0.0
            for c in range(3):
                x[c] = X[T, q, c]
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                sym_outer(e, ee)
                om = dw[d]
                nseg, R, st = walk_ray(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                if st == WALK_FULL:
                    full += 1
                elif st != WALK_OK:
                    fails += 1
                for s in range(nseg):
                    Tp = segT[s]
                    r0 = segr0[s]
                    r1 = segr1[s]
                    if r1 <= r0:
                        continue
                    # d(r) = d0 + d1 r on this segment (P1 signed distance)
                    d0 = 0.0
                    d1 = 0.0
                    for b in range(4):
                        d0 += alpha[s, b] * dv[Tp, b]
                        d1 += beta[s, b] * dv[Tp, b]
                    if d1 == 0.0:
                        if abs(d0) >= w:
                            continue
                        ra = r0
                        rb = r1
                    else:
                        t0 = (-w - d0) / d1
                        t1 = (w - d0) / d1
                        if t0 > t1:
                            t0, t1 = t1, t0
                        ra = max(r0, t0)
                        rb = min(r1, t1)
                        if rb <= ra:
                            continue
                    L = rb - ra
                    for g in range(ng):
                        rg = ra + L * gx[g]
                        wg = L * gw[g] * om
                        for c in range(4):
                            lam[c] = alpha[s, c] + beta[s, c] * rg
                        basis_values(lam, deg, phi)
                        mux = 0.0
                        for c in range(4):
                            mux += lam[c] * muv[Tp, c]
                        for c in range(3):
                            nx[c] = 0.0
                            for b in range(4):
                                nx[c] += lam[b] * nv[Tp, b, c]
                        nn = np.sqrt(nx[0] * nx[0] + nx[1] * nx[1] + nx[2] * nx[2])
                        if nn > 0.0:
                            for c in range(3):
                                nx[c] /= nn
                        NN[0] = nx[0] * nx[0]
                        NN[1] = nx[1] * nx[1]
                        NN[2] = nx[2] * nx[2]
                        NN[3] = nx[0] * nx[1]
                        NN[4] = nx[0] * nx[2]
                        NN[5] = nx[1] * nx[2]
                        for a in range(nloc):
                            j = loc_of[edofs[Tp, a]]
                            f = wg * phi[a]
                            fm = f * mux
                            fr = f * rg
                            for c in range(6):
                                TW[j, c] += fm * ee[c]
                            for c in range(3):
                                TH[j, c] += fr * e[c]
                            for c6 in range(6):
                                fn = fr * NN[c6]
                                for c in range(3):
                                    TN[j, c6, c] += fn * e[c]
                        kk = 0
                        fy = Wy * wg * mux
                        for a in range(nloc):
                            fa = fy * phi[a]
                            for b in range(a, nloc):
                                fab = fa * phi[b]
                                for c in range(6):
                                    YY[Tp, kk, c] += fab * ee[c]
                                kk += 1
            o = optr[p]
            for i in range(n):
                ocol[o + i] = lsets[l0 + i]
                for c in range(6):
                    oTW[6 * (o + i) + c] = TW[i, c]
                for c in range(3):
                    oTH[3 * (o + i) + c] = TH[i, c]
                for c6 in range(6):
                    for c in range(3):
                        oTN[18 * (o + i) + 3 * c6 + c] = TN[i, c6, c]
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return fails, full
