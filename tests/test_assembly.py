"""The LPS weak form: exact structural properties, patch tests, small horizons, bad input."""
import numpy as np
import pytest
import scipy.linalg as sla
import skfem

import nlfem
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field
from nlfem.norms import l2_error
from nlfem.solve import solve

from core_helpers import body_elements, box_mesh, vector_basis


def _rel(a, b):
    return float(np.abs(a).max() / np.abs(b).max())


@pytest.mark.boundscheck
@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("material", ["lam=mu", "homogeneous", "callable", "per-element"])
def test_symmetric_and_rigid_motions(degree, material):
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh, degree)
    h = 1 / 3
    ne = mesh.t.shape[1]
    lam, mu = {
        "lam=mu": (1.0, 1.0),
        "homogeneous": (2.0, 1.0),
        "callable": (lambda x: 1 + x[0] ** 2, lambda x: 1 + 0.5 * np.sin(3 * x[1])),
        "per-element": (np.linspace(0.5, 2.0, ne), np.linspace(1.0, 3.0, ne)[::-1]),
    }[material]
    K = nlfem.assemble(basis, nlfem.LPS(1.5 * h, lam, mu))
    assert K.shape == (basis.N, basis.N)
    assert _rel(K - K.T, K) < 1e-13
    R = rigid_modes(basis)
    assert _rel(K @ R, K) < 1e-12
    # non-trivial: a non-rigid field has positive energy
    u = interpolate(basis, lambda x: np.stack([x[0] ** 2, x[1] * x[2], 0 * x[0]]))
    assert u @ K @ u > 1e-3 * np.abs(K).max()


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.25, 0.4, 0.45])
def test_positive_definite_once_constrained(nu):
    """κ = λ + 2μ/3 > 0 suffices, also for λ − μ < 0 (ν < 1/4)."""
    lam, mu = nlfem.lame_from_young(1.0, nu)
    mesh = box_mesh(4, jitter=0.25, seed=3)
    basis = vector_basis(mesh, 1)
    K = nlfem.assemble(basis, nlfem.LPS(0.4, lam, mu))
    D = basis.get_dofs().all()
    free = np.setdiff1d(np.arange(basis.N), D)
    A = K[free][:, free].toarray()
    ev = sla.eigvalsh(A)
    assert ev[0] > 1e-8 * ev[-1]
    # the free body is only positive semi-definite: six zero modes
    evf = sla.eigvalsh(K.toarray())
    assert np.sum(np.abs(evf) < 1e-10 * evf[-1]) == 6
    assert evf[6] > 1e-8 * evf[-1]


def test_orientation_does_not_change_K():
    mesh = box_mesh(3, jitter=0.2)
    t = mesh.t.copy()
    t[[0, 1]] = t[[1, 0]]                          # mirror every tetrahedron
    mirrored = skfem.MeshTet(mesh.p, t)
    model = nlfem.LPS(0.5, 1.7, 1.0)
    K1 = nlfem.assemble(vector_basis(mesh), model)
    K2 = nlfem.assemble(vector_basis(mirrored), model)
    assert _rel(K1 - K2, K1) < 1e-12


def test_lambda_equals_mu_skips_dilatation():
    """With λ = μ there is no dilatation form: the pattern is that of the shear form only."""
    mesh = box_mesh(4)
    basis = vector_basis(mesh)
    K_s = nlfem.assemble(basis, nlfem.LPS(0.5, 1.0, 1.0))
    K = nlfem.assemble(basis, nlfem.LPS(0.5, 1.0 + 1e-3, 1.0))
    assert K_s.nnz < 0.7 * K.nnz
    # and the dilatation part is a rank-deficient symmetric form scaled by λ − μ
    K2 = nlfem.assemble(basis, nlfem.LPS(0.5, 1.0 + 2e-3, 1.0))
    Kd1 = (K - K_s)
    Kd2 = (K2 - K_s)
    assert _rel(Kd2 - 2 * Kd1, Kd1) < 1e-9


