"""§4–§5 of the paper at a plane material interface, for piecewise-linear fields.

Truths: the corrected closed forms (nlfem.pointwise.interface_limits, derived in
docs/verification.md; for x on Γ they are rational combinations of the jumps), and
independent 2-D adaptive quadrature (tests/_reference.py) for points of Γ_δ off Γ.
For piecewise-linear u, δ·(Op u)(p + ηδn) does not depend on δ.
"""
import numpy as np
import pytest

import nlfem
from nlfem.pointwise.elasticity import bimaterial_gradient, interface_jumps, traction_jump
from nlfem.core.materials import two_phase
from nlfem.pointwise import GAMMA, evaluate, interface_limits

from _reference import piecewise_linear_limits

MAT = (3.0, 1.0, 1.5, 2.5)            # λ₊, μ₊, λ₋, μ₋  (c₊ = 2, c₋ = −1)


def _case(kind, normal, point=(0.1, -0.2, 0.3), seed=0):
    """Plane, materials and a continuous piecewise-linear field of the given kind."""
    plane = nlfem.Plane(normal, point)
    n, p = plane.n, plane.p
    lp, mp, lm, mm = MAT
    rng = np.random.default_rng(seed)
    if kind == "generic":                  # arbitrary kink a ⊗ n, [σ]n ≠ 0, [div u] ≠ 0
        Am = rng.normal(size=(3, 3))
        Ap = Am + np.outer(rng.normal(size=3), n)
    elif kind == "traction":               # [σ]n = 0 and [div u] ≠ 0 (normal strain jumps)
        Am = rng.normal(size=(3, 3))
        Ap = bimaterial_gradient(Am, n, lp, mp, lm, mm)
    elif kind == "shear":                  # [σ]n = 0 and [div u] = 0 (tangential shear)
        t = np.cross(n, [0.3, 0.4, 0.5])
        t /= np.linalg.norm(t)
        Am = np.outer(t, n)
        Ap = bimaterial_gradient(Am, n, lp, mp, lm, mm)
    elif kind == "smooth":                 # no kink: u linear, only the materials jump
        Am = rng.normal(size=(3, 3))
        Ap = Am
    a = (Ap - Am) @ n

    def u(y):
        return Am @ (y - p[:, None]) + np.outer(a, np.maximum(plane.signed_distance(y), 0.0))
    return plane, u, Am, Ap, a


def _lps(plane, delta):
    lam, mu = two_phase(plane, *MAT)
    return nlfem.LPS(delta, lam, mu)


@pytest.mark.parametrize("kind,normal", [("generic", (1, 2, 2)), ("traction", (0.3, -0.8, 0.52)),
                                         ("shear", (0, 0, 1)), ("smooth", (2, -1, 1))])
def test_on_interface_all_operators_match_corrected_limits(kind, normal):
    plane, u, Am, Ap, a = _case(kind, normal)
    delta = 0.2
    x = plane.p[:, None]
    out = evaluate(u, x, _lps(plane, delta), plane)
    lim = interface_limits(Ap, Am, *MAT, plane.n)
    scale = max(1.0, max(np.abs(v).max() for v in lim.values()))
    for op in ("Ls", "Ld", "L", "L1", "L2", "Lstar"):
        np.testing.assert_allclose(delta * out[op][:, 0], lim[op], atol=1e-8 * scale, err_msg=op)
    np.testing.assert_allclose(delta * out["LGamma"][:, 0], lim["L1"] + lim["Ld"] / 4 + lim["L2"],
                               atol=1e-8 * scale)
    # Ls + 5/4 Ld + L1 (eq. L_sd1)
    np.testing.assert_allclose(delta * (out["Ls"] + 1.25 * out["Ld"] + out["L1"])[:, 0],
                               lim["L_sd1"], atol=1e-8 * scale)


def test_Ld_7_fails_by_gamma_and_gamma_is_333_over_2000():
    plane, u, Am, Ap, a = _case("generic", (1, 2, 2))
    delta = 0.1
    out = evaluate(u, plane.p[:, None], _lps(plane, delta), plane, operators=("Ld",), rtol=1e-11)
    paper = interface_limits(Ap, Am, *MAT, plane.n, corrected=False)
    lp, mp, lm, mm = MAT
    jdiv = np.trace(Ap - Am)
    defect = paper["Ld"] - delta * out["Ld"][:, 0]          # = γ (c₊ + c₋)[div u] n
    assert np.linalg.norm(np.cross(defect, plane.n)) < 1e-9
    gamma = defect @ plane.n / ((lp - mp + lm - mm) * jdiv)
    assert abs(gamma - 333 / 2000) < 1e-9
    assert abs(defect @ plane.n) > 0.05                      # the printed Ld_7 is off


def test_paper_formulas_that_hold_and_sign_of_L_1_2():
    plane, u, Am, Ap, a = _case("generic", (0.3, -0.8, 0.52), seed=4)
    delta = 0.15
    out = evaluate(u, plane.p[:, None], _lps(plane, delta), plane, operators=("Ls", "L1"))
    paper = interface_limits(Ap, Am, *MAT, plane.n, corrected=False)
    np.testing.assert_allclose(delta * out["Ls"][:, 0], paper["Ls"], atol=1e-9)    # L_s_6 holds
    np.testing.assert_allclose(delta * out["L1"][:, 0], -paper["L1"], atol=1e-9)   # L_1_2: sign


