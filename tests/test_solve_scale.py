"""Solving at scale (issue 8 §4): AMG-CG, the matrix-free operator, method="auto", bad inputs."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import nlfem
from nlfem.loads import layer_dofs
from nlfem.matrix_free import matrix_free_operator
from nlfem.solve import solve
from nlfem.solvers import factorization_estimate

from core_helpers import box_mesh, vector_basis

N_BODY = 4
H = 1.0 / N_BODY
DELTA = 2 * H


@pytest.fixture(scope="module")
def box():
    mesh = box_mesh(N_BODY, jitter=0.2, seed=3)
    return mesh, vector_basis(mesh)


@pytest.fixture(scope="module")
def small_system(box):
    mesh, basis = box
    model = nlfem.LPS(DELTA, 1.5, 1.0)
    K = nlfem.assemble(basis, model)
    return basis, model, K, np.ones(basis.N), clamped(basis)


def clamped(basis):
    """Dofs on the face x = 0 (free surfaces elsewhere: the hard case for the solvers)."""
    return basis.get_dofs(lambda x: x[0] < 1e-12).all()


def condensed(K, f, D):
    n = K.shape[0]
    free = np.setdiff1d(np.arange(n), D)
    return K[free][:, free].toarray(), f[free], free


def error_bound(A, b, tol):
    """‖u − u*‖ ≤ ‖A⁻¹‖ ‖A u − b‖ ≤ tol ‖b‖ / λ_min(A) for SPD A and relative residual tol."""
    lam_min = np.linalg.eigvalsh(A)[0]
    assert lam_min > 0
    return tol * np.linalg.norm(b) / lam_min


@pytest.mark.parametrize("nu", [0.0, 0.25, 0.45])
def test_amg_cg_converges_and_matches_direct(box, nu):
    mesh, basis = box
    lam, mu = nlfem.lame_from_young(1.0, nu)
    model = nlfem.LPS(DELTA, lam, mu)
    K = nlfem.assemble(basis, model)
    D = clamped(basis)
    f = np.random.default_rng(1).standard_normal(basis.N)
    A, b, free = condensed(K, f, D)
    exact = np.linalg.solve(A, b)
    ud, infod = solve(K, f, D, method="direct")
    assert infod["method"] == "direct" and infod["iterations"] == 0
    np.testing.assert_allclose(ud[free], exact, rtol=0, atol=1e-10 * np.abs(exact).max())
    tol, maxiter = 1e-10, 500
    uc, info = solve(K, f, D, method="amg-cg", basis=basis, model=model, tol=tol,
                     maxiter=maxiter)
    assert info["method"] == "cg" and info["preconditioner"] == "amg-local"
    assert info["amg_levels"] >= 2                      # a real hierarchy, not a coarse solve
    assert 0 < info["iterations"] <= maxiter
    assert info["residual"] <= tol
    # relative difference to the direct solve within what the residual tolerance allows
    rel = np.linalg.norm(uc - ud) / np.linalg.norm(ud)
    assert rel <= 1.01 * error_bound(A, b, tol) / np.linalg.norm(ud)
    assert np.all(uc[D] == 0)
    # the nonlocal shear matrix as preconditioner: also converges, and in fewer iterations
    us, infos = solve(K, f, D, method="cg", basis=basis, model=model, preconditioner="shear",
                      tol=tol, maxiter=maxiter)
    assert infos["preconditioner"] == "amg-shear"
    assert 0 < infos["iterations"] < info["iterations"]
    assert np.linalg.norm(us - ud) <= 1.01 * error_bound(A, b, tol)


def test_cg_reports_non_convergence(small_system):
    basis, model, K, f, D = small_system
    with pytest.raises(RuntimeError, match="did not converge to tol=1e-10 in 2 iterations"):
        solve(K, f, D, method="cg", basis=basis, model=model, maxiter=2)


def _materials(kind, mesh):
    rng = np.random.default_rng(7)
    ne = mesh.t.shape[1]
    if kind == "homogeneous":
        return 2.5, 1.0
    if kind == "per-element":
        return rng.uniform(0.5, 4.0, ne), rng.uniform(0.5, 1.5, ne)
    return (lambda x: 2.0 + np.sin(3 * x[0]) * x[1], lambda x: 1.0 + 0.3 * x[2] ** 2)


@pytest.mark.parametrize("kind", ["homogeneous", "per-element", "callable"])
def test_matrix_free_operator_equals_assembled(box, kind):
    mesh, basis = box
    lam, mu = _materials(kind, mesh)
    model = nlfem.LPS(DELTA, lam, mu)
    K = nlfem.assemble(basis, model)
    op = matrix_free_operator(basis, model)
    assert op.shape == K.shape and isinstance(op, spla.LinearOperator)
    U = np.random.default_rng(2).standard_normal((basis.N, 2))
    for u in U.T:
        assert np.linalg.norm(op @ u - K @ u) <= 1e-12 * np.linalg.norm(K @ u)
    assert np.linalg.norm(op.matmat(U) - K @ U) <= 1e-12 * np.linalg.norm(K @ U)
    assert op.nbytes == (op.Ks.data.nbytes + op.Ks.indices.nbytes + op.Ks.indptr.nbytes
                         + op.D.data.nbytes + op.D.indices.nbytes + op.D.indptr.nbytes
                         + op.c.nbytes)
    # restricted to the free dofs as condensation restricts K
    D = clamped(basis)
    free = np.setdiff1d(np.arange(basis.N), D)
    opF = op.restrict(free)
    v = U[free, 0]
    Kv = K[free][:, free] @ v
    assert np.linalg.norm(opF @ v - Kv) <= 1e-12 * np.linalg.norm(Kv)
    # the solve through it matches the assembled solve
    f = np.random.default_rng(3).standard_normal(basis.N)
    ud, _ = solve(K, f, D, method="direct")
    tol = 1e-10
    um, info = solve(op, f, D, tol=tol)
    assert info["method"] == "cg" and info["preconditioner"] == "amg-shear"
    assert "LinearOperator" in info["reason"] and 0 < info["iterations"] <= 2000
    A, b, _ = condensed(K, f, D)
    assert np.linalg.norm(um - ud) <= 1.01 * error_bound(A, b, tol)


def test_matrix_free_operator_p2():
    mesh = box_mesh(2, jitter=0.2, seed=1)
    basis = vector_basis(mesh, degree=2)
    model = nlfem.LPS(1.0, 3.0, 1.0)                   # δ = 2h
    K = nlfem.assemble(basis, model)
    op = matrix_free_operator(basis, model)
    u = np.random.default_rng(4).standard_normal(basis.N)
    assert np.linalg.norm(op @ u - K @ u) <= 1e-12 * np.linalg.norm(K @ u)


def test_matrix_free_lambda_equal_mu_stores_no_dilatation(box):
    mesh, basis = box
    op = matrix_free_operator(basis, nlfem.LPS(DELTA, 1.0, 1.0))
    assert op.D.shape[0] == 0 and op.c.size == 0
    K = nlfem.assemble(basis, nlfem.LPS(DELTA, 1.0, 1.0))
    assert abs(op.Ks - K).max() == 0


def test_auto_chooses_by_estimate_and_says_why(small_system):
    basis, model, K, _, _ = small_system
    D = layer_dofs(basis, 0.0)
    f = np.random.default_rng(5).standard_normal(basis.N)
    u1, i1 = solve(K, f, D, basis=basis, model=model)
    assert i1["method"] == "direct" and i1["reason"].startswith("direct factorisation predicted")
    est = i1["estimate"]
    n, nnz = i1["free_dofs"], i1["nnz"]
    assert est["direct_fill"] == factorization_estimate(n, nnz)["fill"]
    # the prediction against SuperLU's actual factor of this matrix
    assert 0.5 <= est["direct_fill"] / i1["factor_nnz"] <= 2.0
    u2, i2 = solve(K, f, D, basis=basis, model=model, memory_limit=1e3)
    assert i2["method"] == "cg" and "> memory limit" in i2["reason"]
    assert np.linalg.norm(u2 - u1) <= 1e-8 * np.linalg.norm(u1)


def test_factorization_estimate_grows_faster_than_dofs():
    """Fill per dof grows like n^(1/3) r^(2/3): 8× the dofs at the same row length is 16× fill."""
    a = factorization_estimate(10 ** 5, 1500 * 10 ** 5)
    b = factorization_estimate(8 * 10 ** 5, 1500 * 8 * 10 ** 5)
    extra_a = a["fill"] - 1500 * 10 ** 5
    extra_b = b["fill"] - 1500 * 8 * 10 ** 5
    assert extra_b / extra_a == pytest.approx(16.0, rel=1e-12)
    assert factorization_estimate(10, 100)["fill"] == 100.0          # capped at the dense n²


# ----------------------------------------------------------------------------------------
# bad inputs: one clear ValueError each
# ----------------------------------------------------------------------------------------


def test_bad_shapes_and_values(small_system):
    basis, model, K, f, D = small_system
    n = basis.N
    with pytest.raises(ValueError, match=r"K must be square, got shape \(%d, %d\)" % (n, n - 3)):
        solve(K[:, :-3], f, D)
    with pytest.raises(ValueError, match=r"load vector has shape \(%d,\), expected" % (n - 1)):
        solve(K, f[:-1], D)
    Kn = K.copy()
    Kn.data[5] = np.nan
    with pytest.raises(ValueError, match="K contains non-finite entries"):
        solve(Kn, f, D)
    fn = f.copy()
    fn[7] = np.inf
    with pytest.raises(ValueError, match="load vector f contains non-finite"):
        solve(K, fn, D)
    x = np.zeros(n)
    x[D[0]] = np.nan
    with pytest.raises(ValueError, match=r"prescribed values x\[D\] contain non-finite"):
        solve(K, f, D, x)
    with pytest.raises(ValueError, match="prescribed-value vector x has shape"):
        solve(K, f, D, np.zeros(n + 1))
    with pytest.raises(ValueError, match=r"prescribed dofs D must lie in \[0, %d\)" % n):
        solve(K, f, np.append(D, n))
    with pytest.raises(ValueError, match="D must hold integer dof indices"):
        solve(K, f, D.astype(float))
    with pytest.raises(ValueError, match="all dofs are prescribed"):
        solve(K, f, np.arange(n))
    with pytest.raises(ValueError, match="K must be a scipy sparse matrix"):
        solve("K", f, D)
    with pytest.raises(ValueError, match="unknown solver method 'lu'"):
        solve(K, f, D, method="lu")
    with pytest.raises(ValueError, match="tol must lie in"):
        solve(K, f, D, tol=0.0)
    with pytest.raises(ValueError, match="maxiter must be a positive integer"):
        solve(K, f, D, maxiter=0)
    with pytest.raises(ValueError, match="memory_limit must be a positive number"):
        solve(K, f, D, memory_limit=-1)


def test_free_body_is_refused(small_system):
    basis, model, K, f, D = small_system
    with pytest.raises(ValueError, match=r"leave 6 rigid-body mode\(s\) free \(no dofs prescribed\)"):
        solve(K, f, basis=basis)
    with pytest.raises(ValueError, match=r"leave 3 rigid-body mode\(s\) free \(no dofs prescribed\)"):
        solve(K, f)                                       # without a basis: the translations
    # one node fixed: the three rotations about it remain
    with pytest.raises(ValueError, match=r"leave 3 rigid-body mode\(s\) free \(3 prescribed\)"):
        solve(K, f, D[:3], basis=basis, method="direct")
    # a singular matrix the mode check cannot see: the factorisation says so
    S = sp.identity(6, format="csr")
    S = sp.csr_matrix(S.multiply(np.array([1, 1, 0, 1, 1, 1.0])))
    with pytest.raises(ValueError, match="K is singular"):
        solve(S, np.ones(6) * [1, 1, 0, 1, 1, 1], [0], method="direct")


def test_non_symmetric_with_cg_is_refused(small_system):
    basis, model, K, f, D = small_system
    E = sp.random(K.shape[0], K.shape[0], density=1e-3, random_state=0, format="csr")
    Kn = (K + 1e-2 * abs(K).max() * (E - E.T)).tocsr()
    with pytest.raises(ValueError, match="method='cg' needs a symmetric K"):
        solve(Kn, f, D, method="cg", basis=basis)
    with pytest.raises(ValueError, match="symmetric=True but K is not symmetric"):
        solve(Kn, f, D, symmetric=True)
    # GMRES and direct solve it, and agree
    ug, ig = solve(Kn, f, D, method="gmres", basis=basis, model=model)
    ud, idd = solve(Kn, f, D, method="direct")
    assert ig["method"] == "gmres" and not idd["symmetric"]
    assert np.linalg.norm(ug - ud) <= 1e-7 * np.linalg.norm(ud)


def test_bad_operator_and_preconditioner(small_system):
    basis, model, K, f, D = small_system
    op = matrix_free_operator(basis, model)
    with pytest.raises(ValueError, match="method='direct' needs an assembled sparse K"):
        solve(op, f, D, method="direct")
    with pytest.raises(ValueError, match="preconditioner='system' needs an assembled sparse K"):
        solve(op, f, D, preconditioner="system")
    with pytest.raises(ValueError, match="unknown preconditioner 'ilu'"):
        solve(K, f, D, method="cg", preconditioner="ilu")
    with pytest.raises(ValueError, match=r"preconditioner='local' needs basis= and model="):
        solve(K, f, D, method="cg", preconditioner="local")
    with pytest.raises(ValueError, match=r"preconditioner matrix has shape \(3, 3\)"):
        solve(K, f, D, method="cg", preconditioner=sp.identity(3))
    with pytest.raises(ValueError, match="matrix_free_operator needs the 'rays' quadrature"):
        matrix_free_operator(basis, model,
                             quadrature=nlfem.core.assembly.Quadrature(strategy="indicator"))
    with pytest.raises(ValueError, match="model must be an nlfem.LPS"):
        matrix_free_operator(basis, (DELTA, 1.0, 1.0))