def _patch(n_body, ratio, degree=1, jitter=0.0, lam=1.5, mu=1.0, seed=1, **opts):
    """Cubic manufactured solution, b = −N u, u prescribed on a 2δ layer."""
    h = 1.0 / n_body
    delta = ratio * h
    k = int(np.ceil(2 * delta / h - 1e-9))
    mesh = box_mesh(n_body, k, jitter=jitter)
    basis = vector_basis(mesh, degree)
    u = cubic_field(seed)
    Nu = u.navier(lam, mu)
    F = body_force(basis, lambda x: -Nu(x))
    x = interpolate(basis, u)
    D = layer_dofs(basis, 2 * delta)
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu), **opts)
    uh, info = solve(K, F, D, x)
    body = body_elements(mesh)
    free = np.setdiff1d(np.arange(basis.N), D)
    KL = local_stiffness(basis, lam, mu)
    ul, _ = solve(KL, F, basis.get_dofs().all(), x)
    return dict(err=l2_error(basis, uh, u, body), local=l2_error(basis, ul, u, body),
                nodal=np.abs(uh - x)[free].max(), free=free.size, N=basis.N, h=h)


def test_patch_test_structured_mesh_is_nodally_exact():
    """On a translation-invariant mesh, a_h(I u, φ_i) = a(u, φ_i) for cubic u: K I u = F.

    This checks every constant of the form (15/(2|B_δ|), 3/|B_δ|, signs) against
    the Navier operator of a cubic field, with λ ≠ μ.
    """
    r = _patch(4, 2.0)
    assert r["free"] > 0
    assert r["nodal"] < 1e-11


@pytest.mark.slow
def test_patch_test_rate_fixed_delta():
    delta = 0.25
    e = []
    for n in (4, 8):
        e.append(_patch(n, delta * n, jitter=0.2)["err"])
    rate = np.log(e[0] / e[1]) / np.log(2)
    assert rate >= 1.8


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [2.0, 3.0])
def test_patch_test_rate_delta_proportional_to_h(ratio):
    ns = (4, 8) if ratio == 2.0 else (4, 6)
    e = [_patch(n, ratio, jitter=0.2)["err"] for n in ns]
    rate = np.log(e[0] / e[1]) / np.log(ns[1] / ns[0])
    assert rate >= 1.5


@pytest.mark.parametrize("ratio", [0.5, 1.0])
def test_small_horizons_close_to_local_fe(ratio):
    r = _patch(6, ratio, jitter=0.2)
    assert r["free"] > 50
    assert r["err"] <= 2.0 * r["local"]


@pytest.mark.slow
def test_p2_beats_p1_at_equal_dofs():
    delta = 0.25
    # P1 on n=8 body cells and P2 on n=4 have the same vertex+edge count per side
    r1 = _patch(8, delta * 8, degree=1, jitter=0.2)
    r2 = _patch(4, delta * 4, degree=2, jitter=0.2)
    assert r2["N"] <= r1["N"]
    assert r2["err"] < 0.5 * r1["err"]
    # with its default (accurate) rule the nonlocal P2 error is that of local P2
    assert r2["err"] <= 1.5 * r2["local"]


# -- bad input -------------------------------------------------------------------

def test_bad_horizon():
    for d in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="horizon"):
            nlfem.LPS(d, 1.0, 1.0)


@pytest.mark.parametrize("mu,match", [(0.0, "mu"), (-1.0, "mu"), (np.nan, "mu"), (np.inf, "mu")])
def test_bad_mu(mu, match):
    with pytest.raises(ValueError, match=match):
        nlfem.LPS(0.1, 1.0, mu)


def test_bad_kappa():
    with pytest.raises(ValueError, match="kappa"):
        nlfem.LPS(0.1, -1.0, 1.0)


def test_bad_coefficients_on_mesh(small_mesh):
    basis = vector_basis(small_mesh)
    ne = small_mesh.t.shape[1]
    with pytest.raises(ValueError, match="one value per mesh element"):
        nlfem.assemble(basis, nlfem.LPS(0.3, np.ones(ne + 1), 1.0))
    with pytest.raises(ValueError, match="shape"):
        nlfem.LPS(0.3, np.ones((2, ne)), 1.0)
    with pytest.raises(ValueError, match="mu must be > 0"):
        nlfem.assemble(basis, nlfem.LPS(0.3, 1.0, lambda x: x[0] - 0.5))
    with pytest.raises(ValueError, match="kappa"):
        nlfem.assemble(basis, nlfem.LPS(0.3, lambda x: -2.0 + 0 * x[0], 1.0))
    with pytest.raises(ValueError, match="non-finite"):
        nlfem.assemble(basis, nlfem.LPS(0.3, 1.0, lambda x: np.nan * x[0]))
    with pytest.raises(ValueError, match="returned shape"):
        nlfem.assemble(basis, nlfem.LPS(0.3, 1.0, lambda x: np.ones(3)))


