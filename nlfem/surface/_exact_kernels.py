"""JIT kernels of the exact symmetric surface model (:mod:`nlfem.surface.exact`); internal."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _patch(T, edofs, nbr, buf):
    """The patch J'_T: the scalar dofs of T and of its face neighbours, sorted, unique."""
    nloc = edofs.shape[1]
    k = 0
    for a in range(nloc):
        buf[k] = edofs[T, a]
        k += 1
    for f in range(4):
        Tn = nbr[T, f]
        if Tn < 0:
            continue
        for a in range(nloc):
            buf[k] = edofs[Tn, a]
            k += 1
    return np.unique(buf[:k])


@njit(cache=True)
def patch_projections(cells, edofs, nbr, xs, vol, pptr, pidx, pval):
    """Per cell T: its patch J'_T (the scalar dofs of T and of its face neighbours) and
    ``ω_T P⊥_T``, ``P⊥ = I − Q Qᵀ`` the projection off the affine functions on J'_T
    (``Q`` an orthonormal basis of ``[1, x, y, z]`` there), ``ω_T = |T|``.

    Fills ``pidx[pptr[s]:pptr[s+1]]`` (the patch, sorted; ``pptr`` from
    :func:`patch_sizes`) and ``pval`` (the |J'|² blocks, row-major, one after the other).
    """
    nloc = edofs.shape[1]
    buf = np.empty(5 * nloc, np.int64)
    o2 = 0
    for s in range(cells.shape[0]):
        T = cells[s]
        p0 = pptr[s]
        m = pptr[s + 1] - p0
        u = _patch(T, edofs, nbr, buf)             # as patch_sizes counted it
        for i in range(m):
            pidx[p0 + i] = u[i]
        # orthonormal basis of the affine functions on the patch (centred, scaled)
        A = np.empty((m, 4))
        c = np.zeros(3)
        for i in range(m):
            for d in range(3):
                c[d] += xs[u[i], d] / m
        sc = 0.0
        for i in range(m):
            for d in range(3):
                sc = max(sc, abs(xs[u[i], d] - c[d]))
        for i in range(m):
            A[i, 0] = 1.0
            for d in range(3):
                A[i, d + 1] = (xs[u[i], d] - c[d]) / sc
        Q, _ = np.linalg.qr(A)
        w = vol[T]
        for i in range(m):
            for j in range(m):
                q = 0.0
                for d in range(4):
                    q += Q[i, d] * Q[j, d]
                pval[o2 + i * m + j] = w * ((1.0 if i == j else 0.0) - q)
        o2 += m * m


@njit(cache=True)
def patch_sizes(cells, edofs, nbr):
    """Size of each cell's patch (:func:`_patch`)."""
    out = np.empty(cells.shape[0], np.int64)
    buf = np.empty(5 * edofs.shape[1], np.int64)
    for s in range(cells.shape[0]):
        out[s] = _patch(cells[s], edofs, nbr, buf).shape[0]
    return out


@njit(cache=True)
def _add(bptr, bind, data, rows, cols, M, transpose, r0, r1):
    """Block ``(rows[a], cols[b]) += M[3a:3a+3, 3b:3b+3]`` (``M[3b:3b+3, 3a:3a+3]ᵀ`` when
    ``transpose``) in the block pattern ``bptr, bind`` (block p at ``data[p]``, 3×3);
    ``cols`` sorted.  Returns the blocks missing from the pattern (not written)."""
    miss = 0
    for a in range(rows.shape[0]):
        i = rows[a]
        if i < r0 or i >= r1:                  # another worker's row
            continue
        lo = bptr[i]
        end = bptr[i + 1]
        for b in range(cols.shape[0]):
            j = cols[b]
            hi = end
            while lo < hi:
                mid = (lo + hi) // 2
                if bind[mid] < j:
                    lo = mid + 1
                else:
                    hi = mid
            if lo == end or bind[lo] != j:
                miss += 1
                continue
            for u in range(3):
                for v in range(3):
                    if transpose:
                        data[lo, u, v] += M[3 * b + v, 3 * a + u]
                    else:
                        data[lo, u, v] += M[3 * a + u, 3 * b + v]
    return miss


