"""The corrected interface model ``variant="corrected"`` (nlfem.interface.corrected).

Truths: exact piecewise-linear bimaterial solutions (``bimaterial_gradient``: continuous
u, [σ]n = 0), a kinked field with [σ]n ≠ 0, and the closed-form traction jump.
"""
import numpy as np
import pytest
import scipy.sparse.linalg as spla
import skfem

import nlfem
from nlfem.core.materials import two_phase
from nlfem.interface import side_materials
from nlfem.interface.corrected import (KAPPA, check_band, corrected_matrix,
                                       traction_jump_matrix)
from nlfem.fe import interpolate
from nlfem.loads import layer_dofs
from nlfem.pointwise import evaluate
from nlfem.pointwise.elasticity import bimaterial_gradient
from nlfem.solve import solve


def lame(E, nu):
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def pl_field(plane, Am, Ap):
    def u(y):
        y2 = y.reshape(3, -1)
        d = plane.signed_distance(y2)
        return np.where(d >= 0, Ap @ y2, Am @ y2).reshape(y.shape)
    return u


GRADS = {"tension": np.diag([1.0, 0.0, 0.0]),
         "shear": np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
         "generic": np.array([[0.3, -0.2, 0.1], [0.05, 0.4, -0.3], [0.2, 0.1, -0.15]])}


# --------------------------------------------------------------------------- weak form
DELTA, H = 0.15, 0.1


def bar(contrast, nu_minus=0.45):
    gx = np.linspace(-0.6, 0.6, 13)
    gy = np.linspace(0.0, 1.0, 11)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lm, mm = lame(2 * (1 + nu_minus), nu_minus)
    lp, mp = lame(2 * (1 + 0.2) * contrast, 0.2)
    lam, mu = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    model = nlfem.LPS(DELTA, lam, mu)
    return basis, plane, model, (lp, mp, lm, mm)


@pytest.fixture(scope="module", params=[2, 10, 100])
def bar_system(request):
    basis, plane, model, mats = bar(request.param)
    K = nlfem.assemble(basis, model)
    M = corrected_matrix(basis, model, plane, K=K)
    D = layer_dofs(basis, 2 * DELTA)
    return dict(basis=basis, plane=plane, model=model, mats=mats, K=K, Kc=(K + M).tocsr(), D=D,
                contrast=request.param)


def _residual(K, uI, D):
    free = np.setdiff1d(np.arange(K.shape[0]), D)
    r = K @ uI
    return np.linalg.norm(r[free]) / np.linalg.norm(r[D])


@pytest.mark.parametrize("field", sorted(GRADS))
def test_weak_form_patch_test_exact(bar_system, field):
    """I u of every piecewise-linear bimaterial solution satisfies the corrected rows to round-off.

    What this checks: the kinked fits and local FE, not the nonlocal operator: a replaced row
    ``K[i] − (K − K_loc)[i] P`` returns ``K_loc[i] u`` on every kinked affine field whatever
    ``K`` is (issue 29: it passes with K = 0, ≤ 4.5e-15).  The nonlocal part is pinned in
    tests/test_pin_interface.py (rows outside the band, replaced rows = their definition)."""
    S = bar_system
    n = S["plane"].n
    Am = GRADS[field]
    Ap = bimaterial_gradient(Am, n, *S["mats"])
    uI = interpolate(S["basis"], pl_field(S["plane"], Am, Ap))
    res_c = _residual(S["Kc"], uI, S["D"])
    res_p = _residual(S["K"], uI, S["D"])
    assert res_c <= 1e-10
    assert res_p >= 1e-3                     # plain LPS fails the interface patch test


def test_published_variant_fails_patch_test():
    basis, plane, model, mats = bar(10)
    K = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "alali-gunzburger"))
    Ap = bimaterial_gradient(GRADS["tension"], plane.n, *mats)
    uI = interpolate(basis, pl_field(plane, GRADS["tension"], Ap))
    assert _residual(K, uI, layer_dofs(basis, 2 * DELTA)) >= 1e-3


