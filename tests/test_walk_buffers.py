"""The ray walk never writes past its segment buffers (speed issue §1).

A ray that needs more segments than the buffers hold is reported as full
(nothing is written past the buffers) and the horizon search retries with
larger buffers, so the matrix is the same as with ample buffers.  The later
passes walk the same rays with the capacity the search measured.
"""
import numpy as np
import pytest

import nlfem
from nlfem.core import assembly, kernels as _kernels

from core_helpers import box_mesh, vector_basis


def _walk_once(cap):
    mesh = box_mesh(4, jitter=0.2)
    md = assembly.mesh_data(mesh)
    x = mesh.p[:, mesh.t[:, 0]].mean(axis=1)
    e = np.array([0.6, 0.64, 0.48])
    seg = [np.full(cap + 1, -7, np.int64), np.full(cap + 1, -7.0), np.full(cap + 1, -7.0),
           np.full((cap + 1, 4), -7.0), np.full((cap + 1, 4), -7.0)]
    # the views hold `cap` rows; row `cap` is a sentinel that must stay untouched
    views = [a[:cap] for a in seg]
    nseg, R, st = _kernels.walk_ray(0, x, e, 0.9, md.A, md.nbr, *views)
    return nseg, st, seg


def test_walk_reports_full_and_writes_nothing_past_the_buffer():
    nseg_big, st_big, _ = _walk_once(200)
    assert st_big == _kernels.WALK_OK and nseg_big > 3
    nseg, st, seg = _walk_once(2)
    assert st == _kernels.WALK_FULL and nseg == 2
    assert seg[0][2] == -7 and seg[1][2] == -7.0 and seg[2][2] == -7.0
    assert np.all(seg[3][2] == -7.0) and np.all(seg[4][2] == -7.0)


@pytest.mark.boundscheck
@pytest.mark.parametrize("degree", [1, 2])
def test_tiny_segment_buffer_gives_the_same_matrix(monkeypatch, degree):
    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh, degree)
    model = nlfem.LPS(0.5, 1.7, 1.0)
    K_ref = nlfem.assemble(basis, model)
    monkeypatch.setattr(assembly, "segment_capacity", lambda md, delta: 1)
    K = nlfem.assemble(basis, model)
    assert K.nnz == K_ref.nnz
    assert abs(K - K_ref).max() <= 1e-14 * abs(K_ref).max()


@pytest.mark.boundscheck
def test_tiny_segment_buffer_gradient_map(monkeypatch):
    from nlfem.core.factors import gradient_map

    mesh = box_mesh(3, jitter=0.2)
    basis = vector_basis(mesh)
    model = nlfem.LPS(0.5, 1.7, 1.0)
    G_ref = gradient_map(basis, model).W
    monkeypatch.setattr(assembly, "segment_capacity", lambda md, delta: 1)
    G = gradient_map(basis, model).W
    assert abs(G - G_ref).max() <= 1e-14 * abs(G_ref).max()


def test_check_walks_messages():
    with pytest.raises(RuntimeError, match="could not be walked"):
        assembly.check_walks(3, 0)
    with pytest.raises(RuntimeError, match="more segments"):
        assembly.check_walks(0, 1)
    with pytest.raises(RuntimeError, match="outside the sparsity pattern"):
        assembly.check_walks(0, 0, 2)
    assembly.check_walks(0, 0, 0)