@njit(cache=True, nogil=True)
def energy_update(sel, cptr, cols, bptr, bdata, pptr, pidx, hdata, cinv, indptr, indices, data,
                  r0, r1):
    """Add ``Σ_T [H_Tᵀ C_T⁻¹ B_T + B_Tᵀ C_T⁻¹ H_T + H_Tᵀ C_T⁻¹ H_T]`` into the 3×3 blocks
    ``data[p]`` of the block pattern ``(indptr, indices)`` (scalar dofs, sorted).

    Cell i is the recorded cell ``s = sel[i]``: ``B_T`` is ``bdata[bptr[s] + 18 k + 6 c + m]``
    over its reach set ``cols[cptr[s]:cptr[s+1]]`` (sorted); ``H_T`` is
    ``hdata[18 (pptr[i] + k) + 6 c + m]`` over the patch ``pidx[pptr[i]:pptr[i+1]]``
    (sorted); ``cinv[i]`` is ``C_T⁻¹`` (6×6).
    Only the block rows ``[r0, r1)`` are written (a worker's own rows: the workers of one
    update write disjoint rows, each in the same cell order, so the result does not depend
    on their number); a cell with no row there is skipped.  Returns the number of entries
    missing from the pattern (nothing written there).
    """
    miss = 0
    for i in range(sel.shape[0]):
        s = sel[i]
        J = cols[cptr[s]:cptr[s + 1]]
        P = pidx[pptr[i]:pptr[i + 1]]
        if min(J[0], P[0]) >= r1 or max(J[-1], P[-1]) < r0:
            continue
        nj = J.shape[0]
        npp = P.shape[0]
        B = np.empty((6, 3 * nj))
        for k in range(nj):
            for c in range(3):
                for m in range(6):
                    B[m, 3 * k + c] = bdata[bptr[s] + 18 * k + 6 * c + m]
        H = np.empty((6, 3 * npp))
        for k in range(npp):
            for c in range(3):
                for m in range(6):
                    H[m, 3 * k + c] = hdata[18 * (pptr[i] + k) + 6 * c + m]
        Ci = cinv[i]
        Z = Ci @ H                     # 6 × 3np
        X = Z.T @ B                    # Hᵀ C⁻¹ B (C symmetric), and its transpose Bᵀ C⁻¹ H
        miss += _add(indptr, indices, data, P, J, X, False, r0, r1)
        miss += _add(indptr, indices, data, J, P, X, True, r0, r1)
        miss += _add(indptr, indices, data, P, P, H.T @ Z, False, r0, r1)
    return miss


@njit(cache=True)
def cell_grams(sel, cptr, cols, bptr, bdata, U):
    """``C_T = B_T U`` (6×6) for the recorded cells ``sel``; ``U[3 g + c, m]`` the strain
    modes at the dofs."""
    nc = sel.shape[0]
    C = np.zeros((nc, 6, 6))
    for i in range(nc):
        s = sel[i]
        for k in range(cptr[s + 1] - cptr[s]):
            g = cols[cptr[s] + k]
            o = bptr[s] + 18 * k
            for c in range(3):
                for m in range(6):
                    b = bdata[o + 6 * c + m]
                    if b == 0.0:
                        continue
                    for n in range(6):
                        C[i, m, n] += b * U[3 * g + c, n]
        for m in range(6):
            for n in range(m):
                v = 0.5 * (C[i, m, n] + C[i, n, m])
                C[i, m, n] = v
                C[i, n, m] = v
    return C


@njit(cache=True)
def patch_coo(pptr, pidx, pval):
    """COO rows and columns of the blocks ``pval`` (the |J'|² block of every cell)."""
    n = pval.shape[0]
    rr = np.empty(n, np.int64)
    cc = np.empty(n, np.int64)
    o = 0
    for s in range(pptr.shape[0] - 1):
        for i in range(pptr[s], pptr[s + 1]):
            for j in range(pptr[s], pptr[s + 1]):
                rr[o] = pidx[i]
                cc[o] = pidx[j]
                o += 1
    return rr, cc


@njit(cache=True)
def patch_moments(pptr, pidx, pval, Lam):
    """``H_T``: ``out[pptr[s] + k] = Σ_l (|T| P⊥_T)[k, l] Λ[J'_l]`` (18 values per dof)."""
    out = np.zeros((pidx.shape[0], Lam.shape[1]))
    o2 = 0
    for s in range(pptr.shape[0] - 1):
        m = pptr[s + 1] - pptr[s]
        for k in range(m):
            for l in range(m):
                p = pval[o2 + k * m + l]
                g = pidx[pptr[s] + l]
                for t in range(Lam.shape[1]):
                    out[pptr[s] + k, t] += p * Lam[g, t]
        o2 += m * m
    return out

