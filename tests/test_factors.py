"""The nonlocal gradient map 𝒢 and the dilatation map D = tr 𝒢."""
import numpy as np
import scipy.sparse as sp

import nlfem
from nlfem.core.factors import gradient_map
from nlfem.core.geometry import boundary_distance
from nlfem.fe import interpolate

from core_helpers import box_mesh, vector_basis

A = np.array([[1.0, 2, 3], [4, 5, 6], [7, 8, 10]])


def _affine(x):
    return np.einsum("ij,j...->i...", A, x)


def test_gradient_exact_for_affine_fields_inside():
    """𝒢u = ∇u for affine u at points whose ball is inside the mesh (moment identity ∫ e⊗e = 4π/3 I)."""
    mesh = box_mesh(5, jitter=0.2)
    basis = vector_basis(mesh)
    G = gradient_map(basis, nlfem.LPS(0.3, 2.0, 1.0))
    g = G.gradient(interpolate(basis, _affine))
    inner = boundary_distance(mesh, G.x) > 0.3 + 1e-9
    assert inner.sum() > 100
    np.testing.assert_allclose(g[:, :, inner], np.broadcast_to(A[:, :, None], g[:, :, inner].shape),
                               atol=1e-12)
    # truncated balls at the free surface do not reproduce it
    assert np.abs(g[:, :, ~inner] - A[:, :, None]).max() > 0.1
    np.testing.assert_allclose(G.theta(interpolate(basis, _affine))[inner], np.trace(A), atol=1e-12)


def test_dilatation_factor_reproduces_assembled_matrix():
    """K(λ, μ) − K(μ, μ) = Dᵀ diag(W (λ − μ)) D: the two code paths agree."""
    mesh = box_mesh(4, jitter=0.2, seed=5)
    basis = vector_basis(mesh)
    lam, mu, delta = 2.5, 1.0, 0.35
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu))
    Ks = nlfem.assemble(basis, nlfem.LPS(delta, mu, mu))
    G = gradient_map(basis, nlfem.LPS(delta, lam, mu))
    D = G.theta_matrix()
    Kd = D.T @ sp.diags(G.weights * (lam - mu)) @ D
    assert abs((K - Ks) - Kd).max() < 1e-12 * abs(Kd).max()


def test_subset_and_gradient_matrix():
    mesh = box_mesh(4)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.4, 1.0, 1.0)
    full = gradient_map(basis, model)
    sub = gradient_map(basis, model, elements=[3, 7, 11])
    assert sub.npoints == 3 * 4
    u = interpolate(basis, lambda x: np.stack([x[0] ** 2, x[1] * x[2], np.sin(x[0])]))
    gf = full.gradient(u)
    mask = np.isin(full.elements, [3, 7, 11])
    np.testing.assert_allclose(sub.gradient(u), gf[:, :, mask], atol=1e-13)
    GM = sub.gradient_matrix()
    np.testing.assert_allclose((GM @ u).reshape(-1, 3, 3).transpose(1, 2, 0), sub.gradient(u),
                               atol=1e-13)
