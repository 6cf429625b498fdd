"""Free-surface models ``surface="corrected"`` and ``surface="symmetric"`` (nlfem.surface, issue 17).

Truths: exact affine solutions of local elasticity with their tractions (uniaxial tension
of a bar, constant-stress fields on every face, the piecewise-linear bimaterial solution
with free lateral faces), scikit-fem local P1/P2 elasticity (the affine energy, the
eigenvalues of a free cube), and the core assembly itself (the mirrored-weight kernel with
doubled weights is the plain form).
"""
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem

import nlfem
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.options import Surface
from nlfem.core.quadrature import Quadrature
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.solve import solve
from nlfem.surface.corrected import corrected_form
from nlfem.surface.symmetric import symmetric_form
from nlfem.surface.weights import antipodes, mirrored_matrix

LAM, MU = nlfem.lame_from_young(1.0, 0.3)
G_GENERIC = np.array([[0.3, -0.2, 0.1], [0.05, 0.4, -0.3], [0.2, 0.1, -0.15]])


# --------------------------------------------------------------------------- helpers
def box(lengths, h, x0=0.0, jitter=0.0, shear=0.0, seed=0):
    """[x0, Lx] × [0, Ly] × [0, Lz]; interior vertices jittered; x sheared by ``shear · y``."""
    Lx, Ly, Lz = lengths
    m = skfem.MeshTet.init_tensor(np.linspace(x0, Lx, int(round((Lx - x0) / h)) + 1),
                                  np.linspace(0, Ly, int(round(Ly / h)) + 1),
                                  np.linspace(0, Lz, int(round(Lz / h)) + 1))
    p = m.p.copy()
    if jitter:
        inner = np.ones(p.shape[1], bool)
        inner[m.boundary_nodes()] = False
        p[:, inner] += jitter * h * np.random.default_rng(seed).uniform(-1, 1, (3, inner.sum()))
    if shear:
        p[0] = p[0] + shear * p[1] * (p[0] - x0) / (Lx - x0)
    return skfem.MeshTet(p, m.t)


def vbasis(mesh, degree=1):
    el = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh, skfem.ElementVector(el))


def stress(G, lam=LAM, mu=MU):
    eps = 0.5 * (G + G.T)
    return lam * np.trace(eps) * np.eye(3) + 2 * mu * eps


def traction_load(basis, facets, sigma_of):
    """``∫ σ n · φ ds`` over ``facets``; ``sigma_of(midpoints)`` gives σ (3, 3, nf) per facet."""
    fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets)
    mid = basis.mesh.p[:, basis.mesh.facets[:, facets]].mean(axis=1)
    S = sigma_of(mid)                                       # (3, 3, nf)

    @skfem.LinearForm
    def load(v, w):
        n = w.n
        return sum(S[i, j][:, None] * n[j] * v[i] for i in range(3) for j in range(3))

    return load.assemble(fb)


def affine(G, c=(0.0, 0.0, 0.0)):
    return lambda x: np.einsum("ij,j...->i...", G, x) + np.asarray(c)[:, None]


def rel_l2(basis, u, ref):
    d = np.asarray(basis.interpolate(u - ref))
    r = np.asarray(basis.interpolate(ref))
    return float(np.sqrt(((d ** 2).sum(0) * basis.dx).sum() / ((r ** 2).sum(0) * basis.dx).sum()))


def bar(n, kind="structured", degree=1):
    """Uniaxial tension of the bar [0, 1] × [0, 0.5]², layer x ∈ [−2δ, 0), δ = 2h (issue 17)."""
    h = 1.0 / n
    delta = 2 * h
    shear = 0.3 if kind == "oblique" else 0.0
    mesh = box((1.0, 0.5, 0.5), h, x0=-2 * delta, jitter=0.2 if kind == "jittered" else 0.0,
               shear=shear)
    basis = vbasis(mesh, degree)
    model = nlfem.LPS(delta, LAM, MU)
    bf = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
    far = bf[np.abs(mid[0] - 1.0 - shear * mid[1]) < 1e-9]
    F = traction_load(basis, far, lambda m: np.repeat(np.diag([1.0, 0, 0])[:, :, None],
                                                      m.shape[1], axis=2))
    G = np.diag([1.0, -0.3, -0.3])                          # E = 1, σ₀ = 1, ν = 0.3
    uI = interpolate(basis, affine(G))
    D = np.flatnonzero(basis.doflocs[0] < -1e-9 * h)
    return basis, model, F, D, uI


