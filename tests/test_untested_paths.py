"""Paths that no test exercised before issue 29 §4.

* ``Surface(facets=...)`` with some boundary faces not free;
* ``weights="shear"`` with the corrected surface model;
* the symmetric surface model composed with the corrected interface model;
* a scene with an unknown ``model.surface``;
* tractions and pressures on faces that are not axis-aligned.

Truths: the plain LPS rows (rows a model must not touch), the models' definitions built
from their parts, the affine patch test with its consistent traction load, scikit-fem's
local elasticity (the consistent load of a constant stress on every face of a rotated
cube), and closed-form resultants.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.mesh import mesh_data
from nlfem.core.options import Surface
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.loads import pressure_load, traction_load
from nlfem.solve import solve
from nlfem.surface.band import surface_distance
from nlfem.surface.corrected import corrected_form
from nlfem.surface.symmetric import symmetric_form

from mutations import rows_of

LAM, MU = nlfem.lame_from_young(1.0, 0.3)


def _cube(n=8):
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, n + 1)] * 3)
    return skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))


@pytest.fixture(scope="module")
def cube8():
    basis = _cube()
    model = nlfem.LPS(1.0 / 8, LAM, MU)
    return basis, model, nlfem.assemble(basis, model), local_stiffness(basis, LAM, MU)


def _row_change(A, K):
    """max |A − K| per scalar dof (over its three rows), relative to max |K|."""
    d = abs(sp.csr_matrix(A) - K).max(axis=1).toarray().ravel().reshape(-1, 3).max(axis=1)
    return d / abs(K).max()


# ----------------------------------------------------------------- Surface(facets=...)
@pytest.mark.parametrize("variant", ["corrected", "symmetric"])
def test_only_the_free_facets_act(cube8, variant):
    """facets = the top face z = 1 only (the other five faces are not free): the rows that
    change are those within the band of the top face, every row within 2δ of it changes,
    and the rows near the other faces (balls truncated there, as in the plain model) keep
    their plain LPS rows exactly."""
    basis, model, K, KL = cube8
    mesh = basis.mesh
    bf = mesh.boundary_facets()
    top = bf[np.all(np.abs(mesh.p[2, mesh.facets[:, bf]] - 1.0) < 1e-12, axis=0)]
    assert 0 < top.size < bf.size
    surf = Surface(variant, facets=top)
    form = corrected_form if variant == "corrected" else symmetric_form
    kw = dict(K_local=KL) if variant == "corrected" else {}
    A = form(basis, model, surf, K=K, **kw)
    d_top = 1.0 - basis.doflocs[2, ::3]
    np.testing.assert_allclose(surface_distance(basis, top), d_top, atol=1e-12)
    band = 2 * model.horizon + mesh_data(mesh).h
    change = _row_change(A, K)
    assert change[d_top >= band].max() <= 1e-14
    assert change[d_top < 2 * model.horizon].min() >= 1e-6
    if variant == "corrected":
        _, info = corrected_form(basis, model, surf, K=K, K_local=KL, parts=True)
        assert np.array_equal(info["nodes"], np.flatnonzero(d_top < band))
    # the same through assemble(surface=Surface(..., facets=))
    B = nlfem.assemble(basis, model, surface=surf)
    assert abs(B - A).max() <= 1e-12 * abs(K).max()


def _bar(n=4):
    """Uniaxial tension of [0, 1] × [0, ½]² with a layer x ∈ [−2δ, 0), δ = 2h: basis, model,
    the traction load on xmax, the layer dofs, the interpolated exact solution."""
    h = 1.0 / n
    delta = 2 * h
    mesh = skfem.MeshTet.init_tensor(np.arange(-2 * delta, 1.0 + 1e-9, h),
                                     *[np.linspace(0, 0.5, int(round(0.5 / h)) + 1)] * 2)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    F = traction_load(basis, "xmax", [1.0, 0.0, 0.0])
    D = np.flatnonzero(basis.doflocs[0] < -1e-9 * h)
    G = np.diag([1.0, -0.3, -0.3])
    uI = interpolate(basis, lambda x: np.einsum("ij,j...->i...", G, x))
    return basis, nlfem.LPS(delta, LAM, MU), F, D, uI


def _patch(A, basis, F, D, uI):
    u, _ = solve(A, F, D, uI, method="direct", symmetric=False)
    free = np.setdiff1d(np.arange(basis.N), D)
    err = np.linalg.norm(u - uI) / np.linalg.norm(uI)
    return err, np.abs((A @ uI - F)[free]).max() / np.abs(F).max()


def test_patch_test_with_the_layer_end_face_not_free():
    """The bar's free faces listed (lateral faces and the loaded end; the far face of the
    constraint layer left out): the corrected model still reproduces uniaxial tension."""
    basis, model, F, D, uI = _bar()
    mesh = basis.mesh
    bf = mesh.boundary_facets()
    x0 = mesh.p[0].min()
    free = bf[~np.all(np.abs(mesh.p[0, mesh.facets[:, bf]] - x0) < 1e-12, axis=0)]
    assert free.size < bf.size
    A = nlfem.assemble(basis, model, surface=Surface("corrected", facets=free))
    err, res = _patch(A, basis, F, D, uI)
    assert err <= 1e-8 and res <= 1e-10


# ----------------------------------------------------------------- weights="shear"
def test_corrected_model_with_shear_weights(cube8):
    """weights='shear': the formula on K_s = the symmetric model with shear weights (the
    dilatation truncated), which differs from the 'full' one; for λ = μ (no dilatation form)
    'shear' and 'full' are the same and K_s's energy is exact for affine fields, for λ ≠ μ
    it is not; the bar's patch test holds with 'shear'."""
    basis, model, K, KL = cube8
    A = corrected_form(basis, model, Surface("corrected", weights="shear"), K=K, K_local=KL)
    Ks = symmetric_form(basis, model, Surface("symmetric", weights="shear"), K=K)
    ref = corrected_form(basis, model, Surface("corrected", weights="plain"), K=Ks, K_local=KL)
    scale = abs(K).max()
    assert abs(A - ref).max() <= 1e-12 * scale
    full = corrected_form(basis, model, "corrected", K=K, K_local=KL)
    assert abs(A - full).max() >= 1e-4 * scale
    rng = np.random.default_rng(2)
    us = [interpolate(basis, lambda x, G=rng.normal(size=(3, 3)): np.einsum("ij,j...->i...", G, x))
          for _ in range(2)]
    dev = max(abs(u @ Ks @ u / (u @ KL @ u) - 1) for u in us)
    assert dev >= 1e-3                                # λ ≠ μ: the truncated dilatation
    m1 = nlfem.LPS(model.horizon, MU, MU)
    K1, KL1 = nlfem.assemble(basis, m1), local_stiffness(basis, MU, MU)
    S1 = symmetric_form(basis, m1, Surface("symmetric", weights="shear"), K=K1)
    assert abs(S1 - symmetric_form(basis, m1, "symmetric", K=K1)).max() <= 1e-12 * abs(K1).max()
    assert max(abs(u @ S1 @ u / (u @ KL1 @ u) - 1) for u in us) <= 1e-12
    basis, model, F, D, uI = _bar()
    err, res = _patch(nlfem.assemble(basis, model, surface=Surface("corrected", weights="shear")),
                      basis, F, D, uI)
    assert err <= 1e-8 and res <= 1e-10


