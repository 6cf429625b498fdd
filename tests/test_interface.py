"""The paper's interface model (variant "alali-gunzburger") against independent truths."""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
from nlfem.core.quadrature import Quadrature
from nlfem.interface import (band_dofs, check_interface, interface_load, interface_matrix,
                             resolve_halfwidth, side_materials)
from nlfem.core.geometry import boundary_distance
from nlfem.fe import interpolate
from nlfem.loads import layer_dofs
from nlfem.manufactured import cubic_field
from nlfem.solve import solve

from core_helpers import box_mesh, vector_basis

N_X = np.array([1.0, 0.0, 0.0])


def closed_LGamma(u, x, lam, mu, n=N_X):
    """L_Γδ u = −μ/2 (Δu + 2∇div u) + ¼(λ−μ)∇div u + 5/4 μ (n·Δu) n (homogeneous, cubic u)."""
    Lap, GD = u.laplacian()(x), u.grad_div()(x)
    nn = n.reshape((3,) + (1,) * (x.ndim - 1))
    return -mu / 2 * (Lap + 2 * GD) + 0.25 * (lam - mu) * GD + 1.25 * mu * (Lap * nn).sum(0) * nn


def test_closed_form_matches_pointwise():
    """The closed forms of issue 4 equal nlfem.pointwise (quadrature to 1e-8) for a cubic."""
    from nlfem.pointwise import evaluate
    u = cubic_field(2)
    lam, mu, delta = 2.0, 1.0, 0.2
    x = np.array([[0.55], [0.4], [0.6]])
    pw = evaluate(u, x, nlfem.LPS(delta, lam, mu), interface=nlfem.Plane(N_X, (0.5, 0, 0)),
                  operators=("LGamma",), rtol=1e-8)["LGamma"]
    np.testing.assert_allclose(pw, closed_LGamma(u, x, lam, mu), rtol=1e-6, atol=1e-8)


def _cube(nb=4, layer=2):
    return box_mesh(nb, layer_cells=layer)          # body [0, 1]³, h = 1/nb


@pytest.mark.boundscheck
def test_plain_variant_is_core_and_interface_form_is_nonsymmetric():
    mesh = _cube()
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.25, 2.0, 1.0)
    plane = nlfem.Plane(N_X, (0.5, 0, 0))
    K0 = nlfem.assemble(basis, model)
    KG = interface_matrix(basis, model, plane)
    # two code paths: the variant hook inside assemble against the core form + the direct form
    KA = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "alali-gunzburger"))
    assert abs(KA - K0 - KG).max() < 1e-12 * abs(K0).max()
    assert abs(KA - K0).max() > 1e-3 * abs(K0).max()
    # "plain" adds nothing: its interface form is the zero matrix
    assert interface_matrix(basis, model, plane, variant="plain").nnz == 0
    assert abs(KG - KG.T).max() > 1e-3 * abs(KG).max()
    # affine fields: L_Γδ u = 0 wherever the 2δ-ball is inside the mesh
    A = np.array([[1.0, 2, 3], [4, 5, 6], [7, 8, 10]])
    r = KG @ interpolate(basis, lambda x: np.einsum("ij,j...->i...", A, x))
    inner = boundary_distance(mesh, basis.doflocs) > 2 * 0.25 + 0.25 * 1.01
    assert inner.sum() > 0 and np.abs(r[inner]).max() < 1e-12 * abs(KG).max()
    # the band is only where it should be: rows outside Γ_w ∪ (mesh) are zero
    rs = np.abs(KG).sum(axis=1).A.ravel()
    rows = np.flatnonzero(rs > 1e-12 * rs.max())        # round-off at |d| = w aside
    assert set(rows) <= set(band_dofs(basis, plane, 0.25))


