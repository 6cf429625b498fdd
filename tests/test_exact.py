"""The exact symmetric surface model ``surface="exact"`` (nlfem.surface.exact, issue 26).

Truths: the per-element LPS matrices of the core assembly (the stress moments the one pass
records are ``(K_T U)ᵀ``), exact affine solutions of local elasticity with their traction
loads (the bar of tests/test_surface.py), the rigid motions, the eigenvalues of local P2
elasticity on the free cube (≈ the continuum).  Mutation twins: the model built on a
wrong nonlocal matrix (scaled, a row dropped, λ ↔ μ, no mirrored weights) fails the
checks that the true model passes.
"""
import numpy as np
import pytest
import scipy.sparse as sp

import nlfem
from nlfem.core.assembly import Quadrature, lps_matrix, quadrature_of
from nlfem.core.rayweights import PairWeights
from nlfem.solve import local_stiffness, rigid_modes
from nlfem.surface.exact import exact_form, exact_weights, strain_modes
from nlfem.surface.symmetric import symmetric_form, symmetric_weights

from mutations import assert_twin, mutations
from test_surface import LAM, MU, _eig, _mass, bar, bar_error, box, vbasis


def _recorded(basis, model, quad=None, every=1):
    """A pass with the mirrored weights recording the moments of every ``every``-th element."""
    quad = quadrature_of(quad)
    w0 = symmetric_weights(basis, model, quadrature=quad)
    req = np.arange(0, basis.mesh.t.shape[1], every)
    w = PairWeights(w0.elements, w0.rule, w0.shear, w0.dilatation, moments=req)
    return w0, w, lps_matrix(basis, model, quad, weights=w)


@pytest.mark.boundscheck
@pytest.mark.parametrize("case", ["P1 jittered", "P2", "lambda = mu", "element dilatation"])
def test_moments_are_the_element_matrices_times_the_strain_modes(case):
    """``B_T`` recorded in the one pass = ``(K_T U)ᵀ`` from ``lps_matrix(elements=[T])``
    over T's reach set and zero outside it (measured 1e-13); the matrix itself unchanged."""
    basis, model, *_ = bar(4 if case == "P2" else 5, "jittered" if case == "P1 jittered"
                           else "structured", degree=2 if case == "P2" else 1)
    if case == "lambda = mu":
        model = nlfem.LPS(model.horizon, 1.0, 1.0)
    quad = Quadrature(dilatation="element") if case == "element dilatation" else None
    w0, w, K = _recorded(basis, model, quad, every=5)
    assert abs(K - lps_matrix(basis, model, quadrature_of(quad), weights=w0)).max() == 0.0
    U = strain_modes(basis)
    rec = w.record
    worst = 0.0
    for s, T in enumerate(rec["elements"]):
        KT = lps_matrix(basis, model, quadrature_of(quad), elements=np.array([T]), weights=w0)
        ref = (KT @ U).reshape(-1, 3, 6)
        cols = rec["cols"][rec["cptr"][s]:rec["cptr"][s + 1]]
        B = rec["data"][rec["ptr"][s]:rec["ptr"][s + 1]].reshape(len(cols), 3, 6)
        out = np.ones(ref.shape[0], bool)
        out[cols] = False
        scale = np.abs(ref).max()
        worst = max(worst, np.abs(ref[cols] - B).max() / scale, np.abs(ref[out]).max() / scale)
    assert worst <= 1e-11


@pytest.fixture(scope="module")
def bars():
    out = {}
    for n, kind, degree in ((4, "structured", 1), (4, "jittered", 1), (4, "oblique", 1),
                            (6, "jittered", 1), (3, "structured", 2)):
        basis, model, F, D, uI = bar(n, kind, degree)
        out[n, kind, degree] = (basis, model, F, D, uI,
                                nlfem.assemble(basis, model, surface="exact"))
    return out


@pytest.mark.parametrize("case", [(4, "structured", 1), (4, "jittered", 1), (4, "oblique", 1),
                                  (6, "jittered", 1), (3, "structured", 2)])