def bar_error(A, F, D, uI, basis):
    u, _ = solve(A, F, D, uI, method="direct", symmetric=False)
    free = np.setdiff1d(np.arange(basis.N), D)
    return rel_l2(basis, u, uI), float(np.abs((A @ uI - F)[free]).max() / np.abs(F).max())


@pytest.fixture(scope="module")
def bars():
    out = {}
    for n, kind in ((4, "structured"), (4, "jittered"), (4, "oblique"), (6, "structured"),
                    (6, "jittered")):
        basis, model, F, D, uI = bar(n, kind)
        out[n, kind] = (basis, model, F, D, uI, nlfem.assemble(basis, model))
    return out


# --------------------------------------------------------------------------- patch test
@pytest.mark.parametrize("case", [(4, "structured"), (4, "jittered"), (4, "oblique"),
                                  (6, "structured"), (6, "jittered")])
def test_free_surface_patch_test(bars, case):
    """Uniaxial tension: corrected ≤ 1e-8 (relative L²), every free row to round-off; plain misses.

    What this checks: the fits and local FE, not the nonlocal operator.  A replaced row
    ``K_s[i] − (K_s − K_loc)[i] P`` returns ``K_loc[i] u`` for every affine ``u`` whatever
    ``K_s`` is (issue 29: it passes with K = 0 and K = 3K), and on this mesh every row is
    replaced.  The nonlocal rows are pinned in tests/test_pin_surface.py."""
    basis, model, F, D, uI, K = bars[case]
    err_p, _ = bar_error(K, F, D, uI, basis)
    A = corrected_form(basis, model, "corrected", K=K)
    err, res = bar_error(A, F, D, uI, basis)
    assert err <= 1e-8
    assert res <= 1e-10
    assert err_p >= 0.3                    # plain LPS: the surface effect (0.67 at n = 6)


def test_patch_test_plain_weights_and_all_rows(bars):
    """The literal formula on the plain rows (weights='plain') and width=inf are exact too.

    What this checks: the fits and local FE, not the nonlocal operator.  A replaced row
    ``K_s[i] − (K_s − K_loc)[i] P`` returns ``K_loc[i] u`` for every affine ``u`` whatever
    ``K_s`` is (issue 29: it passes with K = 0 and K = 3K), and on this mesh every row is
    replaced.  The nonlocal rows are pinned in tests/test_pin_surface.py."""
    basis, model, F, D, uI, K = bars[6, "jittered"]
    for surf in (Surface("corrected", weights="plain"), Surface("corrected", width=float("inf")),
                 Surface("corrected", degree=1), Surface("corrected", degree=3, radius=2.5)):
        err, res = bar_error(corrected_form(basis, model, surf, K=K), F, D, uI, basis)
        assert err <= 1e-8 and res <= 1e-10, surf


def test_patch_test_P2():
    """P2 bar: the patch test of the fits and local P2 FE (see test_free_surface_patch_test:
    the nonlocal rows are not tested by it)."""
    basis, model, F, D, uI = bar(4, "structured", degree=2)
    K = nlfem.assemble(basis, model)
    err, res = bar_error(corrected_form(basis, model, "corrected", K=K), F, D, uI, basis)
    assert err <= 1e-8 and res <= 1e-10


def test_assemble_hook_matches_the_form(bars):
    basis, model, F, D, uI, K = bars[4, "structured"]
    A = nlfem.assemble(basis, model, surface="corrected")
    assert abs(A - corrected_form(basis, model, "corrected", K=K)).max() <= 1e-12 * abs(K).max()
    S = nlfem.assemble(basis, model, surface=Surface("symmetric"))
    assert abs(S - symmetric_form(basis, model, "symmetric", K=K)).max() <= 1e-12 * abs(K).max()


@pytest.fixture(scope="module")
def cube4():
    mesh = box((1.0, 1.0, 1.0), 0.25, jitter=0.2)
    basis = vbasis(mesh)
    model = nlfem.LPS(0.5, LAM, MU)
    return basis, model, nlfem.assemble(basis, model), local_stiffness(basis, LAM, MU)


