"""nlfem.distributed on 2 and 3 MPI ranks against the serial assembly and solve.

One ``mpiexec -n 2`` run (tests/mpi_scripts/run_cases.py) assembles and solves
every case of tests/mpi_scripts/dist_cases.py with PETSc and writes the
gathered matrices and solutions, one ``mpiexec -n 3`` run the coupling cases
(``region=`` with the corrected and the Alali–Gunzburger variants); the tests here
rebuild each case serially and compare.  Skipped (with the reason) without
petsc4py, mpi4py or mpiexec.
"""
import functools
import importlib.util
import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import nlfem

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "mpi_scripts"))

from dist_cases import CASES, NUS, REGION_CASES, SURFACE_CASES, build, build_region, \
    build_surface  # noqa: E402

MISSING = [m for m in ("mpi4py", "petsc4py") if importlib.util.find_spec(m) is None]
MPIEXEC = shutil.which("mpiexec")
#: CI sets NLFEM_REQUIRE_MPI=1 so that a broken MPI install fails instead of skipping
REQUIRE = os.environ.get("NLFEM_REQUIRE_MPI") == "1"
needs_mpi = pytest.mark.skipif((bool(MISSING) or MPIEXEC is None) and not REQUIRE,
                               reason=f"distributed tests need {', '.join(MISSING) or 'mpiexec'} "
                                      "(docs/install.md, 'MPI and PETSc')")


