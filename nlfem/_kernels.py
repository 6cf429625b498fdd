"""JIT kernels (numba) for the ray-walking assembly of the LPS forms.

These are the hot loops behind :mod:`nlfem.assembly`; nothing here is public.
Every kernel works on a contiguous range of outer elements ``[e0, e1)`` and
releases the GIL, so that :mod:`nlfem.assembly` runs chunks on threads (and
shows progress between chunks).  Accumulation goes into a precomputed block
sparsity pattern (3×3 blocks on scalar basis functions), so memory is
proportional to ``nnz(K)``, never to the number of quadrature-point pairs.

Notation: element ``T`` holds the outer point ``x``; a ray ``x + r e`` crosses
elements ``T'``; ``λ(r) = α + β r`` are the barycentric coordinates of the ray
point in ``T'``; scalar basis functions ``φ`` (P1: ``λ_b``; P2: vertex
``λ_b(2λ_b − 1)`` and edge ``4 λ_a λ_b`` in scikit-fem's edge order
(0,1), (1,2), (0,2), (0,3), (1,3), (2,3)).
"""
from __future__ import annotations

import numpy as np
from numba import njit

_EA = np.array([0, 1, 0, 0, 1, 2], dtype=np.int64)
_EB = np.array([1, 2, 2, 3, 3, 3], dtype=np.int64)
MAXSTEP = 100000


@njit(cache=True, inline="always")
def _basis(lam, deg, out):
    if deg == 1:
        for i in range(4):
            out[i] = lam[i]
    else:
        for i in range(4):
            out[i] = lam[i] * (2.0 * lam[i] - 1.0)
        out[4] = 4.0 * lam[0] * lam[1]
        out[5] = 4.0 * lam[1] * lam[2]
        out[6] = 4.0 * lam[0] * lam[2]
        out[7] = 4.0 * lam[0] * lam[3]
        out[8] = 4.0 * lam[1] * lam[3]
        out[9] = 4.0 * lam[2] * lam[3]


@njit(cache=True)
def _walk(T0, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta):
    """Walk the ray ``x + r e``, ``0 ≤ r ≤ R``, from element ``T0``.

    Fills the segments ``(T', r0, r1)`` and the barycentric data ``λ(r) = α + β r``
    of each, stops at ``r = δ`` or where the ray leaves the mesh.  Returns
    ``(nseg, R, ok)``.
    """
    T = T0
    r = 0.0
    nseg = 0
    cap = segT.shape[0]
    for step in range(MAXSTEP):
        rexit = delta
        face = -1
        for b in range(4):
            a_ = A[T, b, 0] + A[T, b, 1] * x[0] + A[T, b, 2] * x[1] + A[T, b, 3] * x[2]
            b_ = A[T, b, 1] * e[0] + A[T, b, 2] * e[1] + A[T, b, 3] * e[2]
            alpha[nseg, b] = a_
            beta[nseg, b] = b_
            if b_ < 0.0:
                rb = -a_ / b_
                if rb < rexit:
                    rexit = rb
                    face = b
        if rexit < r:
            rexit = r
        if nseg >= cap:
            return nseg, r, False
        segT[nseg] = T
        segr0[nseg] = r
        segr1[nseg] = rexit
        nseg += 1
        r = rexit
        if face < 0:
            return nseg, delta, True
        N = nbr[T, face]
        if N < 0:
            return nseg, r, True
        T = N
    return nseg, r, False


