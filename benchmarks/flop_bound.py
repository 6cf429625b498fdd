"""The arithmetic bound of the ray rule: flops of one assembly's ray pass against the machine's peak.

Usage::

    python benchmarks/flop_bound.py              # 16³, δ = 2h and 3h, P1, 2 threads; prints the table
    python benchmarks/flop_bound.py --write      # also stores benchmarks/flop_bound.json
                                                 # (docs/performance.md "Where the time goes"
                                                 # is generated from it by bench_assembly.py --write)

What it counts.  The shear part of pass 2 (:func:`nlfem.core.kernels.assemble_rays` with
λ = μ, so no dilatation product) does, per P1 ray point (Gauss point of a segment), the
floating-point operations written out in :data:`FLOPS` (read off the kernel's inner loop:
the point on the segment, barycentric coordinates, μ(y), the x–y sums ``Cb``, the θ sums
``Db`` and the y–y pair sums ``Pd``); per segment the walk to its exit face and the flush of
``Cb``/``Db`` into the point's rows; per ray the x–x sum; per outer point the close of its
rows (:func:`~nlfem.core.kernels._finish_point`: 9 products per own dof and reach dof).
A counting kernel walks every ray of the mesh with the same walk (``walk_ray``) and counts
segments and ray points, so the flop total is exact for this model of the kernel (the
y–y flush per crossed element is counted once per segment: an upper bound).

The peak: a numba loop of independent fused multiply–adds on this machine, measured two
ways — scalar (no SIMD: the kernel's code is scalar, indirectly indexed, in loops of 4) and
with fastmath (SIMD).  The fraction of the scalar peak that the shear pass reaches says
whether it is bound by arithmetic (near 1) or by latency and memory (far below).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from numba import njit

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
JSON = os.path.join(HERE, "flop_bound.json")

#: flops of the P1 shear kernel (λ = μ), read off nlfem/core/kernels.py assemble_rays
FLOPS = {
    # per ray point: rg (2), wl (1), 4 barycentric FMAs (8), μ(y) (8), sw (3), S0 (1),
    # per own dof a (4): Cb FMA (2), Db (3), sa (2); Pd: 10 pair FMAs (20)
    "point": 2 + 1 + 8 + 8 + 3 + 1 + 4 * 7 + 20,
    # per segment: the walk's 4 face tests (a_ 6, b_ 5, −a/b 1) and the segment length,
    # the flush of Cb into C (4 × 6 FMAs) and the y–y flush of Pd (10 × 6 FMAs, upper bound)
    "segment": 4 * 12 + 1 + 4 * 12 + 10 * 12,
    # per ray: Mxx (6 FMAs), R²/2 and the θ x-part (3 FMAs)
    "ray": 12 + 3 + 6,
    # per outer point and reach dof j: _finish_point's x–y block, 9 FMAs per own dof (4)
    "point_reach": 4 * 9 * 2,
}


def counts(basis, delta, quadrature=None):
    """Rays, segments and ray points of the assembly's ray pass, and the reach-set sum."""
    from nlfem.core import kernels
    from nlfem.core.assembly import setup
    from nlfem.core.quadrature import Quadrature
    su = setup(basis, delta, quadrature or Quadrature())
    r = su.rays()
    nseg = _segments(r.A, r.nbr, r.X, r.dirs, r.delta, r.maxseg, kernels.walk_ray)
    ne, nq = su.X.shape[:2]
    rays = ne * nq * r.dirs.shape[0]
    reach = int(np.diff(su.groups.lptr).sum()) * nq
    return dict(rays=int(rays), segments=int(nseg), points=int(nseg * r.gx.size),
                outer_points=int(ne * nq), reach_point_pairs=reach)


def _segments(A, nbr, X, dirs, delta, maxseg, walk):
    kern = _segment_kernel(walk)
    return kern(A, nbr, X, dirs, delta, maxseg)


_KERNELS = {}