@pytest.mark.slow
@pytest.mark.parametrize("order,tol", [(2, 0.12)])   # order 4: 0.033 (docs)
def test_P2_quadratic_weak_form_against_closed_form(order, tol):
    """K_Γ I u = −∫_{Γ_δ} L_Γδ u φ_i for quadratic u (P2 exact), up to the outer-rule error in y."""
    lam, mu, delta = 2.0, 1.0, 0.25
    u = cubic_field(3, degree=2)
    mesh = _cube()
    basis = vector_basis(mesh, 2)
    plane = nlfem.Plane(N_X, (0.5, 0, 0))
    K = interface_matrix(basis, nlfem.LPS(delta, lam, mu), plane,
                         quadrature=Quadrature(outer_order=order))
    r = K @ interpolate(basis, u)
    cG = closed_LGamma(u, np.zeros((3, 1)), lam, mu).ravel()     # constant for quadratics
    F = -interface_load(basis, lambda x: np.broadcast_to(cG.reshape(3, 1, 1), x.shape),
                        variant="plain", intorder=6)
    F = F - (-interface_load(basis, lambda x: np.broadcast_to(cG.reshape(3, 1, 1), x.shape),
                             plane, delta=delta, intorder=6))   # keep only ∫_{Γ_δ}
    band = np.zeros(basis.N, bool)
    band[band_dofs(basis, plane, delta)] = True
    # ∫_{Γ_δ} vanishes on the test functions whose support misses Γ_δ, and both sides agree there
    assert np.abs(F[~band]).max() < 1e-14 * np.abs(F).max()
    assert np.abs(r[~band]).max() < 1e-12 * np.abs(r).max()
    inner = boundary_distance(mesh, basis.doflocs) > 2 * delta + 0.25 * 1.01
    assert inner.sum() > 50 and (inner & band).sum() > 20
    err = np.abs(r[inner] - F[inner]).max() / np.abs(F[inner]).max()
    assert err < tol


