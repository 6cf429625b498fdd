"""Local–nonlocal coupling, ``nlfem.assemble(basis, model, region=R)`` (the splice method).

Truths: the full nonlocal matrix (its rows in the region must be reproduced
exactly by the partial assembly), scikit-fem's local elasticity (the other rows),
exact affine and cubic fields, and direct solves.
"""
import sys
import os

import numpy as np
import pytest

import nlfem
import nlfem.coupling as C
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field
from nlfem.solve import solve

sys.path.insert(0, os.path.dirname(__file__))
from core_helpers import box_mesh, vector_basis  # noqa: E402

G = np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.3], [0.2, 0.6, -0.1]])


def affine(x):
    c = np.array([0.1, 0.2, -0.3]).reshape((3,) + (1,) * (x.ndim - 1))
    return np.einsum("ij,j...->i...", G, x) + c


def rel(A, B):
    return abs(A - B).max() / abs(B).max()


@pytest.mark.parametrize("degree,material", [(1, "callable"), (1, "per-element"), (2, "callable")])
def test_region_rows_equal_full_nonlocal_rows(degree, material):
    """Rows of the region's dofs: partial nonlocal assembly == full assembly; other rows: local FE."""
    mesh = box_mesh(5 if degree == 1 else 4, jitter=0.2)
    basis = vector_basis(mesh, degree)
    if material == "callable":
        model = nlfem.LPS(0.2, lambda x: 1.5 + x[0], lambda x: 1.0 + 0.5 * x[1] * x[2])
    else:
        c = mesh.p[:, mesh.t].mean(axis=1)
        model = nlfem.LPS(0.2, 1.5 + c[0], 1.0 + (c[1] > 0.5))
    region = lambda x: ((x - 0.1) ** 2).sum(axis=0) < 0.2 ** 2  # noqa: E731 - a corner ball
    K = nlfem.assemble(basis, model)
    Kc = nlfem.assemble(basis, model, region=region)
    pl = C.plan(basis, model, region)
    rows = C.row_mask(basis, pl.nonlocal_rows)
    assert 0 < rows.sum() < basis.N
    assert pl.outer_elements.size < mesh.t.shape[1]          # less nonlocal work than full
    assert rel(Kc[rows], K[rows]) <= 1e-14
    KL = local_stiffness(basis, model.lam, model.mu)
    assert rel(Kc[~rows], KL[~rows]) <= 1e-14
    assert np.abs(Kc @ rigid_modes(basis)).max() <= 1e-12 * abs(Kc).max()
    assert abs(Kc - Kc.T).max() > 1e-6 * abs(Kc).max()        # the splice is not symmetric
    # a local stiffness the caller has already: the same matrix, and a wrong shape refused
    Kp = C.splice_matrix(basis, model, region, local=KL)
    assert abs(Kp - Kc).max() == 0.0
    with pytest.raises(ValueError, match="local must be the"):
        C.splice_matrix(basis, model, region, local=KL[:-3, :-3])


def test_region_covering_every_row_is_the_nonlocal_matrix():
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.4, 1.5, 1.0)
    Kc = nlfem.assemble(basis, model, region=np.ones(mesh.t.shape[1], bool))
    assert abs(Kc - nlfem.assemble(basis, model)).max() <= 1e-14 * abs(Kc).max()


REGIONS = {"ball": lambda x: ((x - 0.5) ** 2).sum(axis=0) < 0.2 ** 2,
           "slab": lambda x: np.abs(x[0] - 0.5) < 0.1,
           "corners": C.box_region([0.5, 0.5, 0.5], [1.2, 1.2, 1.2])}


def _structured(n, ratio, degree=1, jitter=0.0):
    h = 1.0 / n
    delta = ratio * h
    mesh = box_mesh(n, int(np.ceil(2 * delta / h - 1e-9)), jitter=jitter)
    basis = vector_basis(mesh, degree)
    return mesh, basis, delta, layer_dofs(basis, 2 * delta)


@pytest.mark.parametrize("name", list(REGIONS))
def test_affine_patch_test(name):
    """Homogeneous medium, structured mesh: the coupled solution is I u to round-off."""
    mesh, basis, delta, D = _structured(6, 1.0)
    model = nlfem.LPS(delta, 1.5, 1.0)
    Kc = nlfem.assemble(basis, model, region=REGIONS[name])
    x = interpolate(basis, affine)
    u, _ = solve(Kc, np.zeros(basis.N), D, x, symmetric=False)
    free = np.setdiff1d(np.arange(basis.N), D)
    rows = C.row_mask(basis, C.plan(basis, model, REGIONS[name]).nonlocal_rows)
    assert rows[free].any() and (~rows[free]).any()           # both models have free rows
    assert np.abs(u - x).max() <= 1e-12 * np.abs(x).max()