def _segment_kernel(walk):
    if "k" not in _KERNELS:
        @njit(cache=False)
        def k(A, nbr, X, dirs, delta, maxseg):
            segT = np.empty(maxseg, np.int64)
            r0 = np.empty(maxseg)
            r1 = np.empty(maxseg)
            al = np.empty((maxseg, 4))
            be = np.empty((maxseg, 4))
            x = np.empty(3)
            e = np.empty(3)
            total = 0
            for T in range(X.shape[0]):
                for q in range(X.shape[1]):
                    for c in range(3):
                        x[c] = X[T, q, c]
                    for d in range(dirs.shape[0]):
                        for c in range(3):
                            e[c] = dirs[d, c]
                        ns, R, st = walk(T, x, e, delta, A, nbr, segT, r0, r1, al, be)
                        for s in range(ns):
                            if r1[s] > r0[s]:
                                total += 1
            return total
        _KERNELS["k"] = k
    return _KERNELS["k"]


def _fma_kernel(fast):
    """16 independent multiply–add chains in registers (no loads): ``s_k ← s_k a + b``."""
    @njit(cache=False, fastmath=fast)
    def k(a, b, n):
        s = np.empty(16)
        for i in range(16):
            s[i] = 1.0 + 1e-3 * i
        s0, s1, s2, s3, s4, s5, s6, s7 = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
        t0, t1, t2, t3, t4, t5, t6, t7 = s[8], s[9], s[10], s[11], s[12], s[13], s[14], s[15]
        for _ in range(n):
            s0 = s0 * a + b
            s1 = s1 * a + b
            s2 = s2 * a + b
            s3 = s3 * a + b
            s4 = s4 * a + b
            s5 = s5 * a + b
            s6 = s6 * a + b
            s7 = s7 * a + b
            t0 = t0 * a + b
            t1 = t1 * a + b
            t2 = t2 * a + b
            t3 = t3 * a + b
            t4 = t4 * a + b
            t5 = t5 * a + b
            t6 = t6 * a + b
            t7 = t7 * a + b
        return s0 + s1 + s2 + s3 + s4 + s5 + s6 + s7 + t0 + t1 + t2 + t3 + t4 + t5 + t6 + t7
    return k


def _simd_kernel():
    """The same chains as a vector loop over 64 lanes (fastmath: fused, SIMD)."""
    @njit(cache=False, fastmath=True)
    def k(a, b, n):
        s = np.empty(64)
        for i in range(64):
            s[i] = 1.0 + 1e-3 * i
        for _ in range(n):
            for i in range(64):
                s[i] = s[i] * a + b
        return s.sum()
    return k


def peak(fast: bool, seconds: float = 0.5) -> float:
    """GFLOP/s of one thread (best of 5 runs): 16 independent scalar multiply–add chains
    (``fast=False``), or the SIMD loop (``fast=True``)."""
    k = _simd_kernel() if fast else _fma_kernel(False)
    lanes = 64 if fast else 16
    a, b = 0.999999, 1e-7
    k(a, b, 10)
    n = 1 << 16
    while True:
        t = _timed(k, a, b, n)
        if t > seconds / 5:
            break
        n *= 2
    best = min(_timed(k, a, b, n) for _ in range(5))
    return 2.0 * lanes * n / best / 1e9


def _timed(k, a, b, n):
    t = time.perf_counter()
    k(a, b, n)
    return time.perf_counter() - t


