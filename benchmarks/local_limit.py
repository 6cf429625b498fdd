"""Local limit for a smooth heterogeneous material (issue 2, "Must show" 4).

Body: the unit cube with n cells per side, padded by a constraint layer of
width 2δ (u = 0 there, for both models), δ = ratio · h, h = 1/n.  Smooth
λ(x), μ(x) and a smooth load; the nonlocal P1 solution u_δ is compared with
the scikit-fem local P1 solution u_local on the same mesh with the same
constrained dofs: ``‖u_δ − u_local‖_{L²(body)} / ‖u_local‖_{L²(body)}`` → 0 as
δ → 0 with h ∝ δ.

    python benchmarks/local_limit.py            # n = 4, 6, 8, 12 at δ = 2h
    python benchmarks/local_limit.py --ratio 1 --n 4 8 12 16
"""
from __future__ import annotations

import argparse

import numpy as np


def lam_fn(x):
    return 1.0 + 0.5 * np.sin(np.pi * x[0]) * np.cos(0.5 * np.pi * x[1])


def mu_fn(x):
    return 1.0 + 0.3 * np.cos(np.pi * x[1]) + 0.2 * x[2]


def load(x):
    s = np.sin(np.pi * np.clip(x, 0, 1))
    return np.stack([s[1] * s[2], 0.5 * s[0] * s[2], -s[0] * s[1]])


def case(n, ratio, jitter=0.0):
    """Returns (h, δ, relative L² difference, free dofs) for one mesh."""
    import skfem
    import nlfem
    from nlfem.fe import local_stiffness
    from nlfem.loads import body_force, layer_dofs
    from nlfem.norms import l2_error
    from nlfem.solve import solve

    h = 1.0 / n
    delta = ratio * h
    k = int(np.ceil(2 * delta / h - 1e-9))
    g = np.linspace(-k * h, 1 + k * h, n + 2 * k + 1)
    mesh = skfem.MeshTet.init_tensor(g, g, g)
    if jitter:
        rng = np.random.default_rng(0)
        p = mesh.p.copy()
        lo, hi = p.min(), p.max()
        inner = ~((np.abs(p - lo) < 1e-12) | (np.abs(p - hi) < 1e-12)).any(axis=0)
        p[:, inner] += jitter * h * rng.uniform(-1, 1, size=(3, inner.sum()))
        mesh = skfem.MeshTet(p, mesh.t)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    F = body_force(basis, load)
    D = layer_dofs(basis, 2 * delta)
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam_fn, mu_fn))
    ud, _ = solve(K, F, D)
    ul, _ = solve(local_stiffness(basis, lam_fn, mu_fn), F, D)
    c = mesh.p[:, mesh.t].mean(axis=1)
    body = np.flatnonzero(((c > 0) & (c < 1)).all(axis=0))
    diff = l2_error(basis, ud - ul, lambda x: 0 * x, body)
    ref = l2_error(basis, ul, lambda x: 0 * x, body)
    return h, delta, diff / ref, basis.N - D.size


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratio", type=float, default=2.0, help="δ / h (default 2)")
    ap.add_argument("--n", type=int, nargs="+", default=[4, 6, 8, 12], help="body cells per side")
    ap.add_argument("--jitter", type=float, default=0.0)
    a = ap.parse_args(argv)
    print("| n | h | δ | ‖u_δ − u_local‖/‖u_local‖ (body) | rate | free dofs |")
    print("|---|---|---|---|---|---|")
    prev = None
    for n in a.n:
        h, d, e, free = case(n, a.ratio, a.jitter)
        rate = "" if prev is None else f"{np.log(prev[1] / e) / np.log(prev[0] / d):.2f}"
        print(f"| {n} | {h:.4f} | {d:.4f} | {e:.4e} | {rate} | {free} |", flush=True)
        prev = (d, e)


if __name__ == "__main__":
    main()
