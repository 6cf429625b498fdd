"""Thread scaling of the default assembly on the issue's target case (16³ cells, δ = 2h).

Prints the scikit-fem local elasticity assembly time and the nonlocal assembly
time with 1 and 2 threads (JIT warmed up first), and the λ = μ case (no
dilatation form), all in one process:

    python benchmarks/bench_threads.py [N]
"""
import sys
import time

import numpy as np
import skfem
from skfem.models.elasticity import linear_elasticity

import nlfem


def main(N=16):
    g = np.linspace(0, 1, N + 1)
    b = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g), skfem.ElementVector(skfem.ElementTetP1()))
    small = np.linspace(0, 1, 4)
    nlfem.assemble(skfem.Basis(skfem.MeshTet.init_tensor(small, small, small),
                               skfem.ElementVector(skfem.ElementTetP1())), nlfem.LPS(0.3, 1.5, 1.0))
    skfem.asm(linear_elasticity(1.5, 1.0), b)
    t = time.perf_counter()
    skfem.asm(linear_elasticity(1.5, 1.0), b)
    tl = time.perf_counter() - t
    for th in (1, 2):
        t = time.perf_counter()
        K = nlfem.assemble(b, nlfem.LPS(2 / N, 1.5, 1.0), options=nlfem.Options(threads=th))
        ta = time.perf_counter() - t
        print(f"threads={th} local={tl:.2f}s nonlocal={ta:.2f}s ratio={ta / tl:.1f}x nnz={K.nnz:,}",
              flush=True)
    t = time.perf_counter()
    K = nlfem.assemble(b, nlfem.LPS(2 / N, 1.0, 1.0))
    ta = time.perf_counter() - t
    print(f"lambda=mu (no dilatation form) nonlocal={ta:.2f}s ratio={ta / tl:.1f}x nnz={K.nnz:,}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 16)
