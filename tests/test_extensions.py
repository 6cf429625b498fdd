"""One protocol for every extension (issue 28): a user model of each kind, registered with
:func:`nlfem.register` as the built-in ones are, run through :func:`nlfem.assemble`,
:func:`nlfem.solve.solve`, a scene and ``mpiexec`` where the kind works on ranks, each
checked against a matrix or solution computed here without it.

The user models are those of tests/mpi_scripts/user_models.py (shared with the MPI script).
"""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem

import nlfem
from nlfem.core import registry
from nlfem.coupling import near, plan, row_mask, splice
from nlfem.fe import local_stiffness
from nlfem.solve import solve

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "mpi_scripts"))

import user_models as um  # noqa: E402

OPTS = nlfem.Options(threads=1)
PLANE = nlfem.Plane((1, 0, 0), (0.4, 0, 0))              # on facets of the cube mesh


@pytest.fixture
def user_models():
    """The four user models registered for one test, the registries restored afterwards."""
    tables = {n: dict(getattr(registry, n)) for n in ("_VARIANT_FORMS", "_SURFACE_FORMS",
                                                      "_SOLVERS", "_SOLVER_ALIASES")}
    regions = list(registry._REGION_HANDLER)
    um.register_all()
    yield um
    for n, saved in tables.items():
        getattr(registry, n).clear()
        getattr(registry, n).update(saved)
    registry._REGION_HANDLER[:] = regions


@pytest.fixture(scope="module")
def cube():
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 6)] * 3)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(0.3, 1.5, 1.0)
    return basis, model, nlfem.assemble(basis, model, options=OPTS), \
        local_stiffness(basis, 1.5, 1.0)


def close(A, B, rtol=1e-13):
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    return abs(A - B).max() <= rtol * abs(B).max()


# ------------------------------------------------------------------ the built-in models
def test_every_built_in_model_is_a_protocol_object():
    for name in registry.variants():
        assert isinstance(registry.interface_variant(name), nlfem.InterfaceVariant)
    for name in registry.surfaces()[1:]:
        assert isinstance(registry.surface_model(name), nlfem.SurfaceModel)
    for name in nlfem.solvers.methods(aliases=True):
        assert isinstance(registry.solver_strategy(name), nlfem.SolverStrategy)
    assert [k.name for k in registry._REGION_HANDLER] == ["splice"]
    assert registry.region_kind(lambda x: x[0] < 0.5).handler is nlfem.coupling.splice_matrix
    # what they declare (read by the splice and the distributed assembly, nothing probed)
    corrected = registry.interface_variant("corrected")
    assert corrected.on_ranks == "rows" and corrected.needs_local_stiffness
    assert registry.interface_variant("alali-gunzburger").on_ranks == "elements"
    exact = registry.interface_variant("exact")
    assert exact.builds_matrix and not exact.in_region and exact.on_ranks is None
    s = registry.surface_model("exact")
    assert not (s.takes_rows or s.in_region or s.on_ranks) and s.symmetric
    assert registry.surface_model("corrected").on_ranks
    assert registry.solver_strategy("amg-cg").symmetric_only
    assert not registry.solver_strategy("direct").operators
    # the registration is the one function, nlfem.register, everywhere
    assert nlfem.register is registry.register is nlfem.solvers.register


def test_the_protocol_refuses_contradictions():
    with pytest.raises(ValueError, match="builds_matrix=True needs the system="):
        nlfem.InterfaceVariant("x", um.half_lps, builds_matrix=True)
    with pytest.raises(ValueError, match="on_ranks must be None, 'elements' or 'rows'"):
        nlfem.InterfaceVariant("x", um.half_lps, on_ranks="yes")
    with pytest.raises(ValueError, match="on_ranks='rows' needs a form that reuses"):
        nlfem.InterfaceVariant("x", um.half_lps, on_ranks="rows")
    with pytest.raises(ValueError, match="in_region=True needs a form that takes rows="):
        nlfem.SurfaceModel("x", um.local_rows_form, in_region=True)
    with pytest.raises(ValueError, match="surface 'none' is the plain model"):
        nlfem.SurfaceModel("none", um.local_rows_form)
    with pytest.raises(ValueError, match="names must be non-empty strings without spaces"):
        nlfem.RegionKind("my kind", um.all_local)
    with pytest.raises(ValueError, match="must be callable"):
        nlfem.SolverStrategy("x", 42)
    with pytest.raises(ValueError, match="register\\(\\) takes an InterfaceVariant"):
        nlfem.register(object())
    assert nlfem.SurfaceModel("x", um.local_rows_form, takes_rows=True).on_ranks   # default


