"""The interface forms pinned by truths a wrong nonlocal part cannot meet (issue 29 §1, §2).

* **published form** (``"alali-gunzburger"``): its rows against the pointwise operator,
  ``(K_Γ I u)_i = −∫_{Γ_δ} L_Γδ u · φ_i`` for a continuous piecewise-linear ``u`` across Γ
  with ``[div u] ≠ 0`` (P1-exact, conforming mesh), ``L_Γδ u`` from
  :func:`nlfem.pointwise.evaluate` (balls split exactly at Γ): the fast version of the slow
  ``test_interface.py::test_bimaterial_weak_form_against_pointwise`` (δ = h = 0.25 instead
  of h = δ/2, every vertex of a column instead of the column's sum).  Pins the size, the
  sign and the materials of the form (``test_interface.py``'s ``e_ag < 1.5 e_plain`` passes
  with the form scaled by 0, 0.5 or −1).
* **corrected form** (``"corrected"``): rows outside its band ``|d| < 2δ + h`` are plain
  LPS rows and satisfy the cubic truth of their phase; the replaced rows are their
  definition ``K[i] − (K − K_loc)[i] P^{(g)}`` with the kinked least-squares fit rebuilt
  here independently (numpy ``pinv`` over the vertices of each fit ball).  The patch
  tests of tests/test_corrected.py pass with ``K = 0`` (a replaced row acts as the local
  row on every kinked affine field): these pins are what fails when ``K`` is wrong.

Each with its mutation twin (tests/mutations.py).
"""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
from nlfem.core.materials import two_phase
from nlfem.core.mesh import mesh_data
from nlfem.core.quadrature import Quadrature
from nlfem.fe import interpolate, local_stiffness
from nlfem.interface import interface_matrix, side_materials
from nlfem.interface.corrected import corrected_matrix
from nlfem.loads import body_force
from nlfem.manufactured import cubic_field

from mutations import SCALES, assert_twin, mutations, rows_of, zero_rows

N_X = np.array([1.0, 0.0, 0.0])
PLANE = nlfem.Plane(N_X, (0.0, 0.0, 0.0))


# ----------------------------------------------------------------- the published form
AG_DELTA = AG_H = 0.25
#: Gauss points per side of Γ for the profile (4 per side change the reference by 3e-4, 6 by 2e-3)
AG_GAUSS = 3
AG_MATS = (3.0, 4.0, 5.0, 1.0)                       # λ₊, μ₊, λ₋, μ₋ (contrast 4, λ ≠ μ)


def _ag_mesh():
    """x ∈ [−3δ, 3δ], y, z ∈ [0, 2(h + 2δ)]: the centre column's rows see only full balls."""
    yc = AG_H + 2 * AG_DELTA
    gx = np.arange(-3 * AG_DELTA, 3 * AG_DELTA + 1e-9, AG_H)
    gy = np.arange(0.0, 2 * yc + 1e-9, AG_H)
    return skfem.MeshTet.init_tensor(gx, gy, gy), yc


def _ag_field():
    Ap, Am = np.zeros((3, 3)), np.zeros((3, 3))
    Ap[:, 0] = (0.2, 0.1, 0.0)
    Am[:, 0] = (1.0, 0.5, 0.3)                       # [∇u] = a ⊗ n, [div u] = −0.8

    def u(x):
        return np.where(x[0:1] >= 0, np.einsum("ij,j...->i...", Ap, x),
                        np.einsum("ij,j...->i...", Am, x))
    return u


def _ag_form(mesh, mats):
    lp, mp, lm, mm = mats
    lam, mu = side_materials(mesh, PLANE, plus=(lp, mp), minus=(lm, mm))
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    return interface_matrix(basis, nlfem.LPS(AG_DELTA, lam, mu), PLANE,
                            quadrature=Quadrature(outer_order=4))