def test_assemble_variant_equals_matrix_sum():
    """``assemble(interface=Interface(plane, "corrected"))`` = K + corrected_matrix (rows from a partial assembly)."""
    basis, plane, model, _ = bar(2)
    Kv = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "corrected"))
    K = nlfem.assemble(basis, model)
    diff = abs(Kv - K - corrected_matrix(basis, model, plane, K=K)).max()
    assert diff <= 1e-12 * abs(K).max()


def _dense_correction(basis, model, plane, K, KL, degree):
    """``M`` by its definition, dense: for each replaced vertex g, the fit ``P`` (point_fit
    over the vertices within R_g = fit_radius of x_g, found by brute force), the nodal
    values ``Π u = B P u_J`` of the fit at every vertex, and ``M[3g+k] = −(K − K_loc)[3g+k] Π``."""
    from nlfem.reconstruction import kinked_basis, fit_radius, point_fit
    p = basis.mesh.p
    d = plane.signed_distance(p)
    _, parts = corrected_matrix(basis, model, plane, K=K, K_local=KL, degree=degree, parts=True)
    A = (K - KL).toarray()
    M = np.zeros((basis.N, basis.N))
    nv = p.shape[1]
    for g in parts["nodes"]:
        R = float(fit_radius(d[g], model.horizon))
        J = np.flatnonzero(np.linalg.norm(p - p[:, [g]], axis=0) < R * (1 + 1e-12))
        P, deg, _ = point_fit(p[:, J] - p[:, [g]], np.maximum(d[J], 0), R, degree)
        B = kinked_basis(p - p[:, [g]], np.maximum(d, 0), R, degree).T     # (nv, nb)
        Pi = B @ P                                                      # vertex values ← u_J
        for k in range(3):
            for l in range(3):
                cols = 3 * np.arange(nv) + l
                M[3 * g + k, 3 * J + l] = -A[3 * g + k, cols] @ Pi
    return M


@pytest.mark.parametrize("degree", [1, 2])
def test_correction_equals_its_dense_definition(degree):
    """The moment and fill kernels give ``M`` of the definition (dense brute force), and
    ``corrected_system`` gives ``K + M`` and, with ``local_rows``, the splice of it."""
    import scipy.sparse as sp
    from nlfem.fe import local_stiffness
    from nlfem.interface.corrected import corrected_system
    basis, plane, model, _ = bar(10)
    K = nlfem.assemble(basis, model)
    KL = local_stiffness(basis, model.lam, model.mu)
    M = corrected_matrix(basis, model, plane, K=K, K_local=KL, degree=degree)
    ref = _dense_correction(basis, model, plane, K, KL, degree)
    scale = np.abs(ref).max()
    assert M.nnz > 0 and np.abs(M.toarray() - ref).max() <= 1e-12 * scale
    S = corrected_system(basis, model, plane, K, KL, degree=degree)
    assert abs(S - (K + M)).max() <= 1e-14 * scale
    local = np.zeros(basis.N, dtype=bool)
    local[basis.nodal_dofs[:, basis.mesh.p[0] > 0.2].ravel()] = True       # rows x ≤ 0.2 kept
    S2 = corrected_system(basis, model, plane, K, KL, degree=degree, local_rows=local)
    keep = sp.diags((~local).astype(float))
    spliced = keep @ (K + M) + sp.diags(local.astype(float)) @ KL
    assert abs(S2 - spliced).max() <= 1e-14 * scale
    assert S2.has_sorted_indices and np.all(np.diff(S2.indptr) >= 0)
    # K handed over (overwrite_k): written into K's own buffers, grown in place, the same
    # matrix; for an assembled K (prefix views after scipy's prune) and for a plain copy
    for Kin in (nlfem.assemble(basis, model), K.copy()):
        S3 = corrected_system(basis, model, plane, Kin, KL, degree=degree, overwrite_k=True)
        assert abs(S3 - S).max() == 0.0
    from nlfem.core.assembly import lps_matrix
    from nlfem.core.quadrature import Quadrature
    from nlfem.coupling.splice import row_mask
    rows = np.flatnonzero(basis.mesh.p[0] <= 0.2)
    mask = row_mask(basis, rows)
    Kr = lps_matrix(basis, model, Quadrature(), None, None, rows=rows)
    data_id = id(Kr.data.base if Kr.data.base is not None else Kr.data)
    S4 = corrected_system(basis, model, plane, Kr, KL, degree=degree, local_rows=~mask,
                          overwrite_k=True)
    owner = S4.data.base if S4.data.base is not None else S4.data
    assert id(owner) == data_id                       # K's buffer became the result's
    assert abs(S4 - S2).max() <= 1e-14 * scale


