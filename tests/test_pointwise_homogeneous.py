"""§3 of the paper: L v → N v inside (smoothly heterogeneous) media, at points."""
import numpy as np
import pytest

import nlfem
from nlfem.pointwise.elasticity import navier, navier_parts
from nlfem.pointwise import evaluate

X = np.array([[0.1, -0.4], [0.2, 0.3], [-0.3, 0.05]])


def _poly_field(degree, seed):
    """A random vector polynomial with terms of total degree 1..degree (deterministic)."""
    rng = np.random.default_rng(seed)
    terms = [(i, j, k) for i in range(degree + 1) for j in range(degree + 1)
             for k in range(degree + 1) if 1 <= i + j + k <= degree]
    C = rng.normal(size=(3, len(terms))) / np.array([1 + sum(t) for t in terms])
    E = np.array(terms)

    def v(x):
        pw = [np.ones_like(x)]                      # pw[k][i] = x_i^k by repeated products
        for _ in range(degree):
            pw.append(pw[-1] * x)
        mono = np.stack([pw[i][0] * pw[j][1] * pw[k][2] for i, j, k in E])   # (T, N)
        return C @ mono
    return v


@pytest.mark.parametrize("degree", [2, 3])
@pytest.mark.parametrize("delta", [0.3, 0.05])
def test_L_equals_Navier_exactly_for_quadratic_and_cubic(degree, delta):
    lam, mu = 2.3, 0.8
    v = _poly_field(degree, seed=degree)
    out = evaluate(v, X, nlfem.LPS(delta, lam, mu), operators=("Ls", "Ld", "L"), rtol=1e-10)
    Ns, Nd = navier_parts(v, X, lam, mu)
    scale = np.abs(Ns + Nd).max()
    np.testing.assert_allclose(out["Ls"], Ns, atol=1e-9 * scale)       # Prop. prop1
    np.testing.assert_allclose(out["Ld"], Nd, atol=1e-9 * scale)       # Prop. prop2
    np.testing.assert_allclose(out["L"], Ns + Nd, atol=1e-9 * scale)   # Thm. thm_convg


def test_cubic_interface_operators_closed_forms():
    """For cubic u, homogeneous: L1 = −μ/2 (Δu + 2∇div u), Ld′ = (λ−μ)∇div u, L2 = 5/4 μ (n·Δu) n."""
    lam, mu = 1.7, 0.6
    v = _poly_field(3, seed=11)
    plane = nlfem.Plane((1.0, 1.0, -0.5), (0.0, 0.1, 0.0))
    n = plane.n
    out = evaluate(v, X, nlfem.LPS(0.2, lam, mu), plane,
                   operators=("L1", "Ld", "L2", "LGamma", "Lstar", "L"), rtol=1e-9)
    graddiv = navier(v, X, 1.0, 0.0)            # N with λ = 1, μ = 0: ∇div v
    lap = navier(v, X, -1.0, 1.0)               # N with λ = −1, μ = 1: Δv
    scale = np.abs(lap).max() + np.abs(graddiv).max()
    np.testing.assert_allclose(out["L1"], -mu / 2 * (lap + 2 * graddiv), atol=1e-9 * scale)
    np.testing.assert_allclose(out["Ld"], (lam - mu) * graddiv, atol=1e-9 * scale)
    np.testing.assert_allclose(out["L2"], 1.25 * mu * np.outer(n, n @ lap), atol=1e-9 * scale)
    gam = out["L1"] + 0.25 * out["Ld"] + out["L2"]
    np.testing.assert_allclose(out["LGamma"], gam, atol=1e-12 * scale)
    band = np.abs(plane.signed_distance(X)) < 0.2
    np.testing.assert_allclose(out["Lstar"], out["L"] + gam * band, atol=1e-12 * scale)


def test_linear_field_is_in_the_kernel():
    A = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, -1.0], [3.0, 0.0, 0.5]])
    out = evaluate(lambda x: A @ x, X, nlfem.LPS(0.1, 2.0, 1.0), operators=("L",))
    assert np.abs(out["L"]).max() < 1e-10 * np.abs(A).max() / 0.1


def test_quartic_error_is_exactly_order_delta_squared():
    lam, mu = 2.0, 1.0
    v = lambda x: np.stack([x[0] ** 4 + x[1] ** 2 * x[2] ** 2, x[0] * x[1] ** 3, x[2] ** 4])
    x = X[:, :1]
    N = navier(v, x, lam, mu)
    errs = []
    for delta in (0.2, 0.1):
        L = evaluate(v, x, nlfem.LPS(delta, lam, mu), operators=("L",), rtol=1e-11)["L"]
        errs.append(np.linalg.norm(L - N))
    rate = np.log2(errs[0] / errs[1])
    assert abs(rate - 2.0) < 1e-6                 # L v − N v = C δ² exactly for quartics
    assert errs[1] > 1e-4                         # and C ≠ 0


def test_smooth_heterogeneous_convergence_rate():
    lam = lambda x: 2.0 + 0.5 * np.sin(x[0] + 0.3 * x[2])
    mu = lambda x: 1.0 + 0.3 * np.cos(0.7 * x[1]) * np.exp(0.2 * x[0])
    v = lambda x: np.stack([np.sin(x[0] + 0.5 * x[1]), np.cos(x[1]) * x[2], np.exp(0.3 * x[0])])
    x = X[:, :1]
    N = navier(v, x, lam, mu)
    errs = [np.linalg.norm(evaluate(v, x, nlfem.LPS(d, lam, mu), operators=("L",),
                                    rtol=1e-10)["L"] - N) for d in (0.2, 0.1, 0.05)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 1.9) and np.all(rates < 2.1), rates   # observed O(δ²), proof gives O(δ)