def test_affine_patch_test_p2():
    mesh, basis, delta, D = _structured(2, 1.0, degree=2)
    model = nlfem.LPS(delta, 1.5, 1.0)
    region = REGIONS["corners"]
    Kc = nlfem.assemble(basis, model, region=region)
    x = interpolate(basis, affine)
    u, _ = solve(Kc, np.zeros(basis.N), D, x, symmetric=False)
    assert np.abs(u - x).max() <= 1e-12 * np.abs(x).max()


def test_cubic_no_error_at_the_coupling_surface():
    """Jittered mesh, cubic u, b = −N u: near the coupling surface the coupled error stays at
    the level of the two models' own errors there (no O(1) ghost-force error)."""
    mesh, basis, delta, D = _structured(6, 1.0, jitter=0.2)
    model = nlfem.LPS(delta, 1.5, 1.0)
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(1.5, 1.0)(x))
    x = interpolate(basis, u)
    slab = lambda p: np.abs(p[0] - 0.5) < 0.1  # noqa: E731
    uc, _ = solve(nlfem.assemble(basis, model, region=slab), F, D, x, symmetric=False)
    un, _ = solve(nlfem.assemble(basis, model), F, D, x)
    ul, _ = solve(local_stiffness(basis, 1.5, 1.0), F, D, x)
    free = np.setdiff1d(np.arange(basis.N), D)
    s = np.abs(basis.doflocs[0] - 0.5) - 0.1                  # distance to the coupling surface
    band = np.intersect1d(free, np.flatnonzero(np.abs(s) < 2 * delta))
    assert band.size > 50
    e = {k: np.abs(v - x)[band].max() for k, v in (("c", uc), ("n", un), ("l", ul))}
    assert e["c"] <= 1.25 * max(e["n"], e["l"])
    ef = {k: np.abs(v - x)[free].max() for k, v in (("c", uc), ("n", un), ("l", ul))}
    assert ef["c"] <= 1.25 * max(ef["n"], ef["l"])


@pytest.mark.parametrize("method", ["direct", "gmres"])
def test_solvable_nearly_incompressible_high_contrast(method):
    """ν = 0.45, contrast 100 across a plane in the region: direct and GMRES agree."""
    mesh = box_mesh(5, jitter=0.1)
    basis = vector_basis(mesh)
    c = mesh.p[:, mesh.t].mean(axis=1)
    E = np.where(c[0] > 0.5, 100.0, 1.0)
    lam, mu = nlfem.lame_from_young(1.0, 0.45)
    model = nlfem.LPS(0.25, lam * E, mu * E)
    Kc = nlfem.assemble(basis, model, region=C.near(nlfem.Plane((1, 0, 0), (0.5, 0, 0)), 0.2))
    D = basis.get_dofs().all()
    F = body_force(basis, lambda x: np.stack([np.ones_like(x[0]), 0 * x[0], 0 * x[0]]))
    ud, infod = solve(Kc, F, D, method="direct", symmetric=False)
    u, info = solve(Kc, F, D, method=method, symmetric=False, basis=basis, tol=1e-10)
    assert info["residual"] < 1e-9
    assert np.abs(u - ud).max() <= 1e-6 * np.abs(ud).max()
    if method == "gmres":
        assert 0 < info["iterations"] < 2000


@pytest.mark.parametrize("variant", ["alali-gunzburger", "corrected"])
def test_interface_variant_inside_the_region(variant):
    """region + variant: rows of the region == rows of (LPS + interface form) on the whole
    mesh (the corrected variant builds the spliced matrix in one step, ``corrected_system``)."""
    mesh = box_mesh(8)
    basis = vector_basis(mesh)
    gamma = nlfem.Plane((1, 0, 0), (0.5, 0, 0))
    c = mesh.p[:, mesh.t].mean(axis=1)
    model = nlfem.LPS(0.125, np.where(c[0] > 0.5, 3.0, 1.5), np.where(c[0] > 0.5, 2.0, 1.0))
    opts = dict(interface=nlfem.Interface(gamma, variant))
    K = nlfem.assemble(basis, model, **opts)
    region = C.near(gamma, 0.25)
    Kc = nlfem.assemble(basis, model, region=region, **opts)
    rows = C.row_mask(basis, C.plan(basis, model, region).nonlocal_rows)
    assert (~rows).any()
    assert rel(Kc[rows], K[rows]) <= 1e-13
    KL = local_stiffness(basis, model.lam, model.mu)
    assert rel(Kc[~rows], KL[~rows]) <= 1e-14
    if variant == "corrected":
        return
    with pytest.raises(ValueError, match="must contain the interface band"):
        nlfem.assemble(basis, model, region=C.near(gamma, 0.1),
                       interface=nlfem.Interface(gamma, "alali-gunzburger", "2delta"))