def one(N=16, ratio=2.0, threads=2, process=0):
    """Counts, flops, the shear pass's thread time and the two peaks, in this process."""
    import skfem
    import profile_assembly as pa
    import nlfem
    g = np.linspace(0, 1, N + 1)
    basis = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g),
                        skfem.ElementVector(skfem.ElementTetP1()))
    delta = ratio / N
    c = counts(basis, delta)
    flops = (c["points"] * FLOPS["point"] + c["segments"] * FLOPS["segment"]
             + c["rays"] * FLOPS["ray"] + c["reach_point_pairs"] * FLOPS["point_reach"])
    timing.jit_warmup(1, None, threads)
    ph = pa._one(basis, nlfem.LPS(delta, pa.MU, pa.MU), threads, timing.NONLOCAL_CALLS)
    t_thread = ph["rays_thread_s"]
    p_scalar, p_simd = peak(False), peak(True)
    return dict(N=N, ratio=ratio, threads=threads, **c, flops=float(flops),
                flops_per_ray=flops / c["rays"], segments_per_ray=c["segments"] / c["rays"],
                rays_thread_s=t_thread, pass2_s=ph["pass2"], us_per_ray=1e6 * t_thread / c["rays"],
                gflops=flops / t_thread / 1e9, peak_scalar=p_scalar, peak_simd=p_simd,
                frac_scalar=flops / t_thread / 1e9 / p_scalar,
                frac_simd=flops / t_thread / 1e9 / p_simd, load=os.getloadavg()[0])


def table(rows) -> str:
    """The bound as a markdown table, one column per case."""
    head = "| quantity |" + "".join(f" {r['N']}³, δ = {r['ratio']:g}h |" for r in rows)
    L = [head, "|---|" + "---|" * len(rows)]

    def line(label, f):
        L.append(f"| {label} |" + "".join(f" {f(r)} |" for r in rows))
    line("rays (outer points × directions)", lambda r: f"{r['rays']:.3g}")
    line("segments per ray", lambda r: f"{r['segments_per_ray']:.2f}")
    line("ray points (segments × radial Gauss points)", lambda r: f"{r['points']:.3g}")
    line(f"flops per ray (point {FLOPS['point']}, segment {FLOPS['segment']}, ray "
         f"{FLOPS['ray']}, close {FLOPS['point_reach']} per reach dof)",
         lambda r: f"{r['flops_per_ray']:.0f}")
    line("flops of the shear pass", lambda r: f"{r['flops']:.3g}")
    line("thread time of the shear pass (λ = μ) [s]", lambda r: f"{r['rays_thread_s']:.2f}")
    line("thread time per ray [µs]", lambda r: f"{r['us_per_ray']:.2f}")
    line("reached [GFLOP/s per thread]", lambda r: f"{r['gflops']:.2f}")
    line("peak, scalar FMA loop [GFLOP/s per thread]", lambda r: f"{r['peak_scalar']:.2f}")
    line("peak, SIMD (fastmath) FMA loop [GFLOP/s per thread]", lambda r: f"{r['peak_simd']:.2f}")
    line("fraction of the scalar peak", lambda r: f"{r['frac_scalar']:.0%}")
    line("fraction of the SIMD peak", lambda r: f"{r['frac_simd']:.0%}")
    return "\n".join(L)


def _markdown(text: str) -> str:
    """The module docstring's reST roles and literals as markdown code spans."""
    import re
    text = re.sub(r":(?:func|data|mod):`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`").replace("\n", " ").strip()


def section(res) -> list:
    """Lines for docs/performance.md (called by bench_assembly.py's page writer)."""
    return ["### The arithmetic bound of the ray rule", "",
            f"`python benchmarks/flop_bound.py --write` ({res['date']}, {res['machine']}). " +
            _markdown(__doc__.split("What it counts.")[1].split("\n\n")[0]), "",
            table(res["rows"]), "",
            "The peak is " + _markdown(__doc__.split("The peak: ")[1]), ""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[16])
    ap.add_argument("--ratios", type=float, nargs="+", default=[2.0, 3.0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(**json.loads(a.one))))
        return
    rows = []
    for N in a.sizes:
        for ratio in a.ratios:
            rows.append(timing.fresh_runs(__file__, dict(N=N, ratio=ratio, threads=a.threads),
                                          processes=1)[0])
            print(table(rows[-1:]), flush=True)
    print(table(rows))
    if a.write:
        import docblock
        with open(JSON, "w") as fh:
            json.dump({"date": time.strftime("%Y-%m-%d"), "machine": docblock.machine(),
                       "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