def test_exact_patch_test(bars, case):
    """Uniaxial tension of the bar with free lateral faces: the solve ≤ 1e-8 (measured
    1e-13), every free row of the affine solution to 1e-10 of the load; the symmetric model
    misses by 0.3–2 % (the same energy, another first variation)."""
    basis, model, F, D, uI, A = bars[case]
    err, res = bar_error(A, F, D, uI, basis)
    assert err <= 1e-8
    assert res <= 1e-10
    err_s, _ = bar_error(nlfem.assemble(basis, model, surface="symmetric"), F, D, uI, basis)
    assert err_s >= 1e-3


@pytest.mark.parametrize("case", [(4, "jittered", 1), (3, "structured", 2)])
def test_exact_is_symmetric_psd_with_six_rigid_modes(bars, case):
    """Symmetric to 1e-14, smallest eigenvalue ≥ −1e-12 × largest, exactly six eigenvalues
    below 1e-10 × largest, and the rigid motions in the kernel."""
    basis, model, F, D, uI, A = bars[case]
    assert abs(A - A.T).max() <= 1e-14 * abs(A).max()
    ev = np.linalg.eigvalsh(A.toarray())
    assert ev[0] >= -1e-12 * ev[-1]
    assert int((np.abs(ev) < 1e-10 * ev[-1]).sum()) == 6
    R = rigid_modes(basis)
    assert np.abs(A @ R).max() <= 1e-11 * abs(A).max() * np.abs(R).max()


def test_exact_every_row_of_every_affine_field():
    """``A U = K_loc U`` for the six strain modes on every row (1e-10 relative, measured 2e-12), with the
    default cells on a structured cube (the plain LPS rows farther in are exact there)
    and on a jittered one with ``width=inf`` (cells everywhere)."""
    for jitter, surface in ((0.0, "exact"), (0.2, nlfem.Surface("exact", width=float("inf")))):
        basis = vbasis(box((1.0, 1.0, 1.0), 1 / 6, jitter=jitter))
        model = nlfem.LPS(1 / 3, LAM, MU)
        A = nlfem.assemble(basis, model, surface=surface)
        U = strain_modes(basis)
        KU = local_stiffness(basis, LAM, MU) @ U
        assert np.abs(A @ U - KU).max() <= 1e-10 * np.abs(KU).max()


def patch_defect(basis, A):
    """The largest ``|(A − K_loc) U|`` over the six strain modes, relative to ``|K_loc U|``."""
    U = strain_modes(basis)
    KU = local_stiffness(basis, LAM, MU) @ U
    return float(np.abs(A @ U - KU).max() / np.abs(KU).max())


@pytest.mark.parametrize("jitter, h", [(0.0, 1 / 6), (0.2, 1 / 8)])
def test_default_band_widens_where_plain_rows_carry_a_defect(jitter, h):
    """A 2³ block (δ = 0.2) with rows no band cell's patch reaches.  Structured (h = 1/6):
    those rows are exact plain LPS rows, the default corrects the band only (10320 of
    10368 cells) and is exact on every row.  Jittered (h = 1/8): plain LPS rows there carry a
    quadrature defect (7.5e-3 of the largest defect row) that the band's correction cannot
    balance (``Σ H_T`` is orthogonal to the affine fields), so the default widens to every
    element and is exact again (measured 1e-11); an explicit finite width warns."""
    basis = vbasis(box((2.0, 2.0, 2.0), h, jitter=jitter))
    model = nlfem.LPS(0.2, LAM, MU)
    info = {}
    w = exact_weights(basis, model)
    K = lps_matrix(basis, model, quadrature_of(None), weights=w)
    A = exact_form(basis, model, "exact", K=K, weighted=w, info=info)
    assert patch_defect(basis, A) <= 1e-10
    ne = basis.mesh.t.shape[1]
    if jitter:
        assert info["extended"] and info["cells"] == ne
        with pytest.warns(RuntimeWarning, match="not exact for affine fields"):
            nlfem.assemble(basis, model, surface=nlfem.Surface("exact", width=0.5))
    else:
        assert not info["extended"] and info["cells"] < ne