def test_a_taken_name_is_refused_unless_replace(user_models):
    other = nlfem.InterfaceVariant("test-half-lps", um.half_lps)
    with pytest.raises(ValueError, match="interface variant 'test-half-lps' is registered "
                                         "already; pass replace=True"):
        nlfem.register(other)
    nlfem.register(um.VARIANT)                                  # the same object again: fine
    assert nlfem.register(other, replace=True) is other
    registry.unregister("test-half-lps", nlfem.InterfaceVariant)
    assert "test-half-lps" not in registry.variants()
    with pytest.raises(ValueError, match="interface variant 'test-half-lps' is not registered"):
        registry.unregister("test-half-lps", nlfem.InterfaceVariant)


# ------------------------------------------------------------------ through assemble
def test_user_variant_through_assemble(cube, user_models):
    basis, model, K, KL = cube
    A = nlfem.assemble(basis, model, interface=nlfem.Interface(PLANE, "test-half-lps"),
                       options=OPTS)
    assert close(A, 1.5 * K)
    # in a region: the splice of 1.5 K with the local stiffness (band Γ_w inside the region)
    plane = nlfem.Plane((1, 0, 0), (0.2, 0, 0))
    region = near(plane, 0.35)
    A = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "test-half-lps"),
                       region=region, options=OPTS)
    rows = row_mask(basis, plan(basis, model, region).nonlocal_rows)
    P = sp.diags(rows.astype(float))
    assert 0 < rows.sum() < rows.size
    assert close(A, P @ (1.5 * K) + (sp.eye(basis.N) - P) @ KL)


def test_user_surface_model_through_assemble(cube, user_models):
    basis, model, K, KL = cube
    P = um.vector_mask(basis, um.chosen_rows(basis, model))
    assert 0 < P.diagonal().sum() < basis.N
    assert close(nlfem.assemble(basis, model, surface="test-local-rows", options=OPTS),
                 K + P @ KL)
    # in a region: the form gets the region's rows (and the splice's local stiffness)
    region = lambda x: x[0] < 0.5  # noqa: E731
    A = nlfem.assemble(basis, model, surface="test-local-rows", region=region, options=OPTS)
    nodes = plan(basis, model, region).nonlocal_rows
    S = nlfem.assemble(basis, model, region=region, options=OPTS)
    Pn = um.vector_mask(basis, um.chosen_rows(basis, model, nodes))
    assert 0 < Pn.diagonal().sum() < P.diagonal().sum()
    assert close(A, S + Pn @ KL)


def test_user_region_kind_through_assemble(cube, user_models):
    basis, model, K, KL = cube
    assert close(nlfem.assemble(basis, model, region=um.AllLocal(), options=OPTS), KL, 0)
    # the other regions still go to the splice
    S = nlfem.assemble(basis, model, region=lambda x: x[0] < 0.5, options=OPTS)
    assert not close(S, KL, 1e-3) and not close(S, K, 1e-3)
    # what it declares it cannot do is refused in one line naming it
    with pytest.raises(ValueError, match=r"^region kind 'test-all-local' cannot take a surface "
                                         r"model \(it declares takes_surface=False\)$"):
        nlfem.assemble(basis, model, region=um.AllLocal(), surface="symmetric")
    with pytest.raises(ValueError, match="region kind 'test-all-local' cannot take an "
                                         "interface variant"):
        nlfem.assemble(basis, model, region=um.AllLocal(),
                       interface=nlfem.Interface(PLANE, "corrected"))


def test_what_a_model_declares_it_cannot_do_is_refused(cube, user_models):
    basis, model, K, KL = cube
    region = lambda x: x[0] < 0.5  # noqa: E731
    with pytest.raises(ValueError, match=r"^surface model 'exact' takes no rows= .* cannot be "
                                         r"combined with region=$"):
        nlfem.assemble(basis, model, surface="exact", region=region)
    with pytest.raises(ValueError, match=r"^interface variant 'exact' cannot be used inside a "
                                         r"region= coupling \(it declares in_region=False\)$"):
        nlfem.assemble(basis, model, interface=nlfem.Interface(PLANE, "exact"), region=region)
    nlfem.register(nlfem.SurfaceModel("test-whole", um.local_rows_form, takes_rows=True,
                                      in_region=False))
    with pytest.raises(ValueError, match=r"^surface model 'test-whole' cannot be combined with "
                                         r"region= \(it declares in_region=False\)$"):
        nlfem.assemble(basis, model, surface="test-whole", region=region)


