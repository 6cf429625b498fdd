"""The ``nlfem`` command line: help, errors, info, and end-to-end run/study/demo."""
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

from nlfem.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "bad_scenes"
EXAMPLES = ROOT / "examples"
BAD_SCENES = sorted(BAD.glob("*.toml"))


def call(capsys, *argv):
    """Run ``nlfem argv``; return (exit status, stdout, stderr)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse: --help, --version, usage errors
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


# --------------------------------------------------------------------------- help
@pytest.mark.parametrize("cmd", [[], ["run"], ["study"], ["info"], ["demo"]])
def test_help(capsys, cmd):
    rc, out, _ = call(capsys, *cmd, "--help")
    assert rc == 0
    assert "usage: nlfem" in out


def test_version_and_no_command(capsys):
    rc, out, _ = call(capsys, "--version")
    assert rc == 0 and out.startswith("nlfem ")
    rc, out, _ = call(capsys)
    assert rc == 2 and "COMMAND" in out


# --------------------------------------------------------------------------- errors
def test_enough_bad_scenes():
    assert len(BAD_SCENES) >= 20


@pytest.mark.parametrize("path", BAD_SCENES, ids=[p.stem for p in BAD_SCENES])
def test_bad_scene(capsys, tmp_path, path):
    expect = path.read_text().splitlines()[0].removeprefix("# expect:").strip()
    rc, out, err = call(capsys, "run", "-q", path, "-o", tmp_path)
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("nlfem: error: ")
    assert expect in lines[0], lines[0]
    assert not list(tmp_path.iterdir())          # nothing written


@pytest.mark.parametrize("argv, expect", [
    (["frobnicate"], "invalid choice"),
    (["study", "examples/step1_local.toml"], "--delta"),
    (["demo", "--n", "x"], "invalid int value"),
    (["run"], "scene"),
])
def test_usage_errors(capsys, argv, expect):
    rc, _, err = call(capsys, *argv)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and expect in err


@pytest.mark.parametrize("argv, expect", [
    (["run", "missing.toml"], "scene file not found: missing.toml"),
    (["info", "missing.msh"], "mesh file not found"),
    (["info", BAD / "hex.vtk"], "hexahedron"),
    (["info", BAD / "bar.msh", "--delta", "-1"], "--delta"),
    (["demo", "--n", "0"], "--n"),
    (["demo", "--delta-over-h", "-2"], "--delta-over-h"),
    (["study", EXAMPLES / "step1_local.toml", "--delta", "-0.1"], "--delta"),
    (["study", EXAMPLES / "step1_local.toml", "--delta", "0.2", "--set", "mesh.n"], "--set"),
    (["run", EXAMPLES / "step1_local.toml", "--set", "mesh.n=-3"], "mesh.n"),
])
def test_command_errors(capsys, tmp_path, argv, expect):
    rc, _, err = call(capsys, *argv, *(["-o", tmp_path] if argv[0] in ("run", "study") else []))
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlfem: error:") and expect in lines[0], err


def test_debug_shows_traceback(capsys):
    with pytest.raises(FileNotFoundError):
        main(["run", "--debug", "missing.toml"])


# --------------------------------------------------------------------------- info
def test_info_mesh(capsys):
    rc, out, err = call(capsys, "info", BAD / "bar.msh")
    assert rc == 0, err
    assert "tetrahedra 12" in out and "soft (6), stiff (6)" in out and "nnz(K)" in out


def test_info_scene_json(capsys):
    rc, out, err = call(capsys, "info", EXAMPLES / "step4_bimaterial.toml", "--json")
    assert rc == 0, err
    info = json.loads(out)
    assert info["subdomains"] == {"soft": 256, "stiff": 256} or set(info["subdomains"]) == \
        {"soft", "stiff"}
    assert len(info["cost"]) == 1 and np.isclose(info["cost"][0]["delta_over_h"], 1.5)
    # the plane x = 1 between the two halves: its facets are the 2·4·4 triangles of the grid
    from nlfem.app.scene import load_scene
    from nlfem.app.study import build_mesh

    mesh = build_mesh(load_scene(EXAMPLES / "step4_bimaterial.toml"))
    on_plane = np.isclose(mesh.p[0, mesh.facets], 1.0).all(axis=0)
    assert info["interface"]["facets"] == int(on_plane.sum()) > 0
    assert info["interface"]["curvature_radius"] is None          # flat


def test_info_sphere_interface(capsys):
    pytest.importorskip("gmsh")
    rc, out, err = call(capsys, "info", EXAMPLES / "step6_corrected.toml", "--json")
    assert rc == 0, err
    itf = json.loads(out)["interface"]
    assert itf["minus"] == "matrix" and itf["plus"] == "inclusion"
    assert abs(itf["curvature_radius"] - 0.25) < 0.01              # the sphere's radius
    rc, out, err = call(capsys, "info", EXAMPLES / "step6_corrected.toml")
    assert "variant 'corrected' needs delta <" in out


def test_python_dash_m():
    r = subprocess.run([sys.executable, "-m", "nlfem", "info", str(BAD / "hex.vtk")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1
    assert r.stderr.strip().startswith("nlfem: error:") and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.skipif(shutil.which("nlfem") is None, reason="console script not installed")
def test_console_script():
    r = subprocess.run(["nlfem", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "usage: nlfem" in r.stdout


# --------------------------------------------------------------------------- end to end
SMALL = {
    "step1_local": ["mesh.n=4"],
    "step2_patch": ["mesh.n=3", "horizon.delta_over_h=1"],
    "step3_horizon": ["mesh.n=3", "horizon.delta_over_h=1"],
    "step4_bimaterial": ["mesh.n=2"],
    "step5_sphere": ["mesh.h=0.3"],
}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_run_example_scene(capsys, tmp_path, name):
    if name == "step5_sphere":
        pytest.importorskip("gmsh")
    sets = [a for s in SMALL[name] for a in ("--set", s)]
    rc, out, err = call(capsys, "run", "-q", EXAMPLES / f"{name}.toml", "-o", tmp_path, *sets)
    assert rc == 0, err
    vtu = tmp_path / f"{name}.vtu"
    summary = json.loads((tmp_path / f"{name}.json").read_text())
    m = meshio.read(vtu)
    for field in ("u_nonlocal", "u_local", "u_difference", "constrained"):
        assert field in m.point_data
    assert m.point_data["u_nonlocal"].shape == (len(m.points), 3)
    assert np.allclose(m.point_data["u_difference"],
                       m.point_data["u_nonlocal"] - m.point_data["u_local"])
    assert "material_id" in m.cell_data
    assert summary["ndofs"] == 3 * len(m.points) and summary["nnz"] > summary["nnz_local"]
    heterogeneous = len(summary["scene"]["materials"]) > 1
    assert ("gamma_delta" in m.cell_data) == heterogeneous
    if heterogeneous:
        assert set(np.unique(m.cell_data["material_id"][0])) == {0, 1}
        assert summary["gamma_delta_elements"] > 0
    else:
        assert "u_exact" in m.point_data
        e = summary["errors"]
        # nonlocal and local P1 are equally accurate for the cubic patch test
        assert e["l2_nonlocal_vs_exact_free"] < 2.0 * e["l2_local_vs_exact_free"] + 1e-12
    if name == "step5_sphere":
        assert (tmp_path / f"{name}.xdmf").is_file()
    if name == "step4_bimaterial":     # the pulled face moves by the prescribed 0.02
        x = m.points[:, 0]
        u = m.point_data["u_nonlocal"][:, 0]
        assert np.allclose(u[x > 2.0 - 1e-9], 0.02) and np.allclose(u[x < 1e-9], 0.0)


@pytest.mark.slow
def test_study_refines_with_delta(capsys, tmp_path):
    rc, out, err = call(capsys, "study", "-q", EXAMPLES / "step1_local.toml", "-o", tmp_path,
                        "--delta", "0.5", "0.25")
    assert rc == 0, err
    md = (tmp_path / "step1_local_study.md").read_text()
    assert "h proportional to delta" in md and "| delta |" in md
    rows = list(csv.DictReader(open(tmp_path / "step1_local_study.csv")))
    assert [float(r["delta"]) for r in rows] == [0.5, 0.25]
    assert [int(r["nelems"]) for r in rows][0] < [int(r["nelems"]) for r in rows][1]
    assert float(rows[1]["rate"]) > 1.5 and float(rows[1]["rate_local"]) > 1.5
    png = tmp_path / "step1_local_study.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_study_fixed_mesh(capsys, tmp_path):
    rc, out, err = call(capsys, "study", "-q", EXAMPLES / "step4_bimaterial.toml", "-o",
                        tmp_path, "--delta", "0.25", "0.2", "--set", "mesh.n=3", "--fixed-mesh")
    assert rc == 0, err
    rows = list(csv.DictReader(open(tmp_path / "step4_bimaterial_study.csv")))
    assert len({r["nelems"] for r in rows}) == 1 and len(rows) == 2
    assert all(float(r["diff_nonlocal_local"]) > 0 for r in rows)


def test_demo(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = call(capsys, "demo", "-q", "--n", "3")
    assert rc == 0, err
    assert "nonlocal (LPS)" in out and "local (FE)" in out and "L2 error vs exact" in out
    m = meshio.read(tmp_path / "nlfem-demo.vtu")
    assert {"u_nonlocal", "u_local", "u_exact"} <= set(m.point_data)
    s = json.loads((tmp_path / "nlfem-demo.json").read_text())
    assert s["errors"]["l2_nonlocal_vs_exact"] < 2 * s["errors"]["l2_local_vs_exact"]


def test_run_mesh_file_scene(capsys, tmp_path):
    """A Gmsh file with physical groups, materials named after them, XDMF output."""
    from nlfem.app.io import write_mesh
    from nlfem.app.meshes import box_interface

    write_mesh(tmp_path / "bar.msh", box_interface(3, size=(2, 1, 1), names=("soft", "stiff")))
    (tmp_path / "bar.toml").write_text("""