def test_exact_mutation_twin():
    """The model built on the true ``K_s`` passes the row-wise patch check (measured
    1e-13, tolerance 1e-10); built on ``s K_s`` (s = 0, 0.5, 2, −1), on ``K_s`` with the rows
    of one boundary dof dropped, with λ ↔ μ, or on the plain K (no mirrored weights) it
    fails: the correction can only repair a matrix whose energy is exact on the affine
    fields (``Uᵀ R = 0``), which each of those is not."""
    basis = vbasis(box((1.0, 0.5, 0.5), 0.25, jitter=0.2))
    model = nlfem.LPS(0.5, LAM, MU)
    w = exact_weights(basis, model)
    quad = quadrature_of(None)
    Ks = lps_matrix(basis, model, quad, weights=w)
    rec = dict(w.record)

    def build(K):
        wk = PairWeights(w.elements, w.rule, w.shear, w.dilatation, moments=w.moments)
        wk.record.update(rec)
        return exact_form(basis, model, "exact", K=K, weighted=wk)

    swapped = lps_matrix(basis, nlfem.LPS(0.5, MU, LAM), quad,
                         weights=symmetric_weights(basis, model, quadrature=quad))
    g = int(np.argmin(np.linalg.norm(basis.mesh.p - np.array([[0.5], [0.25], [0.0]]), axis=0)))
    assert_twin(lambda A: patch_defect(basis, A), build(Ks),
                mutations(Ks, drop=[g], build=build,
                          extra={"lambda <-> mu": build(swapped),
                                 "plain K": build(nlfem.assemble(basis, model))}), tol=1e-10)


def test_cube_eigenvalues_exact():
    """Free 5³ cube, δ = 2h, eigenvalues 7–12 against local P2 (≈ the continuum): exact
    within 7 % (measured 6.1 %; symmetric 6.3 %, plain 44 %).  Twin: the exact model built
    on the plain K or on K_s/2 has spurious near-zero modes (−100 %)."""
    basis = vbasis(box((1.0, 1.0, 1.0), 0.2))
    model = nlfem.LPS(0.4, LAM, MU)
    M = _mass(basis)
    b2 = vbasis(basis.mesh, 2)
    w2 = _eig(local_stiffness(b2, LAM, MU), _mass(b2), True)
    w = exact_weights(basis, model)
    Ks = lps_matrix(basis, model, quadrature_of(None), weights=w)
    rec = dict(w.record)

    def build(K):
        wk = PairWeights(w.elements, w.rule, w.shear, w.dilatation, moments=w.moments)
        wk.record.update(rec)
        return exact_form(basis, model, "exact", K=K, weighted=wk)

    def dev(A):
        return float(np.abs(_eig(A, M, True) / w2 - 1).max())

    assert_twin(dev, build(Ks), {"plain K": build(nlfem.assemble(basis, model)),
                                 "K_s / 2": build(0.5 * Ks)}, tol=0.07)
    assert dev(nlfem.assemble(basis, model)) >= 0.35


def test_exact_through_add_models_equals_assemble():
    """``exact_form`` on a plain K (it runs its own pass) = ``assemble(surface="exact")``."""
    basis, model, *_ = bar(4, "jittered")
    A = nlfem.assemble(basis, model, surface="exact")
    B = exact_form(basis, model, "exact", K=nlfem.assemble(basis, model))
    assert abs(A - B).max() <= 1e-13 * abs(A).max()


@pytest.mark.parametrize("kw, match", [
    (dict(surface=nlfem.Surface("exact", degree=2)), "no degree"),
    (dict(surface=nlfem.Surface("exact", weights="shear")), "weights='full'"),
    (dict(surface="exact", interface=nlfem.Interface(nlfem.Plane([1, 0, 0], [0.5, 0, 0]))),
     "interface variant"),
])
def test_exact_refuses_what_it_cannot_do(kw, match):
    basis, model, *_ = bar(3, "structured")
    with pytest.raises(ValueError, match=match):
        nlfem.assemble(basis, model, **kw)


def test_exact_refused_in_a_region():
    basis, model, *_ = bar(3, "structured")
    with pytest.raises(ValueError, match="region"):
        exact_form(basis, model, "exact", K=sp.csr_matrix((basis.N, basis.N)),
                   rows=np.arange(3))


