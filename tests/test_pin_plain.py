"""The plain LPS form pinned by truths that a wrong nonlocal matrix cannot meet (issue 29).

Two independent truths, each with its mutation twin (tests/mutations.py):

* **cubic rows** – on a translation-invariant mesh, ``K I u = ∫ (−N u) φ_i`` to round-off
  for a cubic ``u`` on every row whose horizon (and dilatation reach) lies in the mesh:
  pins the constants, the scale and every single row of ``K``, and λ against μ.  (Local P1
  is exact there too, so this truth does not tell the nonlocal form from local FE.)
* **truncated-ball energy** – the free unit cube, affine ``u = G y``: ``uᵀ K u`` equals the
  energy of the paper's form with every horizon ball truncated by the cube,
  ``∫_Ω [15μ/|B_δ| ∫ ℓ³/3 (e·Ge)² de + (λ−μ) θ(x)²] dx``, ``θ(x) = 3/|B_δ| ∫ ℓ³/3 e·Ge de``,
  ``ℓ(x, e) = min(δ, exit distance of the ray)``, computed here by brute-force quadrature
  (product Gauss in x split at the kinks, a fine product rule on the sphere).  This is the
  surface effect itself (about half the local energy at δ = 2h): local FE misses it by a
  factor ≈ 2, so this truth does tell the nonlocal form from the local one.
"""
import functools

import numpy as np
import pytest

import nlfem
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field

from core_helpers import box_mesh, vector_basis
from mutations import assert_twin, mutations

LAM, MU = 1.5, 1.0


# ----------------------------------------------------------------- cubic rows (structured)
@pytest.fixture(scope="module")
def cubic_case():
    """Body 4³ cells + a 2-cell layer, δ = h = 1/4, cubic u, F = ∫ (−N u) φ."""
    n, delta = 4, 0.25
    mesh = box_mesh(n, 2)
    basis = vector_basis(mesh)
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(LAM, MU)(x))
    free = np.setdiff1d(np.arange(basis.N), layer_dofs(basis, 2 * delta))
    K = nlfem.assemble(basis, nlfem.LPS(delta, LAM, MU))
    return dict(basis=basis, delta=delta, uI=interpolate(basis, u), F=F, free=free, K=K)


def cubic_residual(c, A):
    """max over the free rows of |A I u − F| / max |F| (free rows: their reach is in the mesh)."""
    r = (A @ c["uI"] - c["F"])[c["free"]]
    return float(np.abs(r).max() / np.abs(c["F"][c["free"]]).max())


def test_cubic_rows_are_exact(cubic_case):
    c = cubic_case
    assert c["free"].size >= 81
    assert cubic_residual(c, c["K"]) <= 1e-11                       # measured 1.4e-14


def test_cubic_rows_mutation_twin(cubic_case):
    """K → sK: 1, 0.5, 1, 2; the row of the free dof with the largest load dropped: 1.0;
    λ ↔ μ: 0.32 (tolerance 1e-11)."""
    c = cubic_case
    g = c["free"][np.argmax(np.abs(c["F"][c["free"]]))] // 3
    swapped = nlfem.assemble(c["basis"], nlfem.LPS(c["delta"], MU, LAM))
    assert_twin(lambda A: cubic_residual(c, A), c["K"],
                mutations(c["K"], drop=[g], extra={"lambda <-> mu": swapped}), tol=1e-11)


# ----------------------------------------------------------------- truncated-ball energy
@functools.lru_cache(maxsize=None)
def truncated_ball_moments(delta, n_out=10, n_theta=64, n_phi=128):
    """``(T, VV)`` of the unit cube (δ ≤ 1/2): ``T_ijkl = ∫_Ω ∫ ℓ³ e_i e_j e_k e_l de dx`` and
    ``VV_ijkl = ∫_Ω V_ij V_kl dx``, ``V_ij(x) = ∫ ℓ³ e_i e_j de``, ``ℓ(x, e)`` the ray length
    in the cube stopped at δ.

    Computed on the octant [0, ½]³ (where only the faces x_a = 0 can cut a ball, since
    δ ≤ ½) with Gauss points split at x_a = δ, and reflected: a reflection x_a → 1 − x_a
    flips e_a, so the cube's integral keeps the index patterns with an even count of every
    axis, eight times the octant's.
    """
    assert delta <= 0.5 + 1e-14
    g, w = np.polynomial.legendre.leggauss(n_out)
    cuts = sorted({0.0, min(delta, 0.5), 0.5})
    x1 = np.concatenate([a + (b - a) * (g + 1) / 2 for a, b in zip(cuts[:-1], cuts[1:])])
    w1 = np.concatenate([(b - a) / 2 * w for a, b in zip(cuts[:-1], cuts[1:])])
    X = np.stack(np.meshgrid(x1, x1, x1, indexing="ij")).reshape(3, -1)
    W = np.einsum("i,j,k->ijk", w1, w1, w1).ravel()
    gt, wt = np.polynomial.legendre.leggauss(n_theta)
    ph = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    ct = np.repeat(gt, n_phi)
    st = np.sqrt(1 - ct ** 2)
    E = np.stack([st * np.cos(np.tile(ph, n_theta)), st * np.sin(np.tile(ph, n_theta)), ct])
    wd = np.repeat(wt, n_phi) * 2 * np.pi / n_phi
    T = np.zeros((3,) * 4)
    VV = np.zeros((3,) * 4)
    for c0 in range(0, X.shape[1], 250):
        x = X[:, c0:c0 + 250]
        ell = np.full((x.shape[1], E.shape[1]), float(delta))
        for a in range(3):
            neg = E[a] < 0
            t = x[a][:, None] / np.where(neg, -E[a], 1.0)[None, :]
            ell = np.where(neg[None, :], np.minimum(ell, t), ell)
        l3 = ell ** 3 * wd[None, :]
        Wc = W[c0:c0 + 250]
        T += np.einsum("p,pd,id,jd,kd,ld->ijkl", Wc, l3, E, E, E, E, optimize=True)
        V = np.einsum("pd,id,jd->pij", l3, E, E, optimize=True)
        VV += np.einsum("p,pij,pkl->ijkl", Wc, V, V, optimize=True)
    idx = np.indices((3,) * 4).reshape(4, -1)
    even = np.ones(idx.shape[1], bool)
    for a in range(3):
        even &= (idx == a).sum(axis=0) % 2 == 0
    mask = even.reshape((3,) * 4)
    return 8 * T * mask, 8 * VV * mask


