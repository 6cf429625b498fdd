"""Ball quadrature of nlfem.pointwise against closed-form moments (paper §3–§5)."""
import itertools

import numpy as np
import pytest

import nlfem
from nlfem.pointwise.quadrature import ball_counts, ball_rule, frame_from_normal, segment_sum
from nlfem.core.model import ball_volume
from nlfem.pointwise import GAMMA, nonlocal_gradient, psi

from _reference import one_minus_psi_bruteforce, psi_closed

NORMALS = [(0, 0, 1), (1, 2, 2), (-0.3, 0.8, 0.52)]


def _cap_volume(delta, s):
    """Volume of {ξ ∈ B_δ : n·ξ > s} (closed form)."""
    h = np.clip(s / delta, -1, 1)
    return np.pi * delta ** 3 * (1 - h) ** 2 * (2 + h) / 3


@pytest.mark.parametrize("normal", NORMALS)
def test_ball_and_cap_volumes_exact(normal):
    fr = frame_from_normal(normal)
    n = fr[2]
    delta = 0.7
    dc = np.array([0.0, 0.3, -0.5, 1e-9, -1e-5, 0.69999, 0.7, 2.0, -0.33])
    planes = (-0.2, 0.0, 0.4)
    R = ball_rule(dc, delta, fr, planes, (False, True, False), (16, 6, 4))
    assert np.array_equal(ball_counts(dc, delta, fr, planes, (False, True, False), (16, 6, 4)),
                          np.diff(np.append(R.starts, R.w.size)))
    vol = segment_sum(R.w, R.starts)
    np.testing.assert_allclose(vol, ball_volume(delta), rtol=1e-14)
    d_nodes = dc[R.owner] + n @ R.xi
    for p in planes:
        beyond = segment_sum(R.w * (d_nodes > p), R.starts)
        np.testing.assert_allclose(beyond, _cap_volume(delta, p - dc), rtol=0, atol=1e-14)


def _zzzz_table(i, j, k, l):
    """The right-hand side of eq. zzzz1 as printed."""
    if i == j == k == l:
        return 6.0
    if (i == j and k == l and i != k) or (i == k and j == l and i != j) or \
            (i == l and j == k and i != j):
        return 2.0
    return 0.0


def test_zzzz1_fourth_moment_table():
    delta = 0.3
    R = ball_rule([0.0], delta, np.eye(3), orders=(6, 6, 2))
    om = R.omega
    m = ball_volume(delta)
    # z_i z_j z_k z_l / |z|^4 = ω_i ω_j ω_k ω_l
    T = 30 / m * np.einsum("in,jn,kn,ln,n->ijkl", om, om, om, om, R.w)
    table = np.array([[[[_zzzz_table(i, j, k, l) for l in range(3)] for k in range(3)]
                       for j in range(3)] for i in range(3)])
    np.testing.assert_allclose(T, table, atol=1e-13)


def test_identity_identity_and_odd_moments_vanish():
    delta = 0.45
    R = ball_rule([0.0], delta, frame_from_normal((1, 2, 3)), orders=(6, 6, 3))
    m = ball_volume(delta)
    om, r, w = R.omega, R.r, R.w
    np.testing.assert_allclose(np.einsum("in,jn,n->ij", om, om, w), m / 3 * np.eye(3),
                               atol=1e-15)                                  # identity_identity
    assert np.abs(np.einsum("in,n->i", om / r, w)).max() < 1e-15           # sym / zero_integral_1
    assert np.abs(np.einsum("in,jn,kn,n->ijk", om, om, om / r, w)).max() < 1e-15   # zzz0


def _K_from_formula(n, A):
    """Lemma lem_K_delta, eq. K_A: K A = 3/32 ((A + Aᵀ) n + (tr A − A n·n) n)."""
    return 3 / 32 * ((A + A.T) @ n + (np.trace(A) - n @ A @ n) * n)


def _K_entries_table(n):
    """The component table eq. K_entries (φ, θ spherical angles of n), symmetric in i, j, k."""
    th = np.arccos(n[2])
    ph = np.arctan2(n[1], n[0])
    c, s, ct, st = np.cos(ph), np.sin(ph), np.cos(th), np.sin(th)
    e = {(0, 0, 0): c * st * (3 - c ** 2 * st ** 2), (0, 0, 1): s * st * (1 - c ** 2 * st ** 2),
         (0, 0, 2): ct * (1 - c ** 2 * st ** 2), (0, 1, 1): c * st * (1 - s ** 2 * st ** 2),
         (0, 1, 2): -s * c * st ** 2 * ct, (0, 2, 2): c * st ** 3,
         (1, 1, 2): ct * (1 - s ** 2 * st ** 2), (1, 2, 2): s * st ** 3,
         (1, 1, 1): s * st * (3 - s ** 2 * st ** 2), (2, 2, 2): ct * (3 - ct ** 2)}
    K = np.zeros((3, 3, 3))
    for (i, j, k), val in e.items():
        for perm in set(itertools.permutations((i, j, k))):
            K[perm] = 3 / 32 * val
    return K