@pytest.mark.slow
def test_bimaterial_weak_form_against_pointwise():
    """vᵀ K_Γ I u = −∫_{Γ_δ} L_Γδ u · v for a piecewise-linear u across Γ (P1 exact, conforming).

    L_Γδ u depends on d = x only; its profile comes from nlfem.pointwise at Gauss points
    in d, the cross-section integrals of v from probes.
    """
    from nlfem.core.materials import two_phase
    from nlfem.pointwise import evaluate
    delta, h = 0.25, 0.125
    gx = np.arange(-0.75, 0.75 + 1e-9, h)
    gy = np.arange(0.0, 1.25 + 1e-9, h)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    plane = nlfem.Plane(N_X, (0, 0, 0))
    lp, mp, lm, mm = 3.0, 4.0, 5.0, 1.0
    lam_e, mu_e = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    basis = vector_basis(mesh)
    Ap, Am = np.zeros((3, 3)), np.zeros((3, 3))
    Ap[:, 0] = (0.2, 0.1, 0.0)
    Am[:, 0] = (1.0, 0.5, 0.3)          # [∇u] = a ⊗ n with [div u] ≠ 0

    def u(x):
        return np.where(x[0:1] >= 0, np.einsum("ij,j...->i...", Ap, x),
                        np.einsum("ij,j...->i...", Am, x))

    K = interface_matrix(basis, nlfem.LPS(delta, lam_e, mu_e), plane,
                         quadrature=Quadrature(outer_order=4))
    r = K @ interpolate(basis, u)
    # test function: e_k times the P1 hat of the vertex column (y, z) = (0.625, 0.625)
    col = (np.abs(mesh.p[1] - 0.625) < 1e-9) & (np.abs(mesh.p[2] - 0.625) < 1e-9)
    g = np.flatnonzero(col)
    # profile of L_Γδ u across the band (Gauss points on each side of Γ)
    t, wt = np.polynomial.legendre.leggauss(6)
    s = np.concatenate([-delta / 2 * (t + 1), delta / 2 * (t + 1)])
    ws = np.concatenate([delta / 2 * wt, delta / 2 * wt])
    lam_c, mu_c = two_phase(plane, lp, mp, lm, mm)
    xs = np.stack([s, np.full_like(s, 0.625), np.full_like(s, 0.625)])
    prof = evaluate(u, xs, nlfem.LPS(delta, lam_c, mu_c), interface=plane,
                    operators=("LGamma",), rtol=1e-5)["LGamma"]
    # A(s) = ∫∫ v(s, y, z) dy dz with v the hat (midpoint rule on a fine grid, v is P1)
    m = 24
    yy = 0.5 + (np.arange(m) + 0.5) / m * 0.25
    Y, Z = np.meshgrid(yy, yy, indexing="ij")
    vscal = np.zeros(basis.N // 3)
    vscal[g] = 1.0
    sb = skfem.Basis(mesh, skfem.ElementTetP1())
    pts = np.stack([np.repeat(s, m * m), np.tile(Y.ravel(), s.size), np.tile(Z.ravel(), s.size)])
    pts[0] = np.clip(pts[0], -delta + 1e-12, delta - 1e-12)
    vals = (sb.probes(pts) @ vscal).reshape(s.size, m * m)
    A = vals.sum(axis=1) * (0.25 / m) ** 2
    ref = -(prof * (ws * A)).sum(axis=1)                  # (3,)
    got = np.array([r[3 * g + k].sum() for k in range(3)])
    assert np.abs(ref).max() > 0.01
    np.testing.assert_allclose(got, ref, atol=0.03 * np.abs(ref).max())


def test_consistency_solution_and_interface_condition():
    """Cubic u, homogeneous, b = −L* u: the AG solution is as accurate as plain LPS on b = −N u.

    Not a pin of the form's size or sign: ``e_ag < 1.5 e_0`` also holds with the form scaled
    by 0, 0.5 or −1 (0.97, 0.96, 1.44 × e_0, issue 29); tests/test_pin_interface.py pins it
    (rows against the pointwise operator, with a mutation twin)."""
    lam, mu, delta = 2.0, 1.0, 0.25
    u = cubic_field(1)
    plane = nlfem.Plane(N_X, (0.5, 0, 0))
    mesh = _cube()
    basis = vector_basis(mesh)
    model = nlfem.LPS(delta, lam, mu)
    K = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "alali-gunzburger"))

    def Nu(x):
        return mu * u.laplacian()(x) + (lam + mu) * u.grad_div()(x)

    def Lstar(x):
        return Nu(x) + np.where(plane.in_band(x, delta)[None], closed_LGamma(u, x, lam, mu), 0)

    D = layer_dofs(basis, 2 * delta)
    F = interface_load(basis, lambda x: -Lstar(x), variant="plain", intorder=6)
    uh, info = solve(K, F, D, interpolate(basis, u), method="direct", symmetric=False)
    assert info["residual"] < 1e-12
    from nlfem.norms import l2_error
    K0 = nlfem.assemble(basis, model)
    u0, _ = solve(K0, interface_load(basis, lambda x: -Nu(x), variant="plain", intorder=6), D,
                  interpolate(basis, u), method="direct")
    body = np.flatnonzero((mesh.p[:, mesh.t].mean(axis=1) > 0).all(0)
                          & (mesh.p[:, mesh.t].mean(axis=1) < 1).all(0))
    e_ag, e_0 = l2_error(basis, uh, u, body), l2_error(basis, u0, u, body)
    assert e_ag < 1.5 * e_0
    # interface condition L* u = 0 on Γ_δ: the load is not tested there
    Fi = interface_load(basis, lambda x: -Lstar(x), plane, delta=delta, intorder=6)
    inside = np.flatnonzero(np.abs(basis.doflocs[0] - 0.5) < 1e-9)   # supports ⊂ Γ_δ
    assert inside.size > 0 and np.abs(Fi[inside]).max() < 1e-14 * np.abs(F).max()
    assert np.abs(F[inside]).max() > 0