# ------------------------------------------------------------------ through solve
def test_user_solver_through_solve(cube, user_models):
    basis, model, K, KL = cube
    f = np.asarray(nlfem.loads.body_force(basis, lambda x: np.stack([x[1], 0 * x[0], x[0]])))
    D = np.flatnonzero(basis.doflocs[0] < 0.25)             # a layer on x = 0
    free = np.setdiff1d(np.arange(basis.N), D)
    u_ref = np.zeros(basis.N)
    u_ref[free] = spla.spsolve(sp.csc_matrix(K[free][:, free]), f[free])
    u, info = solve(K, f, D, method="test-dense-lu")
    assert info["method"] == "test-dense-lu" and info["note"] == "dense LU"
    assert np.linalg.norm(u - u_ref) <= 1e-10 * np.linalg.norm(u_ref)
    # it declares operators=False: a LinearOperator K is refused before it runs
    op = spla.aslinearoperator(K)
    with pytest.raises(ValueError, match="method='test-dense-lu' needs an assembled sparse K"):
        solve(op, f, D, method="test-dense-lu")


# ------------------------------------------------------------------ through a scene
def _scene(model=None, solver="direct"):
    from nlfem.app.scene import parse_scene

    return parse_scene({
        "mesh": {"generator": "box", "n": 4, "size": [3.0, 1.0, 1.0]},
        "materials": {"all": {"E": 1.0, "nu": 0.25}},
        "horizon": {"delta_over_h": 1.5},
        "model": model or {},
        "constraints": {"layer": 2.0, "where": ["xmin"]},
        "load": {"traction": [{"on": "xmax", "value": [0.1, 0.0, 0.0]}]},
        "solver": {"method": solver},
    })


def test_user_models_through_a_scene(user_models):
    from nlfem.app.run import run

    plain = run(_scene(), progress=False, write=False)
    # the solver strategy: [solver] method = "test-dense-lu"
    res = run(_scene(solver="test-dense-lu"), progress=False, write=False)
    assert res.summary["solver"]["nonlocal"]["method"] == "test-dense-lu"
    assert np.abs(res.u_nonlocal - plain.u_nonlocal).max() <= 1e-10 * np.abs(plain.u_nonlocal).max()
    # the surface model: [model] surface = "test-local-rows" is K + P K_loc
    res = run(_scene({"surface": "test-local-rows"}), progress=False, write=False)
    basis, D = res.basis, np.flatnonzero(res.constrained)
    K = nlfem.assemble(basis, nlfem.LPS(res.delta, 0.4, 0.4), options=OPTS)
    A = K + um.vector_mask(basis, um.chosen_rows(basis, nlfem.LPS(res.delta, 0.4, 0.4))) \
        @ local_stiffness(basis, 0.4, 0.4)
    f = nlfem.loads.traction_load(basis, "xmax", [0.1, 0.0, 0.0])
    u_ref, _ = solve(sp.csr_matrix(A), f, D, method="direct")
    assert np.abs(res.u_nonlocal - u_ref).max() <= 1e-9 * np.abs(u_ref).max()
    assert np.abs(res.u_nonlocal - plain.u_nonlocal).max() > 1e-4 * np.abs(u_ref).max()


def test_user_region_kind_through_a_scene(user_models):
    """A user region kind that takes the scene's box regions (``Region(Box, constrained=D)``):
    local FE everywhere, so the nonlocal solution is the local one."""
    from nlfem.app.run import run
    from nlfem.coupling import Box

    nlfem.register(nlfem.RegionKind("test-box-local", um.all_local,
                                    accepts=lambda r: isinstance(getattr(r, "where", r), Box)))
    res = run(_scene({"region": {"box": [2.0, -1.0, -1.0, 4.0, 2.0, 2.0]}}), progress=False,
              write=False)
    assert np.abs(res.u_nonlocal - res.u_local).max() <= 1e-10 * np.abs(res.u_local).max()


def test_user_variant_through_a_scene(user_models):
    """[model] variant = "test-half-lps" on a two-material box: K + K/2, so u = u_plain / 1.5."""
    from nlfem.app.run import run
    from nlfem.app.scene import parse_scene

    def scene(variant):
        return parse_scene({
            "mesh": {"generator": "box_interface", "n": 4},
            "materials": {"minus": {"E": 1.0, "nu": 0.25}, "plus": {"E": 2.0, "nu": 0.25}},
            "horizon": {"delta_over_h": 1.5},
            "model": {"variant": variant},
            "constraints": {"layer": 2.0, "where": ["xmin"]},
            "load": {"traction": [{"on": "xmax", "value": [0.1, 0.0, 0.0]}]},
            "solver": {"method": "direct"},
        })

    plain = run(scene("plain"), progress=False, write=False)
    res = run(scene("test-half-lps"), progress=False, write=False)
    assert np.abs(1.5 * res.u_nonlocal - plain.u_nonlocal).max() \
        <= 1e-9 * np.abs(plain.u_nonlocal).max()