@pytest.mark.parametrize("normal", NORMALS)
@pytest.mark.parametrize("delta", [1.0, 0.05])
def test_lemma_K_delta_and_component_table(normal, delta):
    fr = frame_from_normal(normal)
    n = fr[2]
    # half ball B⁺ = {n·z ≥ 0}: a plane through the centre
    R = ball_rule([0.0], delta, fr, (0.0,), (False,), (6, 6, 2))
    plus = (n @ R.xi) > 0
    m = ball_volume(delta)
    # δ K_δ = δ/m ∫_{B+} z⊗z⊗z/|z|⁴ dz  (eq. K_delta); exact for a plane, every δ
    K = delta / m * np.einsum("in,jn,kn,n->ijk", R.omega, R.omega, R.omega,
                              R.w * plus / R.r)
    np.testing.assert_allclose(K, _K_entries_table(n), atol=1e-14)
    rng = np.random.default_rng(3)
    for _ in range(3):
        A = rng.normal(size=(3, 3))
        np.testing.assert_allclose(np.einsum("ijk,jk->i", K, A), _K_from_formula(n, A),
                                   atol=1e-14)


@pytest.mark.parametrize("normal", NORMALS)
def test_Ld_6_half_ball_moment(normal):
    fr = frame_from_normal(normal)
    n = fr[2]
    delta = 0.2
    R = ball_rule([0.0], delta, fr, (0.0,), (False,), (4, 4, 2))
    plus = (n @ R.xi) >= 0
    val = 3 * delta / ball_volume(delta) * np.einsum("in,n->i", R.omega / R.r, R.w * plus)
    np.testing.assert_allclose(val, 9 / 8 * n, atol=1e-14)


def test_doubling_orders_converges_on_smooth_cut_integrand():
    """The rtol control: doubling the orders of a smooth integrand on cut balls agrees."""
    fr = frame_from_normal((0.2, -0.4, 1.0))
    dc = np.array([0.0, 0.13, -0.31, 1e-6])

    def integral(orders):
        R = ball_rule(dc, 0.5, fr, (-0.5, 0.0, 0.5), (False, True, False), orders)
        f = np.exp(R.xi[0] - 0.7 * R.xi[1]) * np.cos(3 * R.xi[2]) / R.r
        return segment_sum(R.w * f, R.starts)

    a, b, c = integral((6, 6, 6)), integral((12, 12, 12)), integral((24, 24, 24))
    assert np.abs(b - c).max() < 1e-12 * np.abs(c).max()
    assert np.abs(a - c).max() < 1e-5 * np.abs(c).max()


def test_nonlocal_gradient_of_linear_field_is_exact():
    A = np.array([[1.0, 2.0, -1.0], [0.5, -3.0, 0.2], [0.0, 1.5, 2.0]])
    y = np.array([[0.1, -2.0], [0.3, 0.4], [0.0, 1.0]])
    model = nlfem.LPS(0.3, 1.0, 1.0)
    G = nonlocal_gradient(lambda z: A @ z + 1.0, y, model, orders=(4, 4, 2))
    np.testing.assert_allclose(G, np.repeat(A[:, :, None], 2, axis=2), atol=1e-13)


def test_psi_closed_form_against_bruteforce_and_inner_quadrature():
    eta = np.array([0.0, 1e-7, 1e-3, 0.05, 0.3, 0.77, 0.999, 1.0, 1.5])
    for e in eta[eta <= 1]:
        assert abs((1 - psi_closed(e)) - one_minus_psi_bruteforce(e)) < 1e-12
    np.testing.assert_allclose(psi(eta), [psi_closed(e) for e in eta], atol=1e-15)
    np.testing.assert_allclose(psi(-eta), 1 - psi(eta), atol=1e-15)
    # 𝒢 of a kinked piecewise-linear field = ∇u₋ + ψ(d/δ) a⊗n (oblique plane, δ = 0.4)
    plane = nlfem.Plane((1.0, -1.0, 0.5), (0.2, 0.0, -0.1))
    n = plane.n
    a = np.array([0.3, -1.0, 2.0])
    Am = np.array([[0.2, 0.0, 1.0], [0.0, 1.0, 0.0], [-0.5, 0.0, 0.3]])
    u = lambda z: Am @ z + np.outer(a, np.maximum(plane.signed_distance(z), 0.0))
    delta = 0.4
    etas = np.array([-1.3, -0.8, -0.2, -1e-4, 0.0, 1e-6, 0.01, 0.5, 0.9999])
    y = plane.p[:, None] + np.outer(n, etas * delta) + np.array([[0.3], [0.1], [0.0]])
    y = y - np.outer(n, plane.signed_distance(y) - etas * delta)
    G = nonlocal_gradient(u, y, nlfem.LPS(delta, 1.0, 1.0), plane, orders=(10, 6, 4))
    expect = Am[:, :, None] + psi(etas)[None, None, :] * np.outer(a, n)[:, :, None]
    np.testing.assert_allclose(G, expect, atol=1e-11)


def test_gamma_constant_from_psi():
    """γ = 9/2 ∫₀¹ η log(1/η)(1 − ψ(η)) dη = 333/2000 (independent 1-D quadrature)."""
    from scipy.integrate import quad
    val, _ = quad(lambda e: 4.5 * e * np.log(1 / e) * (1 - psi_closed(e)), 0, 1,
                  epsabs=1e-14, epsrel=1e-12, limit=200)
    assert abs(val - 333 / 2000) < 1e-12
    assert GAMMA == 333 / 2000


def test_sympy_derivation_script():
    sp = pytest.importorskip("sympy")
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / \
        "derive_interface_constants.py"
    spec = importlib.util.spec_from_file_location("derive_interface_constants", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.derive()
    assert out["gamma"] == sp.Rational(333, 2000) == out["gamma_direct"]
    assert out["K_nnn"] == sp.Rational(3, 16) and out["K_ntt"] == sp.Rational(3, 32)
    assert out["Ld_6"] == sp.Rational(9, 8)
    assert out["zzzz1_1111"] == 6 and out["zzzz1_1122"] == 2 and out["zzzz1_1112"] == 0