# --------------------------------------------------------------------------- interfaces
def _bimaterial_bar(contrast):
    import test_corrected as tc

    basis, plane, model, mats = tc.bar(contrast)
    return basis, plane, model, mats, tc


@pytest.mark.parametrize("contrast", [10, 100])
def test_interface_exact_patch_test(contrast):
    """``Interface(Γ, "exact")`` (the sides glued at Γ, each with the exact model on Γ):
    every piecewise-linear bimaterial solution (tension, shear, generic) satisfies every row
    away from the clamped layer to 1e-10 (measured 4e-14 … 2e-13), plain LPS misses by
    1e-2 … 0.2; symmetric to 1e-14, positive semi-definite, six rigid modes."""
    from nlfem.pointwise.elasticity import bimaterial_gradient
    from nlfem.solve import interpolate, layer_dofs

    basis, plane, model, mats, tc = _bimaterial_bar(contrast)
    A = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "exact"))
    K = nlfem.assemble(basis, model)
    D = layer_dofs(basis, 2 * tc.DELTA)
    for field in sorted(tc.GRADS):
        Am = tc.GRADS[field]
        uI = interpolate(basis, tc.pl_field(plane, Am, bimaterial_gradient(Am, plane.n, *mats)))
        assert tc._residual(A, uI, D) <= 1e-10
        assert tc._residual(K, uI, D) >= 1e-3
    assert abs(A - A.T).max() <= 1e-14 * abs(A).max()
    if contrast == 100:
        ev = np.linalg.eigvalsh(A.toarray())
        assert ev[0] >= -1e-12 * ev[-1]
        assert int((np.abs(ev) < 1e-10 * ev[-1]).sum()) == 6


def test_interface_and_surface_exact_together():
    """Bimaterial bar with free lateral faces (tests/test_surface.py's case, contrast 10,
    ν 0.45 / 0.2): ``Interface(Γ, "exact")`` with ``surface="exact"`` reproduces the exact
    piecewise-linear solution on every free row (1e-10) and in the solve (1e-8); symmetric."""
    from nlfem.solve import solve
    from test_surface import bimaterial_bar_with_free_faces, rel_l2

    basis, plane, model, uI, F, D, free = bimaterial_bar_with_free_faces()
    A = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "exact"), surface="exact")
    assert np.abs((A @ uI - F)[free]).max() <= 1e-10 * np.abs(A @ uI).max()
    assert abs(A - A.T).max() <= 1e-14 * abs(A).max()
    uh, _ = solve(A, F, D, uI, method="direct")
    assert rel_l2(basis, uh, uI) <= 1e-8


def test_interface_exact_on_a_non_planar_interface():
    """A cube inclusion (Γ with edges and corners, ``FacetInterface``), contrast 10, the free
    body with ``surface="exact"``: ``A u = K_loc u`` on every row for affine fields (the
    interface traction jump included: these fields are no bimaterial solutions), 1e-10;
    the symmetric model with bonds across Γ misses.  Twin: the same glued
    construction with each side's mirrored matrix scaled (0.5, 2) or its moments' patch
    correction dropped (the symmetric model per side) fails."""
    import nlfem.surface.exact as ex
    from nlfem.interface import FacetInterface
    from nlfem.solve import interpolate

    mesh = box((1.0, 1.0, 1.0), 1 / 8)
    c = mesh.p[:, mesh.t].mean(axis=1)
    inner = np.flatnonzero(np.all(np.abs(c - 0.5) < 0.25, axis=0))
    outer = np.setdiff1d(np.arange(mesh.t.shape[1]), inner)
    mesh = mesh.with_subdomains({"matrix": outer, "inclusion": inner})
    basis = vbasis(mesh)
    gamma = FacetInterface(mesh, minus="matrix", plus="inclusion")
    lam = np.where(np.isin(np.arange(mesh.t.shape[1]), inner), 10 * LAM, LAM)
    mu = np.where(np.isin(np.arange(mesh.t.shape[1]), inner), 10 * MU, MU)
    model = nlfem.LPS(1 / 4, lam, mu)
    Kl = local_stiffness(basis, lam, mu)
    rng = np.random.default_rng(3)
    fields = [interpolate(basis, lambda x, G=rng.normal(size=(3, 3)):
                          np.einsum("ij,j...->i...", G, x)) for _ in range(2)]

    def check(A):
        return max(float(np.abs(A @ u - Kl @ u).max() / np.abs(Kl @ u).max()) for u in fields)

    def glued():
        return nlfem.assemble(basis, model, interface=nlfem.Interface(gamma, "exact"),
                              surface="exact")

    true = glued()
    mutated = {}
    original = ex._corrected_energy
    try:
        for s in (0.5, 2.0):
            def scaled(basis_, Ks, U, R, rec, sel, info, s=s):
                return original(basis_, s * Ks, U, R + Ks @ U - s * (Ks @ U), rec, sel, info)
            ex._corrected_energy = scaled
            mutated[f"K_s x {s:g}"] = glued()
        ex._corrected_energy = lambda basis_, Ks, U, R, rec, sel, info: Ks
        mutated["no correction"] = glued()
    finally:
        ex._corrected_energy = original
    assert_twin(check, true, mutated, tol=1e-10)
    assert check(nlfem.assemble(basis, model, surface="symmetric")) >= 1e-3   # bonds across Γ


