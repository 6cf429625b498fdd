"""Every script in examples/ runs at a small size and its key numbers are checked.

Also: the API page generator runs, and (when mkdocs is installed) the docs build
with ``mkdocs build --strict``.
"""
import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(f"nlfem_example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def check_step1_local():
    out = load("step1_local").main(ns=(2, 4), verbose=False)
    assert out["rates_P1"][0] > 1.8          # P1: O(h^2) in L2
    assert out["rates_P2"][0] > 2.7          # P2: O(h^3)
    assert out["P2"][-1] < out["P1"][-1] / 10
    assert out["local_stiffness_difference"] < 1e-12


def check_step2_patch():
    out = load("step2_patch").main(ns=(2, 4), ratio=1.0, verbose=False)
    assert out["affine"]["uniform"] < 1e-10     # affine u reproduced on a uniform mesh
    assert out["affine"]["perturbed"] < 5e-3    # small quadrature error on a perturbed one
    rows = out["rows"]
    assert rows[1]["rate_nonlocal"] > 1.8
    for r in rows:
        assert r["err_nonlocal"] < 1.5 * r["err_local"]


def check_step3_horizon():
    out = load("step3_horizon").main(n=4, ratios=(0.5, 1.0), verbose=False)
    rays = [r for r in out["rows"] if r["strategy"] == "rays"]
    assert len(rays) == 2
    for r in rays:  # small horizons: within 2x of the local P1 error (issue 2)
        assert r["err_over_local"] < 2.0
    assert rays[1]["nnz"] > rays[0]["nnz"]


def check_step4_bimaterial():
    out = load("step4_bimaterial").main(ns=(3, 4), verbose=False)
    plain = {r["n"]: r["rel_diff"] for r in out["rows"] if r["variant"] == "plain"}
    for r in out["rows"]:
        if r["variant"] == "plain":
            assert 0 < r["rel_diff"] < 0.1
        else:   # the published interface model is further from local FE (docs/interfaces.md)
            assert r["rel_diff"] > plain[r["n"]]
        assert r["rel_diff_gamma"] > 0
        assert math.isclose(r["ux_interface_nonlocal"], r["ux_interface_local"], rel_tol=0.15)
        # 1D estimate of the interface displacement: 0.02 * (1/E1) / (1/E1 + 1/E2) = 0.016
        assert math.isclose(r["ux_interface_local"], 0.016, rel_tol=0.2)


def check_step5_sphere(tmp_path):
    pytest.importorskip("gmsh")
    png = tmp_path / "slice.png"
    out = load("step5_sphere").main(h=0.3, figure=png, verbose=False)
    assert 0 < out["rel_diff"] < 0.2
    assert out["gamma_delta_elements"] > 0
    assert abs(out["inclusion_volume"] / (4 / 3 * math.pi * 0.25 ** 3) - 1) < 0.4
    assert png.read_bytes()[:4] == b"\x89PNG"


def check_step6_corrected():
    pytest.importorskip("gmsh")
    rows = load("step6_corrected").main(hs=(0.3,), verbose=False)["rows"]
    assert [r["variant"] for r in rows] == ["plain", "alali-gunzburger", "corrected"]
    for r in rows:
        assert np.isfinite(r["rel_diff"]) and 0 < r["rel_diff"] < 0.5
        assert r["residual"] < 1e-8


def check_step7_coupling(tmp_path):
    png = tmp_path / "coupling.png"
    out = load("step7_coupling").main(n=2, figure=png, verbose=False)
    assert 0 < out["share"] < 1 and out["share"] <= out["assembled_share"] <= 1
    assert np.isfinite(out["rel_to_full"]) and out["rel_full_local"] > 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def check_step8_surface():
    out = load("step8_surface").main(hs=(0.2,), models=("plain", "corrected"), verbose=False)
    plain, corr = out["rows"]
    assert plain["model"] == "plain" and corr["model"] == "corrected"
    # the load: the traction (0, 0, -0.01) on the face x = 2 of area 1 (the beam's section)
    assert corr["area"] == pytest.approx(1.0, rel=1e-12)
    assert corr["force"] == pytest.approx([0.0, 0.0, -0.01], abs=1e-14)
    # plain LPS is far softer than local P1 (the surface effect: about 1.5x at the tip);
    # the corrected model (interface + surface) is within 5 % at the tip, 5.5x closer overall
    assert plain["tip"] / plain["tip_local"] > 1.3
    assert abs(corr["tip"] / corr["tip_local"] - 1) < 0.05
    assert corr["rel_diff"] < plain["rel_diff"] / 4 and corr["rel_diff"] < 0.1
    assert corr["rel_diff_band"] < plain["rel_diff_band"] / 3
    assert corr["residual"] < 1e-8


CHECKS = {
    "step1_local": check_step1_local,
    "step2_patch": check_step2_patch,
    "step3_horizon": check_step3_horizon,
    "step4_bimaterial": check_step4_bimaterial,
    "step5_sphere": check_step5_sphere,
    "step6_corrected": check_step6_corrected,
    "step7_coupling": check_step7_coupling,
    "step8_surface": check_step8_surface,
}


def test_every_example_is_checked():
    scripts = {p.stem for p in EXAMPLES.glob("*.py")}
    assert scripts == set(CHECKS)
    for name in CHECKS:       # and each tutorial has its scene and its page
        assert (EXAMPLES / f"{name}.toml").is_file()
        assert (ROOT / "docs" / "tutorials" / f"{name}.md").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CHECKS))
def test_example(name, tmp_path):
    fn = CHECKS[name]
    fn(tmp_path) if fn.__code__.co_argcount else fn()


def test_gen_api(tmp_path):
    out = tmp_path / "api.md"
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_api.py"), str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    for name in ("nlfem.LPS", "nlfem.app.scene.parse_scene", "nlfem.app.meshes.box", "nlfem.app.io.read_mesh"):
        assert name in text


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="mkdocs not installed")
def test_docs_build(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d",
                        str(tmp_path / "site")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "site" / "img" / "sphere_slice.png").is_file()


def _paper():
    for base in (ROOT.parent / "shared", ROOT / "shared"):
        p = base / "seed" / "alali-gunzburger-peridynamics-material-interfaces.tex"
        if p.is_file():
            return p.read_text()
    return None


def test_theory_labels_match_the_paper():
    import re

    paper = _paper()
    if paper is None:
        pytest.skip("the paper (shared/seed) is not beside this checkout")
    labels = set(re.findall(r"\\label\{([^}]+)\}", paper))
    text = (ROOT / "docs" / "theory.md").read_text()
    cited = set()
    for group in re.findall(r"\(([\w*]+(?:, [\w*]+)*)\)", text):
        for item in group.split(", "):
            if re.search(r"[_\d*]", item) and item != "x_q" or item in {"N", "Ns", "sym", "sigma",
                                                                      "lambda", "natural"}:
                cited.add(item)
    assert cited - labels == set()
    for must in ("Ldel_s_2", "Ldel_d_2", "N", "interface_model", "L*", "L_Gamma",
                 "thm_interface_model", "nonconvg1"):
        assert must in cited