@pytest.mark.parametrize("width", [None, float("inf")])
def test_affine_fields_every_row(cube4, width):
    """Every affine field with its constant-stress traction on all faces: K_c u = f on every row.

    What this checks: the fits and local FE, not the nonlocal operator.  A replaced row
    ``K_s[i] − (K_s − K_loc)[i] P`` returns ``K_loc[i] u`` for every affine ``u`` whatever
    ``K_s`` is (issue 29: it passes with K = 0 and K = 3K), and on this 4³ cube at δ = 2h
    every row is replaced (the default width is width=inf here).  The nonlocal rows are pinned in tests/test_pin_surface.py."""
    basis, model, K, Kl = cube4
    A = corrected_form(basis, model, Surface("corrected", width=width), K=K, K_local=Kl)
    bf = basis.mesh.boundary_facets()
    rng = np.random.default_rng(3)
    for G in (G_GENERIC, rng.normal(size=(3, 3)), np.zeros((3, 3))):
        u = interpolate(basis, affine(G, rng.normal(size=3)))
        S = stress(G)
        f = traction_load(basis, bf, lambda m: np.repeat(S[:, :, None], m.shape[1], axis=2))
        scale = np.abs(K @ u).max() + np.abs(f).max() + 1e-300
        assert np.abs(A @ u - f).max() <= 1e-10 * max(scale, np.abs(K).max() * np.abs(u).max())
    R = rigid_modes(basis)
    assert np.abs(A @ R).max() <= 1e-10 * np.abs(K).max()


# --------------------------------------------------------------------------- symmetric
def test_mirrored_kernel_against_core(cube4):
    """With every ray weight doubled (mode −1) the change is the plain form of those elements
    (shear), and three times the dilatation form (θ doubles, θ² quadruples)."""
    basis, model, _, _ = cube4
    els = np.arange(0, basis.mesh.t.shape[1], 4)
    Ke = nlfem.assemble(basis, model, elements=els)
    Kmu = nlfem.assemble(basis, nlfem.LPS(model.horizon, MU, MU), elements=els)
    for threads in (1, 2):
        Mf = mirrored_matrix(basis, model, elements=els, mode=-1, weights="full", threads=threads)
        Ms = mirrored_matrix(basis, model, elements=els, mode=-1, weights="shear", threads=threads)
        assert abs(Mf - (Ke + 2 * (Ke - Kmu))).max() <= 1e-12 * abs(Ke).max()
        assert abs(Ms - Kmu).max() <= 1e-12 * abs(Ke).max()


def test_mirrored_pass_is_deterministic(cube4):
    """Two runs on 3 threads give the same matrix bit for bit (each worker sums a fixed job
    list: jobs handed out as threads became free summed in a different order each run)."""
    basis, model, _, _ = cube4
    runs = [mirrored_matrix(basis, model, threads=3) for _ in range(3)]
    for M in runs[1:]:
        assert np.array_equal(M.indptr, runs[0].indptr)
        assert np.array_equal(M.indices, runs[0].indices)
        assert np.array_equal(M.data, runs[0].data)


@pytest.mark.parametrize("weights", ["full", "shear"])
def test_symmetric_variant_properties(cube4, weights):
    """Symmetric, exactly the six rigid modes in its kernel, positive definite beyond them."""
    basis, model, K, Kl = cube4
    A = symmetric_form(basis, model, Surface("symmetric", weights=weights), K=K)
    scale = abs(A).max()
    assert abs(A - A.T).max() <= 1e-14 * scale
    R = rigid_modes(basis)
    assert np.abs(A @ R).max() <= 1e-12 * scale
    w = sla.eigvalsh(A.toarray())
    assert np.all(np.abs(w[:6]) <= 1e-10 * w[-1])
    assert w[6] >= 1e-4 * w[-1]