@njit(cache=True, nogil=True)
def local_sets(e0, e1, A, nbr, edofs, lamq, X, dirs, delta, mark, out_ptr, out_buf, maxseg):
    """Pass 1: for every element the sorted set of scalar dofs its rays reach.

    Writes the sets of elements ``e0..e1`` consecutively into ``out_buf``
    (``out_ptr[k]`` = start of element ``e0 + k``), growing nothing: the caller
    sizes ``out_buf``; returns the number of entries used, or −(k+1) when the
    buffer ran out at element ``e0 + k``, and the number of failed walks.
    """
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    nd = dirs.shape[0]
    segT = np.empty(maxseg, np.int64)
    segr0 = np.empty(maxseg)
    segr1 = np.empty(maxseg)
    alpha = np.empty((maxseg, 4))
    beta = np.empty((maxseg, 4))
    x = np.empty(3)
    e = np.empty(3)
    touched = np.empty(out_buf.shape[0], np.int64)
    pos = 0
    fails = 0
    for k in range(e1 - e0):
        T = e0 + k
        out_ptr[k] = pos
        n = 0
        for a in range(nloc):
            g = edofs[T, a]
            if mark[g] == 0:
                mark[g] = 1
                if pos + n >= out_buf.shape[0]:
                    for i in range(n):
                        mark[touched[i]] = 0
                    mark[g] = 0
                    return -(k + 1), fails
                touched[n] = g
                n += 1
        for q in range(nq):
            for c in range(3):
                x[c] = X[T, q, c]
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                nseg, R, ok = _walk(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                if not ok:
                    fails += 1
                for s in range(nseg):
                    Tp = segT[s]
                    for a in range(nloc):
                        g = edofs[Tp, a]
                        if mark[g] == 0:
                            mark[g] = 1
                            if pos + n >= out_buf.shape[0]:
                                for i in range(n):
                                    mark[touched[i]] = 0
                                mark[g] = 0
                                return -(k + 1), fails
                            touched[n] = g
                            n += 1
        srt = np.sort(touched[:n])
        for i in range(n):
            out_buf[pos + i] = srt[i]
            mark[srt[i]] = 0
        pos += n
    out_ptr[e1 - e0] = pos
    return pos, fails


@njit(cache=True, nogil=True)
def build_pattern(nrow, rptr, rsets, cptr, csets, inc_ptr, inc_el, sym):
    """Row-wise block pattern: row g gets ∪ C_T over elements T with g ∈ R_T.

    ``R_T = rsets[rptr[T]:rptr[T+1]]``, ``C_T`` likewise; ``inc_el[inc_ptr[g]:...]``
    lists the elements whose row set contains ``g``.  With ``sym`` the pattern
    is the union of R×C and C×R given by the second incidence (stored after
    the first in ``inc_*`` with element indices offset by ``nelems``).
    Returns ``(indptr, indices)`` with sorted columns.
    """
    ne = rptr.shape[0] - 1
    mark = np.zeros(nrow, np.int64)
    cnt = np.zeros(nrow + 1, np.int64)
    for g in range(nrow):
        n = 0
        for ii in range(inc_ptr[g], inc_ptr[g + 1]):
            T = inc_el[ii]
            if T < ne:
                lo, hi, arr = cptr[T], cptr[T + 1], csets
            else:
                lo, hi, arr = rptr[T - ne], rptr[T - ne + 1], rsets
            for j in range(lo, hi):
                c = arr[j]
                if mark[c] != g + 1:
                    mark[c] = g + 1
                    n += 1
        cnt[g + 1] = n
    indptr = np.cumsum(cnt)
    indices = np.empty(indptr[-1], np.int64)
    mark[:] = 0
    for g in range(nrow):
        n = indptr[g]
        for ii in range(inc_ptr[g], inc_ptr[g + 1]):
            T = inc_el[ii]
            if T < ne:
                lo, hi, arr = cptr[T], cptr[T + 1], csets
            else:
                lo, hi, arr = rptr[T - ne], rptr[T - ne + 1], rsets
            for j in range(lo, hi):
                c = arr[j]
                if mark[c] != g + 1:
                    mark[c] = g + 1
                    indices[n] = c
                    n += 1
        indices[indptr[g]:indptr[g + 1]] = np.sort(indices[indptr[g]:indptr[g + 1]])
    return indptr, indices


@njit(cache=True, inline="always")
def _find(indptr, indices, g, c):
    lo = indptr[g]
    hi = indptr[g + 1] - 1
    while lo <= hi:
        mid = (lo + hi) >> 1
        v = indices[mid]
        if v < c:
            lo = mid + 1
        elif v > c:
            hi = mid - 1
        else:
            return mid
    return -1


@njit(cache=True, nogil=True)
def assemble_rays(e0, e1, A, nbr, edofs, deg, lamq, X, Wq, cq, muv, dirs, dw,
                  gx, gw, delta, cshear, cdil, with_dil,
                  lptr, lsets, indptr, indices, data, YY, loc_of, maxseg):
    """Pass 2: accumulate the shear and dilatation forms of elements ``e0..e1``.

    For outer point x (weight W) of element T and ray direction e (weight ω):

    * shear (eq. Ldel_s_2 in weak form): every ray point y = x + r e adds
      ``cshear · W ω g (μ(x)+μ(y)) b bᵀ`` with the bond vector
      ``b = e ⊗ (φ(y) − φ(x))`` (``cshear = 15/(2|B_δ|)``); expanded into the
      x–x, x–y and y–y blocks, the latter collected per element in ``YY``;
    * dilatation (eq. Ldel_d_2 in weak form): the row of the θ map,
      ``D(x) = cdil Σ ω [Σ_g g r φ(y) − R²/2 φ(x)] ⊗ e`` (``cdil = 3/|B_δ|``),
      and ``K_d += W (λ−μ)(x) D Dᵀ``.

    Returns the number of failed ray walks (0 unless the mesh is broken).
    """
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    nd = dirs.shape[0]
    ng = gx.shape[0]
    npair = nloc * (nloc + 1) // 2
    segT = np.empty(maxseg, np.int64)
    segr0 = np.empty(maxseg)
    segr1 = np.empty(maxseg)
    alpha = np.empty((maxseg, 4))
    beta = np.empty((maxseg, 4))
    x = np.empty(3)
    e = np.empty(3)
    ee = np.empty(6)
    lam = np.empty(4)
    phi = np.empty(nloc)
    phix = np.empty(nloc)
    Cb = np.empty(nloc)
    Db = np.empty(nloc)
    P = np.empty(npair)
    Mxx = np.empty(6)
    tx = np.empty(3)
    maxl = 0
    for T in range(e0, e1):
        n = lptr[T + 1] - lptr[T]
        if n > maxl:
            maxl = n
    Kloc = np.zeros((3 * maxl, 3 * maxl))
    C = np.zeros((maxl, 6))
    Dloc = np.zeros((nq, 3 * maxl))
    Dw = np.zeros((nq, 3 * maxl))
    ownloc = np.empty(nloc, np.int64)
    isown = np.zeros(maxl, np.bool_)
    fails = 0
    for T in range(e0, e1):
        l0 = lptr[T]
        n = lptr[T + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        for a in range(nloc):
            ownloc[a] = loc_of[edofs[T, a]]
            isown[ownloc[a]] = True
        Kloc[:3 * n, :3 * n] = 0.0
        if with_dil:
            Dloc[:, :3 * n] = 0.0
        for q in range(nq):
            W = Wq[T, q]
            for c in range(3):
                x[c] = X[T, q, c]
            for c in range(4):
                lam[c] = lamq[q, c]
            _basis(lam, deg, phix)
            mux = 0.0
            for c in range(4):
                mux += lam[c] * muv[T, c]
            for c in range(6):
                Mxx[c] = 0.0
            for c in range(3):
                tx[c] = 0.0
            C[:n, :] = 0.0
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                ee[0] = e[0] * e[0]
                ee[1] = e[1] * e[1]
                ee[2] = e[2] * e[2]
                ee[3] = e[0] * e[1]
                ee[4] = e[0] * e[2]
                ee[5] = e[1] * e[2]
                om = dw[d]
                nseg, R, ok = _walk(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                if not ok:
                    fails += 1
                S0 = 0.0
                for s in range(nseg):
                    Tp = segT[s]
                    r0 = segr0[s]
                    L = segr1[s] - r0
                    if L <= 0.0:
                        continue
                    for a in range(nloc):
                        Cb[a] = 0.0
                        Db[a] = 0.0
                    for a in range(npair):
                        P[a] = 0.0
                    for g in range(ng):
                        rg = r0 + L * gx[g]
                        wg = L * gw[g] * om
                        for c in range(4):
                            lam[c] = alpha[s, c] + beta[s, c] * rg
                        _basis(lam, deg, phi)
                        muy = 0.0
                        for c in range(4):
                            muy += lam[c] * muv[Tp, c]
                        sw = wg * (mux + muy)
                        S0 += sw
                        k = 0
                        for a in range(nloc):
                            Cb[a] += sw * phi[a]
                            Db[a] += wg * rg * phi[a]
                            sa = sw * phi[a]
                            for b in range(a, nloc):
                                P[k] += sa * phi[b]
                                k += 1
                    for a in range(nloc):
                        j = loc_of[edofs[Tp, a]]
                        for c in range(6):
                            C[j, c] += Cb[a] * ee[c]
                        if with_dil:
                            for c in range(3):
                                Dloc[q, 3 * j + c] += cdil * Db[a] * e[c]
                    Ws = cshear * W
                    k = 0
                    for a in range(nloc):
                        for b in range(a, nloc):
                            for c in range(6):
                                YY[Tp, k, c] += Ws * P[k] * ee[c]
                            k += 1
                for c in range(6):
                    Mxx[c] += S0 * ee[c]
                half = 0.5 * om * R * R
                for c in range(3):
                    tx[c] += half * e[c]
            Ws = cshear * W
            # x–x block: W φ_a(x) φ_b(x) Σ ω ∫(μx+μy) e⊗e
            for a in range(nloc):
                ia = ownloc[a]
                for b in range(nloc):
                    ib = ownloc[b]
                    f = Ws * phix[a] * phix[b]
                    Kloc[3 * ia + 0, 3 * ib + 0] += f * Mxx[0]
                    Kloc[3 * ia + 1, 3 * ib + 1] += f * Mxx[1]
                    Kloc[3 * ia + 2, 3 * ib + 2] += f * Mxx[2]
                    Kloc[3 * ia + 0, 3 * ib + 1] += f * Mxx[3]
                    Kloc[3 * ia + 1, 3 * ib + 0] += f * Mxx[3]
                    Kloc[3 * ia + 0, 3 * ib + 2] += f * Mxx[4]
                    Kloc[3 * ia + 2, 3 * ib + 0] += f * Mxx[4]
                    Kloc[3 * ia + 1, 3 * ib + 2] += f * Mxx[5]
                    Kloc[3 * ia + 2, 3 * ib + 1] += f * Mxx[5]
            # x–y blocks and their transposes: −W φ_a(x) C_j
            for a in range(nloc):
                ia = ownloc[a]
                f = -Ws * phix[a]
                for j in range(n):
                    c0 = f * C[j, 0]
                    c1 = f * C[j, 1]
                    c2 = f * C[j, 2]
                    c3 = f * C[j, 3]
                    c4 = f * C[j, 4]
                    c5 = f * C[j, 5]
                    Kloc[3 * ia + 0, 3 * j + 0] += c0
                    Kloc[3 * ia + 1, 3 * j + 1] += c1
                    Kloc[3 * ia + 2, 3 * j + 2] += c2
                    Kloc[3 * ia + 0, 3 * j + 1] += c3
                    Kloc[3 * ia + 1, 3 * j + 0] += c3
                    Kloc[3 * ia + 0, 3 * j + 2] += c4
                    Kloc[3 * ia + 2, 3 * j + 0] += c4
                    Kloc[3 * ia + 1, 3 * j + 2] += c5
                    Kloc[3 * ia + 2, 3 * j + 1] += c5
                    Kloc[3 * j + 0, 3 * ia + 0] += c0
                    Kloc[3 * j + 1, 3 * ia + 1] += c1
                    Kloc[3 * j + 2, 3 * ia + 2] += c2
                    Kloc[3 * j + 1, 3 * ia + 0] += c3
                    Kloc[3 * j + 0, 3 * ia + 1] += c3
                    Kloc[3 * j + 2, 3 * ia + 0] += c4
                    Kloc[3 * j + 0, 3 * ia + 2] += c4
                    Kloc[3 * j + 2, 3 * ia + 1] += c5
                    Kloc[3 * j + 1, 3 * ia + 2] += c5
            if with_dil:
                for a in range(nloc):
                    ia = ownloc[a]
                    for c in range(3):
                        Dloc[q, 3 * ia + c] -= cdil * tx[c] * phix[a]
        if with_dil:
            m = 3 * n
            for q in range(nq):
                f = Wq[T, q] * cq[T, q]
                for i in range(m):
                    Dw[q, i] = f * Dloc[q, i]
            Kloc[:m, :m] += np.dot(Dw[:, :m].T.copy(), Dloc[:, :m].copy())
        # scatter the local dense matrix into the global block pattern
        for i in range(n):
            gi = lsets[l0 + i]
            for j in range(n):
                gj = lsets[l0 + j]
                s0 = 3 * i
                t0 = 3 * j
                # skip empty blocks cheaply (shear-only: only rows/cols of own dofs)
                if not with_dil and not (isown[i] or isown[j]):
                    continue
                p = _find(indptr, indices, gi, gj)
                for u in range(3):
                    for v in range(3):
                        data[p, u, v] += Kloc[s0 + u, t0 + v]
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
            isown[i] = False
    return fails


@njit(cache=True, nogil=True)
def scatter_yy(YY, edofs, indptr, indices, data):
    """Add the per-element y–y blocks ``YY[T, pair(a≤b), 6]`` into the pattern."""
    ne = edofs.shape[0]
    nloc = edofs.shape[1]
    blk = np.empty((3, 3))
    for T in range(ne):
        k = 0
        for a in range(nloc):
            for b in range(a, nloc):
                blk[0, 0] = YY[T, k, 0]
                blk[1, 1] = YY[T, k, 1]
                blk[2, 2] = YY[T, k, 2]
                blk[0, 1] = YY[T, k, 3]
                blk[1, 0] = YY[T, k, 3]
                blk[0, 2] = YY[T, k, 4]
                blk[2, 0] = YY[T, k, 4]
                blk[1, 2] = YY[T, k, 5]
                blk[2, 1] = YY[T, k, 5]
                ga = edofs[T, a]
                gb = edofs[T, b]
                p = _find(indptr, indices, ga, gb)
                for u in range(3):
                    for v in range(3):
                        data[p, u, v] += blk[u, v]
                if a != b:
                    p = _find(indptr, indices, gb, ga)
                    for u in range(3):
                        for v in range(3):
                            data[p, u, v] += blk[v, u]
                k += 1