def test_clear_errors():
    mesh = box_mesh(3)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.3, 1.5, 1.0)
    ne = mesh.t.shape[1]
    with pytest.raises(ValueError, match="region is empty: the element mask selects no element"):
        nlfem.assemble(basis, model, region=np.zeros(ne, bool))
    with pytest.raises(ValueError, match="region is empty: the element list"):
        nlfem.assemble(basis, model, region=np.array([], dtype=int))
    with pytest.raises(ValueError, match=r"region \(callable\) covers nothing of the mesh"):
        nlfem.assemble(basis, model, region=lambda x: x[0] > 5.0)
    with pytest.raises(ValueError, match=r"region \(box\) covers nothing of the mesh"):
        nlfem.assemble(basis, model, region=C.box_region([2, 2, 2], [3, 3, 3]))
    with pytest.raises(ValueError, match="covers nothing of the mesh: no element lies within r"):
        nlfem.assemble(basis, model, region=C.near(nlfem.Plane((1, 0, 0), (5, 0, 0)), 0.2))
    with pytest.raises(ValueError, match="the distance r must be a finite number > 0"):
        C.near(nlfem.Plane((1, 0, 0), (0.5, 0, 0)), 0.0)
    with pytest.raises(ValueError, match="box: needs lo < hi"):
        C.box_region([0, 0, 0], [1, 0, 1])
    with pytest.raises(ValueError, match=r"region mask must have one bool per element"):
        nlfem.assemble(basis, model, region=np.ones(ne + 1, bool))
    with pytest.raises(ValueError, match=r"region element indices must lie in"):
        nlfem.assemble(basis, model, region=[0, ne])
    with pytest.raises(ValueError, match="region= and elements= cannot be combined"):
        nlfem.assemble(basis, model, region=[0], elements=[0])
    # a free nonlocal row whose horizon crosses a boundary prescribed only on the surface
    D = basis.get_dofs().all()
    with pytest.raises(ValueError, match="free nonlocal rows have horizons .* reach past the "
                                         "prescribed boundary"):
        nlfem.assemble(basis, model, region=C.Region(lambda x: x[0] < 0.5, constrained=D))
    # a region a horizon away from the prescribed boundary is fine
    mesh5 = box_mesh(5)
    b5 = vector_basis(mesh5)
    m5 = nlfem.LPS(0.2, 1.5, 1.0)
    K = nlfem.assemble(b5, m5, region=C.Region(lambda x: ((x - 0.5) ** 2).sum(0) < 0.01,
                                              constrained=b5.get_dofs().all()))
    assert K.shape == (b5.N, b5.N)


# ------------------------------------------------------------------ scenes, study, info
def _bar_scene(region):
    from nlfem.app.scene import parse_scene

    return parse_scene({
        "mesh": {"generator": "box_interface", "n": 2, "size": [4.0, 0.5, 0.5], "axis": "x",
                 "position": 2.0, "names": ["soft", "stiff"]},
        "materials": {"soft": {"E": 1.0, "nu": 0.3}, "stiff": {"E": 4.0, "nu": 0.3}},
        "horizon": {"delta_over_h": 1.5},
        "model": {"region": region},
        "constraints": {"layer": 2.0, "where": ["xmin", "xmax"],
                        "value": {"xmin": [0.0, 0.0, 0.0], "xmax": [0.04, 0.0, 0.0]}},
    })


@pytest.mark.parametrize("region", [{"near_interface": "2delta"}, {"subdomains": ["stiff"]},
                                    {"box": [1.0, -1.0, -1.0, 3.0, 1.0, 1.0]}])
