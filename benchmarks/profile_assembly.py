"""Where the time of one assembly goes: phase timings and the cost of each form.

Usage: ``python benchmarks/profile_assembly.py [N] [delta/h] [threads]`` (default 16 2 2).

Times (wall, JIT warm) the phases of :func:`nlfem.assemble` by wrapping the functions
that implement them — pass 1 (``reach``: the horizon search), the block pattern, pass 2
(``assemble_rays``: ray walks, shear and dilatation accumulation and scatter, summed over
threads), the y–y scatter and the CSR finish — for λ ≠ μ and λ = μ (no dilatation form),
next to scikit-fem's local elasticity assembly in the same process.
"""
import sys
import time

import numpy as np
import skfem

import nlfem
from nlfem.core import assembly, kernels
from nlfem.solve import local_stiffness


def main(N=16, ratio=2.0, threads=2):
    g = np.linspace(0, 1, N + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    b = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    small = skfem.Basis(skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3), b.elem)
    nlfem.assemble(small, nlfem.LPS(0.5, 1.5, 1.0), options=nlfem.Options(threads=threads))
    t = time.perf_counter()
    local_stiffness(b, 1.5, 1.0)
    t_local = time.perf_counter() - t
    times = {}

    def wrap(mod, name):
        f = getattr(mod, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            out = f(*a, **k)
            times[name] = times.get(name, 0.0) + time.perf_counter() - t0
            return out
        setattr(mod, name, timed)

    for name in ("reach", "block_pattern", "_accumulate"):
        wrap(assembly, name)
    for name in ("assemble_rays", "scatter_yy", "blocks_to_csr", "csr_structure"):
        wrap(kernels, name)
    print(f"N={N} δ={ratio:g}h threads={threads}: local assembly {t_local:.2f} s")
    for lam in (1.5, 1.0):
        times.clear()
        t = time.perf_counter()
        K = nlfem.assemble(b, nlfem.LPS(ratio / N, lam, 1.0), options=nlfem.Options(threads=threads))
        total = time.perf_counter() - t
        print(f"  λ={lam:g}: total {total:.2f} s ({total / t_local:.1f}× local), nnz {K.nnz:,}")
        for k, v in times.items():
            note = " (summed over threads)" if k == "assemble_rays" else ""
            print(f"    {k:16s} {v:7.2f} s{note}")


if __name__ == "__main__":
    main(*[float(a) if i == 1 else int(a) for i, a in enumerate(sys.argv[1:])])
