"""Time and peak memory of :func:`nlfem.core.factors.gradient_map` against the size of its result.

Usage: ``python benchmarks/profile_gradient_map.py [N]`` (default 16): the unit cube at
N cells per side, δ = 2h, JIT warm; prints the build time, the size of the CSR map
(data + indices + indptr), the rise of the process's peak resident memory during the
build, and a checksum of θ_u for a fixed random u (to compare two versions).
"""
import resource
import sys
import time

import numpy as np
import skfem

import nlfem
from nlfem.core.factors import gradient_map


def main(N=16):
    g = np.linspace(0, 1, N + 1)
    b = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g), skfem.ElementVector(skfem.ElementTetP1()))
    small = skfem.Basis(skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3), b.elem)
    gradient_map(small, nlfem.LPS(0.5, 1.5, 1.0))                       # JIT
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t = time.perf_counter()
    G = gradient_map(b, nlfem.LPS(2 / N, 1.5, 1.0))
    t = time.perf_counter() - t
    rise = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - r0
    W = G.W
    size = (W.data.nbytes + W.indices.nbytes + W.indptr.nbytes) / 2 ** 20
    u = np.random.default_rng(0).standard_normal(b.N)
    print(f"N={N} δ=2h: build {t:.2f} s, result {size:.0f} MiB, peak rise {rise:.0f} MiB "
          f"({rise / size:.1f}× the result), nnz {W.nnz:,}, Σ|θ_u| = {np.abs(G.theta(u)).sum():.12e}")


if __name__ == "__main__":
    main(*[int(a) for a in sys.argv[1:]])