def test_symmetric_energy_exact_for_affine_fields(cube4):
    """weights='full': uᵀ K_s u = ∫ σ(u):ε(u) for every affine u (plain: about half)."""
    basis, model, K, Kl = cube4
    A = symmetric_form(basis, model, "symmetric", K=K)
    rng = np.random.default_rng(5)
    for _ in range(3):
        u = interpolate(basis, affine(rng.normal(size=(3, 3)), rng.normal(size=3)))
        assert abs(u @ A @ u / (u @ Kl @ u) - 1) <= 1e-12
        assert u @ K @ u / (u @ Kl @ u) <= 0.7


def test_symmetric_is_not_patch_exact(bars):
    """The documented limit: exact energy, but the first variation is not the traction."""
    basis, model, F, D, uI, K = bars[6, "structured"]
    err, _ = bar_error(symmetric_form(basis, model, "symmetric", K=K), F, D, uI, basis)
    err_p, _ = bar_error(K, F, D, uI, basis)
    assert 1e-3 <= err <= 0.05 * err_p       # 2.7 % against plain 67 %


def _mass(basis):
    @skfem.BilinearForm
    def m(u, v, w):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    return m.assemble(basis).tocsr()


def _eig(A, M, sym):
    f = spla.eigsh if sym else spla.eigs
    w = f(A, k=12, M=M, sigma=-1e-2, return_eigenvectors=False)
    return np.sort(w.real)[6:]


def test_cube_eigenvalues():
    """Free 5³ cube, δ = 2h: the 7th–12th eigenvalues against local P1 and local P2 (≈ the
    continuum: P1 at this size is 12–28 % above P2).  Measured (vs P2): plain −37…−44 %,
    symmetric −5.4…+6.3 %, corrected +3.1…+20 %; issue 17's 2 % against local P1 is not
    reached at this size (nor at 10³, docs/surfaces.md).

    Not a pin of the corrected model's scale: its bound 0.25 (measured 0.20) also holds with
    the nonlocal matrix halved (0.136, issue 29); tests/test_pin_surface.py pins it."""
    mesh = box((1.0, 1.0, 1.0), 0.2)
    basis = vbasis(mesh)
    model = nlfem.LPS(0.4, LAM, MU)
    M = _mass(basis)
    b2 = vbasis(mesh, 2)
    w2 = _eig(local_stiffness(b2, LAM, MU), _mass(b2), True)
    w1 = _eig(local_stiffness(basis, LAM, MU), M, True)
    K = nlfem.assemble(basis, model)
    dev = {name: np.abs(_eig(A, M, sym) / w2 - 1).max() for name, A, sym in (
        ("plain", K, True), ("symmetric", symmetric_form(basis, model, "symmetric", K=K), True),
        ("corrected", corrected_form(basis, model, "corrected", K=K), False))}
    assert np.abs(w1 / w2 - 1).max() >= 0.2          # the P1 reference is itself far off here
    assert dev["plain"] >= 0.35
    assert dev["symmetric"] <= 0.07
    assert dev["corrected"] <= 0.25
    assert dev["symmetric"] <= 0.2 * dev["plain"]


# --------------------------------------------------------------------------- composition
def bimaterial_bar_with_free_faces():
    """Bimaterial bar [−1, 1] × [0, 0.6]², Γ: x = 0 (contrast 10, ν 0.45 / 0.2), layers
    |x| > 0.7 carrying the exact piecewise-linear solution, the faces y, z free with its
    tractions: ``(basis, plane, model, uI, F, D, free)``."""
    from nlfem.interface import side_materials
    from nlfem.pointwise.elasticity import bimaterial_gradient

    mesh = box((1.0, 0.6, 0.6), 0.1, x0=-1.0)
    basis = vbasis(mesh)
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lm, mm = nlfem.lame_from_young(2 * 1.45, 0.45)
    lp, mp = nlfem.lame_from_young(2 * 1.2 * 10, 0.2)
    lam, mu = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    model = nlfem.LPS(0.15, lam, mu)
    Am = G_GENERIC
    Ap = bimaterial_gradient(Am, plane.n, lp, mp, lm, mm)
    Sm, Sp = stress(Am, lm, mm), stress(Ap, lp, mp)

    def u(x):
        return np.where(x[0] >= 0, np.einsum("ij,j...->i...", Ap, x),
                        np.einsum("ij,j...->i...", Am, x))

    uI = interpolate(basis, u)
    bf = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
    lateral = bf[np.abs(mid[0]) < 1.0 - 1e-9]
    F = traction_load(basis, lateral, lambda m: np.where(m[0] >= 0, Sp[:, :, None], Sm[:, :, None]))
    D = np.flatnonzero(np.abs(basis.doflocs[0]) > 1.0 - 2 * 0.15 - 1e-9)
    free = np.setdiff1d(np.arange(basis.N), D)
    return basis, plane, model, uI, F, D, free


