"""JIT kernels (numba) for the ray-walking assembly of the LPS forms.

These are the hot loops behind :mod:`nlfem.core.assembly`; nothing here is public.
Every kernel works on a contiguous range of outer elements ``[e0, e1)`` and
releases the GIL, so that :mod:`nlfem.core.assembly` runs chunks on threads (and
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


@njit(cache=True, inline="always")
def _sym_outer(e, ee):
    """The 6 components (00, 11, 22, 01, 02, 12) of e ⊗ e."""
    ee[0] = e[0] * e[0]
    ee[1] = e[1] * e[1]
    ee[2] = e[2] * e[2]
    ee[3] = e[0] * e[1]
    ee[4] = e[0] * e[2]
    ee[5] = e[1] * e[2]


WALK_OK, WALK_FULL, WALK_LOST = 0, 1, 2


@njit(cache=True)
def _walk(T0, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta):
    """Walk the ray ``x + r e``, ``0 ≤ r ≤ R``, from element ``T0``.

    Fills the segments ``(T', r0, r1)`` and the barycentric data ``λ(r) = α + β r``
    of each, stops at ``r = δ`` or where the ray leaves the mesh.  Returns
    ``(nseg, R, status)``: ``WALK_OK``; ``WALK_FULL`` when the ray needs more than
    the ``len(segT)`` segments the buffers hold (nothing is written past them; the
    first ``nseg`` segments are valid and the caller must retry with larger
    buffers); ``WALK_LOST`` when the walk did not end within ``MAXSTEP`` steps.
    """
    T = T0
    r = 0.0
    nseg = 0
    cap = segT.shape[0]
    for step in range(MAXSTEP):
        if nseg >= cap:
            return nseg, r, WALK_FULL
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
        segT[nseg] = T
        segr0[nseg] = r
        segr1[nseg] = rexit
        nseg += 1
        r = rexit
        if face < 0:
            return nseg, delta, WALK_OK
        N = nbr[T, face]
        if N < 0:
            return nseg, r, WALK_OK
        T = N
    return nseg, r, WALK_LOST


@njit(cache=True, inline="always")
def _mark_element(T, edofs, mark, touched, n, room):
    """Append element T's unmarked dofs to ``touched[:n]``; −1 (marks undone) if out of room."""
    for a in range(edofs.shape[1]):
        g = edofs[T, a]
        if mark[g] == 0:
            if n >= room:
                for i in range(n):
                    mark[touched[i]] = 0
                return -1
            mark[g] = 1
            touched[n] = g
            n += 1
    return n


@njit(cache=True, nogil=True)
def local_sets(g0, g1, gptr, gel, A, nbr, edofs, X, dirs, delta, mark, out_ptr, out_buf, maxseg):
    """Pass 1: for every group of outer elements the sorted set of scalar dofs its rays reach.

    Groups ``g0..g1`` (elements ``gel[gptr[g]:gptr[g+1]]``) are written
    consecutively into ``out_buf`` (``out_ptr[k]`` = start of group ``g0 + k``);
    returns the number of entries used, or −(k+1) when the buffer ran out at
    group ``g0 + k``; then the number of lost walks, the number of walks that
    filled the segment buffers (the sets are then incomplete: retry with larger
    buffers) and the most segments one walk used.
    """
    nloc = edofs.shape[1]
    nq = X.shape[1]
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
    full = 0
    maxn = 0
    for k in range(g1 - g0):
        G = g0 + k
        out_ptr[k] = pos
        n = 0
        for t in range(gptr[G], gptr[G + 1]):
            T = gel[t]
            n = _mark_element(T, edofs, mark, touched, n, out_buf.shape[0] - pos)
            if n < 0:
                return -(k + 1), fails, full, maxn
            for q in range(nq):
                for c in range(3):
                    x[c] = X[T, q, c]
                for d in range(nd):
                    for c in range(3):
                        e[c] = dirs[d, c]
                    nseg, R, st = _walk(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                    if st == WALK_FULL:
                        full += 1
                    elif st != WALK_OK:
                        fails += 1
                    if nseg > maxn:
                        maxn = nseg
                    for s in range(nseg):
                        if segr1[s] <= segr0[s]:
                            continue
                        n = _mark_element(segT[s], edofs, mark, touched, n, out_buf.shape[0] - pos)
                        if n < 0:
                            return -(k + 1), fails, full, maxn
        srt = np.sort(touched[:n])
        for i in range(n):
            out_buf[pos + i] = srt[i]
            mark[srt[i]] = 0
        pos += n
    out_ptr[g1 - g0] = pos
    return pos, fails, full, maxn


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


@njit(cache=True)
def _finish_point(nloc, n, ownloc, phix, Ws, Mxx, C, Krow, with_dil, Dloc, col, cdil, tx):
    """Close the bonds of one outer point x: x–x and x–y shear blocks, θ's x part.

    ``Mxx = Σ s e⊗e`` and ``C_j = Σ s φ_j(y) e⊗e`` (6 symmetric components) were
    summed over the inner points; ``Ws = cshear W``.  Writes the element rows
    ``Krow`` (own dof a × reach j); the mirrored blocks are added at the scatter.
    """
    for a in range(nloc):
        for b in range(nloc):
            ib = ownloc[b]
            f = 0.5 * Ws * phix[a] * phix[b]        # half here, half via the mirror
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
            if C[j, 0] == 0.0 and C[j, 1] == 0.0 and C[j, 2] == 0.0:
                continue
            c3 = f * C[j, 3]
            c4 = f * C[j, 4]
            c5 = f * C[j, 5]
            Krow[3 * a + 0, 3 * j + 0] += f * C[j, 0]
            Krow[3 * a + 1, 3 * j + 1] += f * C[j, 1]
            Krow[3 * a + 2, 3 * j + 2] += f * C[j, 2]
            Krow[3 * a + 0, 3 * j + 1] += c3
            Krow[3 * a + 1, 3 * j + 0] += c3
            Krow[3 * a + 0, 3 * j + 2] += c4
            Krow[3 * a + 2, 3 * j + 0] += c4
            Krow[3 * a + 1, 3 * j + 2] += c5
            Krow[3 * a + 2, 3 * j + 1] += c5
    if with_dil:
        for a in range(nloc):
            ia = ownloc[a]
            for c in range(3):
                Dloc[3 * ia + c, col] -= cdil * tx[c] * phix[a]


@njit(cache=True)
def _scatter_rows(T, nloc, n, l0, lsets, edofs, indptr, indices, data, Krow):
    """Add element T's shear rows (own dofs × reach set) and their mirror blocks.

    Returns the number of blocks missing from the pattern (0 unless the pattern
    is broken; nothing is written for a missing block).
    """
    miss = 0
    for a in range(nloc):
        ga = edofs[T, a]
        p = indptr[ga]
        end = indptr[ga + 1]
        for j in range(n):
            gj = lsets[l0 + j]
            while p < end and indices[p] < gj:
                p += 1
            if p == end or indices[p] != gj:
                miss += 1
                continue
            for u in range(3):
                for v in range(3):
                    data[p, u, v] += Krow[3 * a + u, 3 * j + v]
    for j in range(n):
        gj = lsets[l0 + j]
        for a in range(nloc):
            p = _find(indptr, indices, gj, edofs[T, a])
            if p < 0:
                miss += 1
                continue
            for u in range(3):
                for v in range(3):
                    data[p, u, v] += Krow[3 * a + v, 3 * j + u]
    return miss


@njit(cache=True)
def _scatter_dilatation(G, n, l0, mcols, nq, gptr, gel, Wq, cq, Dloc, Dw, wc, pp, lsets,
                        indptr, indices, data):
    """``K_d += Dᵀ diag(W (λ−μ)) D`` over a group's reach set, formed on the fly while scattering.

    Returns the number of blocks missing from the pattern (0 unless it is broken).
    """
    miss = 0
    for cc in range(mcols):
        T = gel[gptr[G] + cc // nq]
        wc[cc] = Wq[T, cc % nq] * cq[T, cc % nq]
    for i in range(3 * n):
        for cc in range(mcols):
            Dw[i, cc] = wc[cc] * Dloc[i, cc]
    # symmetric: form the blocks j >= i once; pp[j] walks row j for the mirror
    for j in range(n):
        pp[j] = indptr[lsets[l0 + j]]
    blk = np.empty((3, 3))
    for i in range(n):
        gi = lsets[l0 + i]
        p = indptr[gi]
        end = indptr[gi + 1]
        s0 = 3 * i
        for j in range(i, n):
            gj = lsets[l0 + j]
            while p < end and indices[p] < gj:
                p += 1
            if p == end or indices[p] != gj:
                miss += 1
                continue
            t0 = 3 * j
            for u in range(3):
                for v in range(3):
                    acc = 0.0
                    for cc in range(mcols):
                        acc += Dw[s0 + u, cc] * Dloc[t0 + v, cc]
                    blk[u, v] = acc
            for u in range(3):
                for v in range(3):
                    data[p, u, v] += blk[u, v]
            if j != i:
                q = pp[j]
                qend = indptr[gj + 1]
                while q < qend and indices[q] < gi:
                    q += 1
                pp[j] = q
                if q == qend or indices[q] != gi:
                    miss += 1
                    continue
                for u in range(3):
                    for v in range(3):
                        data[q, v, u] += blk[u, v]
    return miss


@njit(cache=True, nogil=True)
def assemble_rays(g0, g1, gptr, gel, A, nbr, edofs, deg, lamq, X, Wq, cq, muv, dirs, dw,
                  gx, gw, delta, cshear, cdil, with_dil,
                  lptr, lsets, indptr, indices, data, YY, loc_of, maxseg):
    """Pass 2: accumulate the shear and dilatation forms of element groups ``g0..g1``.

    For outer point x (weight W) of element T and ray direction e (weight ω):

    * shear (eq. Ldel_s_2 in weak form): every ray point y = x + r e adds
      ``cshear · W ω g (μ(x)+μ(y)) b bᵀ`` with the bond vector
      ``b = e ⊗ (φ(y) − φ(x))`` (``cshear = 15/(2|B_δ|)``); expanded into the
      x–x, x–y (scattered per element) and y–y blocks (collected per element in ``YY``);
    * dilatation (eq. Ldel_d_2 in weak form): the row of the θ map,
      ``D(x) = cdil Σ ω [Σ_g g r φ(y) − R²/2 φ(x)] ⊗ e`` (``cdil = 3/|B_δ|``);
      the rows of all outer points of a group are kept densely over the
      group's reach set and ``K_d += Dᵀ diag(W (λ−μ)) D`` is one BLAS product
      per group, scattered once (groups of neighbouring elements share most of
      their reach, so this cuts the scatter work by the group size).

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
    maxg = 0
    for G in range(g0, g1):
        n = lptr[G + 1] - lptr[G]
        if n > maxl:
            maxl = n
        m = gptr[G + 1] - gptr[G]
        if m > maxg:
            maxg = m
    Krow = np.zeros((3 * nloc, 3 * maxl))
    C = np.zeros((maxl, 6))
    ncol = maxg * nq if with_dil else 1
    Dloc = np.zeros((3 * maxl, ncol))
    Dw = np.zeros((3 * maxl, ncol))
    wc = np.zeros(ncol)
    pp = np.zeros(maxl, np.int64)
    ownloc = np.empty(nloc, np.int64)
    fails = 0
    full = 0
    miss = 0
    for G in range(g0, g1):
        l0 = lptr[G]
        n = lptr[G + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        mcols = (gptr[G + 1] - gptr[G]) * nq
        if with_dil:
            Dloc[:3 * n, :mcols] = 0.0
        for t in range(gptr[G], gptr[G + 1]):
            T = gel[t]
            col0 = (t - gptr[G]) * nq
            for a in range(nloc):
                ownloc[a] = loc_of[edofs[T, a]]
            Krow[:, :3 * n] = 0.0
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
                Ws = cshear * W
                for d in range(nd):
                    for c in range(3):
                        e[c] = dirs[d, c]
                    _sym_outer(e, ee)
                    om = dw[d]
                    nseg, R, st = _walk(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                    if st == WALK_FULL:
                        full += 1
                    elif st != WALK_OK:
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
                                    Dloc[3 * j + c, col0 + q] += cdil * Db[a] * e[c]
                        k = 0
                        for a in range(nloc):
                            for b in range(a, nloc):
                                f = Ws * P[k]
                                for c in range(6):
                                    YY[Tp, k, c] += f * ee[c]
                                k += 1
                    for c in range(6):
                        Mxx[c] += S0 * ee[c]
                    half = 0.5 * om * R * R
                    for c in range(3):
                        tx[c] += half * e[c]
                _finish_point(nloc, n, ownloc, phix, Ws, Mxx, C, Krow, with_dil, Dloc,
                              col0 + q, cdil, tx)
            miss += _scatter_rows(T, nloc, n, l0, lsets, edofs, indptr, indices, data, Krow)
        if with_dil:
            miss += _scatter_dilatation(G, n, l0, mcols, nq, gptr, gel, Wq, cq, Dloc, Dw, wc, pp, lsets,
                                indptr, indices, data)
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return fails, full, miss


@njit(cache=True, nogil=True)
def scatter_yy(YY, edofs, indptr, indices, data):
    """Add the per-element y–y blocks ``YY[T, pair(a≤b), 6]`` into the pattern.

    Returns the number of blocks missing from the pattern (0 unless it is broken).
    """
    miss = 0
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
                if p < 0:
                    miss += 1
                    k += 1
                    continue
                for u in range(3):
                    for v in range(3):
                        data[p, u, v] += blk[u, v]
                if a != b:
                    p = _find(indptr, indices, gb, ga)
                    if p < 0:
                        miss += 1
                        k += 1
                        continue
                    for u in range(3):
                        for v in range(3):
                            data[p, u, v] += blk[v, u]
                k += 1
    return miss


@njit(cache=True, nogil=True)
def gradient_weights(els, A, nbr, edofs, deg, lamq, X, dirs, dw, gx, gw, delta, cdil,
                     lptr, lsets, optr, ocol, oval, loc_of, maxseg):
    """Weights of the nonlocal gradient at the outer points of elements ``els``.

    ``𝒢u(x) = cdil ∫_{B_δ(x)∩Ω̂} (u(y) − u(x)) ⊗ e / r dy`` (``e = ξ/|ξ|``,
    ``r = |ξ|``, ``cdil = 3/|B_δ|``) is written as
    ``𝒢u(x)_{ij} = Σ_g w_g(x)_j u_{g,i}`` over scalar basis functions g with
    ``w_g(x) = cdil Σ_rays ω [Σ_seg Σ_gauss γ r φ_g(y) − (R²/2) φ_g(x)] e``.
    Row ``3 p + j`` (outer point p, component j) of the map gets the entries
    ``ocol[optr[p] + k] = g``, ``oval[3 (optr[p] + k) + j]``; the dilatation is
    ``θ_u(x) = tr 𝒢u(x)`` (eq. Ldel_d_2's inner integral).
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
    lam = np.empty(4)
    phi = np.empty(nloc)
    phix = np.empty(nloc)
    maxl = 0
    for k in range(els.shape[0]):
        n = lptr[k + 1] - lptr[k]
        if n > maxl:
            maxl = n
    Wl = np.zeros((maxl, 3))
    fails = 0
    full = 0
    for k in range(els.shape[0]):
        T = els[k]
        l0 = lptr[k]
        n = lptr[k + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        for q in range(nq):
            p = k * nq + q
            Wl[:n, :] = 0.0
            for c in range(3):
                x[c] = X[T, q, c]
            for c in range(4):
                lam[c] = lamq[q, c]
            _basis(lam, deg, phix)
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                om = dw[d]
                nseg, R, st = _walk(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
                if st == WALK_FULL:
                    full += 1
                elif st != WALK_OK:
                    fails += 1
                for s in range(nseg):
                    Tp = segT[s]
                    r0 = segr0[s]
                    L = segr1[s] - r0
                    if L <= 0.0:
                        continue
                    for g in range(ng):
                        rg = r0 + L * gx[g]
                        wg = L * gw[g] * om * rg * cdil
                        for c in range(4):
                            lam[c] = alpha[s, c] + beta[s, c] * rg
                        _basis(lam, deg, phi)
                        for a in range(nloc):
                            j = loc_of[edofs[Tp, a]]
                            f = wg * phi[a]
                            for c in range(3):
                                Wl[j, c] += f * e[c]
                half = 0.5 * om * R * R * cdil
                for a in range(nloc):
                    j = loc_of[edofs[T, a]]
                    f = half * phix[a]
                    for c in range(3):
                        Wl[j, c] -= f * e[c]
            o = optr[p]
            for i in range(n):
                ocol[o + i] = lsets[l0 + i]
                for c in range(3):
                    oval[3 * (o + i) + c] = Wl[i, c]
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return fails, full


@njit(cache=True, nogil=True)
def assemble_pairs(g0, g1, gptr, gel, edofs, deg, lamq, X, Wq, cq, muv, cptr, cand, delta,
                   cshear, cdil, with_dil, lptr, lsets, indptr, indices, data, YY, loc_of):
    """The crude "indicator" rule: inner points are the outer quadrature points.

    A pair (x, y) of quadrature points counts iff ``0 < |y − x| < δ``, with
    weight ``W_x W_y``: the ball is approximated by the quadrature points
    that fall inside it, an O(h/δ) error in the ball's moments.  Same forms
    as :func:`assemble_rays` (bond ``b = ξ ⊗ (φ(y) − φ(x)) / |ξ|²``).
    """
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    npair = nloc * (nloc + 1) // 2
    e = np.empty(3)
    ee = np.empty(6)
    lam = np.empty(4)
    phi = np.empty(nloc)
    phix = np.empty(nloc)
    Mxx = np.empty(6)
    tx = np.empty(3)
    maxl = 0
    for G in range(g0, g1):
        n = lptr[G + 1] - lptr[G]
        if n > maxl:
            maxl = n
    Krow = np.zeros((3 * nloc, 3 * maxl))
    C = np.zeros((maxl, 6))
    Dloc = np.zeros((3 * maxl, nq))
    Dw = np.zeros((3 * maxl, nq))
    wc = np.zeros(nq)
    pp = np.zeros(maxl, np.int64)
    ownloc = np.empty(nloc, np.int64)
    d2 = delta * delta
    miss = 0
    for G in range(g0, g1):
        T = gel[gptr[G]]
        l0 = lptr[G]
        n = lptr[G + 1] - l0
        for i in range(n):
            loc_of[lsets[l0 + i]] = i
        for a in range(nloc):
            ownloc[a] = loc_of[edofs[T, a]]
        Krow[:, :3 * n] = 0.0
        if with_dil:
            Dloc[:3 * n, :] = 0.0
        for q in range(nq):
            Ws = cshear * Wq[T, q]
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
            for kk in range(cptr[T], cptr[T + 1]):
                Tp = cand[kk]
                for qq in range(nq):
                    r2 = 0.0
                    for c in range(3):
                        e[c] = X[Tp, qq, c] - X[T, q, c]
                        r2 += e[c] * e[c]
                    if r2 >= d2 or r2 == 0.0:
                        continue
                    r = np.sqrt(r2)
                    for c in range(3):
                        e[c] /= r
                    _sym_outer(e, ee)
                    for c in range(4):
                        lam[c] = lamq[qq, c]
                    _basis(lam, deg, phi)
                    muy = 0.0
                    for c in range(4):
                        muy += lam[c] * muv[Tp, c]
                    Wy = Wq[Tp, qq]
                    sw = Wy * (mux + muy) / r2
                    for c in range(6):
                        Mxx[c] += sw * ee[c]
                    k = 0
                    for a in range(nloc):
                        j = loc_of[edofs[Tp, a]]
                        f = sw * phi[a]
                        for c in range(6):
                            C[j, c] += f * ee[c]
                        if with_dil:
                            for c in range(3):
                                Dloc[3 * j + c, q] += cdil * Wy / r * phi[a] * e[c]
                        for b in range(a, nloc):
                            g = Ws * f * phi[b]
                            for c in range(6):
                                YY[Tp, k, c] += g * ee[c]
                            k += 1
                    for c in range(3):
                        tx[c] += Wy / r * e[c]
            _finish_point(nloc, n, ownloc, phix, Ws, Mxx, C, Krow, with_dil, Dloc, q, cdil, tx)
        miss += _scatter_rows(T, nloc, n, l0, lsets, edofs, indptr, indices, data, Krow)
        if with_dil:
            miss += _scatter_dilatation(G, n, l0, nq, nq, gptr, gel, Wq, cq, Dloc, Dw, wc, pp, lsets,
                                indptr, indices, data)
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return 0, 0, miss