def test_scene_region_runs_and_marks_the_region(region):
    from nlfem.app.study import result_fields, run

    scene = _bar_scene(region)
    res = run(scene, progress=False, write=False)
    mask = res.nonlocal_region
    assert mask is not None and 0 < mask.sum() < mask.size
    c = res.mesh.p[0, res.mesh.t].mean(axis=0)
    if "subdomains" in region:
        assert np.all(c[mask] > 2.0) and np.all(c[~mask] < 2.0)
    elif "box" in region:
        assert np.all((c[mask] >= 1.0) & (c[mask] <= 3.0))
    else:
        assert np.all(np.abs(c[mask] - 2.0) < 2 * res.delta + res.h)
    cpl = res.summary["coupling"]
    assert np.isclose(cpl["nonlocal_share"], mask.mean())
    assert cpl["nonlocal_share"] < cpl["assembled_share"] <= 1.0
    assert res.summary["solver"]["nonlocal"]["residual"] < 1e-8
    _, cdata = result_fields(res)
    assert np.array_equal(cdata["nonlocal_region"], mask.astype(np.int32))


@pytest.mark.parametrize("region,msg", [
    ({"near_interface": -1.0}, "model.region.near_interface"),
    ({"near_interface": "xdelta"}, "model.region.near_interface"),
    ({"subdomains": []}, "model.region.subdomains"),
    ({"box": [0, 0, 0, 1, 1]}, "model.region.box"),
    ({"box": [1, 0, 0, 0, 1, 1]}, "empty box"),
    ({"sphere": 1}, "expected a table with one key"),
])
def test_scene_region_errors(region, msg):
    from nlfem.app.scene import SceneError

    with pytest.raises(SceneError, match=msg):
        _bar_scene(region)


def test_scene_region_unknown_subdomain():
    from nlfem.app.scene import SceneError
    from nlfem.app.study import run

    with pytest.raises(SceneError, match="unknown subdomain"):
        run(_bar_scene({"subdomains": ["steel"]}), progress=False, write=False)