def test_interface_corrected_with_free_lateral_faces():
    """Bimaterial bar [−1, 1] × [0, 0.6]², Γ: x = 0, layers |x| > 0.7, free faces y, z: interface
    'corrected' + surface 'corrected' reproduce the exact piecewise-linear solution on every
    free row (rows |x| < 2δ + h: the interface model's; 0.4 ≤ |x| ≤ 0.7: the surface model's)."""
    basis, plane, model, uI, F, D, free = bimaterial_bar_with_free_faces()
    iface = nlfem.Interface(plane, "corrected")
    Ki = nlfem.assemble(basis, model, interface=iface)
    A = corrected_form(basis, model, "corrected", K=Ki, interface=iface)

    def res(B):
        return np.abs((B @ uI - F)[free]).max() / np.abs(B @ uI).max()

    assert res(A) <= 1e-10
    assert res(Ki) >= 1e-3                 # the interface model alone misses the free faces
    uh, _ = solve(A, F, D, uI, method="direct", symmetric=False)
    assert rel_l2(basis, uh, uI) <= 1e-8


def test_region_splice_composition(bars):
    """Corrected rows on a spliced matrix (local beyond x = 0.5): the local rows stay local
    and the patch test holds on every free row."""
    from nlfem.coupling.splice import plan

    basis, model, F, D, uI, _ = bars[6, "structured"]
    region = lambda x: x[0] < 0.5                      # noqa: E731
    Kspl = nlfem.assemble(basis, model, region=region)
    rows = plan(basis, model, region).nonlocal_rows
    A = corrected_form(basis, model, "corrected", K=Kspl, rows=rows)
    local = np.setdiff1d(np.arange(basis.N // 3), rows)
    lr = (3 * local[:, None] + np.arange(3)).ravel()
    assert abs(A[lr] - Kspl[lr]).max() == 0.0
    err, res = bar_error(A, F, D, uI, basis)
    assert err <= 1e-8 and res <= 1e-10


# --------------------------------------------------------------------------- bad input
def test_unknown_surface_name():
    mesh = box((1.0, 1.0, 1.0), 0.5)
    basis = vbasis(mesh)
    with pytest.raises(ValueError, match=r"unknown surface model 'bogus'; allowed: none, "
                                         r".*corrected.*symmetric") as exc:
        nlfem.assemble(basis, nlfem.LPS(0.5, 1.0, 1.0), surface="bogus")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kw, match", [
    (dict(degree=4), "degree must be 1, 2 or 3"),
    (dict(radius=0.0), "radius must be a positive"),
    (dict(weights="mirror"), "weights must be 'plain', 'shear' or 'full'"),
    (dict(facets=[]), "empty"),
    (dict(facets=["a"]), "facet indices"),
    (dict(width=-1.0), "positive length"),
])
def test_surface_options_validated(kw, match):
    with pytest.raises(ValueError, match=match):
        Surface("corrected", **kw)


def test_bad_surface_use(cube4):
    basis, model, K, _ = cube4
    with pytest.raises(ValueError, match="has no width"):
        symmetric_form(basis, model, Surface("symmetric", width=0.1), K=K)
    with pytest.raises(ValueError, match="plain model"):
        symmetric_form(basis, model, Surface("symmetric", weights="plain"), K=K)
    inner = np.flatnonzero(basis.mesh.f2t[1] >= 0)[:3]
    with pytest.raises(ValueError, match="boundary facets"):
        corrected_form(basis, model, Surface("corrected", facets=inner), K=K)
    with pytest.raises(ValueError, match="ray quadrature"):
        mirrored_matrix(basis, model, Quadrature(strategy="indicator"))
    with pytest.raises(ValueError, match="antipodally symmetric"):
        antipodes(np.eye(3))