@pytest.fixture(scope="module")
def ag_case():
    """The form, I u, the centre column's vertices in the band's reach and their reference
    ``−∫ L_Γδ u φ_g e_k`` (L_Γδ u depends on x only: a Gauss profile across Γ_δ from the
    pointwise operator, times the cross-section integral of each hat from probes)."""
    mesh, yc = _ag_mesh()
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    u = _ag_field()
    KG = _ag_form(mesh, AG_MATS)
    col = np.flatnonzero((np.abs(mesh.p[1] - yc) < 1e-9) & (np.abs(mesh.p[2] - yc) < 1e-9)
                         & (np.abs(mesh.p[0]) < AG_DELTA + AG_H - 1e-9))
    t, wt = np.polynomial.legendre.leggauss(AG_GAUSS)
    edges = (-AG_DELTA, 0.0, AG_DELTA)
    s = np.concatenate([a + (b - a) * (t + 1) / 2 for a, b in zip(edges[:-1], edges[1:])])
    ws = np.concatenate([(b - a) / 2 * wt for a, b in zip(edges[:-1], edges[1:])])
    from nlfem.pointwise import evaluate
    lam_c, mu_c = two_phase(PLANE, *AG_MATS)
    xs = np.stack([s, np.full_like(s, yc), np.full_like(s, yc)])
    prof = evaluate(u, xs, nlfem.LPS(AG_DELTA, lam_c, mu_c), interface=PLANE,
                    operators=("LGamma",), rtol=1e-5)["LGamma"]              # (3, len(s))
    m = 16                                           # midpoint grid over the hat's (y, z) support
    yy = yc - AG_H + (np.arange(2 * m) + 0.5) / (2 * m) * 2 * AG_H
    Y, Z = np.meshgrid(yy, yy, indexing="ij")
    pts = np.stack([np.repeat(s, Y.size), np.tile(Y.ravel(), s.size), np.tile(Z.ravel(), s.size)])
    probes = skfem.Basis(mesh, skfem.ElementTetP1()).probes(pts).tocsc()
    area = (AG_H / m) ** 2
    ref = np.array([-(prof * (ws * np.asarray(probes[:, g].todense()).ravel()
                              .reshape(s.size, Y.size).sum(axis=1) * area)).sum(axis=1)
                    for g in col])                                           # (ncol, 3)
    return dict(mesh=mesh, KG=KG, uI=interpolate(basis, u), col=col, ref=ref)


def ag_deviation(c, KG):
    """max over the column's rows of |K_Γ I u − ref| / max |ref|."""
    got = (KG @ c["uI"])[rows_of(c["col"])].reshape(-1, 3)
    return float(np.abs(got - c["ref"]).max() / np.abs(c["ref"]).max())


def test_published_form_rows_against_the_pointwise_operator(ag_case):
    """Three vertices (x = −0.25, 0, 0.25) × 3 components: measured 2.9e-2 (outer order 4;
    the remaining error is the outer rule in y of the swapped form, docs/interfaces.md)."""
    c = ag_case
    assert c["col"].size == 3 and np.abs(c["ref"]).max() > 0.05
    assert ag_deviation(c, c["KG"]) <= 0.05


def test_published_form_mutation_twin(ag_case):
    """The form scaled (K_Γ → s K_Γ): 1.0, 0.51, 0.95, 1.97; the row of the vertex on Γ
    dropped: 1.0; the two materials swapped: 1.2 (tolerance 0.05)."""
    c = ag_case
    lp, mp, lm, mm = AG_MATS
    on_gamma = c["col"][np.argmin(np.abs(c["mesh"].p[0, c["col"]]))]
    assert_twin(lambda KG: ag_deviation(c, KG), c["KG"],
                mutations(c["KG"], drop=[on_gamma],
                          extra={"sides swapped": _ag_form(c["mesh"], (lm, mm, lp, mp))}),
                tol=0.05)


# ----------------------------------------------------------------- the corrected form
CO_H = 1.0 / 8
CO_DELTA = CO_H
CO_MATS = dict(plus=(3.0, 2.0), minus=(1.5, 1.0))


def _cubic_load(basis, u, mats):
    (lp, mp), (lm, mm) = mats["plus"], mats["minus"]
    Np, Nm = u.navier(lp, mp), u.navier(lm, mm)
    return body_force(basis, lambda x: -np.where(x[0:1] >= 0, Np(x), Nm(x)))


@pytest.fixture(scope="module")
def co_case():
    """Bimaterial box x ∈ [−1, 1], y, z ∈ [0, ¾], h = δ = 1/8, Γ: x = 0 (structured)."""
    mesh = skfem.MeshTet.init_tensor(np.linspace(-1, 1, 17), *[np.linspace(0, 0.75, 7)] * 2)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    lam, mu = side_materials(mesh, PLANE, **CO_MATS)
    model = nlfem.LPS(CO_DELTA, lam, mu)
    K = nlfem.assemble(basis, model)
    KL = local_stiffness(basis, lam, mu)
    M, info = corrected_matrix(basis, model, PLANE, K=K, K_local=KL, parts=True)
    u = cubic_field(3)
    p = mesh.p
    reach = CO_H + 2 * CO_DELTA                      # support + twice the horizon, per axis
    top = p[1].max()
    inside = ((np.abs(p[0]) <= 1 - reach + 1e-9) & (p[1] >= reach - 1e-9)
              & (p[1] <= top - reach + 1e-9) & (p[2] >= reach - 1e-9)
              & (p[2] <= top - reach + 1e-9))
    band = 2 * CO_DELTA + mesh_data(mesh).h
    out = np.flatnonzero(inside & (np.abs(p[0]) >= band))
    return dict(basis=basis, model=model, lam=lam, mu=mu, K=K, KL=KL, M=M, A=(K + M).tocsr(),
                info=info, out=out, uI=interpolate(basis, u), F=_cubic_load(basis, u, CO_MATS))