def _launch(tmp_path_factory, ranks, *extra):
    if MISSING or MPIEXEC is None:
        pytest.fail(f"NLFEM_REQUIRE_MPI=1 but {', '.join(MISSING) or 'mpiexec'} is missing")
    out = tmp_path_factory.mktemp("mpi") / "cases.npz"
    cmd = [MPIEXEC, "-n", str(ranks), "--allow-run-as-root", "--oversubscribe", sys.executable,
           str(HERE / "mpi_scripts" / "run_cases.py"), str(out), *extra]
    env = dict(os.environ, NLFEM_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env,
                          cwd=str(HERE / "mpi_scripts"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = dict(np.load(out))
    meta = json.loads(pathlib.Path(str(out) + ".json").read_text())
    assert meta["ranks"] == ranks
    return data, meta


@pytest.fixture(scope="module")
def mpi_run(tmp_path_factory):
    return _launch(tmp_path_factory, 2)


@pytest.fixture(scope="module")
def mpi_runs(mpi_run, tmp_path_factory):
    """``{ranks: (data, meta)}``: the 2-rank run (every case) and a 3-rank run (coupling)."""
    return {2: mpi_run, 3: _launch(tmp_path_factory, 3, "--region")}


def _matrix(data, key, N):
    return sp.csr_matrix((data[f"{key}_data"], data[f"{key}_indices"], data[f"{key}_indptr"]),
                         shape=(N, N))


def _serial(name, nu=0.25):
    basis, model, kw, D, f = build(name, nu)
    return basis, nlfem.assemble(basis, model, options=nlfem.Options(threads=1), **kw), D, f


@needs_mpi
@pytest.mark.parametrize("name", list(CASES))
def test_gathered_matrix_equals_serial_assembly(mpi_run, name):
    data, meta = mpi_run
    basis, K, _, _ = _serial(name)
    Kd = _matrix(data, name, basis.N)
    # same pattern (no stored zero on either side) and the same values up to round-off
    Kd.eliminate_zeros()
    Kd.sort_indices()
    Ks = K.tocsr()
    Ks.sort_indices()
    assert np.array_equal(Kd.indptr, Ks.indptr) and np.array_equal(Kd.indices, Ks.indices)
    assert abs(Kd - Ks).max() <= 1e-13 * abs(Ks).max()
    stats = meta["cases"][name]["stats"]
    assert [s["rank"] for s in stats] == [0, 1]
    # the ranks' elements partition the mesh
    assert sum(s["owned_elements"] for s in stats) == basis.mesh.t.shape[1]
    assert sum(s["rows"] for s in stats) == basis.N


@needs_mpi
def test_halo_is_a_proper_submesh_when_delta_is_small(mpi_run):
    _, meta = mpi_run
    stats = meta["cases"]["p1_halo"]["stats"]
    ne = build("p1_halo")[0].mesh.t.shape[1]
    for s in stats:
        assert 0 < s["halo_fraction"] < 1
        assert s["owned_elements"] + s["halo_elements"] < ne


def _check_solve(u, info, K, D, f, tol=1e-10):
    """u solves the serial constrained system to the solver tolerance (and the error bound)."""
    N = K.shape[0]
    free = np.setdiff1d(np.arange(N), D)
    A = K[free][:, free].toarray()
    rhs = f[free]
    res = np.linalg.norm(A @ u[free] - rhs) / np.linalg.norm(rhs)
    assert res <= 1.01 * tol
    assert abs(res - info["residual"]) <= 1e-3 * tol
    assert np.all(u[D] == 0.0)
    us = np.linalg.solve(A, rhs)
    err = np.linalg.norm(u[free] - us) / np.linalg.norm(us)
    assert err <= np.linalg.cond(A) * res * 1.01
    assert info["free_dofs"] == free.size and info["iterations"] >= 1


@needs_mpi
@pytest.mark.parametrize("name", list(CASES))
def test_distributed_solve_equals_serial_solve(mpi_run, name):
    data, meta = mpi_run
    basis, K, D, f = _serial(name)
    info = meta["cases"][name]["info"]
    assert info["method"] == ("gmres+gamg" if name == "p1_interface" else "cg+gamg")
    _check_solve(data[f"{name}_u"], info, K, D, f)


@needs_mpi
@pytest.mark.parametrize("nu", NUS)
def test_gamg_cg_over_poisson_ratios(mpi_run, nu):
    data, meta = mpi_run
    basis, K, D, f = _serial("p1_halo", nu)
    info = meta["cases"][f"nu{nu}"]["info"]
    print(f"nu = {nu}: {info['iterations']} GAMG-CG iterations")
    _check_solve(data[f"nu{nu}_u"], info, K, D, f)


@needs_mpi
def test_bad_setups_raise_on_every_rank(mpi_run):
    _, meta = mpi_run
    errs = meta["errors"]
    assert len(errs) == 2 and errs[0] == errs[1]
    assert errs[0]["empty_rank"].startswith("rank 1 of 2 owns no elements (384 elements")
    assert errs[0]["halo"].startswith("the halo (delta + h = 0.9 + ")
    assert "is larger than the mesh (largest bounding-box side 1)" in errs[0]["halo"]
    # coupling: found on rank 0 only (its rows reach the prescribed face), raised on both,
    # with the serial message; the band check likewise
    from nlfem.coupling import Region, box_region, near

    basis, model, kw, _, _ = build_region("region_alali")
    face = np.flatnonzero(basis.doflocs[0] <= -0.6 + 1e-9)
    cases = {"region_constraints": dict(region=Region(box_region([-0.6, 0, 0], [-0.3, 1, 1]),
                                                      constrained=face)),
             "region_band": dict(region=near(kw["interface"].geometry, 0.05),
                                 interface=kw["interface"])}
    for key, args in cases.items():
        with pytest.raises(ValueError) as serial:
            nlfem.assemble(basis, model, options=nlfem.Options(threads=1), **args)
        assert errs[0][key] == str(serial.value)
    assert errs[0]["region_constraints"].startswith("region: 72 free nonlocal rows have "
                                                    "horizons (delta=0.15) that reach past")


# ------------------------------------------------------------------ coupling and variants
#: (ranks, case): region= with every registered variant (corrected, Alali–Gunzburger, plain)
#: on 2 and 3 ranks, and the corrected variant without a region (its rows rebuilt rank by rank)
REGION_RUNS = [(P, f"region_{v}") for v in ("corrected", "alali", "plain") for P in (2, 3)] + \
    [(2, "corrected")]


@functools.lru_cache(maxsize=None)
def _serial_built(kind, name):
    """``(basis, model, kw, K, D, f)`` of a coupling (``kind="region"``) or surface case,
    ``K`` the serial matrix without stored zeros, its indices sorted."""
    basis, model, kw, D, f = {"region": build_region, "surface": build_surface}[kind](name)
    K = nlfem.assemble(basis, model, options=nlfem.Options(threads=1), **kw).tocsr()
    K.eliminate_zeros()
    K.sort_indices()
    return basis, model, kw, K, D, f


def _serial_region(name):
    return _serial_built("region", name)


@needs_mpi
@pytest.mark.parametrize("ranks,name", REGION_RUNS)
def test_region_and_variant_gathered_matrix_equals_serial_assembly(mpi_runs, ranks, name):
    data, meta = mpi_runs[ranks]
    basis, _, _, Ks, _, _ = _serial_region(name)
    Kd = _matrix(data, name, basis.N)
    Kd.eliminate_zeros()
    Kd.sort_indices()
    assert np.array_equal(Kd.indptr, Ks.indptr) and np.array_equal(Kd.indices, Ks.indices)
    assert abs(Kd - Ks).max() <= 1e-12 * abs(Ks).max()
    assert abs(Ks - Ks.T).max() > 1e-3 * abs(Ks).max()           # truly non-symmetric
    stats = meta["cases"][name]["stats"]
    assert [s["rank"] for s in stats] == list(range(ranks))
    assert sum(s["owned_elements"] for s in stats) == basis.mesh.t.shape[1]
    assert sum(s["rows"] for s in stats) == basis.N


@needs_mpi
@pytest.mark.parametrize("ranks,name", REGION_RUNS)
def test_region_and_variant_distributed_solve_equals_serial_solve(mpi_runs, ranks, name):
    from nlfem.solve import solve

    data, meta = mpi_runs[ranks]
    basis, _, _, K, D, f = _serial_region(name)
    info = meta["cases"][name]["info"]
    # GMRES stops on its own residual estimate (1e-12); the true residual is within 10×
    assert info["method"] == "gmres+gamg" and info["residual"] <= 1e-11
    us, _ = solve(K, f, D=D, method="direct", symmetric=False)
    u = data[f"{name}_u"]
    assert np.linalg.norm(u - us) <= 1e-9 * np.linalg.norm(us)


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_region_each_rank_assembles_only_the_outer_elements_the_rows_need(mpi_runs, ranks):
    """Every outer element the rows N need is assembled once, by its owner, and no other.

    The region (|x| <= 0.3 of the bar x ∈ [-0.6, 1.8]) lies in the first rank's part
    and across the first cut: the ranks beyond x ≈ 0.7 need no outer element at all.
    """
    from nlfem.coupling import plan
    from nlfem.interface.corrected import corrected_nodes

    _, meta = mpi_runs[ranks]
    for name in ("region_corrected", "region_alali", "region_plain"):
        basis, model, kw, _, _, _ = _serial_region(name)
        pl = plan(basis, model, kw["region"])
        ne = basis.mesh.t.shape[1]
        stats = meta["cases"][name]["stats"]
        outer = [s["outer_elements"] for s in stats]
        assert pl.outer_elements.size < ne
        assert sum(outer) == pl.outer_elements.size
        assert max(outer) < pl.outer_elements.size
        assert all(o <= s["owned_elements"] for o, s in zip(outer, stats))
        assert outer[0] > 0 and (ranks == 2 or outer[-1] == 0)
        assert sum(s["nonlocal_rows"] for s in stats) == 3 * pl.nonlocal_rows.size
        # the local stiffness: only the elements touching each rank's rows
        assert all(0 < s["local_elements"] < ne for s in stats)
        rebuilt = sum(s["replaced_rows"] for s in stats)
        if name == "region_corrected":
            nodes = corrected_nodes(basis.mesh, kw["interface"].geometry, model.horizon)
            assert rebuilt == 3 * np.intersect1d(nodes, pl.nonlocal_rows).size > 0
        else:
            assert rebuilt == 0


# ------------------------------------------------------------------ free surfaces (surface=)
#: (ranks, case): the corrected and the symmetric surface model alone, the corrected one with
#: the corrected interface variant and inside a region (dist_cases.SURFACE_CASES), on 2 and 3 ranks
SURFACE_RUNS = [(P, name) for name in SURFACE_CASES for P in (2, 3)]


def _serial_surface(name):
    return _serial_built("surface", name)


@needs_mpi
@pytest.mark.parametrize("ranks,name", SURFACE_RUNS)
def test_surface_gathered_matrix_equals_serial_assembly(mpi_runs, ranks, name):
    """Each rank rebuilds its own rows; together they are the serial surface model's rows."""
    from nlfem.surface.band import surface_dofs

    data, meta = mpi_runs[ranks]
    basis, model, kw, Ks, _, _ = _serial_surface(name)
    Kd = _matrix(data, name, basis.N)
    scale = abs(Ks).max()
    assert abs(Kd - Ks).max() <= 1e-12 * scale
    # the surface model changed the matrix (it is not the plain or the interface one)
    plain = {k: v for k, v in kw.items() if k != "surface"}
    K0 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1), **plain)
    assert abs(Ks - K0).max() > 1e-2 * scale
    sym = abs(Ks - Ks.T).max()
    assert sym <= 1e-13 * scale if name == "surface_symmetric" else sym > 1e-3 * scale
    stats = meta["cases"][name]["stats"]
    assert [s["rank"] for s in stats] == list(range(ranks))
    rows = surface_dofs(basis, model.horizon)
    if "region" in kw:
        from nlfem.coupling import plan

        rows = np.intersect1d(rows, plan(basis, model, kw["region"]).nonlocal_rows)
    assert sum(s["surface_rows"] for s in stats) == 3 * rows.size > 0


