"""Local elasticity quantities (nlfem.pointwise.elasticity) against hand-derived formulas."""
import numpy as np
import pytest
import skfem

import nlfem
from nlfem.pointwise.elasticity import (divergence, gradient, interface_jumps, navier, navier_parts,
                              one_sided_gradient, one_sided_value, sigma, traction_jump)
from nlfem.core.materials import TwoPhase, two_phase

X = np.array([[0.3, -1.2, 0.0], [0.7, 0.4, 2.0], [-0.5, 0.9, 1.0]])


def v_poly(x):
    """v = (x1 x2, x3², x1) — hand-derived N v below."""
    return np.stack([x[0] * x[1], x[2] ** 2, x[0]])


def test_gradient_sigma_navier_heterogeneous_polynomial():
    # λ = 1 + x1, μ = 2 + x2;  ∇v = [[x2, x1, 0], [0, 0, 2x3], [1, 0, 0]], div v = x2
    lam = lambda x: 1 + x[0]
    mu = lambda x: 2 + x[1]
    x1, x2, x3 = X
    G = gradient(v_poly, X)
    Gex = np.array([[x2, x1, 0 * x1], [0 * x1, 0 * x1, 2 * x3], [1 + 0 * x1, 0 * x1, 0 * x1]])
    np.testing.assert_allclose(G, Gex, atol=1e-12)
    np.testing.assert_allclose(divergence(v_poly, X), x2, atol=1e-12)
    S = sigma(v_poly, X, lam, mu)
    Sex = (1 + x1) * x2 * np.eye(3)[:, :, None] + (2 + x2) * (Gex + Gex.transpose(1, 0, 2))
    np.testing.assert_allclose(S, Sex, atol=1e-11)
    # N v = ∇(λ div v) + div(μ(∇v+∇vᵀ)) = (x1 + x2, 7 + x1 + 3 x2, 2 x3)
    Nex = np.stack([x1 + x2, 7 + x1 + 3 * x2, 2 * x3])
    np.testing.assert_allclose(navier(v_poly, X, lam, mu), Nex, atol=1e-9)
    Ns, Nd = navier_parts(v_poly, X, lam, mu)
    # N_d = ∇((λ−μ) div v) = ∇((x1 − x2 − 1) x2) = (x2, x1 − 2 x2 − 1, 0)
    np.testing.assert_allclose(Nd, np.stack([x2, x1 - 2 * x2 - 1, 0 * x3]), atol=1e-9)
    np.testing.assert_allclose(Ns + Nd, Nex, atol=1e-9)


def test_navier_homogeneous_cubic_random():
    rng = np.random.default_rng(7)
    C = rng.normal(size=(3, 3, 3, 3))
    v = lambda x: np.einsum("ijkl,jm,km,lm->im", C, x, x, x)
    lam, mu = 2.3, 0.7
    # second derivatives of v_i = Σ C_ijkl x_j x_k x_l: ∂_p∂_q v_i = Σ_perm C ... x
    Cs = sum(np.transpose(C, (0,) + p) for p in
             [(1, 2, 3), (1, 3, 2), (2, 1, 3), (2, 3, 1), (3, 1, 2), (3, 2, 1)])
    H = np.einsum("ipqk,km->ipqm", Cs, X)              # ∂_p ∂_q v_i
    lap = np.einsum("ippm->im", H)
    graddiv = np.einsum("jjim->im", H)
    Nex = (lam + mu) * graddiv + mu * lap
    np.testing.assert_allclose(navier(v, X, lam, mu), Nex, rtol=0, atol=1e-9 * np.abs(Nex).max())


def test_navier_smooth_nonpolynomial_accuracy():
    # v = (sin x2, 0, 0), λ, μ const: N v = μ Δv = (−μ sin x2, 0, 0)
    v = lambda x: np.stack([np.sin(x[1]), 0 * x[0], 0 * x[0]])
    np.testing.assert_allclose(navier(v, X, 1.0, 0.6), np.stack([-0.6 * np.sin(X[1]),
                               0 * X[0], 0 * X[0]]), atol=1e-9)