@pytest.mark.parametrize("eta", [0.37, -0.6, 1.4])
def test_off_interface_points_against_independent_quadrature(eta):
    plane, u, Am, Ap, a = _case("generic", (1, 2, 2))
    delta = 0.2
    x = plane.p[:, None] + eta * delta * plane.n[:, None]
    out = evaluate(u, x, _lps(plane, delta), plane, operators=("Ls", "L1", "Ld", "L2", "Lstar"))
    ref = piecewise_linear_limits(eta, plane.n, Am, a, *MAT)
    for op in ("Ls", "L1", "Ld", "L2"):
        np.testing.assert_allclose(delta * out[op][:, 0], ref[op], atol=1e-8, err_msg=op)
    star = ref["Ls"] + ref["Ld"]
    if abs(eta) < 1:
        star = star + ref["L1"] + ref["Ld"] / 4 + ref["L2"]
    np.testing.assert_allclose(delta * out["Lstar"][:, 0], star, atol=1e-8)


def test_delta_times_L_is_delta_independent():
    plane, u, Am, Ap, a = _case("traction", (2, -1, 1))
    eta = np.array([0.0, 0.45, -0.8, 1.3])
    vals = []
    for delta in (0.3, 0.04):
        x = plane.p[:, None] + np.outer(plane.n, eta * delta)
        out = evaluate(u, x, _lps(plane, delta), plane, operators=("L", "Lstar"))
        vals.append(np.concatenate([delta * out["L"], delta * out["Lstar"]]))
    np.testing.assert_allclose(vals[0], vals[1], atol=1e-8)
    assert np.abs(vals[0]).max() > 0.1          # L v = O(1/δ): diverges (Thm. nonconvg_thm)


def test_theorem_interface_model_part2_holds_only_without_div_jump():
    lp, mp, lm, mm = MAT
    delta = 0.1
    # (i) traction continuous, [div u] ≠ 0: δ L* u = −5/4 γ (λ₊+λ₋)[div u] n ≠ 45/32 [σ]n = 0
    plane, u, Am, Ap, a = _case("traction", (0.3, -0.8, 0.52), seed=2)
    x = plane.p[:, None]
    lam, mu = two_phase(plane, *MAT)
    assert np.abs(traction_jump(u, x, plane, lam, mu)).max() < 1e-9
    jdiv = interface_jumps(u, x, plane, lam, mu)["jump_div"][0]
    assert abs(jdiv) > 0.05
    star = delta * evaluate(u, x, _lps(plane, delta), plane, operators=("Lstar",))["Lstar"][:, 0]
    np.testing.assert_allclose(star, -1.25 * GAMMA * (lp + lm) * jdiv * plane.n, atol=1e-9)
    # (ii) pure tangential shear jump ([div u] = 0): δ L* u = 45/32 [σ]n = 0 on Γ ...
    plane, u, Am, Ap, a = _case("shear", (1, 1, 1))
    xs = plane.p[:, None] + np.outer(plane.n, [0.0, 0.5]) * delta
    out = evaluate(u, xs, _lps(plane, delta), plane, operators=("Lstar", "L"))
    assert np.abs(delta * out["Lstar"][:, 0]).max() < 1e-9
    # ... but not at the other points of Γ_δ, where the model imposes L* u = 0 too
    assert np.abs(delta * out["Lstar"][:, 1]).max() > 1e-2


def test_band_between_delta_and_two_delta():
    """For δ ≤ |d| < 2δ, L u = O(1/δ) when [div u] ≠ 0 (the inner balls see Γ); Lstar = L."""
    delta = 0.1
    for kind, nonzero in (("traction", True), ("shear", False)):
        plane, u, Am, Ap, a = _case(kind, (1, -2, 0.5), seed=5)
        x = plane.p[:, None] + np.outer(plane.n, [1.5, -1.2]) * delta
        out = evaluate(u, x, _lps(plane, delta), plane, operators=("L", "Lstar", "Ls"))
        np.testing.assert_array_equal(out["Lstar"], out["L"])
        assert np.abs(delta * out["Ls"]).max() < 1e-10       # single integrals do not see Γ
        assert (np.abs(delta * out["L"]).max() > 1e-3) == nonzero


def test_piecewise_quadratic_converges_to_corrected_limit_at_rate_one():
    plane, _, Am, Ap, a = _case("generic", (1, 2, 2), seed=8)
    n, p = plane.n, plane.p
    Q = np.random.default_rng(9).normal(size=(3, 3, 3)) * 0.5

    def u(y):
        z = y - p[:, None]
        d = np.maximum(plane.signed_distance(y), 0.0)
        return Am @ z + np.outer(a, d) + np.einsum("ijk,jm,km->im", Q, z, z)

    lim = interface_limits(Ap, Am, *MAT, n)
    x = p[:, None] + np.array([[0.02], [0.0], [0.0]]) - np.outer(n, n @ [0.02, 0, 0])
    lam, mu = two_phase(plane, *MAT)
    J = interface_jumps(u, x, plane, lam, mu)
    lim = interface_limits(J["grad_plus"][:, :, 0], J["grad_minus"][:, :, 0], *MAT, n)
    errs = []
    for delta in (0.1, 0.05):
        out = evaluate(u, x, _lps(plane, delta), plane, operators=("L",))
        errs.append(np.linalg.norm(delta * out["L"][:, 0] - lim["L"]))
    rate = np.log2(errs[0] / errs[1])
    assert 0.9 < rate < 1.1, (errs, rate)
