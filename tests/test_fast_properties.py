"""Fast versions of the correctness properties that only ``slow`` tests checked (issue 29 §3).

Each test here is a smaller instance of a slow study (kept as it is, ``python -m pytest -m
slow``); the slow test it shortens is named in its docstring, with the numbers measured
at this size.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

import nlfem

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from test_assembly import _consistency_residual, _patch  # noqa: E402


def _rate(e, n):
    return float(np.log(e[0] / e[1]) / np.log(n[1] / n[0]))


def test_patch_test_rates_from_two_small_sizes():
    """Cubic manufactured solution, jittered meshes, L² error on the body.  Fixed δ = 1/4 on
    3 and 4 body cells: rate 2.08 (slow: 4 and 8 cells, ≥ 1.8); δ = h on 4 and 6 cells:
    rate 2.04 (slow: δ = 2h, 3h on 4–8 cells, ≥ 1.5)."""
    e = {n: _patch(n, 0.25 * n, jitter=0.2)["err"] for n in (3, 4)}      # n = 4: δ = 1/4 = h
    e[6] = _patch(6, 1.0, jitter=0.2)["err"]
    assert _rate((e[3], e[4]), (3, 4)) >= 1.8
    assert _rate((e[4], e[6]), (4, 6)) >= 1.5


def test_p2_below_p1_at_equal_dofs():
    """δ = 1/6: P1 on 6 body cells (δ = h) and P2 on 3 (δ = h/2) have the same 11³ nodes;
    P2's error 3.8e-3 against P1's 2.1e-2, and that of local P2 (3.8e-3).  (Slow: P1 on 8
    cells, P2 on 4, δ = 1/4.)"""
    r1 = _patch(6, 1.0, degree=1, jitter=0.2)
    r2 = _patch(3, 0.5, degree=2, jitter=0.2)
    assert r2["N"] == r1["N"]
    assert r2["err"] < 0.5 * r1["err"]
    assert r2["err"] <= 1.5 * r2["local"]


def test_local_limit_at_two_horizons():
    """‖u_δ − u_local‖ / ‖u_local‖ for smooth λ(x), μ(x) and a smooth load (benchmarks/
    local_limit.py), δ = h/2 = 1/8 and 1/12: 0.264 → 0.156, rate 1.30 in δ.  (Slow: δ = 2h
    on 4 and 6 cells, 1.02 → 0.52.)"""
    from local_limit import case

    _, d1, e1, _ = case(4, 0.5)
    _, d2, e2, _ = case(6, 0.5)
    assert e2 < e1
    assert np.log(e1 / e2) / np.log(d1 / d2) >= 1.0


def test_indicator_rule_defect_does_not_shrink():
    """Consistency residual of a cubic field on the structured mesh, δ = h, 4 and 5 cells:
    indicator 5.2e-2, 0.100 (it grows; 0.20 at 6 cells), rays 1e-14 (at 5 cells; at 4 see
    test_assembly.py).  (Slow: δ = 2h.)"""
    rays = [_consistency_residual(5, 1.0, "rays")]
    ind = [_consistency_residual(n, 1.0, "indicator") for n in (4, 5)]
    assert max(rays) < 1e-12
    assert min(ind) > 1e-2
    assert ind[1] > 0.5 * ind[0]


def test_no_bond_through_a_void_or_across_a_reentrant_edge():
    """L-shape and holed cube, h = 1/4, δ = 3h: two vertices closer than δ whose segment
    leaves the body share no ray bond (block exactly 0); the indicator rule couples them
    (3e-4 and 1.6e-3 against diagonals 0.028, 0.048).  (Slow: h = 1/6.)"""
    import hard_cases as H

    rows = H.line_of_sight(4, 3.0, patch=False)
    assert len(rows) == 2
    for r in rows:
        assert r["dist"] < r["delta"]
        assert r["rays_block"] == 0.0
        assert r["indicator_block"] > 1e-3 * r["diag"]
        assert r["asym"] < 1e-14 and r["rigid"] < 1e-13


def test_bending_with_interface_and_surface_models_against_local_fe():
    """Tutorial 8's composite cantilever (stiff sphere in a beam, free faces, end traction)
    at h = 0.25: corrected interface + corrected surface against local P1 on the same mesh:
    tip 1.107× local (plain LPS 1.52×), relative L² difference 0.114 (plain 0.457).  (Slow:
    tests/test_examples.py::test_example[step8_surface] at h = 0.2.)"""
    pytest.importorskip("gmsh")
    sys.path.insert(0, str(ROOT / "examples"))
    import step8_surface

    out = step8_surface.main(hs=(0.25,), models=("plain", "corrected"), verbose=False)
    plain, corr = out["rows"]
    assert plain["model"] == "plain" and corr["model"] == "corrected"
    assert corr["force"] == pytest.approx([0.0, 0.0, -0.01], abs=1e-14)
    assert plain["tip"] / plain["tip_local"] > 1.3
    assert abs(corr["tip"] / corr["tip_local"] - 1) < 0.15
    assert corr["rel_diff"] < plain["rel_diff"] / 3 and corr["rel_diff"] < 0.15
    assert corr["residual"] < 1e-8


def test_fictitious_interface_does_not_spoil_the_surface_model():
    """Equal materials on both sides of Γ (x = 1) of a free bar 2 × 1 × 1 held on xmin and
    bent by an end traction, h = 0.2, δ = 1.5 h: the surface-corrected model alone is within
    10 % of local P1 at the tip (1.10); with ``interface=Interface(Γ, "corrected")`` added it
    was 1.43× in 0.2 (the interface alone 2.36×, plain 1.66×); see the test below."""
    r = _bar_with_fictitious_interface()
    assert abs(r["surface"] - 1) < 0.15
    assert r["plain"] > 1.3


@pytest.mark.parametrize("h, width", [(0.2, 1.0), (1 / 8, 0.5)])
def test_fictitious_interface_composed_with_the_surface_model_stays_accurate(h, width):
    """Interface 'corrected' + surface 'corrected' with equal materials is about as accurate
    as the surface model alone: the interface rows are built on the mirrored rows K_s (one
    ray pass).  When they were built on the plain truncated K (0.2) this measured 1.43×
    local at the tip against 1.10× (h = 1/8, 0.5 thick: 0.26× against 1.14×)."""
    r = _bar_with_fictitious_interface(h, width)
    assert abs(r["both"] - 1) <= abs(r["surface"] - 1) + 0.1


_BAR = {}


def _bar_with_fictitious_interface(h=0.2, width=1.0, length=2.0):
    """Tip deflection / local P1's for plain, surface 'corrected', and interface 'corrected'
    + surface 'corrected', one material, Γ the plane x = length / 2."""
    key = (h, width, length)
    if key in _BAR:
        return _BAR[key]
    import skfem

    import nlfem.surface  # noqa: F401
    from nlfem.fe import local_stiffness
    from nlfem.loads import traction_load
    from nlfem.solve import solve

    delta = 1.5 * h
    x0 = -np.ceil(2 * delta / h - 1e-9) * h
    ny = int(round(width / h))
    mesh = skfem.MeshTet.init_tensor(np.arange(x0, length + 1e-9, h),
                                     *[np.linspace(0, width, ny + 1)] * 2)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    lam, mu = nlfem.lame_from_young(1.0, 0.3)
    model = nlfem.LPS(delta, lam, mu)
    plane = nlfem.Plane((1, 0, 0), (length / 2, 0, 0))
    F = traction_load(basis, "xmax", [0.0, 0.0, -0.01])
    D = np.flatnonzero(basis.doflocs[0] < -1e-9)
    tip = np.flatnonzero(np.abs(basis.doflocs[0] - length) < 1e-9)
    tip = tip[tip % 3 == 2]
    ul, _ = solve(local_stiffness(basis, lam, mu), F, D)
    out = {}
    for name, kw in (("plain", {}), ("surface", dict(surface="corrected")),
                     ("both", dict(surface="corrected",
                                   interface=nlfem.Interface(plane, "corrected")))):
        u, _ = solve(nlfem.assemble(basis, model, **kw), F, D, method="direct", symmetric=False)
        out[name] = float(u[tip].mean() / ul[tip].mean())
    _BAR[key] = out
    return out