# ----------------------------------------------------------------- symmetric + corrected Γ
def _bimaterial_bar():
    """[−0.7, 0.7] × [0, 0.6]², h = 0.1, Γ: x = 0, contrast 10, free faces, δ = h."""
    from nlfem.interface import side_materials

    mesh = skfem.MeshTet.init_tensor(np.linspace(-0.7, 0.7, 15), *[np.linspace(0, 0.6, 7)] * 2)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lm, mm = nlfem.lame_from_young(2 * 1.45, 0.45)
    lp, mp = nlfem.lame_from_young(2 * 1.2 * 10, 0.2)
    lam, mu = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    return basis, plane, nlfem.LPS(0.1, lam, mu), (lp, mp, lm, mm)


def test_symmetric_surface_with_the_corrected_interface():
    """The corrected interface rows (|d| < 2δ + h) are the interface model's rows built on the
    mirrored rows K_s (one ray pass: every row takes the surface model's weights, then the
    interface model rebuilds its rows from them), every other row is the symmetric surface
    model's row of the plain matrix; rigid motions in the
    kernel; the exact piecewise-linear bimaterial solution (with its traction on the free
    lateral faces) satisfies the interface rows to round-off, not the symmetric rows (the
    symmetric model does not pass the patch test, docs/surfaces.md)."""
    from nlfem.interface.corrected import corrected_nodes
    from nlfem.pointwise.elasticity import bimaterial_gradient

    basis, plane, model, mats = _bimaterial_bar()
    from nlfem.interface.corrected import corrected_matrix

    iface = nlfem.Interface(plane, "corrected")
    A = nlfem.assemble(basis, model, interface=iface, surface="symmetric")
    K = nlfem.assemble(basis, model)
    Ki = (K + corrected_matrix(basis, model, plane, K=K)).tocsr()   # = assemble(interface=)
    Ks = symmetric_form(basis, model, "symmetric", K=K)             # = assemble(surface=)
    Kis = (Ks + corrected_matrix(basis, model, plane, K=Ks)).tocsr()  # the interface on K_s
    scale = abs(Ki).max()
    g = corrected_nodes(basis.mesh, plane, model.horizon)
    other = np.setdiff1d(np.arange(basis.N // 3), g)
    assert g.size and other.size
    assert abs(A[rows_of(g)] - Kis[rows_of(g)]).max() <= 1e-12 * scale
    assert abs(A[rows_of(g)] - Ki[rows_of(g)]).max() >= 1e-3 * scale   # not on the plain rows
    assert abs(A[rows_of(other)] - Ks[rows_of(other)]).max() <= 1e-12 * scale
    assert abs(A - Ki).max() >= 1e-3 * scale and abs(A - Ks).max() >= 1e-3 * scale
    assert np.abs(A @ rigid_modes(basis)).max() <= 1e-12 * scale
    Am = np.array([[0.3, -0.2, 0.1], [0.05, 0.4, -0.3], [0.2, 0.1, -0.15]])
    Ap = bimaterial_gradient(Am, plane.n, *mats)
    uI = interpolate(basis, lambda x: np.where(x[0] >= 0, np.einsum("ij,j...->i...", Ap, x),
                                               np.einsum("ij,j...->i...", Am, x)))
    Sp_, Sm_ = (l * np.trace(G) * np.eye(3) + m * (G + G.T) for G, l, m in
                ((Ap, mats[0], mats[1]), (Am, mats[2], mats[3])))
    F = np.zeros(basis.N)
    for name, n in (("ymin", (0, -1, 0)), ("ymax", (0, 1, 0)), ("zmin", (0, 0, -1)),
                    ("zmax", (0, 0, 1))):
        tp, tm = Sp_ @ np.array(n, float), Sm_ @ np.array(n, float)
        F += traction_load(basis, name, lambda x, tp=tp, tm=tm: np.where(
            x[0:1] >= 0, tp.reshape((3,) + (1,) * (x.ndim - 1)),
            tm.reshape((3,) + (1,) * (x.ndim - 1))) + 0 * x)
    r = A @ uI - F
    assert np.abs(r[rows_of(g)]).max() <= 1e-10 * np.abs(A @ uI).max()
    assert np.abs(r[rows_of(other)]).max() >= 1e-4 * np.abs(A @ uI).max()   # symmetric: not exact


# ----------------------------------------------------------------- scenes
@pytest.mark.parametrize("value, match", [("bogus", r"model\.surface: unknown value 'bogus'; "
                                                    r"allowed: none, corrected, symmetric"),
                                          (3, r"model\.surface")])
def test_scene_with_an_unknown_surface_model_is_one_line(tmp_path, capsys, value, match):
    import re

    from nlfem.app import cli
    from nlfem.app.scene import SceneError, parse_scene

    scene = {"mesh": {"generator": "box", "n": 2}, "materials": {"all": {"E": 1.0, "nu": 0.25}},
             "horizon": {"delta_over_h": 1.0}, "load": {"solution": "cubic"},
             "model": {"surface": value}}
    with pytest.raises(SceneError, match=match) as err:
        parse_scene(scene)
    assert "\n" not in str(err.value)
    toml = tmp_path / "s.toml"
    toml.write_text('[mesh]\ngenerator = "box"\nn = 2\n[materials.all]\nE = 1.0\nnu = 0.25\n'
                    '[horizon]\ndelta_over_h = 1.0\n[load]\nsolution = "cubic"\n[model]\n'
                    f'surface = {value!r}\n'.replace("'", '"'))
    capsys.readouterr()
    rc = cli.main(["run", str(toml), "-o", str(tmp_path / "out"), "-q"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(lines) == 1 and lines[0].startswith("nlfem: error: ")
    assert re.search(match, lines[0])
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------- oblique faces
def _rotation():
    a, b, c = 0.4, -0.7, 1.1
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return Rz @ Ry @ Rx


@pytest.mark.parametrize("degree", [1, 2])
def test_tractions_and_pressures_on_faces_that_are_not_axis_aligned(degree):
    """A cube rotated so that no face is axis-aligned, faces selected by callables: the
    traction σ n of a constant stress on every face is the consistent load ∫ σ:ε(φ_i) of
    scikit-fem's elasticity on every row; a pressure is the traction −p n; a face's
    resultant is t × area."""
    R = _rotation()
    m0 = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    mesh = skfem.MeshTet(R @ m0.p, m0.t)
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    basis = skfem.Basis(mesh, skfem.ElementVector(E))
    G = np.array([[0.3, -0.2, 0.1], [0.05, 0.4, -0.3], [0.2, 0.1, -0.15]])
    eps = 0.5 * (G + G.T)
    sigma = LAM * np.trace(eps) * np.eye(3) + 2 * MU * eps

    def face(axis, side):
        def sel(x):
            q = R.T @ x
            return np.abs(q[axis] - side) < 1e-9
        return sel

    F = np.zeros(basis.N)
    for axis in range(3):
        for side in (0.0, 1.0):
            n = R[:, axis] * (1.0 if side else -1.0)            # outward normal
            assert np.abs(n).min() > 0.05                        # not axis-aligned
            f = traction_load(basis, face(axis, side), sigma @ n)
            F += f
            p = 0.7 + axis
            fp = pressure_load(basis, face(axis, side), p)
            np.testing.assert_allclose(fp, traction_load(basis, face(axis, side), -p * n),
                                       atol=1e-14)
            comp = np.arange(basis.N) % 3
            resultant = np.array([f[comp == k].sum() for k in range(3)])
            np.testing.assert_allclose(resultant, sigma @ n, atol=1e-13)   # face area 1
    uI = interpolate(basis, lambda x: np.einsum("ij,j...->i...", G, x))
    KL = local_stiffness(basis, LAM, MU)
    r = KL @ uI
    assert np.abs(F - r).max() <= 1e-12 * np.abs(r).max()
