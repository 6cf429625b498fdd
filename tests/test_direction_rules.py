"""Direction rules of the ray quadrature: the product rule and the Lebedev rules.

Truths: the closed-form sphere moments ``∫ x^{2a} y^{2b} z^{2c} dS = 2 Γ(a+½) Γ(b+½) Γ(c+½) /
Γ(a+b+c+3/2)`` (odd moments vanish), and the plain LPS matrix's cubic patch rows.
"""
import itertools
from math import gamma

import numpy as np
import pytest
import skfem

import nlfem
from nlfem.core.quadrature import direction_rule, lebedev_rule, sphere_rule
from nlfem.surface.weights import antipodes


def moment(a, b, c):
    if a % 2 or b % 2 or c % 2:
        return 0.0
    a, b, c = a // 2, b // 2, c // 2
    return 2 * gamma(a + 0.5) * gamma(b + 0.5) * gamma(c + 0.5) / gamma(a + b + c + 1.5)


@pytest.mark.parametrize("rule, degree", [(("lebedev", 7), 7), (("lebedev", 15), 15),
                                          ((4, 8), 7)])
def test_rules_integrate_their_degree_and_not_beyond(rule, degree):
    dirs, w = direction_rule(rule)
    assert abs(w.sum() - 4 * np.pi) <= 1e-13
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-14)
    antipodes(dirs)                                        # antipodally symmetric
    R = nlfem.core.quadrature.rotation_matrix()
    body = dirs @ R                                        # undo the rotation: octahedral frame
    worst = 0.0
    for a, b, c in itertools.product(range(degree + 3), repeat=3):
        if a + b + c > degree + 2:
            continue
        got = np.sum(w * body[:, 0] ** a * body[:, 1] ** b * body[:, 2] ** c)
        err = abs(got - moment(a, b, c))
        if a + b + c <= degree:
            assert err <= 1e-12, (a, b, c, got, moment(a, b, c))
        else:
            worst = max(worst, err)
    assert worst >= 1e-6                                   # degree + 1 (even) is not exact


def test_lebedev_has_fewer_points_for_the_same_degree():
    assert len(lebedev_rule(7)[1]) == 26 < len(sphere_rule(4, 8)[1]) == 32
    assert len(lebedev_rule(15)[1]) == 86 < len(sphere_rule(8, 16)[1]) == 128


def test_lebedev_quadrature_assembles_and_validates():
    with pytest.raises(ValueError, match="odd integer"):
        nlfem.Quadrature(directions=("lebedev", 8))
    with pytest.raises(ValueError, match="n_theta, n_phi"):
        nlfem.Quadrature(directions=("spiral", 8))
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(0.5, 1.5, 1.0)
    q = nlfem.Quadrature(directions=("lebedev", 7))
    K = nlfem.assemble(basis, model, q, options=nlfem.Options(threads=1))
    K0 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    assert abs(K - K.T).max() <= 1e-14 * abs(K).max()
    assert 1e-4 * abs(K0).max() <= abs(K - K0).max() <= 0.2 * abs(K0).max()   # another rule
    # rigid motions in the kernel, and the symmetric surface model takes the rule
    from nlfem.fe import rigid_modes
    assert np.abs(K @ rigid_modes(basis)).max() <= 1e-12 * abs(K).max()
    S = nlfem.assemble(basis, model, q, surface="symmetric", options=nlfem.Options(threads=1))
    assert abs(S - S.T).max() <= 1e-14 * abs(S).max()
