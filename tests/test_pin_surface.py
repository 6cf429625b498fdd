"""The free-surface models pinned where the patch test cannot pin them (issue 29 §1, §2).

A replaced row ``K_c[i] = K_s[i] − (K_s − K_loc)[i] P`` returns ``K_loc[i] u`` for every
field its fit reproduces, whatever ``K_s`` is: the patch tests of tests/test_surface.py
check the fits and local FE, not the nonlocal operator.  Here, on a free 10³ cube at
δ = h (the band ``2δ + h``, ``h`` the longest edge ``√3/10``, then leaves 27 interior
vertices with plain rows, so replaced rows sit next to plain rows, as on every real mesh):

* rows outside the band are the plain LPS rows (to round-off) and satisfy the cubic truth
  ``K I u = ∫ (−N u) φ_i`` there; every row inside the band differs from the plain row;
* the replaced rows of ``"corrected"`` are their definition, with the least-squares fit
  rebuilt here independently (numpy ``lstsq`` over the dofs of each fit ball) and ``K_s``
  the symmetric model's matrix;
* the symmetric model's energy is exact for affine fields (``uᵀ K_s u = ∫ σ:ε``).

Each with a mutation twin (tests/mutations.py): the nonlocal matrix that enters the model
scaled, a row's nonlocal part dropped, λ and μ swapped in it.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.mesh import mesh_data
from nlfem.core.options import Surface
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force
from nlfem.manufactured import cubic_field
from nlfem.surface.band import surface_distance
from nlfem.surface.corrected import corrected_form
from nlfem.surface.symmetric import symmetric_form

from mutations import assert_twin, mutations, rows_of

LAM, MU = nlfem.lame_from_young(1.0, 0.3)
N_CELLS = 10
H = 1.0 / N_CELLS
DELTA = H


@pytest.fixture(scope="module")
def cube():
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, N_CELLS + 1)] * 3)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(DELTA, LAM, MU)
    K = nlfem.assemble(basis, model)
    KL = local_stiffness(basis, LAM, MU)
    Ks = symmetric_form(basis, model, "symmetric", K=K)
    Kc, info = corrected_form(basis, model, "corrected", K=K, K_local=KL, parts=True)
    d = surface_distance(basis)
    width = 2 * DELTA + mesh_data(mesh).h                         # the default band
    out = np.flatnonzero(d >= width)                              # plain rows of both models
    u = cubic_field(2)
    F = body_force(basis, lambda x: -u.navier(LAM, MU)(x))
    return dict(basis=basis, model=model, K=K, KL=KL, Ks=Ks, Kc=Kc, info=info, d=d, out=out,
                width=width,
                uI=interpolate(basis, u), F=F)


def _plain_path(c, Ks, surface="corrected"):
    """The corrected model rebuilt from an explicit ``K_s`` (weights="plain": K_s used as is)."""
    return corrected_form(c["basis"], c["model"], Surface(surface, weights="plain"), K=Ks,
                          K_local=c["KL"])


def cubic_residual_outside(c, A):
    """max over the rows outside the band of |A I u − F| / max |F| there (cubic u)."""
    r = rows_of(c["out"])
    return float(np.abs((A @ c["uI"] - c["F"])[r]).max() / np.abs(c["F"][r]).max())


def _fit_correction(c, Ks):
    """``−(K_s − K_loc)[i] P^{(g)}`` on the replaced rows, P rebuilt by numpy least squares.

    The fit of dof ``g``: the dofs within its radius (the library's, with its degree), the
    monomials of degree ≤ p in ``(y − x_g)/R``, ``P = B(stencil) · pinv(F(ball))``.
    """
    X = c["basis"].doflocs[:, ::3]
    nodes, degs, radii = c["info"]["nodes"], c["info"]["degrees"], c["info"]["radius"]
    D = (sp.csr_matrix(Ks) - c["KL"]).tocsr()
    ri, ci, vals = [], [], []
    for g, p, R in zip(nodes, degs, radii):
        J = np.flatnonzero(np.linalg.norm(X - X[:, [g]], axis=0) <= R * (1 + 1e-12))
        ex = [(a, b, e) for a in range(p + 1) for b in range(p + 1) for e in range(p + 1)
              if a + b + e <= p]

        def mono(pts):
            z = (pts - X[:, [g]]) / R
            return np.stack([z[0] ** a * z[1] ** b * z[2] ** e for a, b, e in ex], axis=1)

        pinvF = np.linalg.pinv(mono(X[:, J]))                     # (nb, |J|)
        for k in range(3):
            row = D[3 * g + k]
            S, comp = row.indices // 3, row.indices % 3
            Pi = mono(X[:, S]) @ pinvF                            # (entries, |J|)
            for l in range(3):
                sel = comp == l
                if sel.any():
                    ri.append(np.full(J.size, 3 * g + k))
                    ci.append(3 * J + l)
                    vals.append(-(row.data[sel] @ Pi[sel]))
    N = c["basis"].N
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(ci))),
                         shape=(N, N))


@pytest.fixture(scope="module")
def definition(cube):
    c = cube
    return (sp.csr_matrix(c["Ks"]) + _fit_correction(c, c["Ks"])).tocsr()


def definition_deviation(c, ref, A):
    """max |A − K_s − (−(K_s − K_loc) P)| on the replaced rows, relative to max |K|."""
    r = rows_of(c["info"]["nodes"])
    return float(abs((A - ref)[r]).max() / abs(c["K"]).max())


# ----------------------------------------------------------------- rows and band
@pytest.mark.parametrize("variant", ["corrected", "symmetric"])
def test_rows_outside_the_band_are_plain_rows_and_rows_inside_differ(cube, variant):
    """27 interior vertices keep their plain rows (cubic truth to round-off there); every
    row within 2δ of the free faces differs from its plain row, and no row beyond the band.
    (Replaced rows between 3h and the band edge 2δ + √3 h equal the plain rows to
    round-off here: on a structured mesh an interior row of K − K_loc annihilates the
    quadratics its fit returns.)"""
    c = cube
    A = c["Kc"] if variant == "corrected" else c["Ks"]
    K, scale = c["K"], abs(c["K"]).max()
    assert c["out"].size == 27
    assert abs(A[rows_of(c["out"])] - K[rows_of(c["out"])]).max() <= 1e-12 * scale
    assert cubic_residual_outside(c, A) <= 1e-11                   # measured 2e-15
    diff = abs(A - K).max(axis=1).toarray().ravel().reshape(-1, 3).max(axis=1)
    inner = np.flatnonzero(c["d"] < 2 * DELTA - 1e-12)
    assert diff[inner].min() >= 1e-6 * scale
    assert set(np.flatnonzero(diff > 1e-12 * scale)) <= set(np.flatnonzero(c["d"] < c["width"]))
    if variant == "corrected":
        nodes = c["info"]["nodes"]
        assert np.array_equal(nodes, np.flatnonzero(c["d"] < c["width"]))
        assert nodes.size + c["out"].size == c["basis"].N // 3    # band and plain rows: all


def test_replaced_rows_are_their_definition(cube, definition):
    """K_c = K_s − (K_s − K_loc) P on the replaced rows, with the fit rebuilt independently;
    the model rebuilt from K_s (weights='plain') is assemble(surface='corrected')."""
    c = cube
    assert set(np.unique(c["info"]["degrees"])) <= {1, 2} and 2 in c["info"]["degrees"]
    assert definition_deviation(c, definition, c["Kc"]) <= 1e-10   # measured 1e-15
    A = nlfem.assemble(c["basis"], c["model"], surface="corrected")
    assert abs(A - _plain_path(c, c["Ks"])).max() <= 1e-12 * abs(c["K"]).max()
    assert abs(A - c["Kc"]).max() <= 1e-12 * abs(c["K"]).max()


def corrected_check(c, ref, A):
    """The corrected model's pin: the rows outside the band (cubic truth) and the replaced
    rows (their definition), the larger of the two deviations."""
    return max(cubic_residual_outside(c, A), definition_deviation(c, ref, A))


def test_corrected_surface_mutation_twin(cube, definition):
    """K_s → s K_s inside the model (``K_loc P + s K_s (I − P)``: the patch test passes for
    every s): 1.0, 0.5, 1.0, 2.0; the rows of a replaced dof next to an edge dropped (its row
    becomes ``K_loc P``): 0.98; λ ↔ μ in K_s: 0.41 (tolerance 1e-10; true model 1e-13)."""
    c = cube
    g = int(c["info"]["nodes"][np.argmin(np.abs(c["d"][c["info"]["nodes"]] - DELTA))])
    Kswap = nlfem.assemble(c["basis"], nlfem.LPS(DELTA, MU, LAM))
    Ks_swap = symmetric_form(c["basis"], nlfem.LPS(DELTA, MU, LAM), "symmetric", K=Kswap)
    assert_twin(lambda A: corrected_check(c, definition, A), c["Kc"],
                mutations(c["Ks"], drop=[g], build=lambda Ks: _plain_path(c, Ks),
                          extra={"lambda <-> mu": _plain_path(c, Ks_swap)}), tol=1e-10)


def symmetric_check(c, A, fields):
    """The symmetric model's pin: max(|uᵀ A u / uᵀ K_loc u − 1| over affine u, the cubic
    truth on the rows outside the band)."""
    e = max(abs(u @ A @ u / (u @ c["KL"] @ u) - 1) for u in fields)
    return max(e, cubic_residual_outside(c, A))


def test_symmetric_surface_mutation_twin(cube):
    """uᵀ K_s u = ∫ σ:ε for affine u (1e-15) and the plain rows outside the band; twin:
    K_s → s K_s: 1, 0.5, 1, 2; the rows of one boundary dof dropped: 8.3e-3; K_s with λ ↔ μ:
    0.46 (tolerance 1e-10; true model 2.6e-13).  Without mirrored weights (plain K): 0.12."""
    c = cube
    rng = np.random.default_rng(5)
    fields = [interpolate(c["basis"], lambda x, G=rng.normal(size=(3, 3)), b=rng.normal(size=3):
                          np.einsum("ij,j...->i...", G, x) + b[:, None]) for _ in range(3)]
    g = int(np.argmin(np.linalg.norm(c["basis"].mesh.p - np.array([[0.5], [0.5], [0.0]]), axis=0)))
    Kswap = nlfem.assemble(c["basis"], nlfem.LPS(DELTA, MU, LAM))
    swapped = symmetric_form(c["basis"], nlfem.LPS(DELTA, MU, LAM), "symmetric", K=Kswap)
    vals = assert_twin(lambda A: symmetric_check(c, A, fields), c["Ks"],
                       mutations(c["Ks"], drop=[g],
                                 extra={"lambda <-> mu": swapped, "plain K": c["K"]}), tol=1e-10)
    assert vals["plain K"] >= 0.1