def test_one_sided_gradient_and_traction_jump_oblique_plane():
    plane = nlfem.Plane((1.0, -2.0, 0.5), (0.1, 0.2, -0.3))
    n = plane.n
    rng = np.random.default_rng(1)
    Am = rng.normal(size=(3, 3))
    a = rng.normal(size=3)
    Ap = Am + np.outer(a, n)
    Q = rng.normal(size=(3, 3, 3)) * 0.3

    def v(x):   # continuous, piecewise quadratic: kink a⊗n, and a quadratic part on "+"
        d = plane.signed_distance(x)
        dp = np.maximum(d, 0.0)
        return Am @ x + np.outer(a, dp) + np.einsum("ijk,j,km->im", Q, n, x) * dp

    lam, mu = two_phase(plane, 3.0, 1.0, 1.5, 2.5)
    # points on the plane
    t = np.array([[0.0, 1.0, -0.5], [0.0, 0.3, 2.0], [0.0, -1.0, 0.7]])
    x = t - np.outer(n, plane.signed_distance(t))
    Gp = one_sided_gradient(v, x, plane, "+")
    Gm = one_sided_gradient(v, x, plane, "-")
    # ∂/∂x_q [Q_ijk n_j x_k d] on the plane (d = 0) = Q_ijk n_j x_k n_q
    extra = np.einsum("ijk,j,km->im", Q, n, x)[:, None, :] * n[None, :, None]
    np.testing.assert_allclose(Gp, Ap[:, :, None] + extra, atol=1e-10)
    np.testing.assert_allclose(Gm, np.repeat(Am[:, :, None], 3, axis=2), atol=1e-10)
    J = interface_jumps(v, x, plane, lam, mu)
    np.testing.assert_allclose(J["lam_plus"], 3.0, atol=1e-12)
    np.testing.assert_allclose(J["mu_minus"], 2.5, atol=1e-12)
    Sp = 3.0 * np.trace(Gp) * np.eye(3)[:, :, None] + 1.0 * (Gp + Gp.transpose(1, 0, 2))
    Sm = 1.5 * np.trace(Gm) * np.eye(3)[:, :, None] + 2.5 * (Gm + Gm.transpose(1, 0, 2))
    np.testing.assert_allclose(traction_jump(v, x, plane, lam, mu),
                               np.einsum("ijm,j->im", Sp - Sm, n), atol=1e-9)
    np.testing.assert_allclose(J["jump_div"], np.einsum("iim->m", Gp - Gm), atol=1e-12)


def test_one_sided_value_extrapolates_graded_phase():
    plane = nlfem.Plane((0, 0, 1))
    f = TwoPhase(plane, lambda x: 1 + x[2] + x[0] ** 2, 5.0)
    x = np.array([[0.5], [0.0], [0.0]])
    assert abs(one_sided_value(f, x, plane, "+")[0] - 1.25) < 1e-11
    assert abs(one_sided_value(f, x, plane, "-")[0] - 5.0) < 1e-11