def test_solvability_direct_gmres_condition(bar_system):
    """Direct and GMRES solves recover I u; small condition estimate; no NaN (ν = 0.45)."""
    S = bar_system
    n = S["plane"].n
    Ap = bimaterial_gradient(GRADS["generic"], n, *S["mats"])
    uI = interpolate(S["basis"], pl_field(S["plane"], GRADS["generic"], Ap))
    F = np.zeros(S["basis"].N)
    uh, info = solve(S["Kc"], F, S["D"], uI, method="direct", symmetric=False)
    assert np.all(np.isfinite(uh))
    assert np.abs(uh - uI).max() <= 1e-9 * np.abs(uI).max()
    ug, infog = solve(S["Kc"], F, S["D"], uI, method="gmres", symmetric=False, tol=1e-12)
    assert np.abs(ug - uI).max() <= 1e-7 * np.abs(uI).max()
    free = np.setdiff1d(np.arange(S["basis"].N), S["D"])

    def cond1(K):
        A = K[free][:, free].tocsc()
        lu = spla.splu(A)
        inv = spla.LinearOperator(A.shape, matvec=lu.solve,
                                  rmatvec=lambda x: lu.solve(x, trans="T"))
        return spla.onenormest(A) * spla.onenormest(inv)

    # measured: 10.6 (contrast 2) and 365 (contrast 100), plain LPS 12.9 and 350
    cond, cond_plain = cond1(S["Kc"]), cond1(S["K"])
    assert np.isfinite(cond) and cond < 2.0 * cond_plain


# --------------------------------------------------------------------------- pointwise
PL = nlfem.Plane((1, 2, 2))
MATS = (0.5769, 0.3846, 2.7778, 4.1667)           # λ₊, μ₊, λ₋, μ₋ (docs/verification.md)
#: two depths per field, one inside Γ_δ and one in δ ≤ |d| < 2δ (benchmarks/verify_paper.py
#: scans η ∈ {0, 0.5, −0.75, 1.25, −1.5} for all three fields, docs/verification.md row 5c)
ETAS = {"tension": (0.0, 1.5), "shear": (-0.5, 1.25), "generic": (0.75, -1.5)}


def _points(etas, delta):
    off = np.array([0.01, 0.02, -0.03])
    off = off - PL.n * (PL.n @ off)
    return np.outer(PL.n, np.asarray(etas) * delta) + off[:, None]


@pytest.mark.parametrize("field", sorted(GRADS))
def test_pointwise_vanishes_on_exact_solutions(field):
    delta = 0.1
    model = nlfem.LPS(delta, *two_phase(PL, *MATS))
    Am = 0.1 * GRADS[field]
    u = pl_field(PL, Am, bimaterial_gradient(Am, PL.n, *MATS))
    x = _points(ETAS[field], delta)
    out = evaluate(u, x, model, PL, operators=("Lstar_corrected", "L"), rtol=1e-10)
    scale = delta * np.abs(out["L"]).max()        # δ|L u| over the band profile
    assert scale > 1e-3
    assert delta * np.abs(out["Lstar_corrected"]).max() <= 1e-8 * scale


