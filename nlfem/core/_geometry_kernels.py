"""JIT kernels (numba) of :mod:`nlfem.core.geometry`: exact closest points on triangles.

Nothing here is public (:class:`nlfem.core.geometry.TriangleSet` calls them).
"""
from __future__ import annotations

import numpy as np
from numba import njit


# --------------------------------------------------------------------------- closest points
@njit(cache=True, nogil=True)
def _closest_on_triangle(px, py, pz, tri, f):
    """Closest point of triangle ``tri[f]`` to ``p`` (Ericson, Real-Time Collision Detection 5.1.5)."""
    ax, ay, az = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
    abx, aby, abz = tri[f, 1, 0] - ax, tri[f, 1, 1] - ay, tri[f, 1, 2] - az
    acx, acy, acz = tri[f, 2, 0] - ax, tri[f, 2, 1] - ay, tri[f, 2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - tri[f, 1, 0], py - tri[f, 1, 1], pz - tri[f, 1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = px - tri[f, 2, 0], py - tri[f, 2, 1], pz - tri[f, 2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return tri[f, 2, 0], tri[f, 2, 1], tri[f, 2, 2]
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bx, by, bz = tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2]
        return (bx + w * (tri[f, 2, 0] - bx), by + w * (tri[f, 2, 1] - by),
                bz + w * (tri[f, 2, 2] - bz))
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@njit(cache=True, nogil=True)
def closest_on_each(p, tri, out):
    """``out[i]``: the closest point of triangle ``tri[i]`` to ``p[i]``."""
    for i in range(p.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _closest_on_triangle(p[i, 0], p[i, 1], p[i, 2], tri, i)


@njit(cache=True, nogil=True)
def closest_candidates(x, tri, normals, use_normals, todo, cand, tol, best, bidx, bcp, bdot):
    """Measure the candidate triangles ``cand[r, :]`` of the points ``x[todo[r]]`` exactly
    and keep the closest (ties within ``tol``: the largest ``|n·(x − c)|``)."""
    for r in range(todo.size):
        i = todo[r]
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        for j in range(cand.shape[1]):
            f = cand[r, j]
            if f < 0 or f >= tri.shape[0]:
                continue
            cx, cy, cz = _closest_on_triangle(px, py, pz, tri, f)
            ex, ey, ez = px - cx, py - cy, pz - cz
            dd = np.sqrt(ex * ex + ey * ey + ez * ez)
            if use_normals:
                dot = abs(ex * normals[f, 0] + ey * normals[f, 1] + ez * normals[f, 2])
                better = dd < best[i] - tol or (abs(dd - best[i]) <= tol and dot > bdot[i])
            else:
                dot = bdot[i]
                better = dd < best[i]
            if better:
                best[i] = dd
                bidx[i] = f
                bcp[i, 0], bcp[i, 1], bcp[i, 2] = cx, cy, cz
                bdot[i] = dot