[mesh]
file = "bar.msh"
[materials.soft]
E = 1.0
nu = 0.3
[materials.stiff]
lam = 2.0
mu = 1.5
[horizon]
delta = 0.2
[constraints]
layer = 1.0
where = ["xmin", "xmax"]
value = { xmax = [0.01, 0.0, 0.0] }
[load]
body_force = [0.0, 0.0, -0.1]
[output]
formats = ["vtu", "xdmf"]
""")
    rc, out, err = call(capsys, "-q", "run", tmp_path / "bar.toml", "-o", tmp_path / "out")
    assert rc == 0, err
    assert err == ""                                   # -q before the command works too
    m = meshio.read(tmp_path / "out" / "bar.vtu")
    assert set(np.unique(m.cell_data["material_id"][0])) == {0, 1}
    assert m.cell_data["gamma_delta"][0].sum() > 0
    assert (tmp_path / "out" / "bar.xdmf").stat().st_size > 0
    s = json.loads((tmp_path / "out" / "bar.json").read_text())
    assert np.isclose(s["delta"], 0.2) and s["errors"]["relative_nonlocal_minus_local"] < 0.5


def test_run_subdomain_constraint(capsys, tmp_path):
    """constraints.subdomain prescribes a named subdomain (here the padding of a box)."""
    (tmp_path / "s.toml").write_text("""