def test_thin_beam_nu045_has_no_negative_eigenvalue():
    """The thin cantilever 2 × 0.5 × 0.5 at h = 1/4, δ = 2h (two cells across, δ the whole
    thickness), ν = 0.45, clamped by the layer x ≤ 0: the generalized eigenvalues of
    ``(A_FF, K_loc,FF)`` on the free dofs are real and positive for the exact model
    (smallest measured 0.073; the corrected model has real parts down to −0.31 here,
    docs/surfaces.md)."""
    import scipy.linalg as sla

    lam, mu = nlfem.lame_from_young(1.0, 0.45)
    h = 0.25
    mesh = box((2.0, 0.5, 0.5), h, x0=-2 * 2 * h)
    basis = vbasis(mesh)
    model = nlfem.LPS(2 * h, lam, mu)
    A = nlfem.assemble(basis, model, surface="exact")
    Kl = local_stiffness(basis, lam, mu)
    free = np.flatnonzero(basis.doflocs[0] > 1e-9 * h)
    w = sla.eigh(A[free][:, free].toarray(), Kl[free][:, free].toarray(), eigvals_only=True)
    assert w[0] > 0.05
    Kc = nlfem.assemble(basis, model, surface="corrected")
    wc = sla.eigvals(Kc[free][:, free].toarray(), Kl[free][:, free].toarray())
    assert wc.real.min() < 0                          # the corrected model is not stable here


def test_interface_exact_on_a_sphere():
    """A sphere inclusion (Gmsh, curved Γ, contrast 10) with free faces: ``A u = K_loc u`` on
    every row for affine fields (1e-10; measured 7e-14), symmetric to 1e-14."""
    pytest.importorskip("gmsh")
    from nlfem.app.meshes import sphere_inclusion
    from nlfem.interface import FacetInterface
    from nlfem.solve import interpolate

    mesh = sphere_inclusion(h=0.2, size=1.0, radius=0.3)
    basis = vbasis(mesh)
    inc = np.zeros(mesh.t.shape[1], bool)
    inc[mesh.subdomains["inclusion"]] = True
    lam, mu = np.where(inc, 10 * LAM, LAM), np.where(inc, 10 * MU, MU)
    model = nlfem.LPS(0.3, lam, mu)
    A = nlfem.assemble(basis, model, interface=nlfem.Interface(FacetInterface(mesh), "exact"),
                       surface="exact")
    Kl = local_stiffness(basis, lam, mu)
    rng = np.random.default_rng(1)
    for _ in range(2):
        G = rng.normal(size=(3, 3))
        u = interpolate(basis, lambda x: np.einsum("ij,j...->i...", G, x))
        assert np.abs(A @ u - Kl @ u).max() <= 1e-10 * np.abs(Kl @ u).max()
    assert abs(A - A.T).max() <= 1e-14 * abs(A).max()
