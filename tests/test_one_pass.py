"""The one ray pass: a model's pair factors on the ray weights set inside the core pass.

``assemble(..., surface=...)`` sets the mirrored weights of the surface models in the ray
pass itself (``nlfem.core.rayweights.PairWeights``).  Truths:

* the separate mirrored-weight kernel (``nlfem.surface.weights.mirrored_matrix``, its own
  ray walk): ``K_s = K + (K_s − K)`` on meshes whose correction band leaves interior
  elements untouched, with interface rows and a region;
* the weights are linear in the shear form and quadratic in the dilatation (rule
  ``"double"``: ``2 K_μ + 4 (K − K_μ)``, with ``K_μ`` the λ = μ matrix);
* the affine energy ``uᵀ K_s u = ∫ σ(u):ε(u)`` (closed form), which the plain weights and a
  wrong pair rule miss (mutation twins);
* rows whose horizon no boundary cuts are the plain LPS rows.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
import nlfem.coupling
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.assembly import lps_matrix
from nlfem.core.options import Surface
from nlfem.core.quadrature import Quadrature
from nlfem.core.rayweights import PairWeights
from nlfem.fe import interpolate, local_stiffness
from nlfem.surface.band import surface_band_elements
from nlfem.surface.corrected import corrected_form
from nlfem.surface.symmetric import symmetric_form

LAM, MU = 1.3, 0.7
OPTS = nlfem.Options(threads=2)


def cube(n, jitter=0.25, degree=1, seed=0):
    m = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, n + 1)] * 3)
    p = m.p.copy()
    inner = np.ones(p.shape[1], bool)
    inner[m.boundary_nodes()] = False
    p[:, inner] += jitter / n * np.random.default_rng(seed).uniform(-1, 1, (3, inner.sum()))
    e = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(skfem.MeshTet(p, m.t), skfem.ElementVector(e))


@pytest.fixture(scope="module")
def c7():
    """7³ jittered cube, δ = 1.5h: the band leaves interior elements out."""
    basis = cube(7)
    model = nlfem.LPS(1.5 / 7, LAM, MU)
    band = surface_band_elements(basis.mesh, model.horizon)
    assert 0 < band.size < basis.mesh.t.shape[1]
    return basis, model, nlfem.assemble(basis, model, options=OPTS)


def rel(A, B):
    return abs(sp.csr_matrix(A) - B).max() / abs(B).max()


def affine_field(basis, G):
    X = basis.doflocs
    u = np.zeros(basis.N)
    for c in range(3):
        u[c::3] = G[c] @ X[:, c::3]
    return u


@pytest.mark.boundscheck          # the pair-weight path of the ray kernel, with bounds checks in CI
@pytest.mark.parametrize("surface", [
    Surface("symmetric"), Surface("symmetric", weights="shear"),
    Surface("corrected"), Surface("corrected", weights="shear")])
def test_one_pass_equals_the_mirrored_kernel(c7, surface):
    basis, model, K = c7
    A = nlfem.assemble(basis, model, surface=surface, options=OPTS)
    form = symmetric_form if surface.variant == "symmetric" else corrected_form
    B = form(basis, model, surface, K=K, options=OPTS)       # K + mirrored_matrix: two passes
    assert rel(A, B) <= 1e-12
    assert rel(A, K) >= 1e-2                                 # the weights did something


def test_one_pass_some_faces_free(c7):
    basis, model, K = c7
    clamped = basis.mesh.facets_satisfying(lambda x: x[0] > 1 - 1e-9, boundaries_only=True)
    free = np.setdiff1d(basis.mesh.boundary_facets(), clamped)
    s = Surface("symmetric", facets=free)
    A = nlfem.assemble(basis, model, surface=s, options=OPTS)
    assert rel(A, symmetric_form(basis, model, s, K=K, options=OPTS)) <= 1e-12
    # fewer elements take the factors than with every face free
    assert surface_band_elements(basis.mesh, model.horizon, free).size < \
        surface_band_elements(basis.mesh, model.horizon).size
    assert rel(A, nlfem.assemble(basis, model, surface="symmetric", options=OPTS)) >= 1e-3


def test_one_pass_P2_and_lambda_equal_mu():
    basis = cube(2, degree=2)
    for lam in (LAM, MU):
        model = nlfem.LPS(0.6, lam, MU)
        K = nlfem.assemble(basis, model, options=OPTS)
        A = nlfem.assemble(basis, model, surface="symmetric", options=OPTS)
        assert rel(A, symmetric_form(basis, model, "symmetric", K=K, options=OPTS)) <= 1e-12
        assert abs(A - A.T).max() <= 1e-14 * abs(A).max()


def bimaterial_bar():
    m = skfem.MeshTet.init_tensor(np.linspace(0, 3, 13), np.linspace(0, 1, 5),
                                  np.linspace(0, 1, 5))
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(0.5, lambda x: np.where(x[0] < 1.5, 1.0, 10.0),
                      lambda x: np.where(x[0] < 1.5, 0.6, 6.0))
    return basis, model, nlfem.Interface(nlfem.Plane((1, 0, 0), (1.5, 0, 0)), "corrected")


@pytest.mark.parametrize("variant", ["symmetric", "corrected"])
def test_one_pass_builds_the_interface_rows_on_K_s(variant):
    """The rows the corrected interface model rebuilds are formed from the weighted rows
    ``K_s`` (every row takes the mirrored weights, then the interface, then the surface
    model): the composition built by hand from the two-pass ``K_s`` (the mirrored kernel)."""
    from nlfem.core.assembly import add_models
    from nlfem.surface.weights import mirrored_matrix
    basis, model, iface = bimaterial_bar()
    A = nlfem.assemble(basis, model, interface=iface, surface=variant, options=OPTS)
    K = nlfem.assemble(basis, model, options=OPTS)
    Ks = (K + mirrored_matrix(basis, model, threads=2)).tocsr()
    Ki = add_models(basis, model, Ks, Quadrature(), iface, None, OPTS)
    form = symmetric_form if variant == "symmetric" else corrected_form
    B = form(basis, model, variant, K=Ki, interface=iface, options=OPTS, weighted=True)
    assert rel(A, B) <= 1e-12
    # add_models on the plain matrix builds the same model (it assembles K_s itself)
    assert rel(add_models(basis, model, K, Quadrature(), iface, Surface(variant), OPTS), A) <= 1e-12
    # not the composition on the plain rows (0.2): the interface rows differ
    old = form(basis, model, variant, K=add_models(basis, model, K, Quadrature(), iface, None,
                                                   OPTS), interface=iface, options=OPTS)
    assert rel(A, old) >= 1e-3


def test_one_pass_region(c7):
    """Inside a region the nonlocal rows get the weights in the same pass (splice path)."""
    basis, model, _ = c7
    reg = nlfem.coupling.box_region((-1, -1, -1), (0.5, 2, 2))
    pl = nlfem.coupling.plan(basis, model, reg)
    Kl = local_stiffness(basis, model.lam, model.mu)
    Kr = nlfem.assemble(basis, model, region=reg, options=OPTS)
    for variant in ("symmetric", "corrected"):
        A = nlfem.assemble(basis, model, surface=variant, region=reg, options=OPTS)
        B = nlfem.coupling.splice_surface(basis, model, variant, Kr, pl, Kl, options=OPTS)
        assert rel(A, B) <= 1e-12


def test_pair_rule_double_scales_the_forms(c7):
    """s = 2 on every ray: shear linear in the weights, dilatation quadratic."""
    basis, model, K = c7
    Kmu = nlfem.assemble(basis, nlfem.LPS(model.horizon, MU, MU), options=OPTS)
    every = np.arange(basis.mesh.t.shape[1])
    q = Quadrature()
    D = lps_matrix(basis, model, q, options=OPTS, weights=PairWeights(every, "double"))
    assert rel(D, 2 * Kmu + 4 * (K - Kmu)) <= 1e-12
    S = lps_matrix(basis, model, q, options=OPTS,
                   weights=PairWeights(every, "double", dilatation=False))
    assert rel(S, 2 * Kmu + (K - Kmu)) <= 1e-12


def test_affine_energy_is_exact_and_its_mutations_fail(c7):
    """uᵀ K_s u = |Ω| (λ (tr ε)² + 2μ ε:ε) for affine u; plain weights and the wrong pair
    rule on the band elements miss it (mutation twins)."""
    basis, model, K = c7
    rng = np.random.default_rng(2)
    band = surface_band_elements(basis.mesh, model.horizon)
    A = nlfem.assemble(basis, model, surface="symmetric", options=OPTS)
    wrong = lps_matrix(basis, model, Quadrature(), options=OPTS,
                       weights=PairWeights(band, "double"))
    for _ in range(3):
        G = rng.normal(size=(3, 3))
        u = affine_field(basis, G)
        eps = 0.5 * (G + G.T)
        exact = LAM * np.trace(eps) ** 2 + 2 * MU * np.sum(eps * eps)      # |Ω| = 1
        assert abs(u @ A @ u / exact - 1) <= 1e-12
        assert abs(u @ K @ u / exact - 1) >= 0.05                          # plain LPS
        assert abs(u @ wrong @ u / exact - 1) >= 0.05                      # wrong factors


def test_rows_no_boundary_cuts_are_plain():
    """Rows whose stencil no cut ball reaches are the plain LPS rows; the others are not."""
    basis = cube(12, jitter=0.0)
    model = nlfem.LPS(1 / 12, LAM, MU)
    K = nlfem.assemble(basis, model, options=OPTS)
    A = nlfem.assemble(basis, model, surface="symmetric", options=OPTS)
    X = basis.doflocs[:, ::3]
    d = np.min(np.stack([X, 1 - X]), axis=(0, 1))          # distance to the cube's boundary
    h = np.sqrt(3) / 12                                     # longest edge
    far = np.flatnonzero(d > 2 * model.horizon + h)         # no cut ball reaches their stencil
    near = np.flatnonzero(d < model.horizon)
    assert far.size >= 27 and near.size
    r3 = lambda g: (3 * g[:, None] + np.arange(3)).ravel()  # noqa: E731
    assert abs(A[r3(far)] - K[r3(far)]).max() <= 1e-14 * abs(K).max()
    assert abs(A[r3(near)] - K[r3(near)]).max() >= 1e-2 * abs(K).max()


def test_one_pass_needs_an_antipodal_rule(c7):
    basis, model, _ = c7
    with pytest.raises(ValueError, match="antipodal"):
        nlfem.assemble(basis, model, Quadrature(directions=(4, 7)), surface="symmetric")


def test_one_pass_is_deterministic(c7):
    basis, model, _ = c7
    o = nlfem.Options(threads=3)
    A, B = (nlfem.assemble(basis, model, surface="symmetric", options=o) for _ in range(2))
    assert np.array_equal(A.indices, B.indices) and np.array_equal(A.data, B.data)


def test_pair_weights_validated():
    with pytest.raises(ValueError, match="pair rule"):
        PairWeights(np.arange(3), "cubic")
