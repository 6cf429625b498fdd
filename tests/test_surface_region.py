"""A free-surface model inside a coupling region: ``assemble(..., surface=S, region=R)``.

The splice applies the registered surface form last, on the region's nonlocal rows only
(``rows=``), with the local stiffness it built (``K_local=``) and its outer elements
(``elements=``).  Truths: the fully nonlocal matrix with the same surface model (its
rows in the region must be reproduced), scikit-fem's local elasticity (the other rows),
the exact affine solution of uniaxial tension with free lateral faces and its consistent
traction load (:func:`nlfem.loads.traction_load`), and the rigid motions.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
import nlfem.coupling as C
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.registry import register_surface
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.loads import traction_load
from nlfem.solve import solve

LAM, MU = nlfem.lame_from_young(1.0, 0.3)
NU = 0.3
H = 1.0 / 6
DELTA = 2 * H
G_UNIAXIAL = np.diag([1.0, -NU, -NU])          # E = 1, σ = e_x ⊗ e_x


def bar_mesh(length, layers=("xmin",), jitter=0.0, seed=0):
    """[−2δ, L] × [0, 0.5]² (and up to L + 2δ with a layer on xmax), h = 1/6, δ = 2h."""
    x0 = -2 * DELTA
    x1 = length + (2 * DELTA if "xmax" in layers else 0.0)
    m = skfem.MeshTet.init_tensor(np.linspace(x0, x1, int(round((x1 - x0) / H)) + 1),
                                  np.linspace(0, 0.5, 4), np.linspace(0, 0.5, 4))
    if jitter:
        p = m.p.copy()
        inner = np.ones(p.shape[1], bool)
        inner[m.boundary_nodes()] = False
        p[:, inner] += jitter * H * np.random.default_rng(seed).uniform(-1, 1, (3, inner.sum()))
        m = skfem.MeshTet(p, m.t)
    return m


def vbasis(mesh):
    return skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))


def affine(G, c=(0.0, 0.0, 0.0)):
    return lambda x: np.einsum("ij,j...->i...", G, x) + np.asarray(c).reshape(3, 1)


def rel_l2(basis, u, ref):
    d = np.asarray(basis.interpolate(u - ref))
    r = np.asarray(basis.interpolate(ref))
    return float(np.sqrt(((d ** 2).sum(0) * basis.dx).sum() / ((r ** 2).sum(0) * basis.dx).sum()))


def vector_rows(scalar_rows):
    return (3 * np.asarray(scalar_rows)[:, None] + np.arange(3)).ravel()


def rel(A, B):
    return abs(A - B).max() / abs(B).max()


MODEL = nlfem.LPS(DELTA, LAM, MU)
HALVES = {"near the layer": lambda x: x[0] < 1.0, "at the loaded end": lambda x: x[0] > 1.0}


@pytest.fixture(scope="module")
def long_bar():
    """The bar of length 2 held on xmin: basis, the fully nonlocal matrices, local stiffness."""
    basis = vbasis(bar_mesh(2.0))
    full = {v: nlfem.assemble(basis, MODEL, surface=v) for v in ("corrected", "symmetric")}
    return basis, full, local_stiffness(basis, LAM, MU)


# ------------------------------------------------------------------ the rows of each model
@pytest.mark.parametrize("variant", ["corrected", "symmetric"])
def test_region_covering_every_row_is_the_surface_model(long_bar, variant):
    """A region that is the whole mesh: the matrix of assemble(surface=...) without a region."""
    basis, full, _ = long_bar
    K = nlfem.assemble(basis, MODEL, surface=variant,
                       region=np.ones(basis.mesh.t.shape[1], bool))
    assert abs(K - full[variant]).max() <= 1e-12 * abs(full[variant]).max()


@pytest.mark.parametrize("variant", ["corrected", "symmetric"])
@pytest.mark.parametrize("half", list(HALVES))
def test_region_rows_are_the_surface_rows_and_the_others_local(long_bar, variant, half):
    """Half the bar nonlocal: its rows are those of the fully nonlocal surface model (the
    mirrored pass restricted to the splice's outer elements), every other row is exactly
    the local stiffness row (the surface form did not touch them)."""
    basis, full, KL = long_bar
    region = HALVES[half]
    pl = C.plan(basis, MODEL, region)
    assert pl.outer_elements.size < basis.mesh.t.shape[1]        # the restriction is exercised
    K = nlfem.assemble(basis, MODEL, surface=variant, region=region)
    rows = vector_rows(pl.nonlocal_rows)
    local = vector_rows(np.setdiff1d(np.arange(basis.N // 3), pl.nonlocal_rows))
    assert rows.size and local.size
    assert rel(K[rows], full[variant][rows]) <= 1e-12
    assert abs(K[local] - KL[local]).max() == 0.0
    assert np.abs(K @ rigid_modes(basis)).max() <= 1e-12 * abs(K).max()


def test_local_stiffness_is_assembled_once(long_bar, monkeypatch):
    """splice_matrix(local=K_loc) with surface 'corrected': the same matrix, and neither the
    splice nor the surface form assembles a local stiffness again (both are disabled)."""
    import importlib

    splice_module = importlib.import_module("nlfem.coupling.splice")   # not the function splice
    corrected_module = importlib.import_module("nlfem.surface.corrected")

    basis, _, KL = long_bar
    region = HALVES["at the loaded end"]
    K = nlfem.assemble(basis, MODEL, surface="corrected", region=region)

    def refuse(*args, **kwargs):
        raise AssertionError("local stiffness assembled twice")

    monkeypatch.setattr(splice_module, "local_stiffness", refuse)
    monkeypatch.setattr(corrected_module, "local_stiffness", refuse)
    assert abs(C.splice_matrix(basis, MODEL, region, surface="corrected", local=KL) - K).max() \
        == 0.0


# ------------------------------------------------------------------ free-surface patch test
@pytest.mark.parametrize("half, jitter", [("near the layer", 0.0), ("at the loaded end", 0.0),
                                          ("at the loaded end", 0.2)])
def test_free_surface_patch_test_with_coupling(half, jitter):
    """Uniaxial tension (layer x < 0, traction e_x on xmax, other faces free), nonlocal in half
    the bar: the exact affine solution to 1e-8 (relative L²), every free row to round-off;
    the same splice without the surface model misses it (the surface effect).

    What this checks: the fits, local FE and the splice, not the nonlocal operator: a
    replaced row returns ``K_loc[i] u`` on affine fields whatever ``K_s`` is (issue 29); the
    nonlocal rows of the region are pinned by test_region_rows_are_the_surface_rows_and_the_others_local
    (against the fully nonlocal surface model, itself pinned in tests/test_pin_surface.py)."""
    basis = vbasis(bar_mesh(2.0, jitter=jitter))
    D = np.flatnonzero(basis.doflocs[0] < -1e-9 * H)
    F = traction_load(basis, "xmax", [1.0, 0.0, 0.0])
    uI = interpolate(basis, affine(G_UNIAXIAL))
    free = np.setdiff1d(np.arange(basis.N), D)
    region = C.Region(HALVES[half], constrained=D)
    rows = C.row_mask(basis, C.plan(basis, MODEL, region).nonlocal_rows)
    assert rows[free].any() and (~rows[free]).any()               # both models have free rows
    for surface, bound in (("corrected", 1e-8), (None, None)):
        A = nlfem.assemble(basis, MODEL, surface=surface, region=region)
        u, _ = solve(A, F, D, uI, method="direct", symmetric=False)
        err = rel_l2(basis, u, uI)
        res = np.abs((A @ uI - F)[free]).max() / np.abs(F).max()
        if bound is not None:
            assert err <= bound, err
            assert res <= 1e-10, res
        else:
            assert err >= 0.3, err                 # plain rows near the free faces: 0.47-0.56


def test_affine_fields_with_free_lateral_faces_every_free_row():
    """Layers on both ends, lateral faces free: every affine field with zero traction on them
    (uniaxial stress plus a rigid motion) gives K I u = 0 on every free row of the coupled
    matrix with the surface model, nonlocal and local rows alike; the rigid motions on every
    row.  Without the surface model the nonlocal rows near the free faces do not vanish.

    What this checks: the fits and local FE on affine fields (the replaced rows act as local
    rows there for any nonlocal matrix, issue 29), not the size of the nonlocal part."""
    basis = vbasis(bar_mesh(2.0, layers=("xmin", "xmax")))
    D = np.flatnonzero((basis.doflocs[0] < -1e-9 * H) | (basis.doflocs[0] > 2.0 + 1e-9 * H))
    free = np.setdiff1d(np.arange(basis.N), D)
    region = C.Region(HALVES["near the layer"], constrained=D)
    rows = C.row_mask(basis, C.plan(basis, MODEL, region).nonlocal_rows)
    A = nlfem.assemble(basis, MODEL, surface="corrected", region=region)
    P = nlfem.assemble(basis, MODEL, region=region)
    rng = np.random.default_rng(7)
    W = rng.normal(size=(3, 3))
    assert rows[free].any() and (~rows[free]).any()               # both models have free rows
    for G, c in ((G_UNIAXIAL, np.zeros(3)), (0.7 * G_UNIAXIAL + (W - W.T), rng.normal(size=3))):
        u = interpolate(basis, affine(G, c))
        scale = abs(A).max() * np.abs(u).max()
        assert np.abs(A @ u)[free].max() <= 1e-12 * scale
        assert np.abs(P @ u)[free].max() >= 1e-4 * scale           # plain rows: 3e-4, 7e-4
    assert np.abs(A @ rigid_modes(basis)).max() <= 1e-12 * abs(A).max()


# ------------------------------------------------------------------ interface + surface + region
@pytest.mark.parametrize("variant", ["corrected", "alali-gunzburger"])
def test_interface_and_surface_inside_the_region(variant):
    """An interface variant ('corrected' builds the spliced matrix itself, 'alali-gunzburger'
    adds its form before the splice) and the surface model in a region around Γ: rows of
    the region == rows of the fully nonlocal interface + surface matrix, the other rows
    local."""
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 7)] * 3)
    basis = vbasis(mesh)
    gamma = nlfem.Plane((1, 0, 0), (0.5, 0, 0))
    c = mesh.p[:, mesh.t].mean(axis=1)
    model = nlfem.LPS(1 / 6, np.where(c[0] > 0.5, 3.0, 1.5), np.where(c[0] > 0.5, 2.0, 1.0))
    iface = nlfem.Interface(gamma, variant)
    full = nlfem.assemble(basis, model, interface=iface, surface="corrected")
    region = C.near(gamma, 1 / 3)
    K = nlfem.assemble(basis, model, interface=iface, surface="corrected", region=region)
    pl = C.plan(basis, model, region)
    rows = C.row_mask(basis, pl.nonlocal_rows)
    assert (~rows).any()
    assert rel(K[rows], full[rows]) <= 1e-12
    KL = local_stiffness(basis, model.lam, model.mu)
    assert abs(K[~rows] - KL[~rows]).max() == 0.0


# ------------------------------------------------------------------ the registry
def test_registered_form_gets_rows_local_stiffness_and_elements():
    """A registered surface form that takes rows= (and K_local=, elements= through
    **kwargs) gets the splice's nonlocal rows, its local stiffness and its outer elements."""
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    basis = vbasis(mesh)
    model = nlfem.LPS(0.4, 1.5, 1.0)
    region = lambda x: x[0] < 0.5  # noqa: E731
    seen = {}

    def keep(basis_, model_, surface, *, K, quadrature, options, rows=None, **kw):
        seen.update(rows=rows, **kw)
        return sp.csr_matrix(K)

    register_surface("test-keep", keep)
    try:
        KL = local_stiffness(basis, 1.5, 1.0)
        K = C.splice_matrix(basis, model, region, surface="test-keep", local=KL)
        pl = C.plan(basis, model, region)
        assert np.array_equal(seen["rows"], pl.nonlocal_rows)
        assert seen["K_local"] is KL
        assert np.array_equal(seen["elements"], pl.outer_elements)
        assert "interface" not in seen
        assert abs(K - nlfem.assemble(basis, model, region=region)).max() == 0.0
    finally:
        from nlfem.core import registry
        registry._SURFACE_FORMS.pop("test-keep", None)


# ------------------------------------------------------------------ the scene path
def _uniaxial_scene(surface):
    from nlfem.app.scene import parse_scene

    return parse_scene({
        "mesh": {"generator": "box", "n": 4, "size": [3.0, 1.0, 1.0]},
        "materials": {"all": {"E": 1.0, "nu": 0.0}},
        "horizon": {"delta_over_h": 1.5},
        "model": {"surface": surface, "region": {"box": [2.0, -1.0, -1.0, 4.0, 2.0, 2.0]}},
        "constraints": {"layer": 2.0, "where": ["xmin"]},
        "load": {"traction": [{"on": "xmax", "value": [0.1, 0.0, 0.0]}]},
        "solver": {"method": "direct"},
    })


def test_scene_surface_in_a_region():
    """[model] surface = "corrected" with a region: a bar held by a layer on xmin, pulled on
    xmax, ν = 0, nonlocal in its last third: u_x = t (x − x_L)/E beyond the layer, 0 in it
    (the region's rows never see the layer), to 1e-8; with surface = "none" it is missed."""
    from nlfem.app.study import run

    err = {}
    for surface in ("corrected", "none"):
        res = run(_uniaxial_scene(surface), progress=False, write=False)
        basis = res.basis
        x_left = basis.doflocs[0][res.constrained].max()
        assert x_left == pytest.approx(0.75)                       # the layer holds x <= 2δ
        comp = np.arange(basis.N) % 3
        exact = np.where(comp == 0, 0.1 * np.maximum(basis.doflocs[0] - x_left, 0.0), 0.0)
        assert np.abs(res.u_local - exact).max() <= 1e-10 * 0.1 * 2.25
        mask = res.nonlocal_region
        assert 0 < mask.sum() < mask.size
        err[surface] = np.abs(res.u_nonlocal - exact).max() / np.abs(exact).max()
    assert err["corrected"] <= 1e-8, err
    assert err["none"] >= 1e-3, err