def test_info_reports_the_nonlocal_share(capsys, tmp_path):
    import json

    from nlfem.app.cli import main

    toml = os.path.join(os.path.dirname(__file__), "..", "examples", "step7_coupling.toml")
    assert main(["info", toml, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    c = info["coupling"]
    assert c["region"] == {"near_interface": "2delta"}
    assert 0 < c["nonlocal_share"] < c["assembled_share"] < 1
    assert main(["info", toml]) == 0
    assert "predicted nonlocal assembly cost:" in capsys.readouterr().out


def test_tutorial_step7(tmp_path):
    """examples/step7_coupling.py at n = 2: the region, the shares and the figure."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
    import step7_coupling

    out = step7_coupling.main(n=2, figure=tmp_path / "bar.png", verbose=False)
    res = out["coupled"]
    assert 0 < out["share"] < out["assembled_share"] <= 1
    c = res.mesh.p[0, res.mesh.t].mean(axis=0)
    assert np.all(np.abs(c[res.nonlocal_region] - 2.0) < 2 * res.delta + res.h)
    # the coupled solution lies between local FE and fully nonlocal (in L² distance)
    assert 0 < out["rel_to_full"] < 1
    assert 0 < out["rel_full_local"] < 0.2
    assert (tmp_path / "bar.png").stat().st_size > 10000


# ------------------------------------------------------------------ constraint layer sides
def _ragged_box(n, jitter=0.3, seed=3):
    """Unit cube, ``n`` cells a side, every vertex coordinate jittered by up to
    ``jitter * h`` unless it lies on 0 or 1: faces stay planar and edges straight, but the
    face triangulations are irregular, so a layer ends raggedly on the side faces."""
    import skfem

    g = np.linspace(0.0, 1.0, n + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    p = m.p.copy()
    move = (np.abs(p) > 1e-12) & (np.abs(p - 1) > 1e-12)
    p[move] += jitter / n * np.random.default_rng(seed).uniform(-1, 1, size=move.sum())
    return skfem.MeshTet(p, m.t)


def _free_rows_reaching(basis, model, rows, D, dist):
    """Brute force: free rows ``g`` with an outer point of ``supp φ_g`` (the splice's
    rule) closer than δ to a plane, ``dist(X)`` the distance of the points ``X (..., 3)``."""
    from nlfem.core.dofs import element_degree, scalar_dofs
    from nlfem.core.quadrature import Quadrature, outer_points

    fixed = np.zeros(basis.N, bool)
    fixed[D] = True
    free = rows[~fixed[3 * rows[:, None] + np.arange(3)].all(axis=1)]
    X = outer_points(basis.mesh, Quadrature().resolved(element_degree(basis))[0])[0]
    close = (dist(X) < model.horizon).any(axis=1)                   # per element
    edofs = scalar_dofs(basis)
    reach = np.zeros(basis.N // 3, bool)
    reach[np.unique(edofs[close])] = True
    return free[reach[free]]


def test_layer_sides_are_free_surfaces():
    """A volume-constraint layer on xmin (width >= δ) and a region that runs along every
    side face into the layer: the free rows just beyond the layer's ragged end lie in
    front of side-face facets the layer constrains, and their balls leave the body through
    those free faces -- allowed (this raised before).  The solution is exact: a rigid
    motion prescribed on the layer, no load, free surfaces elsewhere, is the solution
    (every row annihilates it, the truncated ones included, on any mesh; affine fields are
    reproduced by the LPS rows of structured meshes only, test_affine_patch_test)."""
    from nlfem.loads import layer_dofs_on

    mesh = _ragged_box(8)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.15, 1.5, 1.0)
    D = layer_dofs_on(basis, "xmin", 0.2)
    slab = lambda x: x[0] < 0.45  # noqa: E731
    rows = C.plan(basis, model, slab).nonlocal_rows
    side = _free_rows_reaching(basis, model, rows, D,
                               lambda X: np.minimum(X[..., 1:], 1 - X[..., 1:]).min(axis=-1))
    assert side.size > 20                          # the side-face horizons are exercised
    assert _free_rows_reaching(basis, model, rows, D, lambda X: X[..., 0]).size == 0
    Kc = nlfem.assemble(basis, model, region=C.Region(slab, constrained=D))
    W = np.array([[0.0, -0.3, 0.2], [0.3, 0.0, -0.1], [-0.2, 0.1, 0.0]])
    r = interpolate(basis, lambda x: np.einsum("ij,j...->i...", W, x)
                    + np.array([0.1, -0.2, 0.3]).reshape((3,) + (1,) * (x.ndim - 1)))
    u, _ = solve(Kc, np.zeros(basis.N), D, r, symmetric=False)
    assert np.abs(u - r).max() <= 1e-10 * np.abs(r).max()


def test_layer_thinner_than_delta_still_raises_with_the_exact_count():
    """The same layer at width 0.07 < δ = 0.15: the free rows whose horizons reach through
    xmin (the face the layer was laid on) are refused -- exactly those (brute force: an
    outer point of the row's support closer than δ to x = 0), none for the side faces."""
    from nlfem.loads import layer_dofs_on

    mesh = _ragged_box(8)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.15, 1.5, 1.0)
    D = layer_dofs_on(basis, "xmin", 0.07)
    slab = lambda x: x[0] < 0.45  # noqa: E731
    rows = C.plan(basis, model, slab).nonlocal_rows
    n = _free_rows_reaching(basis, model, rows, D, lambda X: X[..., 0]).size
    assert n > 10
    with pytest.raises(ValueError, match=rf"^region: {n} free nonlocal rows have horizons "
                                         r"\(delta=0.15\) that reach past the prescribed"):
        nlfem.assemble(basis, model, region=C.Region(slab, constrained=D))


def test_inclusions_fibres_through_the_side_faces_layer_on_xmin():
    """The reported case: fibres along z through zmin/zmax (Gmsh), the region near a fibre
    next to a layer of width 2δ on xmin: assembles, and a rigid motion on the layer is
    the solution."""
    pytest.importorskip("gmsh")
    from nlfem.app.meshes import inclusions
    from nlfem.loads import layer_dofs_on
    import skfem

    mesh = inclusions(h=0.2, shape="cylinder", centers=[[0.42, 0.5, 0.5]], radius=0.12,
                      axis="z", h_interface=0.1, fine_width=0.2, wall_gap=0.05)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(0.1, 1.5, 1.0)
    D = layer_dofs_on(basis, "xmin", 0.2)
    near = lambda x: np.hypot(x[0] - 0.42, x[1] - 0.5) < 0.32  # noqa: E731
    Kc = nlfem.assemble(basis, model, region=C.Region(near, constrained=D))
    r = rigid_modes(basis) @ np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.3])
    u, _ = solve(Kc, np.zeros(basis.N), D, r, symmetric=False)
    assert np.abs(u - r).max() <= 1e-10 * np.abs(r).max()