@needs_mpi
@pytest.mark.parametrize("ranks,name", SURFACE_RUNS)
def test_surface_distributed_solve_equals_serial_solve(mpi_runs, ranks, name):
    from nlfem.solve import solve

    data, meta = mpi_runs[ranks]
    basis, _, _, K, D, f = _serial_surface(name)
    info = meta["cases"][name]["info"]
    krylov = "cg+gamg" if name == "surface_symmetric" else "gmres+gamg"
    assert info["method"] == krylov and info["residual"] <= 1e-11
    us, _ = solve(K, f, D=D, method="direct", symmetric=name == "surface_symmetric")
    u = data[f"{name}_u"]
    assert np.linalg.norm(u - us) <= 1e-9 * np.linalg.norm(us)


# ------------------------------------------------------------------ without MPI
def test_partition_and_layout_serially():
    from nlfem.distributed.partition import check_partition, layout, rcb_partition

    basis = build("p2_homogeneous")[0]
    mesh = basis.mesh
    ne = mesh.t.shape[1]
    for P in (1, 2, 3, 5):
        part = rcb_partition(mesh, P)
        sizes = np.bincount(part, minlength=P)
        assert sizes.sum() == ne and sizes.max() - sizes.min() <= 1
        lay = layout(basis, part, P)
        perm = lay.perm
        assert np.array_equal(np.sort(perm), np.arange(basis.N))
        # each rank's rows are contiguous and hold the dofs it owns
        for r in range(P):
            lo, hi = lay.row_range(r)
            owned = np.flatnonzero(lay.owner[np.arange(basis.N) // 3] == r)
            assert np.array_equal(np.sort(perm[owned]), np.arange(lo, hi))
    with pytest.raises(ValueError, match=r"rank 2 of 3 owns no elements \(2 elements"):
        check_partition(np.array([0, 1]), 2, 3)
    with pytest.raises(ValueError, match=r"partition ranks must lie in \[0, 2\), got 0..2"):
        check_partition(np.array([0, 2]), 2, 2)
    with pytest.raises(ValueError, match=r"one rank per element, shape \(3,\), got \(2,\)"):
        check_partition(np.array([0, 1]), 3, 2)


def test_halo_submesh_maps_dofs_and_sums_to_serial():
    """The halo submeshes of a partition reproduce the serial matrix (no MPI needed)."""
    import skfem

    from nlfem.distributed.halo import dof_map, halo
    from nlfem.distributed.partition import rcb_partition

    basis, model, _, _, _ = build("p1_halo")
    mesh = basis.mesh
    part = rcb_partition(mesh, 2)
    K = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    S = sp.csr_matrix(K.shape)
    for r in range(2):
        hl = halo(mesh, np.flatnonzero(part == r), model.horizon)
        assert 0 < hl.halo_fraction < 1
        sb = skfem.Basis(hl.submesh, basis.elem)
        m = dof_map(sb, basis, hl.elements)
        assert np.allclose(sb.doflocs, basis.doflocs[:, m], atol=0)
        Kr = nlfem.assemble(sb, model, options=nlfem.Options(threads=1), elements=hl.owned_local).tocoo()
        S = S + sp.csr_matrix((Kr.data, (m[Kr.row], m[Kr.col])), shape=K.shape)
    assert abs(S - K).max() <= 1e-13 * abs(K).max()


def test_region_cases_cover_every_registered_variant():
    """The MPI coupling cases name every registered variant that declares it runs on ranks
    and in a region ("interface" is an alias); the others (``"exact"``: builds the whole
    matrix, no ranks) are refused there, before any work."""
    from nlfem.core.registry import interface_variant, variants

    able = {v for v in variants()
            if interface_variant(v).on_ranks is not None and interface_variant(v).in_region}
    assert able - {"interface"} == {v for v, _ in REGION_CASES.values()}
    assert "exact" in set(variants()) - able


def test_interface_forms_split_by_elements_and_by_rows():
    """The restrictions the ranks use: ``interface_matrix(elements=)`` over a partition sums
    to the whole form; ``corrected_matrix(rows=)`` with K holding only those rows gives
    exactly those rows of the whole correction (and nothing else)."""
    from nlfem.distributed.assembly import form_restriction
    from nlfem.distributed.partition import layout, rcb_partition
    from nlfem.fe import local_stiffness
    from nlfem.interface.corrected import corrected_matrix
    from nlfem.interface.forms import interface_matrix

    basis, model, kw, _, _ = build("p1_interface")
    plane = kw["interface"].geometry
    part = rcb_partition(basis.mesh, 3)
    full = interface_matrix(basis, model, plane)
    parts = [interface_matrix(basis, model, plane, elements=np.flatnonzero(part == r))
             for r in range(3)]
    assert all(P.nnz for P in parts)
    assert abs(sum(parts) - full).max() <= 1e-13 * abs(full).max()

    basis, model, kw, _, _ = build_region("corrected")
    plane = kw["interface"].geometry
    K = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    KL = local_stiffness(basis, model.lam, model.mu)
    M = corrected_matrix(basis, model, plane, K=K, K_local=KL)
    lay = layout(basis, rcb_partition(basis.mesh, 3), 3)
    mine = np.flatnonzero(lay.owner[np.arange(basis.N) // 3] == 0)   # rank 0's rows: x < 0.2
    P = sp.diags(np.isin(np.arange(basis.N), mine).astype(float))
    Mr = corrected_matrix(basis, model, plane, K=P @ K, K_local=P @ KL, rows=mine)
    assert 0 < Mr.nnz < M.nnz
    assert abs(Mr - P @ M).max() <= 1e-14 * abs(M).max()
    assert form_restriction(interface_matrix, "alali-gunzburger") == "elements"
    assert form_restriction(corrected_matrix, "corrected") == "rows"
    with pytest.raises(ValueError, match="variant 'x' cannot be assembled distributed: its "
                                         "form takes neither elements="):
        form_restriction(lambda basis, model, geometry, **kw: None, "x")


def test_halo_larger_than_mesh_and_missing_petsc_messages(monkeypatch):
    from nlfem.distributed.backend import require_petsc
    from nlfem.distributed.halo import check_halo_fits

    mesh = build("p1_homogeneous")[0].mesh
    with pytest.raises(ValueError, match=r"the halo \(delta \+ h = 0\.6 \+ 0\.538.*\) is larger "
                                         r"than the mesh \(largest bounding-box side 1\)"):
        check_halo_fits(mesh, 0.6)
    check_halo_fits(mesh, 0.4)
    monkeypatch.setitem(sys.modules, "petsc4py", None)
    monkeypatch.setitem(sys.modules, "petsc4py.PETSc", None)
    with pytest.raises(ImportError, match=r"distributed runs need petsc4py, which is not "
                                          r"importable .*docs/install\.md"):
        require_petsc()


# ------------------------------------------------------------------ command line
SCENE = HERE.parent / "examples" / "step1_local.toml"


def test_cli_distributed_without_petsc_is_one_clear_error(monkeypatch, tmp_path, capsys):
    from nlfem.app.cli import main

    monkeypatch.setitem(sys.modules, "petsc4py", None)
    monkeypatch.setitem(sys.modules, "petsc4py.PETSc", None)
    rc = main(["run", str(SCENE), "--set", "mesh.n=3", "-o", str(tmp_path), "--distributed",
               "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert err[0].startswith("nlfem: error: distributed runs need petsc4py, which is not "
                             "importable")
    assert "docs/install.md" in err[0]
    assert not any(tmp_path.iterdir())


@needs_mpi
def test_mpiexec_nlfem_run_writes_what_a_serial_run_writes(tmp_path):
    from nlfem.app.cli import main

    if MISSING or MPIEXEC is None:
        pytest.fail(f"NLFEM_REQUIRE_MPI=1 but {', '.join(MISSING) or 'mpiexec'} is missing")

    ser, dis = tmp_path / "serial", tmp_path / "mpi"
    assert main(["run", str(SCENE), "--set", "mesh.n=3", "-o", str(ser), "-q"]) == 0
    env = dict(os.environ, NLFEM_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([MPIEXEC, "-n", "2", "--allow-run-as-root", "--oversubscribe",
                           sys.executable, "-m", "nlfem", "run", str(SCENE), "--set", "mesh.n=3",
                           "-o", str(dis), "-q"], capture_output=True, text=True, timeout=300,
                          env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "per rank (2 ranks):" in proc.stdout and proc.stdout.count("wrote ") == 2
    assert sorted(p.name for p in dis.iterdir()) == sorted(p.name for p in ser.iterdir())
    js = json.loads((ser / "step1_local.json").read_text())
    jd = json.loads((dis / "step1_local.json").read_text())
    assert [r["rank"] for r in jd["distributed"]["per_rank"]] == [0, 1]
    assert jd["nnz"] == js["nnz"] and jd["ndofs"] == js["ndofs"]
    assert jd["solver"]["nonlocal"]["method"] == "cg+gamg"
    assert jd["solver"]["nonlocal"]["residual"] <= 1e-10
    for k in ("l2_nonlocal", "l2_nonlocal_vs_exact", "l2_local"):
        assert abs(jd["errors"][k] - js["errors"][k]) <= 1e-8 * js["errors"][k]
    import meshio

    us = meshio.read(ser / "step1_local.vtu").point_data
    ud = meshio.read(dis / "step1_local.vtu").point_data
    assert sorted(us) == sorted(ud)
    for k in us:
        assert np.allclose(ud[k], us[k], rtol=0, atol=1e-8 * max(1.0, np.abs(us[k]).max()))


@needs_mpi
def test_mpiexec_nlfem_run_with_region_and_corrected_variant(tmp_path):
    """``[model] region`` + ``variant = "corrected"`` on 2 ranks: what the serial run gives."""
    from nlfem.app.cli import main

    if MISSING or MPIEXEC is None:
        pytest.fail(f"NLFEM_REQUIRE_MPI=1 but {', '.join(MISSING) or 'mpiexec'} is missing")
    scene = HERE.parent / "examples" / "step7_coupling.toml"
    sets = ["--set", "model.variant=corrected"]
    ser, dis = tmp_path / "serial", tmp_path / "mpi"
    assert main(["run", str(scene), *sets, "-o", str(ser), "-q"]) == 0
    # PETSc's own options tighten the distributed solve (the scene has no tolerance)
    env = dict(os.environ, NLFEM_NUM_THREADS="1", OMP_NUM_THREADS="1",
               PETSC_OPTIONS="-ksp_rtol 1e-13")
    proc = subprocess.run([MPIEXEC, "-n", "2", "--allow-run-as-root", "--oversubscribe",
                           sys.executable, "-m", "nlfem", "run", str(scene), *sets, "-o", str(dis),
                           "-q"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "per rank (2 ranks):" in proc.stdout
    js = json.loads((ser / "step7_coupling.json").read_text())
    jd = json.loads((dis / "step7_coupling.json").read_text())
    assert jd["scene"]["model"]["variant"] == "corrected"
    assert jd["coupling"] == js["coupling"] and 0 < js["coupling"]["assembled_share"] < 1
    assert jd["nnz"] == js["nnz"] and jd["ndofs"] == js["ndofs"]
    assert jd["solver"]["nonlocal"]["method"] == "gmres+gamg"
    assert jd["solver"]["nonlocal"]["residual"] <= 1e-12
    # the solutions agree (serial: direct): the errors (differences of u) to 1e-10 ‖u‖
    scale = js["errors"]["l2_nonlocal"]
    for k in ("l2_nonlocal", "l2_nonlocal_minus_local", "l2_local"):
        assert abs(jd["errors"][k] - js["errors"][k]) <= 1e-10 * scale
    import meshio

    ms, md = meshio.read(ser / "step7_coupling.vtu"), meshio.read(dis / "step7_coupling.vtu")
    assert sorted(md.cell_data) == sorted(ms.cell_data) and "nonlocal_region" in md.cell_data
    assert np.array_equal(md.cell_data["nonlocal_region"][0], ms.cell_data["nonlocal_region"][0])
    uk = "u_nonlocal"
    assert np.allclose(md.point_data[uk], ms.point_data[uk], rtol=0,
                       atol=1e-10 * np.abs(ms.point_data[uk]).max())