def test_degenerate_tetrahedron():
    mesh = box_mesh(2)
    p = mesh.p.copy()
    t = mesh.t.copy()
    t[3, 0] = t[2, 0]                               # a repeated vertex: zero volume
    bad = skfem.MeshTet(p, t, validate=False)
    with pytest.raises(ValueError, match="degenerate"):
        nlfem.assemble(vector_basis(bad), nlfem.LPS(0.3, 1.0, 1.0))


def test_horizon_larger_than_mesh(small_mesh):
    with pytest.raises(ValueError, match="larger than the mesh"):
        nlfem.assemble(vector_basis(small_mesh), nlfem.LPS(5.0, 1.0, 1.0))


def test_unsupported_mesh_and_element():
    hexmesh = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 3)] * 3)
    with pytest.raises(ValueError, match="tetrahedral"):
        nlfem.assemble(skfem.Basis(hexmesh, skfem.ElementVector(skfem.ElementHex1())),
                       nlfem.LPS(0.3, 1.0, 1.0))
    tet = box_mesh(2)
    with pytest.raises(ValueError, match="vector basis"):
        nlfem.assemble(skfem.Basis(tet, skfem.ElementTetP1()), nlfem.LPS(0.3, 1.0, 1.0))
    with pytest.raises(ValueError, match="unsupported element"):
        nlfem.assemble(skfem.Basis(tet, skfem.ElementVector(skfem.ElementTetP0())),
                       nlfem.LPS(0.3, 1.0, 1.0))
    with pytest.raises(ValueError, match="strategy"):
        nlfem.assemble(vector_basis(tet), nlfem.LPS(0.3, 1.0, 1.0), quadrature="magic")


@pytest.mark.slow
def test_local_limit_smooth_heterogeneous_material():
    """‖u_δ − u_local‖ → 0 as δ → 0 with h ∝ δ (smooth λ(x), μ(x), smooth load)."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from local_limit import case

    _, d1, e1, _ = case(4, 2.0)
    _, d2, e2, _ = case(6, 2.0)
    rate = np.log(e1 / e2) / np.log(d1 / d2)
    assert e2 < e1
    assert rate >= 1.0


def test_amg_cg_matches_direct_and_reports_iterations():
    mesh = box_mesh(6, 2, jitter=0.2)
    basis = vector_basis(mesh)
    K = nlfem.assemble(basis, nlfem.LPS(1 / 6, 1.2, 1.0))
    u = cubic_field(2)
    F = body_force(basis, lambda x: -u.navier(1.2, 1.0)(x))
    D = layer_dofs(basis, 1 / 3)
    x = interpolate(basis, u)
    ud, infod = solve(K, F, D, x, method="direct")
    uc, infoc = solve(K, F, D, x, method="cg", basis=basis, tol=1e-12)
    assert infoc["iterations"] > 0 and infoc["residual"] < 1e-10
    assert np.abs(ud - uc).max() < 1e-8 * np.abs(ud).max()


def test_discontinuous_callable_is_one_sided_on_a_conforming_mesh():
    """A material that jumps across element faces: callable and per-element array give the same K."""
    mesh = box_mesh(4, jitter=0.0)                      # faces on x = 0.5
    basis = vector_basis(mesh)
    c = mesh.p[:, mesh.t].mean(axis=1)

    def mu(x):
        return np.where(x[0] >= 0.5, 3.0, 1.0)

    def lam(x):
        return np.where(x[0] >= 0.5, 5.0, 0.5)

    K1 = nlfem.assemble(basis, nlfem.LPS(0.4, lam, mu))
    K2 = nlfem.assemble(basis, nlfem.LPS(0.4, lam(c), mu(c)))
    assert abs(K1 - K2).max() < 1e-12 * abs(K2).max()


def _consistency_residual(n, ratio, strategy):
    """‖(K I u − F)_free‖ / ‖F_free‖ for cubic u on the structured padded mesh."""
    h = 1.0 / n
    delta = ratio * h
    mesh = box_mesh(n, int(np.ceil(2 * delta / h - 1e-9)))
    basis = vector_basis(mesh)
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(1.5, 1.0)(x))
    free = np.setdiff1d(np.arange(basis.N), layer_dofs(basis, 2 * delta))
    K = nlfem.assemble(basis, nlfem.LPS(delta, 1.5, 1.0), strategy)
    r = (K @ interpolate(basis, u) - F)[free]
    return np.linalg.norm(r) / np.linalg.norm(F[free])


@pytest.mark.slow
def test_crude_indicator_rule_is_not_asymptotically_compatible():
    """δ = 2h: the ray rule is consistent to round-off, the indicator rule's defect does not shrink."""
    rays = [_consistency_residual(n, 2.0, "rays") for n in (4, 6)]
    ind = [_consistency_residual(n, 2.0, "indicator") for n in (4, 6)]
    assert max(rays) < 1e-12
    assert min(ind) > 1e-2
    assert ind[1] > 0.5 * ind[0]