def test_pointwise_kinked_field_gives_traction_jump():
    """δ L*_c u = κ [σ]n on Γ (and at depth 0.5δ) for a kinked field with [σ]n ≠ 0."""
    delta = 0.1
    lp, mp, lm, mm = MATS
    model = nlfem.LPS(delta, *two_phase(PL, *MATS))
    n = PL.n
    Am = 0.1 * GRADS["generic"]
    a = np.array([0.2, -0.1, 0.3])
    Ap = Am + np.outer(a, n)
    u = pl_field(PL, Am, Ap)
    sig = lambda G, l, m: l * np.trace(G) * n + m * (G + G.T) @ n  # noqa: E731
    jump = sig(Ap, lp, mp) - sig(Am, lm, mm)
    assert np.linalg.norm(jump) > 0.05
    out = evaluate(u, _points((0.0, 0.5), delta), model, PL, operators=("Lstar_corrected",),
                   rtol=1e-10)["Lstar_corrected"]
    for k in range(2):
        assert np.allclose(delta * out[:, k], KAPPA * jump, rtol=0, atol=1e-9 * np.abs(jump).max())


def test_pointwise_quadratic_homogeneous_equals_navier():
    """No interface jump, quadratic u: Π_x u = u (V₂), so L*_c u = N u exactly (= L u)."""
    from nlfem.pointwise.elasticity import navier

    lam, mu = 1.5, 1.0
    Q = np.random.default_rng(2).normal(size=(3, 3, 3))

    def u(y):
        return np.einsum("lab,a...,b...->l...", Q, y, y)

    x = _points((0.3,), 0.1)
    out = evaluate(u, x, nlfem.LPS(0.1, lam, mu), PL, operators=("Lstar_corrected",),
                   rtol=1e-10)["Lstar_corrected"]
    ref = navier(u, x, lam, mu)
    assert np.abs(out - ref).max() <= 1e-8 * np.abs(ref).max()


def test_traction_matrix_against_closed_form():
    rng = np.random.default_rng(3)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    G, a = rng.normal(size=(3, 3)), rng.normal(size=3)
    lp, mp, lm, mm = 1.3, 0.7, 2.1, 1.9
    R = 0.3
    c = np.zeros((3, 5))
    c[:, 1:4] = G * R
    c[:, 4] = a * R
    Gp = G + np.outer(a, n)
    ref = (lp * np.trace(Gp) * n + mp * (Gp + Gp.T) @ n) - (lm * np.trace(G) * n
                                                           + mm * (G + G.T) @ n)
    S = traction_jump_matrix(n, R, lp, mp, lm, mm, degree=1)
    assert np.allclose(S @ c.ravel(), ref, atol=1e-13)


# --------------------------------------------------------------------------- errors
def test_errors():
    basis, plane, model, _ = bar(2)
    with pytest.raises(ValueError, match="does not conform"):
        corrected_matrix(basis, model, nlfem.Plane((1.0, 0.0, 0.0), (0.05, 0.0, 0.0)),
                         K=nlfem.assemble(basis, model))
    with pytest.raises(ValueError, match="fixed band"):
        corrected_matrix(basis, model, plane, halfwidth="2delta")
    with pytest.raises(ValueError, match="needs an interface"):
        corrected_matrix(basis, model, None)
    with pytest.raises(ValueError, match="degree must be 1 or 2"):
        corrected_matrix(basis, model, plane, degree=3)
    p2 = skfem.Basis(basis.mesh, skfem.ElementVector(skfem.ElementTetP2()))
    with pytest.raises(ValueError, match="P1"):
        corrected_matrix(p2, model, plane)
    with pytest.raises(ValueError, match="unknown operator"):
        evaluate(lambda y: y, np.zeros((3, 1)), nlfem.LPS(0.1, 1.0, 1.0), PL,
                 operators=("Lstar_corected",))


