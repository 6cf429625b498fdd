"""Region coupling pinned by a truth that a wrong nonlocal part cannot meet (issue 29 §1).

On a translation-invariant mesh both models are exact for cubic fields row by row
(``K I u = ∫ (−N u) φ_i``: the LPS rows whose reach lies in the mesh, and scikit-fem's P1
rows), so the spliced matrix is exact on every free row, nonlocal and local alike: a slab
region across the body, δ = h.  The affine patch test of tests/test_coupling.py passes for
any scale of the nonlocal rows (they annihilate affine fields for every scale); this check
does not.  Twin: the nonlocal rows' matrix scaled, one nonlocal row dropped, λ and μ
swapped in the nonlocal rows (the local rows kept).
"""
import numpy as np
import pytest
import scipy.sparse as sp

import nlfem
import nlfem.coupling as C
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field

from core_helpers import box_mesh, vector_basis
from mutations import assert_twin, mutations

LAM, MU = 1.5, 1.0


def slab(x):
    return np.abs(x[0] - 0.5) < 0.1


@pytest.fixture(scope="module")
def coupled():
    n, delta = 6, 1.0 / 6
    mesh = box_mesh(n, 2)
    basis = vector_basis(mesh)
    model = nlfem.LPS(delta, LAM, MU)
    Kc = nlfem.assemble(basis, model, region=slab)
    nl = C.row_mask(basis, C.plan(basis, model, slab).nonlocal_rows)
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(LAM, MU)(x))
    free = np.setdiff1d(np.arange(basis.N), layer_dofs(basis, 2 * delta))
    return dict(basis=basis, model=model, Kc=Kc, nl=nl, KL=local_stiffness(basis, LAM, MU),
                uI=interpolate(basis, u), F=F, free=free, delta=delta)


def coupled_residual(c, A):
    """max over the free rows of |A I u − F| / max |F|."""
    r = (A @ c["uI"] - c["F"])[c["free"]]
    return float(np.abs(r).max() / np.abs(c["F"][c["free"]]).max())


def test_coupled_rows_are_exact_for_cubic_fields(coupled):
    c = coupled
    nl_free = c["nl"][c["free"]]
    assert nl_free.sum() >= 100 and (~nl_free).sum() >= 40         # both models on free rows
    assert coupled_residual(c, c["Kc"]) <= 1e-11                  # measured 3e-14


def test_coupled_rows_mutation_twin(coupled):
    """Nonlocal rows × s: 1.0, 0.5, 1.0, 2.0; one nonlocal free row dropped: 1.0; λ ↔ μ in
    the nonlocal rows: 0.33 (tolerance 1e-11)."""
    c = coupled
    nl = c["nl"].astype(float)

    def splice(Knl):                                   # nonlocal rows from Knl, the rest local
        return (sp.diags(nl) @ Knl + sp.diags(1 - nl) @ c["KL"]).tocsr()

    Knl = sp.diags(nl) @ c["Kc"]
    cand = c["free"][c["nl"][c["free"]]]
    g = int(cand[np.argmax(np.abs(c["F"][cand]))] // 3)
    swapped = nlfem.assemble(c["basis"], nlfem.LPS(c["delta"], MU, LAM), region=slab)
    assert_twin(lambda A: coupled_residual(c, A), c["Kc"],
                mutations(Knl, drop=[g], build=splice,
                          extra={"lambda <-> mu (nonlocal rows)": splice(swapped)}), tol=1e-11)
