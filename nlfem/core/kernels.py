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

from collections import namedtuple

import numpy as np
from numba import njit

#: what the ray kernels read about the mesh and the quadrature (built by nlfem.core.assembly)
Rays = namedtuple("Rays", ["A", "nbr", "edofs", "deg", "lamq", "X", "dirs", "dw", "gx", "gw",
                           "delta", "maxseg"])
#: the coefficients of the two forms at the outer points / element vertices; ``dil_mean``:
#: the dilatation energy with the element mean of θ (``Quadrature(dilatation="element")``)
#: ``pair_el[T] != 0``: the outer points of element T take the pair factors ``s_d(x)`` of
#: rule ``pair_rule`` on their ray weights (:func:`pair_factor`; the shear form when
#: ``pair_shear``, the dilatation when ``pair_dil``); an empty ``pair_el``: no element does
#: ``mom_slot[T] ≥ 0`` (an empty ``mom_slot``: none): the pass also records element T's
#: stress moments ``B_T = (K_T U)ᵀ`` (``U`` the six affine strain modes ``A_m x``, order
#: 00, 11, 22, 01, 02, 12 with ``A_01 = (E_01 + E_10)/2``; ``K_T`` the part of the matrix
#: that T's outer points contribute) over T's own reach set, into
#: ``mom_out[mom_ptr[slot] + 6 (3 k + c) + m]`` (k-th dof of the set, component c, mode m);
#: ``mom_xs``: the coordinates of the scalar dofs
Forms = namedtuple("Forms", ["Wq", "cq", "muv", "cshear", "cdil", "with_dil", "dil_mean",
                             "pair_el", "pair_rule", "pair_shear", "pair_dil",
                             "mom_slot", "mom_xs", "mom_ptr", "mom_out"],
                   defaults=(np.zeros(0, np.int64), 1, True, True, np.zeros(0, np.int64),
                             np.zeros((0, 3)), np.zeros(1, np.int64), np.zeros(0)))
#: element groups and their reach sets (pass 1)
Groups = namedtuple("Groups", ["gptr", "gel", "lptr", "lsets"])
#: where a worker adds its blocks: the block pattern ``bptr, bind`` (3×3 blocks on scalar dofs)
#: and the block data (row-major 3×3 each): block row g starts at ``9 boff[g]`` in ``out``
#: (the shared result, ``boff[g] = bptr[g]``) when ``boff[g] ≥ 0``, at ``9 (−3 − boff[g])``
#: in the worker's private buffer ``priv`` when ``boff[g] ≤ −3`` (rows another worker also
#: writes); ``boff[g] = −1`` (:data:`NOT_MINE`): not this worker's row (a write there is
#: counted as a miss); ``boff[g] = −2`` (:data:`SKIP`): a row the caller did not ask for
#: (``rows=``), whose writes are dropped.  :func:`blocks_to_csr` reorders in place.
Target = namedtuple("Target", ["bptr", "bind", "boff", "out", "priv"])

EDGE_A = np.array([0, 1, 0, 0, 1, 2], dtype=np.int64)
EDGE_B = np.array([1, 2, 2, 3, 3, 3], dtype=np.int64)
MAXSTEP = 100000
NOT_MINE = -1
SKIP = -2


@njit(cache=True, inline="always")
def basis_values(lam, deg, out):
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
def sym_outer(e, ee):
    """The 6 components (00, 11, 22, 01, 02, 12) of e ⊗ e."""
    ee[0] = e[0] * e[0]
    ee[1] = e[1] * e[1]
    ee[2] = e[2] * e[2]
    ee[3] = e[0] * e[1]
    ee[4] = e[0] * e[2]
    ee[5] = e[1] * e[2]


WALK_OK, WALK_FULL, WALK_LOST = 0, 1, 2
#: the pair rules of :func:`pair_factor` (``Forms.pair_rule``)
PAIR_EVEN, PAIR_ODD, PAIR_DOUBLE = 0, 1, -1
#: a pair factor within this of 1 is 1 (the pair is not cut)
PAIR_TOL = 1e-12


@njit(cache=True, inline="always")
def pair_factor(l1, l2, delta, rule):
    """Weight factor ``s`` of a ray of length ``l1`` whose antipode has length ``l2``.

    ``PAIR_EVEN`` (even moments): ``s = 2δ³/(l1³ + l2³)`` on both rays of the pair;
    ``PAIR_ODD`` (even and first odd moment): ``s = 2δ³ l2 / (l1³ (l1 + l2))``;
    ``PAIR_DOUBLE``: ``s = 2`` on every ray (a check: the change is then the plain form).
    An uncut pair (``l1 = l2 = δ``) gets 1 under both moment rules.
    """
    if rule == PAIR_DOUBLE:
        return 2.0
    if rule == PAIR_EVEN:
        return 2.0 * delta ** 3 / (l1 ** 3 + l2 ** 3)
    return 2.0 * delta ** 3 * l2 / (l1 ** 3 * (l1 + l2))