def test_error_gamma_too_close_to_boundary():
    """One coarse cell beyond Γ: the fit balls of radius 2δ find no vertex on the + side."""
    import scipy.sparse as sp

    gx = np.append(np.linspace(-0.6, 0.0, 7), 0.5)
    gy = np.linspace(0.0, 1.0, 11)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    model = nlfem.LPS(0.15, *side_materials(mesh, plane, plus=(1.0, 1.0), minus=(2.0, 1.5)))
    Z = sp.csr_matrix((basis.N, basis.N))        # the fits are checked before the rows are used
    with pytest.raises(ValueError, match=r"Γ is too close to the mesh boundary.*must extend at "
                                         r"least 0.15 beyond Γ"):
        corrected_matrix(basis, model, plane, K=Z)


def test_quadratic_fit_falls_back_to_affine_with_one_layer():
    """One vertex layer beyond Γ: degree-1 fits there, the patch test stays exact."""
    import scipy.sparse as sp

    gx = np.linspace(-0.6, 0.1, 8)
    gy = np.linspace(0.0, 1.0, 11)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    model = nlfem.LPS(0.15, *side_materials(mesh, plane, plus=(1.0, 1.0), minus=(2.0, 1.5)))
    _, info = corrected_matrix(basis, model, plane, K=sp.csr_matrix((basis.N, basis.N)),
                               parts=True)
    assert set(np.unique(info["degrees"])) == {1}


def test_error_band_reaches_constraint_layer():
    gx = np.linspace(-1.2, 1.2, 25)
    gy = np.linspace(0.0, 1.0, 11)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    check_band(basis, plane, DELTA, layer_dofs(basis, 2 * DELTA))       # free plain rows remain
    # constrain the + phase beyond x = 0.35: the band (|d| < 2δ + h ≈ 0.47) reaches the layer
    near = np.flatnonzero(basis.doflocs[0] > 0.35)
    D = np.union1d(layer_dofs(basis, 2 * DELTA), near)
    with pytest.raises(ValueError, match="reaches the constraint layer on the \\+ side"):
        check_band(basis, plane, DELTA, D)


def test_curved_interface_defaults_degree_one_and_band_rows():
    """On a curved Γ the fits are kinked affine and only rows with |d| < 2δ are replaced."""
    from nlfem.interface.corrected import corrected_nodes, default_degree
    from nlfem.interface.geometry import Sphere

    mesh = skfem.MeshTet.init_tensor(*(np.linspace(-1, 1, 9),) * 3)
    sph, plane = Sphere((0.0, 0.0, 0.0), 0.5), nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert default_degree(sph) == 1 and default_degree(plane) == 2
    delta = 0.3
    d = np.abs(np.sqrt((mesh.p ** 2).sum(axis=0)) - 0.5)
    np.testing.assert_array_equal(corrected_nodes(mesh, sph, delta), np.flatnonzero(d < 2 * delta))
    from nlfem.core.mesh import mesh_data

    h = mesh_data(mesh).h
    np.testing.assert_array_equal(corrected_nodes(mesh, plane, delta),
                                  np.flatnonzero(np.abs(mesh.p[0]) < 2 * delta + h))


def test_curvature_radius_and_warning():
    """Sphere: its radius; facets of a Gmsh sphere: within 10 % of it; 2δ ≥ it warns."""
    import warnings

    from nlfem.interface.corrected import check_curvature
    from nlfem.interface.geometry import FacetInterface, Sphere

    assert nlfem.Plane((0.0, 0.0, 1.0)).curvature_radius() == np.inf
    assert Sphere((0.0, 0.0, 0.0), 0.3).curvature_radius() == 0.3
    meshes = pytest.importorskip("nlfem.app.meshes")
    pytest.importorskip("gmsh")
    mesh = meshes.sphere_inclusion(h=0.12, radius=0.3)
    rc = FacetInterface(mesh).curvature_radius()
    assert abs(rc - 0.3) < 0.03
    with pytest.warns(UserWarning, match="reaches the curvature radius"):
        check_curvature(FacetInterface(mesh), 0.16)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_curvature(FacetInterface(mesh), 0.14)
        check_curvature(nlfem.Plane((0.0, 0.0, 1.0)), 10.0)
