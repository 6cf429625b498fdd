"""``assembly.write_counts`` against a brute-force count of the additions into K (issue 18 §1).

The brute force runs the pass-2 kernels themselves as plain Python (every numba
kernel of :mod:`nlfem.core.kernels` replaced by its ``py_func``) with the block data
held in an array that counts its item assignments, so every ``out[i] += v`` of the
shear rows, the y–y scatter and the dilatation is counted where it happens.  The
matrix it builds is also compared with the compiled kernels' one, so the count is
that of the code that runs.  Tiny meshes only: the kernels run in the interpreter.
"""
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import nlfem
from nlfem.core import assembly, kernels
from nlfem.core.model import ball_volume

from core_helpers import box_mesh, vector_basis


class CountingArray:
    """A float array that counts item assignments (``a[i] += v`` is one)."""

    def __init__(self, n):
        self.a = np.zeros(n)
        self.writes = 0

    def __getitem__(self, i):
        return self.a[i]

    def __setitem__(self, i, v):
        self.writes += 1
        self.a[i] = v


def _pass2(basis, model, quad, group_size, out_factory):
    """Pass 2 as :func:`assemble` runs it, on one worker, into ``out_factory(nnz)``.

    Returns (setup, λ − μ at the outer points, with_dil, the block data)."""
    mesh = basis.mesh
    pts = assembly.outer_points(mesh, quad.resolved(assembly.element_degree(basis))[0])
    muv, cq = assembly._coefficients(model, mesh, pts[0])
    with_dil = bool(np.any(cq != 0.0))
    su = assembly.setup(basis, model.horizon, quad, None, 1, 1, points=pts)
    B = ball_volume(model.horizon)
    forms = kernels.Forms(su.W, cq, muv, 15.0 / (2.0 * B), 3.0 / B, with_dil, False)
    rays = su.rays()
    groups, (eptr, esets) = assembly.pass2_groups(su, group_size if with_dil else 1)
    own = rays.edofs[groups.gel]
    optr = np.arange(0, own.size + 1, own.shape[1])
    bptr, bind = assembly.block_pattern(basis.N // 3, optr, np.ascontiguousarray(own.ravel()),
                                        eptr, esets, with_dil, 1)
    nnz = 9 * int(bptr[-1])
    out = out_factory(nnz)
    tg = kernels.Target(bptr, bind, bptr[:-1].copy(), out, np.zeros(0))
    ne, nloc = rays.edofs.shape
    YY = np.zeros((ne, nloc * (nloc + 1) // 2, 6))
    loc = -np.ones(basis.N // 3, np.int64)
    ng = groups.gptr.shape[0] - 1
    stats = kernels.assemble_rays(0, ng, rays, forms, groups, tg, YY, loc, eptr, esets)
    assert tuple(stats) == (0, 0, 0)
    assert kernels.scatter_yy(YY, rays.edofs, tg) == 0
    return su, cq, with_dil, out


def _interpreted(monkeypatch):
    """Every numba kernel of nlfem.core.kernels replaced by its Python function."""
    for name, obj in list(vars(kernels).items()):
        if isinstance(obj, CPUDispatcher):
            monkeypatch.setattr(kernels, name, obj.py_func)


CASES = [
    # (name, degree, cells, delta, lam, group_size, quadrature)
    ("P1 homogeneous, default groups", 1, 2, 0.6, 1.5, None, nlfem.Quadrature()),
    ("P1 groups of one", 1, 2, 0.6, 1.5, 1, nlfem.Quadrature(directions=(2, 4))),
    ("P1 groups of 5", 1, 2, 0.6, 1.5, 5, nlfem.Quadrature(directions=(2, 4))),
    ("P1 lambda = mu", 1, 2, 0.6, 1.0, None, nlfem.Quadrature(directions=(2, 4))),
    ("P1 per-element, some lambda = mu, groups of one", 1, 2, 0.6, "mixed", 1,
     nlfem.Quadrature(directions=(2, 4))),
    ("P1 per-element, some lambda = mu, groups of 4", 1, 2, 0.6, "mixed", 4,
     nlfem.Quadrature(directions=(2, 4))),
    ("P2 homogeneous", 2, 1, 0.7, 1.5, None,
     nlfem.Quadrature(outer_order=2, directions=(2, 4))),
]


@pytest.mark.parametrize("name,degree,cells,delta,lam,group_size,quad", CASES,
                         ids=[c[0] for c in CASES])
def test_write_counts_match_brute_force(monkeypatch, name, degree, cells, delta, lam, group_size,
                                        quad):
    mesh = box_mesh(cells, jitter=0.15)
    basis = vector_basis(mesh, degree)
    if lam == "mixed":
        ne = mesh.t.shape[1]
        lam = np.where(np.arange(ne) % 3 == 0, 1.0, 1.8)     # λ = μ on a third of the elements
    model = nlfem.LPS(delta, lam, 1.0)
    # compiled kernels first: the reference block data
    su, cq, with_dil, ref = _pass2(basis, model, quad, group_size, np.zeros)
    with monkeypatch.context() as mp:
        _interpreted(mp)
        _, _, _, cnt = _pass2(basis, model, quad, group_size, CountingArray)
    assert np.abs(cnt.a - ref).max() <= 1e-13 * np.abs(ref).max()
    counts = assembly.write_counts(su, cq if with_dil else False, group_size)
    assert counts["total"] == cnt.writes
    assert counts["total"] == counts["shear_rows"] + counts["yy"] + counts["dilatation"]
    assert counts["shear"] == counts["shear_rows"] + counts["yy"]
    if not with_dil:
        assert counts["dilatation"] == 0
    else:
        assert counts["dilatation"] > 0
    # True (every group active) is the homogeneous count
    if np.all(cq != 0.0):
        assert assembly.write_counts(su, True, group_size) == counts


def test_write_counts_closed_form_and_threads():
    """Groups of one: Σ (3 r)², 18 nloc Σ r, 9 nloc² ne; larger groups write fewer
    dilatation blocks, the same shear blocks; nothing depends on the thread count."""
    mesh = box_mesh(4)
    basis = vector_basis(mesh)
    su1 = assembly.setup(basis, 0.5, nlfem.Quadrature(), threads=1)
    su2 = assembly.setup(basis, 0.5, nlfem.Quadrature(), threads=2)
    c1, c2 = assembly.write_counts(su1, group_size=1), assembly.write_counts(su2, group_size=1)
    assert c1 == c2
    r = np.diff(su1.groups.lptr)
    assert c1["dilatation"] == int(((3 * r) ** 2).sum())
    assert c1["shear_rows"] == int(18 * 4 * r.sum())
    assert c1["yy"] == 9 * 16 * mesh.t.shape[1]
    c8 = assembly.write_counts(su1, group_size=8)
    assert c8["shear"] == c1["shear"] and c8["dilatation"] < c1["dilatation"]
    assert assembly.write_counts(su1) == assembly.write_counts(su1, True,
                                                              assembly.DEFAULT_GROUP_SIZE)
    assert assembly.write_counts(su1, False)["dilatation"] == 0
    with pytest.raises(ValueError, match="shape"):
        assembly.write_counts(su1, np.zeros(3))


def test_group_size_keeps_the_matrix_and_its_pattern():
    """Any group size gives today's matrix to round-off with the same stored pattern."""
    mesh = box_mesh(4, jitter=0.2)
    basis = vector_basis(mesh)
    ne = mesh.t.shape[1]
    lam = np.where(np.arange(ne) % 4 == 0, 1.0, 2.0)
    model = nlfem.LPS(0.55, lam, 1.0)
    K1 = nlfem.assemble(basis, model, options=nlfem.Options(threads=2, group_size=1))
    for size in (3, 16, 100):
        K = nlfem.assemble(basis, model, options=nlfem.Options(threads=2, group_size=size))
        assert K.nnz == K1.nnz
        assert np.array_equal(K.indptr, K1.indptr) and np.array_equal(K.indices, K1.indices)
        assert abs(K - K1).max() <= 1e-14 * abs(K1).max()
