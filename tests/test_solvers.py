"""The solver registry (issue 16 §2): built-in strategies against scipy's spsolve, a
user-registered strategy reached from solve() and from a scene, unknown names, auto's reason."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import nlfem
import nlfem.solve as nlsolve
from nlfem import solvers
from nlfem.app.scene import SceneError, parse_scene
from nlfem.matrix_free import matrix_free_operator
from nlfem.solve import solve
from nlfem.solvers import factorization_estimate, iterative_estimate

from core_helpers import box_mesh, vector_basis

DELTA = 2.0 / 3.0                                   # 2h on the 3-cell body


@pytest.fixture(scope="module")
def system():
    """A clamped LPS block with prescribed non-zero values on the face x = 0."""
    mesh = box_mesh(3, jitter=0.2, seed=5)
    basis = vector_basis(mesh)
    model = nlfem.LPS(DELTA, 1.5, 1.0)
    K = nlfem.assemble(basis, model)
    D = basis.get_dofs(lambda x: x[0] < 1e-12).all()
    rng = np.random.default_rng(11)
    f = rng.standard_normal(basis.N)
    x = np.zeros(basis.N)
    x[D] = 0.01 * rng.standard_normal(D.size)
    return basis, model, K, f, D, x


def truth(K, f, D, x):
    """Independent truth: condense by hand, scipy.sparse.linalg.spsolve on K_FF."""
    n = K.shape[0]
    free = np.setdiff1d(np.arange(n), D)
    xd = np.zeros(n)
    xd[D] = x[D]
    A = sp.csr_matrix(K)[free][:, free].tocsc()
    b = f[free] - (K @ xd)[free]
    u = xd.copy()
    u[free] = spla.spsolve(A, b)
    return u, A, b, free


def error_bound(A, b, tol):
    """‖u − u*‖ ≤ ‖A⁻¹‖ ‖A u − b‖ ≤ tol ‖b‖ / σ_min(A) for relative residual ≤ tol."""
    smin = np.linalg.svd(A.toarray(), compute_uv=False)[-1]
    assert smin > 0
    return tol * np.linalg.norm(b) / smin


@pytest.fixture
def registered():
    """Register strategies for one test, then remove them (the registry is global)."""
    names = []

    def reg(name, fn, **kw):
        solvers.register(name, fn, **kw)
        names.append(name)
        return fn

    yield reg
    for nm in names:
        if nm in solvers.methods():
            solvers.unregister(nm)


def test_builtin_names_and_methods():
    assert solvers.methods()[:4] == ("auto", "direct", "cg", "gmres")
    assert {"amg-cg", "amg-gmres"} <= set(solvers.methods(aliases=True))
    assert nlsolve.METHODS == solvers.methods()
    assert solvers.get("amg-cg") == ("cg", solvers.cg)
    assert solvers.get("amg-gmres") == ("gmres", solvers.gmres)


@pytest.mark.parametrize("method", ["direct", "cg", "gmres", "auto", "amg-cg", "amg-gmres"])
def test_builtin_strategy_matches_spsolve(system, method):
    basis, model, K, f, D, x = system
    u_ref, A, b, free = truth(K, f, D, x)
    tol = 1e-10
    u, info = solve(K, f, D, x, method=method, basis=basis, model=model, tol=tol)
    assert np.array_equal(u[D], x[D])
    assert info["free_dofs"] == free.size and info["nnz"] == A.nnz and info["symmetric"]
    canon = {"amg-cg": "cg", "amg-gmres": "gmres"}.get(method, method)
    if canon == "auto":
        assert info["method"] == "direct"            # 144 free dofs: the factorisation wins
        assert info["reason"].startswith("direct factorisation predicted")
    else:
        assert info["method"] == canon and info["reason"] == "requested"
    res = np.linalg.norm(A @ u[free] - b) / np.linalg.norm(b)
    assert info["residual"] == pytest.approx(res, rel=1e-6, abs=1e-15)
    if info["method"] == "direct":
        assert info["iterations"] == 0 and info["factor_nnz"] >= A.nnz
        assert np.linalg.norm(u - u_ref) <= 1e-10 * np.linalg.norm(u_ref)
    else:
        assert info["preconditioner"] == "amg-local" and info["amg_levels"] >= 2
        assert 0 < info["iterations"] <= 2000 and info["residual"] <= tol
        assert np.linalg.norm(u - u_ref) <= 1.01 * error_bound(A, b, tol)


@pytest.mark.parametrize("method", ["direct", "cg", "gmres", "auto"])
def test_strategy_on_a_hand_built_problem(system, method):
    """A strategy called through the registry alone: the default preconditioner (AMG on A)."""
    basis, model, K, f, D, x = system
    u_ref, A, b, free = truth(K, f, D, x)
    pb = solvers.Problem(A=A.tocsr(), b=b, free=free, n=K.shape[0], symmetric=True)
    tol = 1e-9
    uf, info = solvers.run_strategy(method, pb, solvers.SolverOptions(tol=tol, maxiter=500))
    assert uf.shape == (free.size,)
    if info["method"] == "direct":
        assert np.linalg.norm(uf - u_ref[free]) <= 1e-10 * np.linalg.norm(u_ref[free])
    else:
        assert info["preconditioner"] == "amg-system" and info["residual"] <= tol
        assert np.linalg.norm(uf - u_ref[free]) <= 1.01 * error_bound(A, b, tol)


def test_gmres_and_direct_on_a_non_symmetric_system(system):
    basis, model, K, f, D, x = system
    E = sp.random(K.shape[0], K.shape[0], density=5e-3, random_state=2, format="csr")
    Kn = (K + 1e-2 * abs(K).max() * (E - E.T)).tocsr()
    u_ref, A, b, free = truth(Kn, f, D, x)
    tol = 1e-10
    ug, ig = solve(Kn, f, D, x, method="gmres", basis=basis, model=model, tol=tol)
    assert ig["method"] == "gmres" and not ig["symmetric"] and ig["residual"] <= tol
    assert np.linalg.norm(ug - u_ref) <= 1.01 * error_bound(A, b, tol)
    ud, idd = solve(Kn, f, D, x, method="direct")
    assert np.linalg.norm(ud - u_ref) <= 1e-10 * np.linalg.norm(u_ref)
    # auto on a non-symmetric K with no memory for a factor: GMRES, and it says why
    ua, ia = solve(Kn, f, D, x, basis=basis, model=model, memory_limit=1e3, tol=tol)
    assert ia["method"] == "gmres" and "> memory limit" in ia["reason"]
    assert np.linalg.norm(ua - u_ref) <= 1.01 * error_bound(A, b, tol)


@pytest.mark.parametrize("method", ["cg", "gmres"])
def test_large_k_is_condensed_as_an_operator(system, monkeypatch, method):
    """Above ``CONDENSE_COPY_NNZ`` the Krylov methods use ``v ↦ (K [0; v])_F`` instead of a
    copy of ``K_FF``: the same solution (spsolve truth, residual bound) and it says so;
    ``preconditioner="system"`` (AMG on K_FF itself) still copies."""
    basis, model, K, f, D, x = system
    u_ref, A, b, free = truth(K, f, D, x)
    tol = 1e-10
    u0, i0 = solve(K, f, D, x, method=method, basis=basis, model=model, tol=tol)
    assert i0["condensed"] == "copy"
    monkeypatch.setattr(nlsolve, "CONDENSE_COPY_NNZ", 0)
    u1, i1 = solve(K, f, D, x, method=method, basis=basis, model=model, tol=tol)
    assert i1["condensed"] == "operator" and i1["residual"] <= tol and i1["nnz"] == K.nnz
    assert np.linalg.norm(u1 - u_ref) <= 1.01 * error_bound(A, b, tol)
    assert np.all(u1[D] == x[D])
    _, i2 = solve(K, f, D, x, method=method, basis=basis, preconditioner="system", tol=tol)
    assert i2["condensed"] == "copy"


def test_auto_reports_its_reason_with_the_estimates(system):
    basis, model, K, f, D, x = system
    u_ref, A, b, free = truth(K, f, D, x)
    u, info = solve(K, f, D, x, basis=basis, model=model)
    est = factorization_estimate(free.size, A.nnz, True)
    it = iterative_estimate(free.size, A.nnz, K.shape[0])
    assert info["method"] == "direct"
    assert info["reason"] == (f"direct factorisation predicted {est['seconds']:.3g} s "
                              f"({est['bytes'] / 2 ** 30:.3g} GiB) <= AMG-cg "
                              f"{it['seconds']:.3g} s")
    assert info["estimate"]["direct_fill"] == est["fill"]
    assert info["estimate"]["iterative_seconds"] == it["seconds"]
    # too little memory for the factor: CG, with the predicted size in the reason
    limit = 1e3
    u2, i2 = solve(K, f, D, x, basis=basis, model=model, memory_limit=limit)
    assert i2["method"] == "cg" and i2["estimate"]["memory_limit"] == limit
    assert i2["reason"] == (f"direct factor predicted {est['fill']:.3g} nonzeros "
                            f"({est['bytes'] / 2 ** 30:.3g} GiB) > memory limit "
                            f"{limit / 2 ** 30:.3g} GiB")
    assert np.linalg.norm(u2 - u_ref) <= 1.01 * error_bound(A, b, 1e-10)
    # a LinearOperator: nothing to factor
    op = matrix_free_operator(basis, model)
    u3, i3 = solve(op, f, D, x)
    assert i3["method"] == "cg" and i3["reason"] == "K is a LinearOperator (nothing to factor)"
    assert "estimate" not in i3
    assert np.linalg.norm(u3 - u_ref) <= 1.01 * error_bound(A, b, 1e-10)


def test_user_strategy_dispatched_from_solve(system):
    basis, model, K, f, D, x = system
    u_ref, A, b, free = truth(K, f, D, x)
    seen = {}

    @solvers.register("test-dense")
    def dense(problem, options):
        seen.update(problem=problem, options=options)
        return np.linalg.solve(problem.A.toarray(), problem.b), {"note": "dense LU"}

    try:
        assert "test-dense" in solvers.methods() and "test-dense" in nlsolve.METHODS
        u, info = solve(K, f, D, x, method="test-dense", basis=basis, model=model, tol=1e-7,
                        maxiter=17)
    finally:
        solvers.unregister("test-dense")
    assert "test-dense" not in nlsolve.METHODS
    assert info["method"] == "test-dense" and info["reason"] == "requested"
    assert info["note"] == "dense LU" and info["iterations"] == 0
    assert np.linalg.norm(u - u_ref) <= 1e-10 * np.linalg.norm(u_ref)
    assert info["residual"] == pytest.approx(
        np.linalg.norm(A @ u[free] - b) / np.linalg.norm(b), rel=1e-6, abs=1e-15)
    # what the strategy was handed: the condensed system, computed independently above
    pb, opts = seen["problem"], seen["options"]
    assert np.array_equal(pb.free, free) and pb.n == K.shape[0] and pb.symmetric
    assert abs(pb.A - A).max() == 0 and np.allclose(pb.b, b, rtol=0, atol=1e-14)
    assert pb.basis is basis and pb.model is model and pb.near_null.shape == (free.size, 6)
    assert opts.tol == 1e-7 and opts.maxiter == 17
    # the caller's preconditioner choice is there to build on demand
    M, name, setup = solvers.build_preconditioner(pb, opts)
    assert name == "amg-local" and M.shape == (free.size, free.size) and setup >= 0


def test_register_forms_aliases_and_errors(system, registered):
    basis, model, K, f, D, x = system
    u_ref, *_ = truth(K, f, D, x)

    def plain_cg(problem, options):
        u, flag = spla.cg(problem.A, problem.b, rtol=options.tol, maxiter=options.maxiter)
        assert flag == 0
        return u, {"preconditioner": "none"}

    registered("test-cg", plain_cg, aliases=("test-cg-alias",))
    assert solvers.get("test-cg-alias") == ("test-cg", plain_cg)
    u, info = solve(K, f, D, x, method="test-cg-alias", tol=1e-12)
    assert info["method"] == "test-cg" and info["preconditioner"] == "none"
    assert np.linalg.norm(u - u_ref) <= 1e-8 * np.linalg.norm(u_ref)
    with pytest.raises(ValueError, match="solver method 'test-cg' is already registered"):
        solvers.register("test-cg", plain_cg)
    with pytest.raises(ValueError, match="solver method 'direct' is already registered"):
        solvers.register("test-other", plain_cg, aliases=("direct",))
    with pytest.raises(ValueError, match="non-empty strings without spaces"):
        solvers.register("my method", plain_cg)
    with pytest.raises(ValueError, match="must be callable"):
        solvers.register("test-none", 42)
    with pytest.raises(ValueError, match="solver method 'never' is not registered"):
        solvers.unregister("never")
    # replace=True swaps it; unregistering the strategy drops its alias too
    registered("test-cg", solvers.direct, replace=True)
    assert solve(K, f, D, x, method="test-cg")[1]["factor_nnz"] > 0
    solvers.unregister("test-cg")
    assert "test-cg-alias" not in solvers.methods(aliases=True)


def test_a_bad_strategy_result_is_caught(system, registered):
    basis, model, K, f, D, x = system
    registered("test-short", lambda problem, options: (problem.b[:-1], {}))
    with pytest.raises(ValueError, match=r"'test-short' returned a solution of shape \(\d+,\), "
                                         r"expected \(\d+,\)"):
        solve(K, f, D, x, method="test-short")
    registered("test-nan", lambda problem, options: (np.full(problem.b.size, np.nan), {}))
    with pytest.raises(ValueError, match="K is singular or numerically singular"):
        solve(K, f, D, x, method="test-nan")


def test_unknown_method_is_one_line_naming_the_choices(system, registered):
    basis, model, K, f, D, x = system
    registered("test-listed", solvers.direct)
    for bad in ("lu", None, 3):
        with pytest.raises(ValueError) as err:
            solve("not even a matrix", f, D, method=bad)      # refused before any other check
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith(f"unknown solver method {bad!r}; allowed: ")
        allowed = msg.split("allowed: ")[1].split(", ")
        assert allowed == list(solvers.methods(aliases=True))
        assert {"auto", "direct", "cg", "gmres", "amg-cg", "amg-gmres", "test-listed"} \
            <= set(allowed)


def scene_dict(method):
    return {"mesh": {"generator": "box", "n": 2, "pad": "auto"},
            "materials": {"all": {"E": 1.0, "nu": 0.25}},
            "horizon": {"delta_over_h": 1.0},
            "load": {"solution": "affine"},
            "solver": {"method": method}}


def test_scene_accepts_registered_names_and_the_run_dispatches(registered):
    from nlfem.app.study import run

    with pytest.raises(SceneError) as err:
        parse_scene(scene_dict("test-scene"))
    assert "solver.method" in str(err.value) and "gmres" in str(err.value)
    assert parse_scene(scene_dict("amg-cg")).solver.method == "amg-cg"
    calls = []

    def dense(problem, options):
        calls.append(problem.free.size)
        return np.linalg.solve(problem.A.toarray(), problem.b), {"note": "dense"}

    registered("test-scene", dense)
    scene = parse_scene(scene_dict("test-scene"))
    assert scene.solver.method == "test-scene"
    res = run(scene, progress=False, write=False)
    s = res.summary["solver"]
    assert len(calls) == 2                             # the nonlocal and the local system
    for side in ("nonlocal", "local"):
        assert s[side]["method"] == "test-scene" and s[side]["note"] == "dense"
        assert s[side]["residual"] < 1e-10
    # an affine field is reproduced by both models (the patch test): the solve was real
    e = res.summary["errors"]
    assert e["l2_nonlocal_vs_exact"] < 1e-8 and e["l2_local_vs_exact"] < 1e-8


SCENE_TOML = """\
[mesh]
generator = "box"
n = 2
pad = "auto"

[materials.all]
E = 1.0
nu = 0.25

[horizon]
delta_over_h = 1.0

[load]
solution = "affine"

[output]
name = "reg"
"""


def test_cli_takes_registered_names(tmp_path, registered, capsys):
    import json

    from nlfem.app.cli import main

    scene = tmp_path / "reg.toml"
    scene.write_text(SCENE_TOML)
    registered("test-cli", lambda problem, options: (
        np.linalg.solve(problem.A.toarray(), problem.b), {"note": "from the CLI"}))
    rc = main(["run", str(scene), "--set", "solver.method='nope'", "-o", str(tmp_path), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "\n" not in err and err.startswith("nlfem: error: solver.method")
    assert err.endswith("allowed: " + ", ".join(solvers.methods(aliases=True)))
    assert "test-cli" in err
    rc = main(["run", str(scene), "--set", "solver.method='test-cli'", "-o", str(tmp_path), "-q"])
    assert rc == 0
    summary = json.loads((tmp_path / "reg.json").read_text())
    for side in ("nonlocal", "local"):
        assert summary["solver"][side]["method"] == "test-cli"
        assert summary["solver"][side]["note"] == "from the CLI"
    assert summary["errors"]["l2_nonlocal_vs_exact"] < 1e-8
