"""Faults and bad input: deterministic assembly, broken meshes, results that are never lost."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import skfem

import nlfem
from nlfem.app import cli
from nlfem.core.mesh import check_mesh, folded_faces
from nlfem.loads import body_force
from nlfem.solve import solve

from core_helpers import box_mesh, vector_basis

ROOT = Path(__file__).resolve().parents[1]


def _same_bits(A, B):
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    A.sort_indices()
    B.sort_indices()
    return (np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
            and np.array_equal(A.data, B.data))


# --------------------------------------------------------------------------- determinism
@pytest.fixture(scope="module")
def det_case():
    mesh = box_mesh(4, jitter=0.2)
    return vector_basis(mesh), nlfem.LPS(0.35, 2.0, 1.0)


def test_assembly_is_bitwise_repeatable_on_one_thread(det_case):
    basis, model = det_case
    K1 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    K2 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    assert _same_bits(K1, K2)


def test_assembly_is_bitwise_repeatable_on_two_threads(det_case):
    """Same thread count, same bits: needs a static job-to-thread assignment in run_threads."""
    basis, model = det_case
    Ks = [nlfem.assemble(basis, model, options=nlfem.Options(threads=2, chunk=8)) for _ in range(3)]
    assert _same_bits(Ks[0], Ks[1]) and _same_bits(Ks[0], Ks[2]), \
        "threads=2 sums the per-thread buffers of dynamically scheduled jobs"


def test_one_and_two_threads_agree_to_round_off(det_case):
    basis, model = det_case
    K1 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    K2 = nlfem.assemble(basis, model, options=nlfem.Options(threads=2, chunk=8))
    assert abs(K1 - K2).max() <= 1e-14 * abs(K1).max()
    assert np.array_equal(np.sort(K1.nonzero()[0]), np.sort(K2.nonzero()[0]))


# --------------------------------------------------------------------------- mesh faults
def _cube(n=2):
    g = np.linspace(0, 1, n + 1)
    return skfem.MeshTet.init_tensor(g, g, g)


def test_nan_coordinates():
    m = _cube()
    p = m.p.copy()
    p[1, 5] = np.nan
    with pytest.raises(ValueError, match=r"^mesh: 1 vertices have non-finite .* first vertex 5$"):
        check_mesh(skfem.MeshTet(p, m.t))


def test_no_elements():
    m = _cube()
    with pytest.raises(ValueError, match="no elements"):
        check_mesh(skfem.MeshTet(m.p, np.zeros((4, 0), dtype=np.int64)))


def test_unused_vertices():
    m = _cube()
    p = np.hstack([m.p, [[3.0], [3.0], [3.0]]])
    with pytest.raises(ValueError, match=f"1 vertices are used by no element, first vertex "
                                         f"{m.p.shape[1]}"):
        check_mesh(skfem.MeshTet(p, m.t))


def test_duplicate_vertices():
    """Two halves glued without merging the shared vertices: a crack rays cannot cross."""
    m = _cube(2)
    c = m.p[:, m.t].mean(axis=1)
    right = c[0] > 0.5
    on_plane = np.flatnonzero(np.isclose(m.p[0], 0.5))
    p = np.hstack([m.p, m.p[:, on_plane]])
    t = m.t.copy()
    remap = np.arange(m.p.shape[1])
    remap[on_plane] = m.p.shape[1] + np.arange(on_plane.size)
    t[:, right] = remap[t[:, right]]
    mesh = skfem.MeshTet(p, t)
    with pytest.raises(ValueError, match=r"duplicate vertices \d+ and \d+ at the same point"):
        check_mesh(mesh)
    with pytest.raises(ValueError, match="duplicate vertices"):
        nlfem.assemble(vector_basis(mesh), nlfem.LPS(0.4, 1.0, 1.0))


def test_disconnected_pieces():
    m = _cube(1)
    p = np.hstack([m.p, m.p + np.array([[3.0], [0], [0]])])
    t = np.hstack([m.t, m.t + m.p.shape[1]])
    mesh = skfem.MeshTet(p, t)
    with pytest.raises(ValueError, match=r"2 disconnected pieces \(elements per piece: 6, 6\)"):
        check_mesh(mesh, connected=True)
    check_mesh(mesh)                   # the assembly accepts it (sub-meshes of a partition)
    from nlfem.app.meshes import from_meshio
    from nlfem.app.meshes import to_meshio
    with pytest.raises(ValueError, match=r"^two\.vtu: the mesh has 2 disconnected pieces"):
        from_meshio(to_meshio(mesh), name="two.vtu")


def test_negatively_oriented_elements_are_accepted_with_the_same_matrix():
    """The documented fix: orientation does not matter (|det J|, barycentric maps)."""
    mesh = box_mesh(3, jitter=0.2)
    t = mesh.t.copy()
    swap = np.arange(0, t.shape[1], 2)
    t[0, swap], t[1, swap] = mesh.t[1, swap], mesh.t[0, swap]
    flipped = skfem.MeshTet(mesh.p, t, sort_t=False)

    def signed(m):
        p = m.p[:, m.t]
        J = p[:, 1:] - p[:, :1]
        return np.einsum("ie,ie->e", J[:, 0], np.cross(J[:, 1], J[:, 2], axis=0))

    assert np.all(np.sign(signed(flipped)[swap]) == -np.sign(signed(mesh)[swap]))
    check_mesh(flipped)
    model = nlfem.LPS(0.4, 1.5, 1.0)
    K1 = nlfem.assemble(vector_basis(mesh), model, options=nlfem.Options(threads=1))
    K2 = nlfem.assemble(vector_basis(flipped), model, options=nlfem.Options(threads=1))
    assert abs(K1 - K2).max() < 1e-13 * abs(K1).max()


def test_folded_elements_are_rejected():
    """Moving a vertex out of the star of its elements folds them over their neighbours."""
    mesh = _cube(2)
    centre = int(np.argmin(((mesh.p - 0.5) ** 2).sum(axis=0)))
    assert folded_faces(mesh).shape == (0, 2)
    p = mesh.p.copy()
    p[:, centre] = [0.5, 0.5, 1.2]                          # beyond the top face
    bad = skfem.MeshTet(p, mesh.t)
    assert folded_faces(bad).shape[0] > 0
    with pytest.raises(ValueError, match=r"folds over itself at \d+ faces: elements \d+ and \d+ "
                                         "lie on the same side of their shared face"):
        check_mesh(bad)
    # a jittered grid folds from about 0.3 h on; the generator refuses more than 0.25 h
    assert folded_faces(box_mesh(6, 2, jitter=0.45, seed=3)).shape[0] > 0
    from nlfem.app import meshes
    with pytest.raises(ValueError, match=r"jitter must be a number in \[0, 0.25\]"):
        meshes.box(3, jitter=0.3)


def test_mesh_fault_in_a_file_is_one_line_from_the_cli(tmp_path, capsys):
    import meshio

    m = _cube(1)
    p = np.vstack([m.p.T, m.p.T[:1]])                      # vertex 8 duplicates vertex 0
    t = m.t.T.copy()
    with0 = np.flatnonzero((t == 0).any(axis=1))
    assert with0.size > 1
    t[with0[1:]] = np.where(t[with0[1:]] == 0, 8, t[with0[1:]])   # the others use the copy
    meshio.write(tmp_path / "dup.vtu", meshio.Mesh(p, [("tetra", t)]))
    assert cli.main(["info", str(tmp_path / "dup.vtu")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nlfem: error: ")
    assert "duplicate vertices 0 and 8" in err[0]


def test_free_body_solve_is_refused():
    """Without constraints the six rigid motions are free: a clear error, not garbage."""
    mesh = box_mesh(2, jitter=0.2)
    basis = vector_basis(mesh)
    K = nlfem.assemble(basis, nlfem.LPS(0.6, 1.5, 1.0))
    f = body_force(basis, lambda x: np.stack([0 * x[0], 0 * x[1], -np.ones_like(x[2])]))
    with pytest.raises(ValueError, match="rigid"):
        solve(K, f)


# --------------------------------------------------------------------------- nlfem run
SCENE = """
title = "faults"
[mesh]
generator = "box"
n = {n}
pad = "auto"
[materials.all]
E = 1.0
nu = 0.25
[horizon]
delta_over_h = 1.0
[load]
solution = "cubic"
[output]
formats = ["vtu", "xdmf"]
"""


def _scene(tmp_path, n=2):
    path = tmp_path / "s.toml"
    path.write_text(SCENE.format(n=n))
    return path


def _files(d):
    return sorted(p.name for p in Path(d).iterdir()) if Path(d).exists() else []


def test_existing_output_needs_force(tmp_path, capsys):
    scene, out = _scene(tmp_path), tmp_path / "out"
    assert cli.main(["run", str(scene), "-o", str(out), "-q"]) == 0
    assert _files(out) == ["s.json", "s.vtu", "s.xdmf"]
    capsys.readouterr()
    (out / "s.vtu").write_text("keep me")
    assert cli.main(["run", str(scene), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "s.vtu exists; use --force to overwrite it" in err[0]
    assert (out / "s.vtu").read_text() == "keep me"
    assert cli.main(["run", str(scene), "-o", str(out), "-q", "--force"]) == 0
    assert (out / "s.vtu").read_text().startswith("<?xml")
    assert _files(out) == ["s.json", "s.vtu", "s.xdmf"]


def test_interrupt_during_assembly_leaves_no_files(tmp_path, capsys, monkeypatch):
    from nlfem.app import run as run_module       # where the scene run calls nlfem.assemble

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "_assemble", interrupted)
    out = tmp_path / "out"
    assert cli.main(["run", str(_scene(tmp_path)), "-o", str(out), "-q"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["nlfem: error: interrupted (Ctrl-C); no partial result files were left"]
    assert _files(out) == []


def test_interrupt_while_writing_keeps_the_old_file_and_no_temporary(tmp_path, capsys,
                                                                     monkeypatch):
    import meshio

    scene, out = _scene(tmp_path), tmp_path / "out"
    assert cli.main(["run", str(scene), "-o", str(out), "-q"]) == 0
    before = (out / "s.vtu").read_bytes()
    real = meshio.Mesh.write

    def half_then_interrupt(self, path, *args, **kwargs):
        Path(path).write_text("<?xml half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(meshio.Mesh, "write", half_then_interrupt)
    assert cli.main(["run", str(scene), "-o", str(out), "-q", "--force"]) == 130
    assert (out / "s.vtu").read_bytes() == before
    assert _files(out) == ["s.json", "s.vtu", "s.xdmf"]            # no temporary left
    monkeypatch.setattr(meshio.Mesh, "write", real)


@pytest.mark.slow
def test_ctrl_c_in_a_real_run(tmp_path):
    """SIGINT to ``python -m nlfem run`` during assembly: status 130, one line, no files.

    n = 12 (about 3 s of assembly on one thread): at n = 8 a warm JIT cache let the whole
    run finish within the half second before the signal."""
    scene, out = _scene(tmp_path, n=12), tmp_path / "out"
    env = dict(os.environ, NLFEM_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "nlfem", "run", str(scene), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=tmp_path)
    lines = []
    for line in proc.stderr:                    # progress lines; wait for the assembly
        lines.append(line)
        if "assembling the nonlocal matrix" in line:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    rc = proc.wait(timeout=300)
    tail = [s for s in rest.split("\n") if "nlfem: error" in s]     # on a line of its own
    assert rc == 130, (rc, rest[-2000:])
    assert tail == ["nlfem: error: interrupted (Ctrl-C); no partial result files were left"], rest
    assert "Traceback" not in rest
    assert _files(out) == []


# --------------------------------------------------------------------------- docs cannot drift
def test_api_page_is_the_generator_output(tmp_path):
    """docs/api.md is exactly what ``python docs/gen_api.py`` writes (regenerate it if not)."""
    out = tmp_path / "api.md"
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_api.py"), str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == (ROOT / "docs" / "api.md").read_text(), \
        "docs/api.md is stale: run python docs/gen_api.py"


def _masked(text):
    """A transcript with its timings (``1.23 s``) masked."""
    import re
    return [re.sub(r"\s*\d+\.\d+ s\b", " <t> s", line).rstrip()
            for line in text.strip().splitlines()]


@pytest.mark.slow
def test_quickstart_transcript_is_a_real_run(tmp_path, capsys, monkeypatch):
    """The demo output in docs/quickstart.md equals ``nlfem demo`` now, timings aside."""
    text = (ROOT / "docs" / "quickstart.md").read_text()
    block = text.split("prints something like\n\n```text\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("NLFEM_NUM_THREADS", "1")
    capsys.readouterr()
    assert cli.main(["demo", "-q"]) == 0
    assert _masked(capsys.readouterr().out) == _masked(block)


def test_scenes_that_would_build_huge_meshes_are_refused_before_meshing(tmp_path, capsys):
    """Found by the hypothesis run test: a wide layer or a huge δ with pad = "auto" hung."""
    scene = _scene(tmp_path)
    for opt, msg in (("constraints.layer=50.0", "constraints.layer: invalid value 50.0; must be "
                                                "<= 10"),
                     ("horizon={delta = 30.0}", "more than the 20,000,000 the generators build"),
                     ("mesh.n=1000", "more than the 20,000,000 the generators build")):
        assert cli.main(["run", str(scene), "-o", str(tmp_path / "o"), "-q", "--set", opt]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], (opt, err)
