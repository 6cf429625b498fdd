"""Thread scaling of the default assembly on the issue's target case (16³ cells, δ = 2h).

Prints the nonlocal assembly time with 1 and 2 threads and the λ = μ case (no
dilatation form, 2 threads) against scikit-fem's local elasticity assembly, timed by
the rule of ``benchmarks/timing.py``: each row in fresh processes (``--processes``,
default 3), the local assembly warm (minimum of 3 calls after one discarded), the
nonlocal one the best of 2 after a JIT warm-up; the spread (min–max) over the processes:

    python benchmarks/bench_threads.py [N] [--processes P]
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402


def one(N, threads, lam, process=0):
    import numpy as np
    import skfem
    import nlfem
    timing.jit_warmup(1, None, threads)
    g = np.linspace(0, 1, N + 1)
    b = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g), skfem.ElementVector(skfem.ElementTetP1()))
    tl = timing.warm_local(b, 1.5, 1.0).wall
    model = nlfem.LPS(2 / N, lam, 1.0)
    tm = timing.best_of(lambda: nlfem.assemble(b, model, options=nlfem.Options(threads=threads)))
    return dict(t_local=tl, t_asm=tm.wall, nnz=int(tm.value.nnz))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("N", nargs="?", type=int, default=16)
    ap.add_argument("--processes", type=int, default=timing.PROCESSES)
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        spec = json.loads(a.one)
        print(json.dumps(one(spec["N"], spec["threads"], spec["lam"])))
        return
    print(timing.caption(a.processes))
    for label, th, lam in (("threads=1", 1, 1.5), ("threads=2", 2, 1.5),
                           ("lambda=mu (no dilatation form), threads=2", 2, 1.0)):
        r = timing.combine(timing.fresh_runs(__file__, dict(N=a.N, threads=th, lam=lam),
                                             a.processes))
        print(f"{label}: local={timing.fmt_spread(r['t_local_runs'])}s "
              f"nonlocal={timing.fmt_spread(r['t_asm_runs'])}s "
              f"ratio={timing.fmt_spread(r['x_local_runs'], '{:.1f}', 'x')} nnz={r['nnz']:,}",
              flush=True)


if __name__ == "__main__":
    main()
