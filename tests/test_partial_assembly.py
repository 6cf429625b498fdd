"""``assemble(..., elements=)``: the outer points of a subset of elements.

The LPS form is a sum over outer points, so the matrices of a partition of the
elements add up to the full matrix (the brute-force truth here is the full
assembly), and each part is itself symmetric and free of rigid-motion energy.
"""
import numpy as np
import pytest

import nlfem
from nlfem.fe import rigid_modes

from core_helpers import box_mesh, vector_basis


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("strategy", ["rays", "indicator"])
def test_partition_of_elements_sums_to_full_matrix(degree, strategy):
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh, degree)
    ne = mesh.t.shape[1]
    model = nlfem.LPS(0.45, lambda x: 1.5 + x[0], 1.0)
    K = nlfem.assemble(basis, model, strategy)
    rng = np.random.default_rng(1)
    part = rng.integers(0, 3, ne)
    parts = [nlfem.assemble(basis, model, strategy, elements=np.flatnonzero(part == k))
             for k in range(3)]
    S = parts[0] + parts[1] + parts[2]
    assert abs(S - K).max() <= 1e-13 * abs(K).max()
    R = rigid_modes(basis)
    for P in parts:
        assert P.nnz < K.nnz
        assert abs(P - P.T).max() <= 1e-13 * abs(P).max()
        assert np.abs(P @ R).max() <= 1e-12 * abs(P).max()
    # a boolean mask selects the same elements
    M = nlfem.assemble(basis, model, strategy, elements=part == 1)
    assert abs(M - parts[1]).max() == 0.0


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("lam", [1.0, 1.7])
def test_partition_with_a_small_horizon(degree, lam):
    """δ below the mesh size: rays from one part reach elements of the other part only
    partly, and (λ = μ) the pattern holds no dilatation couplings to hide a missing block."""
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh, degree)
    model = nlfem.LPS(0.3, lam, 1.0)
    K = nlfem.assemble(basis, model)
    x = mesh.p[:, mesh.t].mean(axis=1)[0]
    parts = [nlfem.assemble(basis, model, elements=x < 0.5),
             nlfem.assemble(basis, model, elements=x >= 0.5)]
    assert abs(parts[0] + parts[1] - K).max() <= 1e-13 * abs(K).max()


def test_bad_elements():
    mesh = box_mesh(2)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.6, 1.0, 1.0)
    ne = mesh.t.shape[1]
    with pytest.raises(ValueError, match="selects no element"):
        nlfem.assemble(basis, model, elements=[])
    with pytest.raises(ValueError, match="must lie in"):
        nlfem.assemble(basis, model, elements=[0, ne])
    with pytest.raises(ValueError, match="mask must have shape"):
        nlfem.assemble(basis, model, elements=np.ones(ne + 1, bool))


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("strategy", ["rays", "indicator"])
@pytest.mark.parametrize("lam", [1.0, 1.7])
def test_rows_are_the_rows_of_the_full_matrix(degree, strategy, lam):
    """``lps_matrix(..., rows=)``: the kept rows equal the full matrix's bit for bit (with
    and without ``elements=``), the other rows are empty, and the pattern holds only them."""
    from nlfem.core.assembly import lps_matrix
    from nlfem.core.quadrature import Quadrature
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh, degree)
    model = nlfem.LPS(0.45, lambda x: lam + x[0], 1.0)
    q = Quadrature(strategy=strategy)
    rng = np.random.default_rng(2)
    rows = rng.choice(basis.N // 3, basis.N // 9, replace=False)
    keep = np.zeros(basis.N, dtype=bool)
    for k in range(3):
        keep[3 * rows + k] = True
    x = mesh.p[:, mesh.t].mean(axis=1)[0]
    for elements in (None, np.flatnonzero(x < 0.6)):
        K = lps_matrix(basis, model, q, elements)
        Kr = lps_matrix(basis, model, q, elements, rows=rows)
        assert abs(Kr[keep] - K[keep]).max() == 0.0
        assert Kr[~keep].nnz == 0
        assert np.diff(Kr.indptr)[~keep].max() == 0          # no stored entries off the rows
        assert Kr.nnz == K[keep].nnz


def test_bad_rows():
    from nlfem.core.assembly import lps_matrix
    from nlfem.core.quadrature import Quadrature
    mesh = box_mesh(2)
    basis = vector_basis(mesh)
    with pytest.raises(ValueError, match="rows must be scalar dofs"):
        lps_matrix(basis, nlfem.LPS(0.6, 1.0, 1.0), Quadrature(), rows=[0, basis.N])