@njit(cache=True)
def direction_pairs(dirs):
    """The antipodal pairs of a direction rule: ``(npairs, 2)``, ``[d, d']`` with
    ``e_d' = −e_d`` (to 1e-12) and ``d < d'``, or ``[d, −1]`` for a direction without
    antipode.  Every direction appears once."""
    nd = dirs.shape[0]
    used = np.zeros(nd, np.bool_)
    out = np.empty((nd, 2), np.int64)
    n = 0
    for d in range(nd):
        if used[d]:
            continue
        used[d] = True
        out[n, 0] = d
        out[n, 1] = -1
        for k in range(d + 1, nd):
            if not used[k] and abs(dirs[k, 0] + dirs[d, 0]) <= 1e-12 and \
                    abs(dirs[k, 1] + dirs[d, 1]) <= 1e-12 and abs(dirs[k, 2] + dirs[d, 2]) <= 1e-12:
                used[k] = True
                out[n, 1] = k
                break
        n += 1
    return out[:n]


@njit(cache=True)
def walk_ray(T0, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta):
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
                    nseg, R, st = walk_ray(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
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
def group_unions(gptr, lptr, lsets, nsdofs):
    """Reach sets of groups of consecutive per-element reach sets: their sorted unions.

    Group ``G`` unites the sets ``lsets[lptr[t]:lptr[t+1]]`` of ``gptr[G] ≤ t < gptr[G+1]``.
    Returns ``(uptr, usets)`` (CSR).
    """
    ng = gptr.shape[0] - 1
    mark = np.zeros(nsdofs, np.int64)
    uptr = np.zeros(ng + 1, np.int64)
    for G in range(ng):
        k = 0
        for t in range(gptr[G], gptr[G + 1]):
            for i in range(lptr[t], lptr[t + 1]):
                c = lsets[i]
                if mark[c] != G + 1:
                    mark[c] = G + 1
                    k += 1
        uptr[G + 1] = uptr[G] + k
    usets = np.empty(uptr[ng], np.int64)
    mark[:] = 0
    for G in range(ng):
        k = uptr[G]
        for t in range(gptr[G], gptr[G + 1]):
            for i in range(lptr[t], lptr[t + 1]):
                c = lsets[i]
                if mark[c] != G + 1:
                    mark[c] = G + 1
                    usets[k] = c
                    k += 1
        usets[uptr[G]:k] = np.sort(usets[uptr[G]:k])
    return uptr, usets


@njit(cache=True, nogil=True)
def dilatation_pairs(gptr, lptr, lsets, active, nsdofs):
    """Σ over groups of the reach-dof pairs (i, j) that one active element of the group
    reaches both of: the 3×3 blocks :func:`_scatter_dilatation` writes.

    ``lptr, lsets``: per-element reach sets (position t in the groups' element order),
    ``active[t]``: element t has λ ≠ μ at some outer point.
    """
    ng = gptr.shape[0] - 1
    mask = np.zeros(nsdofs, np.int64)
    touched = np.empty(nsdofs, np.int64)
    total = 0
    for G in range(ng):
        n = 0
        for t in range(gptr[G], gptr[G + 1]):
            if not active[t]:
                continue
            bit = np.int64(1) << np.int64(t - gptr[G])
            for i in range(lptr[t], lptr[t + 1]):
                c = lsets[i]
                if mask[c] == 0:
                    touched[n] = c
                    n += 1
                mask[c] |= bit
        if n == 0:
            continue
        m = np.empty(n, np.int64)
        for i in range(n):
            m[i] = mask[touched[i]]
            mask[touched[i]] = 0
        m = np.sort(m)
        vals = np.empty(n, np.int64)
        cnts = np.zeros(n, np.int64)
        k = 0
        for i in range(n):
            if k == 0 or m[i] != vals[k - 1]:
                vals[k] = m[i]
                k += 1
            cnts[k - 1] += 1
        for a in range(k):
            for b in range(k):
                if (vals[a] & vals[b]) != 0:
                    total += cnts[a] * cnts[b]
    return total


@njit(cache=True, nogil=True, inline="always")
def _row_columns(g, ne, rptr, rsets, cptr, csets, inc_ptr, inc_el, mark, out, n, write):
    """The distinct columns of block row g (see :func:`build_pattern`): their count, and
    with ``write`` stored at ``out[n:]``; ``mark[c] == g + 1`` flags the columns seen."""
    k = 0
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
                if write:
                    out[n + k] = c
                k += 1
    return k


@njit(cache=True, nogil=True)
def build_pattern(g0, g1, nrow, rptr, rsets, cptr, csets, inc_ptr, inc_el, sym):
    """Rows ``g0 ≤ g < g1`` of the block pattern: row g gets ∪ C_T over elements T with g ∈ R_T.

    ``R_T = rsets[rptr[T]:rptr[T+1]]``, ``C_T`` likewise; ``inc_el[inc_ptr[g]:...]``
    lists the elements whose row set contains ``g``.  With ``sym`` the pattern
    is the union of R×C and C×R given by the second incidence (stored after
    the first in ``inc_*`` with element indices offset by ``nelems``).
    Returns ``(counts, indices)``: the ``g1 − g0`` row lengths and the sorted
    columns of those rows, one after the other (rows of disjoint ranges can be
    built on separate threads and concatenated).
    """
    ne = rptr.shape[0] - 1
    mark = np.zeros(nrow, np.int64)
    cnt = np.zeros(g1 - g0 + 1, np.int64)
    none = np.empty(0, np.int64)
    for g in range(g0, g1):
        cnt[g - g0 + 1] = _row_columns(g, ne, rptr, rsets, cptr, csets, inc_ptr, inc_el, mark,
                                       none, 0, False)
    ptr = np.cumsum(cnt)
    indices = np.empty(ptr[-1], np.int64)
    mark[:] = 0
    for g in range(g0, g1):
        a, b = ptr[g - g0], ptr[g - g0 + 1]
        _row_columns(g, ne, rptr, rsets, cptr, csets, inc_ptr, inc_el, mark, indices, a, True)
        indices[a:b] = np.sort(indices[a:b])
    return cnt[1:], indices


@njit(cache=True, inline="always")
def find_column(indptr, indices, g, c):
    """Position of column ``c`` in the sorted row ``g`` of a CSR-like pattern, or −1."""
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



@njit(cache=True, inline="always")
def _lower_bound(bind, lo, hi, c):
    """First position in ``bind[lo:hi]`` (sorted) whose value is ≥ c."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if bind[mid] < c:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _row_data(tg, g):
    """The array holding block row g and the offset that maps pattern position p to ``9 p + off``."""
    b = tg.boff[g]
    if b >= 0:
        return tg.out, 9 * (b - tg.bptr[g])
    return tg.priv, 9 * (-3 - b - tg.bptr[g])


@njit(cache=True, inline="always")
def _add_block(tg, g, p, M, r0, c0):
    """``K[3g:3g+3, 3c:3c+3] += M[r0:r0+3, c0:c0+3]`` for the block at pattern position p of row g."""
    arr, off = _row_data(tg, g)
    o = 9 * p + off
    for u in range(3):
        for v in range(3):
            arr[o + 3 * u + v] += M[r0 + u, c0 + v]


@njit(cache=True, inline="always")
def _add_block_t(tg, g, p, M, r0, c0):
    """``K[3g:3g+3, 3c:3c+3] += M[r0:r0+3, c0:c0+3]ᵀ`` (the mirrored block)."""
    arr, off = _row_data(tg, g)
    o = 9 * p + off
    for u in range(3):
        for v in range(3):
            arr[o + 3 * u + v] += M[r0 + v, c0 + u]


@njit(cache=True)
def _finish_point(nloc, n, ownloc, phix, Ws, Mxx, C, Krow, with_dil, DT, col, cdil, tx):
    """Close the bonds of one outer point x: x–x and x–y shear blocks, θ's x part.

    ``Mxx = Σ s e⊗e`` and ``C_j = Σ s φ_j(y) e⊗e`` (6 symmetric components) were
    summed over the inner points; ``Ws = cshear W``.  Writes the element rows
    ``Krow`` (own dof a × reach j); the mirrored blocks are added at the scatter.
    ``DT[col, 3 j + c]`` is the θ row of this point (reach dof j, component c).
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
                DT[col, 3 * ia + c] -= cdil * tx[c] * phix[a]


@njit(cache=True)
def _scatter_rows(T, nloc, n, l0, lsets, edofs, tg, Krow, emask, bit):
    """Add element T's shear rows (own dofs × reach set) and their mirror blocks.

    Only the columns j of the group's reach set that T's own reach set holds
    (``emask[j] & bit``; every column for groups of one) are written: the others
    are zero.  Returns the number of blocks missing from the pattern or from this
    worker's rows (0 unless something is broken; nothing is written for a missing block).
    """
    miss = 0
    bptr, bind = tg.bptr, tg.bind
    for a in range(nloc):
        ga = edofs[T, a]
        if tg.boff[ga] == NOT_MINE or tg.boff[ga] == SKIP:
            miss += tg.boff[ga] == NOT_MINE
            continue
        end = bptr[ga + 1]
        p = _lower_bound(bind, bptr[ga], end, lsets[l0])
        for j in range(n):
            if (emask[j] & bit) == 0:
                continue
            gj = lsets[l0 + j]
            while p < end and bind[p] < gj:
                p += 1
            if p == end or bind[p] != gj:
                miss += 1
                continue
            _add_block(tg, ga, p, Krow, 3 * a, 3 * j)
    for j in range(n):
        if (emask[j] & bit) == 0:
            continue
        gj = lsets[l0 + j]
        if tg.boff[gj] == NOT_MINE or tg.boff[gj] == SKIP:
            miss += tg.boff[gj] == NOT_MINE
            continue
        for a in range(nloc):
            p = find_column(bptr, bind, gj, edofs[T, a])
            if p < 0:
                miss += 1
                continue
            _add_block_t(tg, gj, p, Krow, 3 * a, 3 * j)
    return miss


@njit(cache=True)
def _element_means(els, nq, n, Wq, cq, wc, DT, tmp):
    r"""Replace the θ rows of the outer points by one row per element: the element mean.

    Rows ``k nq + q`` of ``DT`` (element ``els[k]``, point q) become row k,
    ``θ_T = Σ_q W_q θ(x_q) / Σ_q W_q``, with the energy weight
    ``wc[k] = Σ_q W_q (λ − μ)(x_q)`` (so ``Σ_T wc_T θ_T²`` replaces ``Σ_q W_q (λ−μ) θ_q²``:
    one-point (reduced) integration of the dilatation energy; for λ < μ, where the term
    is negative, ``θ_T² ≤ mean θ_q²`` keeps the form at least as coercive).
    Returns the number of rows, ``len(els)``.
    """
    n3 = 3 * n
    for k in range(els.shape[0]):
        T = els[k]
        W = 0.0
        E = 0.0
        for q in range(nq):
            W += Wq[T, q]
            E += Wq[T, q] * cq[T, q]
        for t in range(n3):
            tmp[t] = 0.0
        for q in range(nq):
            f = Wq[T, q] / W
            r = k * nq + q
            for t in range(n3):
                tmp[t] += f * DT[r, t]
        for t in range(n3):
            DT[k, t] = tmp[t]
        wc[k] = E
    return els.shape[0]


@njit(cache=True)
def _scatter_dilatation(n, l0, m, wc, DT, lsets, tg, R, pp, dmask):
    """v1: full rows, mask-selected blocks."""
    miss = 0
    bptr, bind = tg.bptr, tg.bind
    lo = lsets[l0]
    n3 = 3 * n
    for i in range(n):
        mi = dmask[i]
        if mi == 0:
            continue
        gi = lsets[l0 + i]
        if tg.boff[gi] == NOT_MINE or tg.boff[gi] == SKIP:
            miss += tg.boff[gi] == NOT_MINE
            continue
        s0 = 3 * i
        for u in range(3):
            for t in range(n3):
                R[u, t] = 0.0
        for cc in range(m):
            w = wc[cc]
            a0 = w * DT[cc, s0]
            a1 = w * DT[cc, s0 + 1]
            a2 = w * DT[cc, s0 + 2]
            if a0 == 0.0 and a1 == 0.0 and a2 == 0.0:
                continue
            for t in range(n3):
                d = DT[cc, t]
                R[0, t] += a0 * d
                R[1, t] += a1 * d
                R[2, t] += a2 * d
        end = bptr[gi + 1]
        p = _lower_bound(bind, bptr[gi], end, lo)
        out, o0 = _row_data(tg, gi)
        for j in range(n):
            if (dmask[j] & mi) == 0:
                continue
            gj = lsets[l0 + j]
            while p < end and bind[p] < gj:
                p += 1
            if p == end or bind[p] != gj:
                miss += 1
                continue
            o = o0 + 9 * p
            t0 = 3 * j
            for u in range(3):
                out[o + 3 * u] += R[u, t0]
                out[o + 3 * u + 1] += R[u, t0 + 1]
                out[o + 3 * u + 2] += R[u, t0 + 2]
    return miss


@njit(cache=True)
def _moments_out(Bl, out, base, k0, k1, esets, loc_of):
    """Write an element's moment block ``Bl[j, c, m]`` (group-local j) over its own set."""
    for k in range(k0, k1):
        j = loc_of[esets[k]]
        o = base + 18 * (k - k0)
        for c in range(3):
            for m in range(6):
                out[o + 6 * c + m] += Bl[j, c, m]


@njit(cache=True)
def _strain_mode(m, x, c):
    """Component c of the affine strain mode ``A_m x`` (order 00, 11, 22, 01, 02, 12)."""
    if m < 3:
        return x[c] if c == m else 0.0
    a, b = (0, 1) if m == 3 else ((0, 2) if m == 4 else (1, 2))
    if c == a:
        return 0.5 * x[b]
    if c == b:
        return 0.5 * x[a]
    return 0.0


@njit(cache=True)
def _dilatation_moments(G, gptr, gel, nq, n, l0, lsets, dil_mean, wc, DT, forms, eptr, esets,
                        loc_of):
    """The dilatation part of ``B_T`` for the recorded elements of group G:
    ``Σ_rows wc θ_m D`` with ``θ_m = D · U_m`` (rows: the element's points, or its mean)."""
    xs, out, ptr, slot = forms.mom_xs, forms.mom_out, forms.mom_ptr, forms.mom_slot
    th = np.zeros(6)
    for t in range(gptr[G], gptr[G + 1]):
        T = gel[t]
        if slot[T] < 0:
            continue
        k = t - gptr[G]
        r0, r1 = (k, k + 1) if dil_mean else (k * nq, (k + 1) * nq)
        base = ptr[slot[T]]
        for r in range(r0, r1):
            w = wc[r]
            if w == 0.0:
                continue
            th[:] = 0.0
            for j in range(n):
                g = lsets[l0 + j]
                for c in range(3):
                    d = DT[r, 3 * j + c]
                    if d != 0.0:
                        for m in range(6):
                            th[m] += d * _strain_mode(m, xs[g], c)
            for kk in range(eptr[t], eptr[t + 1]):
                j = loc_of[esets[kk]]
                o = base + 18 * (kk - eptr[t])
                for c in range(3):
                    f = w * DT[r, 3 * j + c]
                    for m in range(6):
                        out[o + 6 * c + m] += f * th[m]


@njit(cache=True, nogil=True)
def assemble_rays(g0, g1, rays, forms, groups, tg, YY, loc_of, eptr, esets):
    """Pass 2: accumulate the shear and dilatation forms of element groups ``g0..g1``.

    ``eptr, esets``: the reach set of each outer element on its own (position t in
    ``groups.gel``; the groups' sets themselves for groups of one): a group's rows are
    formed over the union of its elements' sets (one dense dilatation product per
    group), and each block is written only where one of its elements reaches both
    dofs (:func:`_scatter_rows`, :func:`_scatter_dilatation`), i.e. into the pattern
    of the elements' own sets.

    For outer point x (weight W) of element T and ray direction e (weight ω):

    * shear (eq. Ldel_s_2 in weak form): every ray point y = x + r e adds
      ``cshear · W ω g (μ(x)+μ(y)) b bᵀ`` with the bond vector
      ``b = e ⊗ (φ(y) − φ(x))`` (``cshear = 15/(2|B_δ|)``); expanded into the
      x–x, x–y (scattered per element) and y–y blocks (collected per element in ``YY``);
    * dilatation (eq. Ldel_d_2 in weak form): the row of the θ map,
      ``D(x) = cdil Σ ω [Σ_g g r φ(y) − R²/2 φ(x)] ⊗ e`` (``cdil = 3/|B_δ|``);
      the rows of all outer points of a group are kept densely over the group's
      reach set and ``K_d += Dᵀ diag(W (λ−μ)) D`` is formed and scattered once
      per group (:func:`_scatter_dilatation`).

    Returns the numbers of lost walks, of walks that filled the segment buffers
    and of blocks outside the pattern (all 0 unless something is broken).

    Glossary of the short names below (what each array holds):

    * ``A`` barycentric maps of the elements, ``nbr`` face neighbours, ``edofs`` scalar
      dofs per element, ``lamq`` barycentric coordinates of the outer rule's points,
      ``X`` the outer points, ``dirs``/``dw`` the direction rule, ``gx``/``gw`` the Gauss
      rule on [0, 1] per segment;
    * ``Wq`` outer weights W, ``cq`` the dilatation coefficient ``(λ − μ)(x)``,
      ``muv`` μ at the element vertices (μ(y) interpolated), ``cshear``/``cdil`` the
      constants 15/(2|B_δ|) and 3/|B_δ|;
    * ``gptr``/``gel`` the element groups (pass-2 work units), ``lptr``/``lsets`` each
      group's reach set (the dofs its rays reach), ``eptr``/``esets`` each element's own;
      ``loc_of`` a dof's position in the current reach set; ``emask``/``dmask`` which
      element of the group reaches a dof (shear / dilatation), one bit per element;
    * per ray segment: ``Cb`` the x–y shear sum ``Σ_g ω_s g (μ(x)+μ(y)) φ(y)``, ``Db`` θ's
      y part ``Σ_g g r φ(y)``, ``Eb`` the strain-mode moment ``Σ_g ω_s g (μ(x)+μ(y)) r φ(y)``; per
      element crossed, ``Pd`` the y–y shear sums of the pair (upper triangle of φφᵀ);
    * per outer point: ``Mxx = Σ s e⊗e`` (x–x shear), ``C[j] = Σ s φ_j(y) e⊗e`` (x–y
      shear), ``tx`` θ's x part, ``phix`` φ(x), ``mux`` μ(x); per element ``Krow`` its
      shear rows (own dofs × reach set), ``DT`` the θ rows of the group's points,
      ``wc`` their energy weights ``W (λ − μ)``, ``Bl``/``X3`` the stress moments ``B_T``;
    * ``tg`` where the blocks go (:data:`Target`), ``YY`` the y–y blocks per element.
    """
    A, nbr, edofs, deg, lamq, X = rays.A, rays.nbr, rays.edofs, rays.deg, rays.lamq, rays.X
    dirs, dw, gx, gw, delta, maxseg = rays.dirs, rays.dw, rays.gx, rays.gw, rays.delta, rays.maxseg
    Wq, cq, muv, cshear, cdil, with_dil = (forms.Wq, forms.cq, forms.muv, forms.cshear,
                                           forms.cdil, forms.with_dil)
    dil_mean = forms.dil_mean
    gptr, gel, lptr, lsets = groups.gptr, groups.gel, groups.lptr, groups.lsets
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
    nd = dirs.shape[0]
    ng = gx.shape[0]
    npair = nloc * (nloc + 1) // 2
    # the two rays x ± r e of an antipodal pair are walked before either is integrated
    # (a pair factor needs both lengths); side 0: e_d, side 1: e_d' = −e_d
    pairs = direction_pairs(dirs)
    segT = np.empty((2, maxseg), np.int64)
    segr0 = np.empty((2, maxseg))
    segr1 = np.empty((2, maxseg))
    alpha = np.empty((2, maxseg, 4))
    beta = np.empty((2, maxseg, 4))
    nsg = np.zeros(2, np.int64)
    Rs = np.zeros(2)
    x = np.empty(3)
    e = np.empty(3)
    ee = np.empty(6)
    lam = np.empty(4)
    phi = np.empty(nloc)
    Cb = np.empty(nloc)
    Db = np.empty(nloc)
    pair_el, prule = forms.pair_el, forms.pair_rule
    any_pair = pair_el.shape[0] > 0
    mom_slot = forms.mom_slot
    any_mom = mom_slot.shape[0] > 0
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
    C = np.zeros((nq, maxl, 6))
    Mxx = np.zeros((nq, 6))
    tx = np.zeros((nq, 3))
    phix = np.zeros((nq, nloc))
    mux = np.zeros(nq)
    ncol = maxg * nq if with_dil else 1
    DT = np.zeros((ncol, 3 * maxl))
    R = np.zeros((3, 3 * maxl))
    wc = np.zeros(ncol)
    pp = np.zeros(maxl, np.int64)
    emask = np.zeros(maxl, np.int64)
    dmask = np.zeros(maxl, np.int64)
    ownloc = np.empty(nloc, np.int64)
    # stress moments B_T of the recorded elements: ray sums Eb (y part) and X3 (x part)
    Bl = np.zeros((maxl if any_mom else 1, 3, 6))
    X3 = np.zeros((nq, 3, 6))
    Eb = np.zeros(nloc)
    # y–y pair sums of one direction pair, per element its rays cross
    ne = edofs.shape[0]
    el_loc = -np.ones(ne, np.int64)
    el_list = np.empty(2 * nq * maxseg, np.int64)
    Pd = np.zeros((2 * nq * maxseg, npair))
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
            DT[:mcols, :3 * n] = 0.0
        emask[:n] = 0
        dmask[:n] = 0
        for t in range(gptr[G], gptr[G + 1]):
            bit = np.int64(1) << np.int64(t - gptr[G])
            active = False
            if with_dil:
                for q in range(nq):
                    if cq[gel[t], q] != 0.0:
                        active = True
            for k in range(eptr[t], eptr[t + 1]):
                j = loc_of[esets[k]]
                emask[j] |= bit
                if active:
                    dmask[j] |= bit
        for t in range(gptr[G], gptr[G + 1]):
            T = gel[t]
            col0 = (t - gptr[G]) * nq
            for a in range(nloc):
                ownloc[a] = loc_of[edofs[T, a]]
            Krow[:, :3 * n] = 0.0
            C[:, :n, :] = 0.0
            Mxx[:, :] = 0.0
            tx[:, :] = 0.0
            for q in range(nq):
                if with_dil:
                    wc[col0 + q] = Wq[T, q] * cq[T, q]
                for c in range(4):
                    lam[c] = lamq[q, c]
                basis_values(lam, deg, phi)
                for a in range(nloc):
                    phix[q, a] = phi[a]
                mx = 0.0
                for c in range(4):
                    mx += lam[c] * muv[T, c]
                mux[q] = mx
            paired = any_pair and pair_el[T] != 0
            rec = any_mom and mom_slot[T] >= 0
            if rec:
                Bl[:n, :, :] = 0.0
                X3[:, :, :] = 0.0
            for ip in range(pairs.shape[0]):
                nside = 1 if pairs[ip, 1] < 0 else 2
                # e ⊗ e is the same for both rays of a pair: their y–y sums share Pd
                for c in range(3):
                    e[c] = dirs[pairs[ip, 0], c]
                sym_outer(e, ee)
                nel = 0
                for q in range(nq):
                    Ws = cshear * Wq[T, q]
                    for c in range(3):
                        x[c] = X[T, q, c]
                    for sd in range(nside):
                        d = pairs[ip, sd]
                        for c in range(3):
                            e[c] = dirs[d, c]
                        ns, Rr, st = walk_ray(T, x, e, delta, A, nbr, segT[sd], segr0[sd],
                                              segr1[sd], alpha[sd], beta[sd])
                        if st == WALK_FULL:
                            full += 1
                        elif st != WALK_OK:
                            fails += 1
                        nsg[sd] = ns
                        Rs[sd] = Rr
                    for sd in range(nside):
                        d = pairs[ip, sd]
                        for c in range(3):
                            e[c] = dirs[d, c]
                        # ray weights: ω_d, times the model's pair factor s_d(x) (if any)
                        om_s = dw[d]
                        om_d = dw[d]
                        if paired and nside == 2:
                            sf = pair_factor(Rs[sd], Rs[1 - sd], delta, prule)
                            if abs(sf - 1.0) > PAIR_TOL:
                                if forms.pair_shear:
                                    om_s *= sf
                                if forms.pair_dil:
                                    om_d *= sf
                        S0 = 0.0
                        S1 = 0.0
                        for s in range(nsg[sd]):
                            Tp = segT[sd, s]
                            r0 = segr0[sd, s]
                            L = segr1[sd, s] - r0
                            if L <= 0.0:
                                continue
                            le = el_loc[Tp]
                            if le < 0:
                                le = nel
                                el_loc[Tp] = le
                                el_list[le] = Tp
                                for k in range(npair):
                                    Pd[le, k] = 0.0
                                nel += 1
                            for a in range(nloc):
                                Cb[a] = 0.0
                                Db[a] = 0.0
                                Eb[a] = 0.0
                            # Gauss points of the segment: the shear sums Cb (x–y), Pd (y–y)
                            # and S0 (x–x), weight ω_s g (μ(x)+μ(y)); θ's y part Db, weight g r
                            for g in range(ng):
                                rg = r0 + L * gx[g]
                                wl = L * gw[g]
                                for c in range(4):
                                    lam[c] = alpha[sd, s, c] + beta[sd, s, c] * rg
                                basis_values(lam, deg, phi)
                                muy = 0.0
                                for c in range(4):
                                    muy += lam[c] * muv[Tp, c]
                                sw = wl * om_s * (mux[q] + muy)
                                S0 += sw
                                if rec:
                                    # K_x U_m: the bond b = e ⊗ (φ(y) − φ(x)) times
                                    # bᵀ U_m = r (e·A_m e), r = rg
                                    S1 += sw * rg
                                    for a in range(nloc):
                                        Eb[a] += sw * rg * phi[a]
                                k = 0
                                for a in range(nloc):
                                    Cb[a] += sw * phi[a]
                                    Db[a] += wl * rg * phi[a]
                                    sa = Ws * sw * phi[a]
                                    for b in range(a, nloc):
                                        Pd[le, k] += sa * phi[b]
                                        k += 1
                            for a in range(nloc):
                                j = loc_of[edofs[Tp, a]]
                                for c in range(6):
                                    C[q, j, c] += Cb[a] * ee[c]
                                if with_dil:
                                    f = cdil * om_d * Db[a]
                                    for c in range(3):
                                        DT[col0 + q, 3 * j + c] += f * e[c]
                                if rec:
                                    f = Ws * Eb[a]
                                    for c in range(3):
                                        fe = f * e[c]
                                        for m in range(6):
                                            Bl[j, c, m] += fe * ee[m]
                        for c in range(6):
                            Mxx[q, c] += S0 * ee[c]
                        if rec:
                            f = Ws * S1
                            for c in range(3):
                                fe = f * e[c]
                                for m in range(6):
                                    X3[q, c, m] += fe * ee[m]
                        half = 0.5 * om_d * Rs[sd] * Rs[sd]
                        for c in range(3):
                            tx[q, c] += half * e[c]
                # y–y blocks of this direction pair, per element crossed
                for i in range(nel):
                    Tp = el_list[i]
                    el_loc[Tp] = -1
                    for k in range(npair):
                        f = Pd[i, k]
                        for c in range(6):
                            YY[Tp, k, c] += f * ee[c]
            for q in range(nq):
                _finish_point(nloc, n, ownloc, phix[q], cshear * Wq[T, q], Mxx[q], C[q], Krow,
                              with_dil, DT, col0 + q, cdil, tx[q])
            miss += _scatter_rows(T, nloc, n, l0, lsets, edofs, tg, Krow, emask,
                                  np.int64(1) << np.int64(t - gptr[G]))
            if rec:
                # the shear part of B_T: the x part of every bond, then out over T's own set
                for q in range(nq):
                    for a in range(nloc):
                        j = ownloc[a]
                        for c in range(3):
                            for m in range(6):
                                Bl[j, c, m] -= phix[q, a] * X3[q, c, m]
                _moments_out(Bl, forms.mom_out, forms.mom_ptr[mom_slot[T]], eptr[t],
                             eptr[t + 1], esets, loc_of)
        if with_dil:
            if dil_mean:
                mcols = _element_means(gel[gptr[G]:gptr[G + 1]], nq, n, Wq, cq, wc, DT, R[0])
            if any_mom:
                _dilatation_moments(G, gptr, gel, nq, n, l0, lsets, dil_mean, wc, DT,
                                    forms, eptr, esets, loc_of)
            miss += _scatter_dilatation(n, l0, mcols, wc, DT, lsets, tg, R, pp, dmask)
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return fails, full, miss


@njit(cache=True, nogil=True)
def scatter_yy(YY, edofs, tg):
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
                k += 1
                ga = edofs[T, a]
                gb = edofs[T, b]
                if tg.boff[ga] != SKIP:
                    p = find_column(tg.bptr, tg.bind, ga, gb)
                    if p < 0:
                        miss += 1
                    else:
                        _add_block(tg, ga, p, blk, 0, 0)
                if a != b and tg.boff[gb] != SKIP:
                    p = find_column(tg.bptr, tg.bind, gb, ga)
                    if p < 0:
                        miss += 1
                    else:
                        _add_block_t(tg, gb, p, blk, 0, 0)
    return miss


@njit(cache=True, nogil=True)
def add_private(tg):
    """Add a worker's private rows (``boff ≤ −3``) into the shared result ``tg.out``."""
    bptr, boff = tg.bptr, tg.boff
    for g in range(boff.shape[0]):
        if boff[g] <= -3:
            a = 9 * bptr[g]
            b = 9 * (-3 - boff[g])
            for i in range(9 * (bptr[g + 1] - bptr[g])):
                tg.out[a + i] += tg.priv[b + i]


@njit(cache=True)
def csr_structure(bptr, bind, indptr, indices):
    """Fill the scalar CSR ``indptr, indices`` of the 3×3 block pattern ``bptr, bind``.

    Row ``3 g + u`` holds the columns ``3 c + v`` of the blocks c of block row g;
    :func:`blocks_to_csr` puts the block data in this order.
    """
    nb = bptr.shape[0] - 1
    nnz = 9 * bptr[nb]
    for g in range(nb):
        L = bptr[g + 1] - bptr[g]
        for u in range(3):
            start = 9 * bptr[g] + 3 * L * u
            indptr[3 * g + u] = start
            for k in range(L):
                c = bind[bptr[g] + k]
                for v in range(3):
                    indices[start + 3 * k + v] = 3 * c + v
    indptr[3 * nb] = nnz


@njit(cache=True, nogil=True)
def segment_transpose(data, ptr, a, b):
    """Reorder, segment by segment and in place, ``[item k][u][v]`` to ``[u][item k][v]``.

    Segment s holds the items ``ptr[s] ≤ k < ptr[s+1]``, each ``a · b`` values at
    ``data[a b ptr[s]:]``; u < a, v < b.  This turns per-item blocks into CSR rows.
    """
    ns = ptr.shape[0] - 1
    maxl = 0
    for g in range(ns):
        if ptr[g + 1] - ptr[g] > maxl:
            maxl = ptr[g + 1] - ptr[g]
    ab = a * b
    tmp = np.empty(ab * maxl)
    for g in range(ns):
        L = ptr[g + 1] - ptr[g]
        b0 = ab * ptr[g]
        for i in range(ab * L):
            tmp[i] = data[b0 + i]
        for k in range(L):
            for u in range(a):
                for v in range(b):
                    data[b0 + b * L * u + b * k + v] = tmp[ab * k + b * u + v]


@njit(cache=True, nogil=True)
def blocks_to_csr(out, bptr):
    """Reorder block data ``[block k][u][v]`` to CSR ``[u][block k][v]`` in place, row by row."""
    segment_transpose(out, bptr, 3, 3)


@njit(cache=True, nogil=True)
def gradient_csr(optr, ocol, oval, indptr, indices):
    """CSR of the gradient map from the output of :func:`gradient_weights`, ``oval`` in place.

    Point p owns rows ``3 p + j`` (j = 0, 1, 2), each with the columns
    ``ocol[optr[p]:optr[p+1]]``; ``oval[3 (optr[p] + k) + j]`` (order [k][j]) is
    reordered to ``[j][k]`` so that ``oval`` becomes the CSR data, and ``indptr``
    (3M + 1), ``indices`` (3 nnz) are filled.
    """
    segment_transpose(oval, optr, 3, 1)
    M = optr.shape[0] - 1
    for p in range(M):
        L = optr[p + 1] - optr[p]
        b0 = 3 * optr[p]
        for j in range(3):
            indptr[3 * p + j] = b0 + j * L
            for k in range(L):
                indices[b0 + j * L + k] = ocol[optr[p] + k]
    indptr[3 * M] = 3 * optr[M]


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
            basis_values(lam, deg, phix)
            for d in range(nd):
                for c in range(3):
                    e[c] = dirs[d, c]
                om = dw[d]
                nseg, R, st = walk_ray(T, x, e, delta, A, nbr, segT, segr0, segr1, alpha, beta)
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
                        basis_values(lam, deg, phi)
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
def assemble_pairs(g0, g1, rays, forms, groups, cptr, cand, tg, YY, loc_of):
    """The crude "indicator" rule: inner points are the outer quadrature points.

    A pair (x, y) of quadrature points counts iff ``0 < |y − x| < δ``, with
    weight ``W_x W_y``: the ball is approximated by the quadrature points
    that fall inside it, an O(h/δ) error in the ball's moments.  Same forms
    as :func:`assemble_rays` (bond ``b = ξ ⊗ (φ(y) − φ(x)) / |ξ|²``); groups
    of one element (``cptr, cand``: candidate elements of each).
    """
    edofs, deg, lamq, X, delta = rays.edofs, rays.deg, rays.lamq, rays.X, rays.delta
    Wq, cq, muv, cshear, cdil, with_dil = (forms.Wq, forms.cq, forms.muv, forms.cshear,
                                           forms.cdil, forms.with_dil)
    dil_mean = forms.dil_mean
    gptr, gel, lptr, lsets = groups.gptr, groups.gel, groups.lptr, groups.lsets
    nloc = edofs.shape[1]
    nq = lamq.shape[0]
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
    DT = np.zeros((nq, 3 * maxl))
    R = np.zeros((3, 3 * maxl))
    wc = np.zeros(nq)
    pp = np.zeros(maxl, np.int64)
    ones = np.ones(maxl, np.int64)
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
            DT[:, :3 * n] = 0.0
        for q in range(nq):
            Ws = cshear * Wq[T, q]
            wc[q] = Wq[T, q] * cq[T, q]
            for c in range(4):
                lam[c] = lamq[q, c]
            basis_values(lam, deg, phix)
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
                    sym_outer(e, ee)
                    for c in range(4):
                        lam[c] = lamq[qq, c]
                    basis_values(lam, deg, phi)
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
                                DT[q, 3 * j + c] += cdil * Wy / r * phi[a] * e[c]
                        for b in range(a, nloc):
                            g = Ws * f * phi[b]
                            for c in range(6):
                                YY[Tp, k, c] += g * ee[c]
                            k += 1
                    for c in range(3):
                        tx[c] += Wy / r * e[c]
            _finish_point(nloc, n, ownloc, phix, Ws, Mxx, C, Krow, with_dil, DT, q, cdil, tx)
        miss += _scatter_rows(T, nloc, n, l0, lsets, edofs, tg, Krow, ones, 1)
        if with_dil:
            act = False
            for q in range(nq):
                if wc[q] != 0.0:
                    act = True
            if act:
                m = nq
                if dil_mean:
                    m = _element_means(gel[gptr[G]:gptr[G] + 1], nq, n, Wq, cq, wc, DT, R[0])
                miss += _scatter_dilatation(n, l0, m, wc, DT, lsets, tg, R, pp, ones)
        for i in range(n):
            loc_of[lsets[l0 + i]] = -1
    return 0, 0, miss