@pytest.mark.parametrize("full", [True, False])
def test_block_pattern_threads_and_brute_force(full):
    """The row ranges built on threads give the pattern of the definition (any thread count)."""
    from nlfem.core.assembly import block_pattern

    rng = np.random.default_rng(3)
    n, ng = 1500, 300
    own = [rng.choice(n, 4, replace=False) for _ in range(ng)]
    reach = [np.unique(np.concatenate([o, rng.choice(n, 30)])) for o in own]
    ptr = lambda sets: np.concatenate([[0], np.cumsum([s.size for s in sets])]).astype(np.int64)  # noqa: E731
    cat = lambda sets: np.concatenate(sets).astype(np.int64)  # noqa: E731
    want = [set() for _ in range(n)]
    for o, r in zip(own, reach):
        for a in (r if full else o):
            want[a].update(r.tolist())
        if not full:
            for a in r:
                want[a].update(o.tolist())
    ref = [sorted(w) for w in want]
    for nt in (1, 2, 3):
        bptr, bind = block_pattern(n, ptr(own), cat(own), ptr(reach), cat(reach), full, nt)
        got = [bind[bptr[g]:bptr[g + 1]].tolist() for g in range(n)]
        assert got == ref


def test_mesh_data_cache_follows_the_mesh():
    """``mesh_data`` is cached per mesh object; a mesh moved in place gets new data (the same
    matrix as a fresh copy of the moved mesh), an untouched one the cached object."""
    import skfem
    from nlfem.core.mesh import mesh_data
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    assert mesh_data(mesh) is mesh_data(mesh)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(0.5, 1.5, 1.0)
    nlfem.assemble(basis, model)
    mesh.p[:, 5] += 0.02
    fresh = skfem.MeshTet(mesh.p.copy(), mesh.t.copy())
    K = nlfem.assemble(skfem.Basis(mesh, basis.elem), model)
    K0 = nlfem.assemble(skfem.Basis(fresh, basis.elem), model)
    assert abs(K - K0).max() <= 1e-14 * abs(K0).max()


@pytest.mark.parametrize("lam", [1.5, 0.5])
def test_element_mean_dilatation(lam):
    """``Quadrature(dilatation="element")``: the θ of each element's outer points replaced by
    their mean (one-point dilatation energy).  Still symmetric, rigid-free, nodally exact for
    cubic fields on a structured mesh (K I u = F), and on a jittered mesh its patch error
    stays within 1 % of the default rule's; for λ < μ (negative dilatation term) it stays
    positive definite on the free dofs."""
    q = nlfem.Quadrature(dilatation="element")
    r = _patch(4, 2.0, lam=lam, quadrature=q)
    assert r["free"] > 0 and r["nodal"] < 1e-11
    e0 = _patch(4, 2.0, jitter=0.2, lam=lam)["err"]
    e1 = _patch(4, 2.0, jitter=0.2, lam=lam, quadrature=q)["err"]
    assert abs(e1 - e0) <= 0.01 * e0
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.45, lam, 1.0)
    K = nlfem.assemble(basis, model, q)
    K0 = nlfem.assemble(basis, model)
    assert abs(K - K.T).max() <= 1e-14 * abs(K).max()
    assert np.abs(K @ rigid_modes(basis)).max() <= 1e-12 * abs(K).max()
    assert 1e-6 < abs(K - K0).max() / abs(K0).max() < 0.05       # a different rule, close
    free = np.setdiff1d(np.arange(basis.N), basis.get_dofs().all())
    assert free.size > 0
    ev = sla.eigvalsh(K[free][:, free].toarray())
    assert ev[0] > 0
    with pytest.raises(ValueError, match="unknown dilatation rule"):
        nlfem.Quadrature(dilatation="nodes")