def _kinked_fit_correction(c, K):
    """``−(K − K_loc)[i] Π^{(g)}`` on the replaced rows, the fit rebuilt with numpy:
    basis {1, ξ, d₊, ξ_iξ_j, d₊ξ_j} (degree 2) or {1, ξ, d₊} (degree 1) over the vertices
    within R = max(2δ, |d_g| + δ) of x_g, Π = B(stencil) · pinv(B(ball))."""
    p = c["basis"].mesh.p
    d = p[0]                                          # signed distance to x = 0
    D = (sp.csr_matrix(K) - c["KL"]).tocsr()
    ri, ci, vals = [], [], []
    for g, deg in zip(c["info"]["nodes"], c["info"]["degrees"]):
        R = max(2 * CO_DELTA, abs(d[g]) + CO_DELTA)
        J = np.flatnonzero(np.linalg.norm(p - p[:, [g]], axis=0) < R * (1 + 1e-12))

        def basis_at(v):
            xi, dp = (p[:, v] - p[:, [g]]) / R, np.maximum(d[v], 0) / R
            cols = [np.ones(v.size), *xi, dp]
            if deg == 2:
                cols += [xi[i] * xi[j] for i in range(3) for j in range(i, 3)]
                cols += [dp * xi[j] for j in range(3)]
            return np.stack(cols, axis=1)

        pinvB = np.linalg.pinv(basis_at(J))
        for k in range(3):
            row = D[3 * g + k]
            S, comp = row.indices // 3, row.indices % 3
            Pi = basis_at(S) @ pinvB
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
def co_definition(co_case):
    return (co_case["K"] + _kinked_fit_correction(co_case, co_case["K"])).tocsr()


def co_check(c, ref, A):
    """max(cubic truth on the interior rows outside the band, |A − definition| on the
    replaced rows / max |K|)."""
    r = rows_of(c["out"])
    cub = np.abs((A @ c["uI"] - c["F"])[r]).max() / np.abs(c["F"][r]).max()
    b = rows_of(c["info"]["nodes"])
    return float(max(cub, abs((A - ref)[b]).max() / abs(c["K"]).max()))


def test_corrected_form_rows_outside_the_band_and_replaced_rows(co_case, co_definition):
    """4 interior vertices outside the band (|x| = 0.5, 0.625 on the axis y = z = 3/8):
    plain rows, cubic truth of their phase to 1e-14; replaced rows = their definition
    (1e-15); every replaced row within 2δ of Γ changed."""
    c = co_case
    assert c["out"].size == 4
    assert set(np.unique(c["info"]["degrees"])) <= {1, 2} and 2 in c["info"]["degrees"]
    scale = abs(c["K"]).max()
    r = rows_of(c["out"])
    assert abs(c["A"][r] - c["K"][r]).max() == 0.0
    assert co_check(c, co_definition, c["A"]) <= 1e-10
    near = c["info"]["nodes"][np.abs(c["basis"].mesh.p[0, c["info"]["nodes"]]) < 2 * CO_DELTA]
    change = abs(c["M"][rows_of(near)]).max(axis=1).toarray().ravel()
    assert change.min() >= 1e-6 * scale


def test_corrected_form_mutation_twin(co_case, co_definition):
    """K → s K inside the model (s K + corrected_matrix(K = s K)): 1.0, 0.5, 1.0, 2.0; the
    rows of a vertex on Γ dropped from K: 0.61; the sides swapped in K: 0.50 (tolerance 1e-10;
    true model 3e-14)."""
    c = co_case
    on_gamma = int(c["info"]["nodes"][np.argmin(np.linalg.norm(
        c["basis"].mesh.p[:, c["info"]["nodes"]] - np.array([[0.0], [0.375], [0.375]]), axis=0))])
    basis, KL = c["basis"], c["KL"]

    def build(Km):
        return (Km + corrected_matrix(basis, c["model"], PLANE, K=Km, K_local=KL)).tocsr()

    lam_s, mu_s = side_materials(basis.mesh, PLANE, plus=CO_MATS["minus"], minus=CO_MATS["plus"])
    Ksw = nlfem.assemble(basis, nlfem.LPS(CO_DELTA, lam_s, mu_s))
    assert_twin(lambda A: co_check(c, co_definition, A), c["A"],
                mutations(c["K"], drop=[on_gamma], build=build,
                          extra={"sides swapped": build(Ksw)}), tol=1e-10)
