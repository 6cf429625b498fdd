"""JIT kernels (numba) of :mod:`nlfem.surface`; nothing here is public.

* :func:`mirrored_difference` – the change of the LPS form when the rays of the outer
  points near the boundary get the mirrored weights ``ω_d s_d(x)``
  (:mod:`nlfem.surface.weights`);
* :func:`scatter_pairs` – the y–y blocks of that change, collected per crossed element;
* :func:`row_moments` – ``(K − K_loc)[i] B`` over the stored entries of the replaced rows
  (:mod:`nlfem.surface.corrected`);
* :func:`gram` – the Gram matrices of the polynomial fits.

Notation and the ray expansion of the forms as in :mod:`nlfem.core.kernels` (whose walk
and basis functions are reused).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..core.kernels import (WALK_FULL, WALK_OK, basis_values, find_column, pair_factor,
                            sym_outer, walk_ray)


@njit(cache=True, nogil=True)
def mirrored_difference(els, A, nbr, edofs, deg, lamq, X, dirs, dw, opp, gx, gw, delta, maxseg,
                        Wq, cq, muv, cshear, cdil, with_dil, lptr, lsets, bptr, bind, mode,
                        out, YY, loc_of, tol):
    """Add ``K_s − K`` of the outer points of elements ``els[k]`` (reach set ``k``) into ``out``.

    Every ray of a point is walked once (segments kept per direction); a point whose
    factors are all 1 (no pair cut) is skipped.  Shear: the bond terms with weight
    ``ω (s − 1)`` (x–x half + x–y rows of the own dofs, mirrored at the scatter; y–y
    per crossed element into ``YY[T, pair, 6]``).  Dilatation (``with_dil``):
    ``W (λ−μ) (D̃ D̃ᵀ − D Dᵀ) = W (λ−μ) ((D + ΔD) ΔDᵀ + ΔD Dᵀ)`` over the reach set.
    ``out[9 p + 3u + v]``: entry (u, v) of block ``p`` of the pattern ``bptr, bind``.
    Returns ``(points changed, lost walks, full buffers, missing blocks)``.
    """
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    nd = dirs.shape[0]
    ng = gx.shape[0]
    npair = nloc * (nloc + 1) // 2
    segT = np.empty((nd, maxseg), np.int64)
    segr0 = np.empty((nd, maxseg))
    segr1 = np.empty((nd, maxseg))
    alpha = np.empty((nd, maxseg, 4))
    beta = np.empty((nd, maxseg, 4))
    nseg = np.zeros(nd, np.int64)
    x = np.empty(3)
    e = np.empty(3)
    ee = np.empty(6)
    lam = np.empty(4)
    phi = np.empty(nloc)
    phix = np.empty(nloc)
    Cb = np.empty(nloc)
    Db = np.empty(nloc)
    Pd = np.empty(npair)
    maxl = 0
    for k in range(els.shape[0]):
        n = lptr[k + 1] - lptr[k]
        if n > maxl:
            maxl = n
    Krow = np.zeros((3 * nloc, 3 * maxl))
    C = np.zeros((maxl, 6))
    Mxx = np.zeros(6)
    D = np.zeros((nq, 3 * maxl))
    dD = np.zeros((nq, 3 * maxl))
    wc = np.zeros(nq)
    Lr = np.zeros(nd)
    fac = np.zeros(nd)
    ownloc = np.empty(nloc, np.int64)
    Rrow = np.zeros((3, 3 * maxl))
    changed = 0
    fails = 0
    full = 0
    miss = 0
    for k in range(els.shape[0]):
        T = els[k]
        l0 = lptr[k]
        n = lptr[k + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        for a in range(nloc):
            ownloc[a] = loc_of[edofs[T, a]]
        anyq = False
        for q in range(nq):
            for c in range(3):
                x[c] = X[T, q, c]
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                ns, Rr, st = walk_ray(T, x, e, delta, A, nbr, segT[d], segr0[d], segr1[d],
                                      alpha[d], beta[d])
                if st == WALK_FULL:
                    full += 1
                elif st != WALK_OK:
                    fails += 1
                nseg[d] = ns
                Lr[d] = Rr
            some = False
            for d in range(nd):
                f = pair_factor(Lr[d], Lr[opp[d]], delta, mode) - 1.0
                if abs(f) <= tol:
                    f = 0.0
                else:
                    some = True
                fac[d] = dw[d] * f
            wc[q] = 0.0
            if not some:
                continue
            if not anyq:
                anyq = True
                Krow[:, :3 * n] = 0.0
                if with_dil:
                    D[:, :3 * n] = 0.0
                    dD[:, :3 * n] = 0.0
            changed += 1
            if with_dil:
                wc[q] = Wq[T, q] * cq[T, q]
            for c in range(4):
                lam[c] = lamq[q, c]
            basis_values(lam, deg, phix)
            mux = 0.0
            for c in range(4):
                mux += lam[c] * muv[T, c]
            Ws = cshear * Wq[T, q]
            C[:n, :] = 0.0
            Mxx[:] = 0.0
            for d in range(nd):
                om = fac[d]
                if om == 0.0 and not with_dil:
                    continue
                for c in range(3):
                    e[c] = dirs[d, c]
                sym_outer(e, ee)
                S0 = 0.0
                for s in range(nseg[d]):
                    Tp = segT[d, s]
                    r0 = segr0[d, s]
                    L = segr1[d, s] - r0
                    if L <= 0.0:
                        continue
                    for a in range(nloc):
                        Cb[a] = 0.0
                        Db[a] = 0.0
                    for kk in range(npair):
                        Pd[kk] = 0.0
                    for g in range(ng):
                        rg = r0 + L * gx[g]
                        wl = L * gw[g]
                        for c in range(4):
                            lam[c] = alpha[d, s, c] + beta[d, s, c] * rg
                        basis_values(lam, deg, phi)
                        muy = 0.0
                        for c in range(4):
                            muy += lam[c] * muv[Tp, c]
                        sw = wl * om * (mux + muy)
                        S0 += sw
                        kk = 0
                        for a in range(nloc):
                            Cb[a] += sw * phi[a]
                            Db[a] += wl * rg * phi[a]
                            sa = Ws * sw * phi[a]
                            for b in range(a, nloc):
                                Pd[kk] += sa * phi[b]
                                kk += 1
                    if om != 0.0:
                        for kk in range(npair):
                            for c in range(6):
                                YY[Tp, kk, c] += Pd[kk] * ee[c]
                    for a in range(nloc):
                        j = loc_of[edofs[Tp, a]]
                        if j < 0:
                            miss += 1
                            continue
                        if om != 0.0:
                            for c in range(6):
                                C[j, c] += Cb[a] * ee[c]
                        if with_dil:
                            f0 = cdil * dw[d] * Db[a]
                            f1 = cdil * om * Db[a]
                            for c in range(3):
                                D[q, 3 * j + c] += f0 * e[c]
                                dD[q, 3 * j + c] += f1 * e[c]
                for c in range(6):
                    Mxx[c] += S0 * ee[c]
                if with_dil:
                    half = 0.5 * Lr[d] * Lr[d]
                    for a in range(nloc):
                        ia = ownloc[a]
                        for c in range(3):
                            D[q, 3 * ia + c] -= cdil * dw[d] * half * phix[a] * e[c]
                            dD[q, 3 * ia + c] -= cdil * om * half * phix[a] * e[c]
            # x–x (half; the mirror adds the other half) and x–y shear blocks of this point
            for a in range(nloc):
                for b in range(nloc):
                    ib = ownloc[b]
                    f = 0.5 * Ws * phix[a] * phix[b]
                    Krow[3 * a + 0, 3 * ib + 0] += f * Mxx[0]
                    Krow[3 * a + 1, 3 * ib + 1] += f * Mxx[1]
                    Krow[3 * a + 2, 3 * ib + 2] += f * Mxx[2]
                    Krow[3 * a + 0, 3 * ib + 1] += f * Mxx[3]
                    Krow[3 * a + 1, 3 * ib + 0] += f * Mxx[3]
                    Krow[3 * a + 0, 3 * ib + 2] += f * Mxx[4]
                    Krow[3 * a + 2, 3 * ib + 0] += f * Mxx[4]
                    Krow[3 * a + 1, 3 * ib + 2] += f * Mxx[5]
                    Krow[3 * a + 2, 3 * ib + 1] += f * Mxx[5]
            for a in range(nloc):
                f = -Ws * phix[a]
                for j in range(n):
                    Krow[3 * a + 0, 3 * j + 0] += f * C[j, 0]
                    Krow[3 * a + 1, 3 * j + 1] += f * C[j, 1]
                    Krow[3 * a + 2, 3 * j + 2] += f * C[j, 2]
                    Krow[3 * a + 0, 3 * j + 1] += f * C[j, 3]
                    Krow[3 * a + 1, 3 * j + 0] += f * C[j, 3]
                    Krow[3 * a + 0, 3 * j + 2] += f * C[j, 4]
                    Krow[3 * a + 2, 3 * j + 0] += f * C[j, 4]
                    Krow[3 * a + 1, 3 * j + 2] += f * C[j, 5]
                    Krow[3 * a + 2, 3 * j + 1] += f * C[j, 5]
        if anyq:
            # shear rows of the own dofs and their mirror blocks
            for a in range(nloc):
                ga = edofs[T, a]
                for j in range(n):
                    gj = lsets[l0 + j]
                    nz = False
                    for u in range(3):
                        for v in range(3):
                            if Krow[3 * a + u, 3 * j + v] != 0.0:
                                nz = True
                    if not nz:
                        continue
                    p = find_column(bptr, bind, ga, gj)
                    p2 = find_column(bptr, bind, gj, ga)
                    if p < 0 or p2 < 0:
                        miss += 1
                        continue
                    for u in range(3):
                        for v in range(3):
                            val = Krow[3 * a + u, 3 * j + v]
                            out[9 * p + 3 * u + v] += val
                            out[9 * p2 + 3 * v + u] += val
            # dilatation: W (λ−μ) ((D + ΔD) ΔDᵀ + ΔD Dᵀ), row by row over the reach set; the
            # change is symmetric: blocks j ≥ i are formed and mirrored to (j, i)
            if with_dil:
                for i in range(n):
                    gi = lsets[l0 + i]
                    nz = False
                    t0 = 3 * i
                    for u in range(3):
                        for t in range(t0, 3 * n):
                            Rrow[u, t] = 0.0
                    for q in range(nq):
                        w = wc[q]
                        if w == 0.0:
                            continue
                        for u in range(3):
                            di = D[q, 3 * i + u]
                            ddi = dD[q, 3 * i + u]
                            if di == 0.0 and ddi == 0.0:
                                continue
                            nz = True
                            a1 = w * (di + ddi)
                            a2 = w * ddi
                            for t in range(t0, 3 * n):
                                Rrow[u, t] += a1 * dD[q, t] + a2 * D[q, t]
                    if not nz:
                        continue
                    p = bptr[gi]
                    end = bptr[gi + 1]
                    for j in range(i, n):
                        gj = lsets[l0 + j]
                        while p < end and bind[p] < gj:
                            p += 1
                        if p == end or bind[p] != gj:
                            miss += 1
                            continue
                        for u in range(3):
                            for v in range(3):
                                out[9 * p + 3 * u + v] += Rrow[u, 3 * j + v]
                        if j > i:
                            p2 = find_column(bptr, bind, gj, gi)
                            if p2 < 0:
                                miss += 1
                                continue
                            for u in range(3):
                                for v in range(3):
                                    out[9 * p2 + 3 * v + u] += Rrow[u, 3 * j + v]
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return changed, fails, full, miss


@njit(cache=True, nogil=True)
def scatter_pairs(YY, edofs, touched, bptr, bind, out):
    """Add the y–y blocks ``YY[T, pair(a ≤ b), 6]`` of the elements ``touched`` into ``out``."""
    miss = 0
    nloc = edofs.shape[1]
    blk = np.empty((3, 3))
    for t in range(touched.shape[0]):
        T = touched[t]
        kk = 0
        for a in range(nloc):
            for b in range(a, nloc):
                blk[0, 0] = YY[T, kk, 0]
                blk[1, 1] = YY[T, kk, 1]
                blk[2, 2] = YY[T, kk, 2]
                blk[0, 1] = YY[T, kk, 3]
                blk[1, 0] = YY[T, kk, 3]
                blk[0, 2] = YY[T, kk, 4]
                blk[2, 0] = YY[T, kk, 4]
                blk[1, 2] = YY[T, kk, 5]
                blk[2, 1] = YY[T, kk, 5]
                kk += 1
                ga = edofs[T, a]
                gb = edofs[T, b]
                p = find_column(bptr, bind, ga, gb)
                if p < 0:
                    miss += 1
                    continue
                for u in range(3):
                    for v in range(3):
                        out[9 * p + 3 * u + v] += blk[u, v]
                if a != b:
                    p = find_column(bptr, bind, gb, ga)
                    if p < 0:
                        miss += 1
                        continue
                    for u in range(3):
                        for v in range(3):
                            out[9 * p + 3 * u + v] += blk[v, u]
    return miss


@njit(cache=True, nogil=True)
def row_moments(rows, centre_of, indptr, indices, data, lptr, lind, ldat, X, R, ex, Z):
    """``Z[r, l, f] = Σ_j (K − K_loc)[rows[r], 3j + l] b_f((X_j − X_c)/R_r)`` (c = centre_of[r]).

    ``b_f(z) = z^ex[f]`` (scaled monomials), ``K`` and ``K_loc`` given as CSR arrays.
    """
    nb = Z.shape[2]
    pw = np.empty((3, 4))
    for r in range(rows.size):
        i = rows[r]
        c = centre_of[r]
        inv = 1.0 / R[r]
        for which in range(2):
            if which == 0:
                ip, ind, dat, sgn = indptr, indices, data, 1.0
            else:
                ip, ind, dat, sgn = lptr, lind, ldat, -1.0
            for p in range(ip[i], ip[i + 1]):
                col = ind[p]
                j = col // 3
                l_ = col - 3 * j
                v = sgn * dat[p]
                for k in range(3):
                    zk = (X[k, j] - X[k, c]) * inv
                    pw[k, 0] = 1.0
                    pw[k, 1] = zk
                    pw[k, 2] = zk * zk
                    pw[k, 3] = zk * zk * zk
                for f in range(nb):
                    Z[r, l_, f] += v * pw[0, ex[f, 0]] * pw[1, ex[f, 1]] * pw[2, ex[f, 2]]


@njit(cache=True, nogil=True)
def gram(G, owner, F):
    """``G[o] += F[p] F[p]ᵀ`` for every fit pair ``p`` of centre ``o = owner[p]``."""
    for p in range(F.shape[0]):
        o = owner[p]
        for a in range(F.shape[1]):
            fa = F[p, a]
            for b in range(F.shape[1]):
                G[o, a, b] += fa * F[p, b]