def test_two_phase_side_convention_and_errors():
    plane = nlfem.Plane((0, 0, 2), (0, 0, 1))
    lam, mu = two_phase(plane, 2.0, 1.0, 4.0, 3.0)
    x = np.array([[0, 0, 0], [0, 0, 0], [1.0, 1.5, 0.5]])
    np.testing.assert_array_equal(mu(x), [1.0, 1.0, 3.0])     # Γ itself is "+"
    np.testing.assert_array_equal(lam(x), [2.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="mu_minus"):
        two_phase(plane, 1.0, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="bulk"):
        two_phase(plane, -5.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="Plane"):
        two_phase("z=0", 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        two_phase(plane, "a", 1.0, 1.0, 1.0)


def test_elasticity_bad_input():
    with pytest.raises(ValueError, match="callable"):
        gradient(np.zeros(3), X)
    with pytest.raises(ValueError, match="shape"):
        gradient(v_poly, np.zeros((2, 4)))
    with pytest.raises(ValueError, match="step"):
        navier(v_poly, X, 1.0, 1.0, h=0.0)
    plane = nlfem.Plane((0, 0, 1))
    with pytest.raises(ValueError, match="interface plane"):
        one_sided_gradient(v_poly, np.array([[0.0], [0.0], [0.5]]), plane, "+")
    with pytest.raises(ValueError, match="side"):
        one_sided_gradient(v_poly, np.zeros((3, 1)), plane, "up")


@pytest.mark.parametrize("degree", [1, 2])
def test_local_stiffness_in_chunks_is_the_one_call_matrix(degree, monkeypatch):
    """``local_stiffness`` assembles large meshes in element chunks: the sum equals one
    scikit-fem call (per-element λ and a callable μ, whose points must follow the chunk)."""
    import nlfem.fe as S
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    el = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    basis = skfem.Basis(mesh, skfem.ElementVector(el))
    lam = 1.0 + np.random.default_rng(0).random(mesh.t.shape[1])
    mu = lambda x: 1.0 + x[0] * x[1]  # noqa: E731
    K0 = S.local_stiffness(basis, lam, mu)
    monkeypatch.setattr(S, "LOCAL_CHUNK", 37)
    K1 = S.local_stiffness(basis, lam, mu)
    assert abs(K1 - K0).max() <= 1e-14 * abs(K0).max()


@pytest.mark.parametrize("chunk", [None, 29])
def test_p1_closed_form_local_stiffness_is_scikit_fems(chunk, monkeypatch):
    """P1 with per-element λ, μ takes the closed-form element matrices: equal to scikit-fem's
    own assembly of ``∫ λ tr ε(u) tr ε(v) + 2μ ε(u):ε(v)`` on a jittered mesh (also in
    element chunks); a callable coefficient goes through scikit-fem."""
    import nlfem.fe as S
    from skfem import BilinearForm
    from skfem.helpers import ddot, sym_grad, trace
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    rng = np.random.default_rng(3)
    inner = np.all((mesh.p > 1e-9) & (mesh.p < 1 - 1e-9), axis=0)
    p = mesh.p.copy()
    p[:, inner] += 0.05 * rng.uniform(-1, 1, (3, inner.sum()))
    mesh = skfem.MeshTet(p, mesh.t)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    ne = mesh.t.shape[1]
    lam, mu = 1.0 + rng.random(ne), 0.5 + rng.random(ne)

    @BilinearForm
    def elasticity(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return w["lam"] * trace(eu) * trace(ev) + 2.0 * w["mu"] * ddot(eu, ev)

    nq = basis.X.shape[1]
    ref = elasticity.assemble(basis, lam=np.repeat(lam[:, None], nq, 1),
                              mu=np.repeat(mu[:, None], nq, 1)).tocsr()
    if chunk:
        monkeypatch.setattr(S, "LOCAL_CHUNK", chunk)
    assert S._p1_elasticity(basis, lam, mu) is not None
    K = S.local_stiffness(basis, lam, mu)
    assert abs(K - ref).max() <= 1e-13 * abs(ref).max()
    assert K.has_sorted_indices
    assert S._p1_elasticity(basis, lam, lambda x: 1.0 + x[0]) is None
    ref_c = elasticity.assemble(basis, lam=np.full((ne, nq), 1.5), mu=np.full((ne, nq), 1.0))
    Kc = S._p1_elasticity(basis, 1.5, 1)                     # numbers: constant per element
    assert abs(Kc - ref_c).max() <= 1e-13 * abs(ref_c).max()
    ref_c.eliminate_zeros()
    assert Kc.nnz == ref_c.nnz                          # nothing stored that vanishes
