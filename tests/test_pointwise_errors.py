"""Bad input to nlfem.pointwise / nlfem.core.materials gives clear ValueErrors."""
import numpy as np
import pytest

import nlfem
from nlfem.pointwise import evaluate, interface_limits

U = lambda x: np.stack([x[0], 0 * x[1], 0 * x[2]])
X = np.zeros((3, 2))
M = nlfem.LPS(0.1, 1.0, 1.0)


def test_non_callable_field():
    with pytest.raises(ValueError, match="callable"):
        evaluate(np.ones((3, 2)), X, M)


@pytest.mark.parametrize("x", [np.zeros(3), np.zeros((2, 5)), np.zeros((3, 2, 1)),
                               np.zeros((3, 0)), [[0, 0], [0, np.nan], [0, 0]], "points"])
def test_wrong_point_shapes(x):
    with pytest.raises(ValueError, match="shape|finite|point"):
        evaluate(U, x, M)


def test_field_returning_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(3, N\)"):
        evaluate(lambda x: x[0], X, M)
    with pytest.raises(ValueError, match="non-finite"):
        evaluate(lambda x: np.full(x.shape, np.inf), X, M)


def test_horizon_and_normal_validation():
    with pytest.raises(ValueError, match="delta"):
        nlfem.LPS(0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="delta"):
        nlfem.LPS(-0.1, 1.0, 1.0)
    with pytest.raises(ValueError, match="non-zero"):
        nlfem.Plane((0, 0, 0))
    with pytest.raises(ValueError, match="non-zero"):
        interface_limits(np.eye(3), np.eye(3), 1, 1, 1, 1, (0, 0, 0))


def test_model_interface_operator_and_rtol_validation():
    with pytest.raises(ValueError, match="LPS"):
        evaluate(U, X, (0.1, 1.0, 1.0))
    with pytest.raises(ValueError, match="per-element"):
        evaluate(U, X, nlfem.LPS(0.1, np.ones(4), 1.0))
    with pytest.raises(ValueError, match="Plane"):
        evaluate(U, X, M, interface="z=0")
    if hasattr(nlfem.interface.geometry, "Sphere"):
        with pytest.raises(ValueError, match="planes only"):
            evaluate(U, X, M, interface=nlfem.interface.geometry.Sphere((0, 0, 0), 1.0))
    with pytest.raises(ValueError, match="unknown operator"):
        evaluate(U, X, M, operators=("Lx",))
    with pytest.raises(ValueError, match="interface"):
        evaluate(U, X, M, operators=("L2",))
    with pytest.raises(ValueError, match="rtol"):
        evaluate(U, X, M, rtol=0.0)
    with pytest.raises(ValueError, match="max_level"):
        evaluate(U, X, M, operators=("Ls",), max_level=0)


def test_default_operator_set_without_interface():
    out = evaluate(U, X, M)
    assert set(out) == {"Ls", "Ld", "L", "L1", "Lstar"}
    np.testing.assert_array_equal(out["Lstar"], out["L"])
    for val in out.values():
        assert val.shape == (3, 2)


def test_interface_limits_rejects_tangential_gradient_jump():
    with pytest.raises(ValueError, match="a ⊗ n"):
        interface_limits(np.eye(3) + np.outer([1, 0, 0], [1, 0, 0]), np.eye(3), 1, 1, 1, 1,
                         (0, 0, 1))


def test_unconverged_quadrature_warns():
    f = lambda x: np.stack([np.sin(40 * x[0] + 0.3), 0 * x[1], 0 * x[2]])
    with pytest.warns(RuntimeWarning, match="did not reach"):
        evaluate(f, X[:, :1], nlfem.LPS(0.5, 1.0, 1.0), operators=("Ls",), rtol=1e-12,
                 max_level=1)
