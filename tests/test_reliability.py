"""Small versions of the hard cases of benchmarks/hard_cases.py (docs/reliability.md).

Each asserts against an independent truth: the exact (manufactured or piecewise-linear)
solution, local scikit-fem FE on the same mesh, exact eigenvalues, or the matrix of the
same problem in other units.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

import nlfem

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import hard_cases as H  # noqa: E402

from core_helpers import box_mesh  # noqa: E402


def _sound(r, asym=1e-14, rigid=1e-13):
    """Assembled, finite, symmetric and free of rigid motions, solved to round-off."""
    assert "error" not in r, r.get("error")
    assert r["finite"] and r["finite_u"]
    assert r["asym"] < asym and r["rigid"] < rigid
    assert r["residual"] < 1e-12


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.49])
def test_poisson_ratio_negative_dilatation_and_near_incompressible(nu):
    """λ − μ < 0 (ν < 1/4) and λ/μ = 49 (ν = 0.49): SPD, as accurate as local P1."""
    lam, mu = H.lame(1.0, nu)
    h = 0.25
    r = H.patch_case(H.padded_cube(4, h / 2), lam, mu, h / 2, cg=False, local_p2=nu == 0.49)
    _sound(r)
    assert r["lmin"] > 0                                   # positive definite free block
    assert r["err"] < 1.25 * r["err_local"]
    if nu == 0.49:
        assert r["err_local_p2"] < 0.2 * r["err_local"]     # P2 does not lock like P1


def test_condition_grows_with_lambda_over_mu():
    mesh = H.padded_cube(4, 0.125)
    conds = [H.patch_case(mesh, *H.lame(1.0, nu), 0.125, cg=False)["cond"] for nu in (0.3, 0.49)]
    assert conds[1] > 3 * conds[0]                        # 4.2x measured (λ/μ: 1.5 → 49)


@pytest.mark.parametrize("variant", ["plain", "alali-gunzburger"])
def test_contrast_across_a_plane(variant):
    """μ₊/μ₋ up to 1e6: local P1 exact, LPS error bounded and not growing with the contrast."""
    rows = [H.interface_bar(c, variant, n=6) for c in (1e2, 1e6)]
    for r in rows:
        assert "error" not in r and r["finite"] and r["finite_u"]
        assert r["residual"] < 1e-10
        assert r["err_local"] < 1e-10                        # the exact solution is P1
        assert r["err"] < 0.2
        if variant == "plain":
            assert r["asym"] < 1e-14 and r["rigid"] < 1e-12 and r["lmin"] > 0
        else:
            assert r["asym"] > 1e-3                          # non-symmetric by construction
        assert isinstance(r["iters"], int)
    assert rows[1]["err"] < 1.5 * rows[0]["err"]


def test_horizon_from_quarter_h_to_2h():
    rows = H.horizon_sweep((0.25, 1.0, 2.0), n_body=3)
    for r in rows:
        _sound(r)
        assert r["lmin"] > 0
    small, mid, big = rows
    # δ → 0 approaches local P1 (asymptotic compatibility); larger δ stays as accurate
    assert abs(small["err"] / small["err_local"] - 1) < 0.1
    assert mid["err"] < 1.5 * mid["err_local"] and big["err"] < 1.5 * big["err_local"]


@pytest.mark.slow
def test_poor_meshes():
    """Graded 8×, slivers (dihedral < 5°), jitter 0.25 h: sound and close to local P1;
    jitter 0.45 h folds elements and is refused with a message.

    (Cells 100× smaller than δ next to cells larger than δ: see docs/reliability.md, not
    asserted here -- a measured limitation of the ray rule.)
    """
    rows = {r["case"]: r for r in H.poor_meshes(
        delta=0.15, sizes={"graded": 5, "sliver": 10, "jitter": 4},
        only=("graded, h varies 8x", "Delaunay slivers", "jitter 0.25 h", "jitter 0.45 h"))}
    assert rows["Delaunay slivers"]["dihedral"] < 5
    assert rows["graded, h varies 8x"]["edge_max"] > 7 * rows["graded, h varies 8x"]["edge_min"]
    for name, factor in (("graded, h varies 8x", 3.0), ("Delaunay slivers", 1.5),
                         ("jitter 0.25 h", 1.5)):
        r = rows[name]
        _sound(r, rigid=1e-12)
        assert r["lmin"] > 0
        assert r["err"] < factor * r["err_local"], name      # graded: 2.6x measured
    assert "folds over itself" in rows["jitter 0.45 h"]["error"]


@pytest.mark.slow
def test_line_of_sight_across_a_reentrant_edge_and_a_void():
    for r in H.line_of_sight(6, patch=False):
        assert r["dist"] < r["delta"]
        assert r["rays_block"] == 0.0                       # no bond through the void
        assert r["indicator_block"] > 1e-3 * r["diag"]      # the indicator rule has one
        assert r["asym"] < 1e-14 and r["rigid"] < 1e-13


def test_dilatation_still_couples_across_the_reentrant_edge():
    """With λ ≠ μ, a and b are coupled through the points that see both (the θ scatter)."""
    from core_helpers import vector_basis
    n = 6
    h = 1.0 / n
    mesh = H.l_shape(n)
    K = nlfem.assemble(vector_basis(mesh), nlfem.LPS(3 * h, 2.0, 1.0))
    a = H.vertex_near(mesh, (0.5 + 2 * h, 0.5, 0.5))
    b = H.vertex_near(mesh, (0.5, 0.5 + 2 * h, 0.5))
    assert np.abs(H.block(K, a, b)).max() > 1e-4 * np.abs(H.block(K, a, a)).max()


def test_thin_plate():
    r = H.thin_plate(n=10)
    assert r["asym"] < 1e-14 and r["rigid"] < 1e-13 and r["residual"] < 1e-12
    assert r["lmin"] > 0 and r["local_exact"] < 1e-12
    assert 0 < r["diff_local"] < 0.1                        # the surface effect, bounded
    assert "covers the whole mesh" in r["layer_message"]


@pytest.mark.parametrize("degree", [1, 2])
def test_free_body_has_exactly_six_zero_modes(degree):
    r = H.free_body(2, degree)
    assert r["zero"] == 6 and r["negative"] == 0
    assert r["ev7"] > 1e-6


def test_units_metres_millimetres_micrometres():
    rows = H.units((1.0, 1e3, 1e-6), n_body=3)
    for r in rows:
        assert r["u_diff"] < 1e-10 and r["K_diff"] < 1e-10


def test_horizon_larger_than_the_mesh_is_refused():
    from core_helpers import vector_basis
    with pytest.raises(ValueError, match="larger than the mesh"):
        nlfem.assemble(vector_basis(box_mesh(2)), nlfem.LPS(2.0, 1.0, 1.0))


def test_tiny_cells_next_to_cells_larger_than_delta_warn():
    """The measured limitation above is not silent: assemble warns and names the sizes."""
    import warnings

    import skfem

    import nlfem
    g = np.array([0.0, 0.25, 0.496, 0.498, 0.5, 0.502, 0.504, 0.75, 1.0])
    m = skfem.MeshTet.init_tensor(g, g, g)
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    with pytest.warns(RuntimeWarning, match="element sizes range from"):
        nlfem.assemble(basis, nlfem.LPS(0.2, 1.0, 1.0))
    # a uniform mesh with δ = 2h does not warn
    u = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        nlfem.assemble(skfem.Basis(u, basis.elem), nlfem.LPS(0.5, 1.0, 1.0))