def truncated_ball_energy(G, lam, mu, delta, moments):
    """``a(u, u)`` of the paper's form for ``u = G y`` with balls truncated by the cube."""
    T, VV = moments
    m = 4 * np.pi * delta ** 3 / 3
    shear = 15 * mu / m / 3 * np.einsum("ijkl,ij,kl->", T, G, G)
    dil = (lam - mu) * (1 / m) ** 2 * np.einsum("ijkl,ij,kl->", VV, G, G)
    return shear + dil


def test_truncated_ball_energy_brute_force_is_converged():
    """The brute-force rule against a finer one (14 outer points per part, 96 × 192
    directions): 7.7e-6, 7.7e-5, 5.9e-5 relative.  Full ball (δ small): the local energy."""
    rng = np.random.default_rng(5)
    lam, mu = nlfem.lame_from_young(1.0, 0.3)
    Ms = truncated_ball_moments(0.5, n_out=6, n_theta=32, n_phi=64)
    M = truncated_ball_moments(0.5)
    for _ in range(2):
        G = rng.normal(size=(3, 3))
        e, es = (truncated_ball_energy(G, lam, mu, 0.5, m) for m in (M, Ms))
        assert abs(es / e - 1) <= 2e-3
    # δ → 0: the balls are full except in a layer of width δ, the energy tends to ∫ σ:ε
    G = rng.normal(size=(3, 3))
    eps = 0.5 * (G + G.T)
    local = lam * np.trace(eps) ** 2 + 2 * mu * (eps * eps).sum()
    small = truncated_ball_energy(G, lam, mu, 1e-3, truncated_ball_moments(1e-3, n_out=6))
    assert abs(small / local - 1) <= 5e-3


@pytest.fixture(scope="module")
def free_cube():
    """The jittered free 4³ cube, δ = 2h = 1/2, ν = 0.3, 12 × 24 ray directions."""
    mesh = box_mesh(4, jitter=0.2)
    basis = vector_basis(mesh)
    lam, mu = nlfem.lame_from_young(1.0, 0.3)
    delta = 0.5
    q = nlfem.Quadrature(directions=(12, 24))
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu), q)
    rng = np.random.default_rng(5)
    Gs = [rng.normal(size=(3, 3)) for _ in range(3)]
    moments = truncated_ball_moments(delta)
    truth = [truncated_ball_energy(G, lam, mu, delta, moments) for G in Gs]
    us = [interpolate(basis, lambda x, G=G: np.einsum("ij,j...->i...", G, x)) for G in Gs]
    return dict(basis=basis, lam=lam, mu=mu, delta=delta, q=q, K=K, truth=truth, us=us)


def energy_deviation(c, A):
    """max over the affine fields of |uᵀ A u / a_trunc(u, u) − 1|."""
    return max(abs(u @ A @ u / t - 1) for u, t in zip(c["us"], c["truth"]))


def test_affine_energy_is_the_truncated_ball_energy(free_cube):
    """Measured 1.2e-3 (default directions 6 × 12: 1.3e-2); local P1 is 1.92-2.04× it."""
    c = free_cube
    assert energy_deviation(c, c["K"]) <= 5e-3
    KL = local_stiffness(c["basis"], c["lam"], c["mu"])
    assert min(u @ KL @ u / t for u, t in zip(c["us"], c["truth"])) >= 1.8     # the surface effect


def test_affine_energy_mutation_twin(free_cube):
    """K → sK: 1, 0.5, 1, 2; λ ↔ μ: 0.40; local P1 in place of K: 1.04 (tolerance 5e-3).
    The energy is a sum over rows: one corner row dropped moves it by 1.2e-3 only (inside the
    tolerance; single rows are pinned by the cubic rows above), so the rows of the 25 dofs
    on the face x = 0 are dropped here: 0.13."""
    c = free_cube
    face = np.flatnonzero(np.abs(c["basis"].mesh.p[0]) < 1e-12)
    swapped = nlfem.assemble(c["basis"], nlfem.LPS(c["delta"], c["mu"], c["lam"]), c["q"])
    KL = local_stiffness(c["basis"], c["lam"], c["mu"])
    assert_twin(lambda A: energy_deviation(c, A), c["K"],
                mutations(c["K"], drop=face,
                          extra={"lambda <-> mu": swapped, "local P1": KL}), tol=5e-3)
