"""Timings of nlfem.pointwise.evaluate (issue 3, "Must show" 3).

Run:  python benchmarks/bench_pointwise.py

Prints the wall time of a full evaluation (all operators) at one point to rtol = 1e-8
for smooth fields and at a material interface, after a warm-up call that compiles the
numba kernels (its time is printed separately).  Each timing is the best of 3 runs.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import nlfem  # noqa: E402
from nlfem.pointwise.elasticity import bimaterial_gradient  # noqa: E402
from nlfem.core.materials import two_phase  # noqa: E402
from nlfem.pointwise import evaluate  # noqa: E402


def best_of(fn, k=3):
    best = np.inf
    for _ in range(k):
        t = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t)
    return best, res


def main():
    smooth = lambda x: np.stack([np.sin(x[0] + 0.5 * x[1]), np.cos(x[1]) * x[2],
                                 np.exp(0.3 * x[0])])
    cubic = lambda x: np.stack([x[0] ** 3 + x[1] * x[2], x[0] * x[1] ** 2, x[2] ** 3 - x[0]])
    lamf = lambda x: 2.0 + 0.5 * np.sin(x[0] + 0.3 * x[2])
    muf = lambda x: 1.0 + 0.3 * np.cos(0.7 * x[1]) * np.exp(0.2 * x[0])
    x0 = np.array([[0.1], [0.2], [0.3]])
    plane = nlfem.Plane((1.0, 2.0, 2.0), (0.1, -0.2, 0.3))
    n, p = plane.n, plane.p
    lam2, mu2 = two_phase(plane, 0.5769, 0.3846, 2.7778, 4.1667)
    Am = np.array([[0.12, 0.0, 0.02], [0.0, -0.02, 0.0], [0.02, 0.0, 0.1]])
    Ap = bimaterial_gradient(Am, n, 0.5769, 0.3846, 2.7778, 4.1667)
    a = (Ap - Am) @ n
    kinked = lambda y: Am @ (y - p[:, None]) + np.outer(a, np.maximum(plane.signed_distance(y), 0))

    t = time.perf_counter()
    evaluate(kinked, p[:, None], nlfem.LPS(0.1, lam2, mu2), plane, rtol=1e-6, max_level=1)
    print(f"warm-up (numba compile or cache load): {time.perf_counter() - t:.2f} s\n")

    cases = [
        ("smooth field, homogeneous, no interface, all ops", smooth, x0,
         nlfem.LPS(0.1, 2.0, 1.0), None, 1e-8),
        ("cubic field, homogeneous, plane given, all 7 ops", cubic, x0,
         nlfem.LPS(0.1, 2.0, 1.0), plane, 1e-8),
        ("smooth field, smooth heterogeneous λ, μ, all ops", smooth, x0,
         nlfem.LPS(0.1, lamf, muf), None, 1e-8),
        ("smooth field, heterogeneous, δ = 0.4, all ops", smooth, x0,
         nlfem.LPS(0.4, lamf, muf), None, 1e-8),
        ("interface: x on Γ, kinked field, all 7 ops", kinked, p[:, None],
         nlfem.LPS(0.1, lam2, mu2), plane, 1e-8),
        ("interface: x on Γ, kinked field, all 7 ops, rtol 1e-10", kinked, p[:, None],
         nlfem.LPS(0.1, lam2, mu2), plane, 1e-10),
        ("interface: x in Γ_δ, d = 0.5δ, all 7 ops", kinked, p[:, None] + 0.05 * n[:, None],
         nlfem.LPS(0.1, lam2, mu2), plane, 1e-8),
        ("interface: x in Γ_δ, d = 1e-3δ, all 7 ops", kinked, p[:, None] + 1e-4 * n[:, None],
         nlfem.LPS(0.1, lam2, mu2), plane, 1e-8),
        ("interface: x at d = 1.5δ (layer outside Γ_δ)", kinked, p[:, None] + 0.15 * n[:, None],
         nlfem.LPS(0.1, lam2, mu2), plane, 1e-8),
    ]
    print(f"{'case':58s} {'time [s]':>9s} {'est. rel. err':>14s} {'levels':>8s}")
    for name, f, x, model, itf, rtol in cases:
        dt, (res, info) = best_of(lambda: evaluate(f, x, model, itf, rtol=rtol, full_output=True))
        err = max(info.get("single_error", [0])[0], np.nan_to_num(info.get("double_error", [0])[0]))
        lev = f"{info.get('single_level', [-1])[0]}/{info.get('double_level', [-1])[0]}"
        print(f"{name:58s} {dt:9.3f} {err:14.1e} {lev:>8s}")
    xs = np.random.default_rng(0).uniform(-1, 1, size=(3, 100))
    dt, _ = best_of(lambda: evaluate(smooth, xs, nlfem.LPS(0.1, lamf, muf)), k=1)
    print(f"{'batch: 100 points, smooth heterogeneous, all ops':58s} {dt:9.3f}")


if __name__ == "__main__":
    main()