# ------------------------------------------------------------------ through mpiexec
MISSING = [m for m in ("mpi4py", "petsc4py") if __import__("importlib").util.find_spec(m) is None]
MPIEXEC = shutil.which("mpiexec")
REQUIRE = os.environ.get("NLFEM_REQUIRE_MPI") == "1"


@pytest.mark.skipif((bool(MISSING) or MPIEXEC is None) and not REQUIRE,
                    reason="needs mpi4py, petsc4py and mpiexec (docs/install.md)")
def test_user_models_on_mpi_ranks(tmp_path, user_models):
    """The user variant (on_ranks="elements") and surface model (takes_rows: each rank its
    rows) on 2 ranks equal the serial matrices; the user region kind (on_ranks=False) is
    refused there in one line."""
    if MISSING or MPIEXEC is None:
        pytest.fail(f"NLFEM_REQUIRE_MPI=1 but {', '.join(MISSING) or 'mpiexec'} is missing")
    from dist_cases import build_region

    out = tmp_path / "ext.npz"
    cmd = [MPIEXEC, "-n", "2", "--allow-run-as-root", "--oversubscribe", sys.executable,
           str(HERE / "mpi_scripts" / "extension_cases.py"), str(out)]
    env = dict(os.environ, NLFEM_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env,
                          cwd=str(HERE / "mpi_scripts"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data, meta = dict(np.load(out)), json.loads(pathlib.Path(str(out) + ".json").read_text())
    assert meta["ranks"] == 2
    assert meta["region_error"] == ("region kind 'test-all-local' cannot be assembled on MPI "
                                    "ranks (nlfem.distributed) (it declares on_ranks=False)")
    basis, model, _, _, _ = build_region("corrected")
    K = nlfem.assemble(basis, model, options=OPTS)
    KL = local_stiffness(basis, model.lam, model.mu)
    kws = um.case_keywords()
    region = kws["surface_region"]["region"]
    S = nlfem.assemble(basis, model, region=region, options=OPTS)
    nodes = plan(basis, model, region).nonlocal_rows
    truth = {"variant": 1.5 * K,
             "surface": K + um.vector_mask(basis, um.chosen_rows(basis, model)) @ KL,
             "surface_region": S + um.vector_mask(basis, um.chosen_rows(basis, model, nodes)) @ KL}
    for key, T in truth.items():
        A = sp.csr_matrix((data[f"{key}_data"], data[f"{key}_indices"], data[f"{key}_indptr"]),
                          shape=(basis.N, basis.N))
        assert close(A, T, 1e-12), key
        assert close(A, nlfem.assemble(basis, model, options=OPTS, **kws[key]), 1e-12), key


# ------------------------------------------------------------------ the bare-geometry trap
def test_a_bare_geometry_is_plain_lps_and_says_so(cube):
    """``Interface(Γ)`` is the corrected variant; ``interface=Γ`` alone is plain LPS, with a
    warning that says so and names both spellings."""
    basis, model, K, KL = cube
    assert nlfem.Interface(PLANE).variant == "corrected"
    with pytest.warns(UserWarning, match=r"^interface=Plane\(\.\.\.\) without nlfem\.Interface is "
                                         r"the plain LPS model .*Interface\(geometry, 'plain'\) "
                                         r".*nlfem\.Interface\(geometry\) for the corrected"):
        A = nlfem.assemble(basis, model, interface=PLANE, options=OPTS)
    assert close(A, K, 0)
    C = nlfem.assemble(basis, model, interface=nlfem.Interface(PLANE), options=OPTS)
    assert close(C, nlfem.assemble(basis, model, interface=nlfem.Interface(PLANE, "corrected"),
                                   options=OPTS), 0)
    assert not close(C, K, 1e-3)


# ------------------------------------------------------------------ the docs example
def test_the_docs_example_runs():
    """docs/extending.md: its python blocks, run in order (they register their models)."""
    import re

    text = (HERE.parent / "docs" / "extending.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 3
    tables = {n: dict(getattr(registry, n)) for n in ("_VARIANT_FORMS", "_SURFACE_FORMS",
                                                      "_SOLVERS", "_SOLVER_ALIASES")}
    regions = list(registry._REGION_HANDLER)
    try:
        ns: dict = {}
        for b in blocks:
            exec(compile(b, "docs/extending.md", "exec"), ns)
        assert {"half-lps", "local-rows", "dense-lu"} <= set(registry.variants()) \
            | set(registry.surfaces()) | set(registry.solver_names())
    finally:
        for n, saved in tables.items():
            getattr(registry, n).clear()
            getattr(registry, n).update(saved)
        registry._REGION_HANDLER[:] = regions