[mesh]
generator = "box"
n = 3
pad = 2
[materials.all]
lam = 1.0
mu = 1.0
[horizon]
delta_over_h = 0.75
[constraints]
subdomain = "layer"
[load]
solution = "quadratic"
""")
    rc, out, err = call(capsys, "run", "-q", tmp_path / "s.toml", "-o", tmp_path)
    assert rc == 0, err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["free_elements"] > 0
    e = s["errors"]
    assert e["l2_nonlocal_vs_exact_free"] < 2 * e["l2_local_vs_exact_free"] + 1e-12


def test_warning_is_one_line(monkeypatch, capsys):
    """A warning raised by a command is printed as one ``nlfem: warning:`` line."""
    import warnings

    from nlfem.app import cli

    def noisy(args):
        warnings.warn("first part\n   second part", UserWarning)
        return 0

    monkeypatch.setitem(cli.COMMANDS, "demo", noisy)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        # print through formatwarning, as Python does outside pytest's recorder
        warnings.showwarning = lambda m, c, f, n, file=None, line=None: sys.stderr.write(
            warnings.formatwarning(m, c, f, n, line))
        before = warnings.formatwarning
        assert cli.main(["demo"]) == 0
        assert warnings.formatwarning is before                  # restored
    err = capsys.readouterr().err
    assert err == "nlfem: warning: first part second part\n"