def test_bad_input():
    mesh = _cube(2, 1)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.3, 2.0, 1.0)
    with pytest.raises(ValueError, match="misses the mesh"):
        interface_matrix(basis, model, nlfem.Plane(N_X, (5.0, 0, 0)))
    with pytest.raises(ValueError, match="does not conform"):
        interface_matrix(basis, model, nlfem.Plane(N_X, (0.3, 0, 0)))
    with pytest.raises(ValueError, match="wider than the body"):
        interface_matrix(basis, model, nlfem.Plane(N_X, (0.5, 0, 0)), halfwidth=5.0)
    with pytest.raises(ValueError, match="unknown variant"):
        nlfem.assemble(basis, model, interface=nlfem.Interface(nlfem.Plane(N_X, (0.5, 0, 0)), "natural"))
    with pytest.raises(ValueError, match="needs an interface"):
        interface_matrix(basis, model, None)
    with pytest.raises(ValueError, match="half-width"):
        resolve_halfwidth(-1.0, 0.3)
    assert resolve_halfwidth("2delta", 0.3) == 0.6
    with pytest.raises(ValueError, match="ambiguous|conform"):
        side_materials(mesh, nlfem.Plane((1, 1, 0), (0.4, 0.4, 0)), (1, 1), (2, 2))
    with pytest.raises(ValueError):
        check_interface(mesh, object())


def test_scene_pipeline_runs_the_interface_variant_on_gmsh_subdomains(tmp_path):
    """model.variant = "alali-gunzburger" on a two-subdomain Gmsh mesh: solved to round-off."""
    import copy
    import sys
    from pathlib import Path

    pytest.importorskip("gmsh")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    from step5_sphere import RADIUS, SCENE

    from nlfem.app import meshes
    from nlfem.app.io import read_mesh
    from nlfem.app.scene import parse_scene
    from nlfem.app.study import run

    msh = tmp_path / "inclusion.msh"
    meshes.sphere_inclusion(h=0.25, radius=RADIUS, msh_file=msh)
    mesh = read_mesh(msh)
    out = {}
    for variant in ("plain", "alali-gunzburger"):
        sc = copy.deepcopy(SCENE)
        sc["model"] = {"variant": variant}
        res = run(parse_scene(sc, base_dir=tmp_path), progress=False, write=False, mesh=mesh)
        assert res.summary["solver"]["nonlocal"]["residual"] < 1e-10
        out[variant] = res.u_nonlocal
    diff = np.abs(out["plain"] - out["alali-gunzburger"]).max()
    assert diff > 1e-6 * np.abs(out["plain"]).max()


def test_one_closest_point_routine_is_exact_against_brute_force():
    """TriangleSet (KD-tree shortlist + verification) equals the minimum over all triangles."""
    from nlfem.core.geometry import TriangleSet, distance_to_facets, point_triangle_distance
    mesh = box_mesh(3, jitter=0.2)
    bf = mesh.boundary_facets()
    tri = np.transpose(mesh.p[:, mesh.facets[:, bf]], (2, 1, 0))
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.5, 1.5, size=(200, 3))
    brute = np.min([point_triangle_distance(x, *(np.repeat(tri[f:f + 1, k], 200, axis=0)
                                                 for k in range(3)))
                    for f in range(tri.shape[0])], axis=0)
    assert np.allclose(TriangleSet(tri).distance(x), brute, rtol=0, atol=1e-14)
    assert np.allclose(boundary_distance(mesh, x.T), brute, rtol=0, atol=1e-14)
    d = distance_to_facets(x.T, mesh, bf, cutoff=0.2)
    near = brute <= 0.2
    assert np.allclose(d[near], brute[near], atol=1e-14) and np.all(np.isinf(d[~near]))


def test_one_band_definition():
    """app.meshes.interface_band (from material ids) = interface.forms.band_elements."""
    from nlfem.app import meshes
    from nlfem.interface import band_elements
    from nlfem.interface.geometry import FacetInterface
    m = meshes.box_interface(4, size=(2, 1, 1), position=1.0)
    mid = meshes.subdomain_ids(m, ["minus", "plus"])
    plane = nlfem.Plane(N_X, (1.0, 0, 0))
    for w in (0.2, 0.3, 0.6):
        band = meshes.interface_band(m, mid, w)
        assert np.array_equal(np.flatnonzero(band), band_elements(m, plane, w))
        assert np.array_equal(np.flatnonzero(band), band_elements(m, FacetInterface(m), w))
        # an element meets Γ_w iff one of its vertices is closer than w to x = 1
        assert np.array_equal(band, np.abs(m.p[0, m.t] - 1.0).min(axis=0) < w)
