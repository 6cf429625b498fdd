"""``nlfem demo``: the composite specimen, its files, and its numbers against independent truths.

* the mesh: the box it claims to be (volume), conforming to the sphere (Γ's vertices on it);
* the load: the traction's resultant;
* the local P1 field: a direct scikit-fem solve of the same problem, written here from
  scikit-fem's own forms (no nlfem code);
* plain LPS and the recommended model: their differences to local FE are the ones measured
  by ``benchmarks/demo_study.py`` (``benchmarks/demo_study.json``), and the recommended
  model is at least 1.8 times as close to local FE as plain LPS in the cube (measured at
  n = 12: 2.2×);
  a mutation twin shows that the claim fails when the nonlocal matrix is scaled by 0.5.
"""
from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest
import skfem
from skfem.models.elasticity import linear_elasticity

import nlfem.core.assembly
from nlfem.app import cli, demo

ROOT = Path(__file__).resolve().parents[1]
STUDY = json.loads((ROOT / "benchmarks" / "demo_study.json").read_text())
#: relative tolerance of the demo's differences against the stored study: the study and
#: the demo run the same code on the same mesh, so they agree to the solver tolerance
#: (1e-10) unless the library changes; 2 % leaves room for a change of summation order
#: (threads) and flags a change of the model
REL_TOL = 0.02
#: the recommended model is this many times closer to local FE than plain LPS in the cube
#: (measured at n = 12: 8.54 % against 3.95 %, i.e. 2.16×; the claim keeps a margin)
MIN_GAIN = 1.8


def stored(n: int) -> dict:
    """``{model: differences}`` of the study at ``n`` cells."""
    return {r["model"]: r["differences"] for r in STUDY["rows"] if r["n"] == n}


def claim(summary: dict, n: int, gain: float | None = MIN_GAIN) -> bool:
    """The demo's claim: plain LPS and the recommended model differ from local FE by the
    measured amounts (every region, within ``REL_TOL``), and the recommended model is at
    least ``gain`` times closer in the cube."""
    ref = stored(n)
    for name in ("plain", "recommended"):
        got = summary["models"][name]["differences"]
        for k in demo.REGIONS:
            if abs(got[k] - ref[name][k]) > REL_TOL * ref[name][k]:
                return False
    m = summary["models"]
    return gain is None or (m["plain"]["differences"]["body"]
                            >= gain * m["recommended"]["differences"]["body"])


@pytest.fixture(scope="module")
def medium(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return demo.run_demo("medium", out=out, progress=False), out


def test_mesh_is_the_box_and_conforms_to_the_sphere():
    sp = demo.specimen(12)
    m = sp.mesh
    from nlfem.core.mesh import element_volumes

    vol = element_volumes(m)
    layer = 3 / 12                                             # 2δ = 3h: three cells
    assert vol.min() > 0
    assert np.isclose(vol.sum(), 1.0 + layer, rtol=0, atol=1e-12)
    assert np.allclose(m.p.min(axis=1), [0, 0, -layer]) and np.allclose(m.p.max(axis=1), 1)
    # Γ = the facets between the inclusion and the matrix: their vertices lie on the sphere
    inc = np.zeros(m.t.shape[1], dtype=bool)
    inc[m.subdomains["inclusion"]] = True
    f2t = m.f2t
    between = (f2t[1] >= 0) & (inc[f2t[0]] != inc[np.maximum(f2t[1], 0)])
    verts = np.unique(m.facets[:, between])
    r = np.linalg.norm(m.p[:, verts] - np.array(demo.CENTER)[:, None], axis=0)
    assert verts.size > 100 and np.allclose(r, demo.RADIUS, atol=1e-12)
    # the inclusion is the inscribed polyhedron: a little less than the ball
    ball = 4 / 3 * np.pi * demo.RADIUS ** 3
    assert 0.97 * ball < vol[inc].sum() < ball


def test_load_resultant():
    sp = demo.specimen(6)
    total = [sp.F[sp.basis.nodal_dofs[k]].sum() for k in range(3)]
    assert np.allclose(total, demo.TRACTION, atol=1e-15)       # the top face has area 1


def skfem_local(sp) -> np.ndarray:
    """Local P1 elasticity on the demo's mesh from scikit-fem's forms alone."""
    mesh = sp.mesh
    e = skfem.ElementVector(skfem.ElementTetP1())
    K = None
    for name, E in (("matrix", demo.E_MATRIX), ("inclusion", demo.E_INCLUSION)):
        nu = demo.NU
        lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
        b = skfem.Basis(mesh, e, elements=mesh.subdomains[name])
        Ki = skfem.asm(linear_elasticity(lam, mu), b)
        K = Ki if K is None else K + Ki
    basis = skfem.Basis(mesh, e)
    top = mesh.facets_satisfying(lambda x: np.isclose(x[2], 1.0), boundaries_only=True)
    fb = skfem.FacetBasis(mesh, e, facets=top)
    t = demo.TRACTION

    @skfem.LinearForm
    def traction(v, w):
        return t[0] * v[0] + t[1] * v[1] + t[2] * v[2]

    f = skfem.asm(traction, fb)
    clamped = basis.nodal_dofs[:, mesh.p[2] <= 1e-12].ravel()
    return skfem.solve(*skfem.condense(K, f, D=clamped))


def test_local_field_is_a_direct_scikit_fem_solve(medium):
    res, _ = medium
    u = skfem_local(res.specimen)
    ul = res.fields["local"]
    assert np.linalg.norm(ul - u) <= 1e-9 * np.linalg.norm(u)


@pytest.mark.parametrize("name", ["recommended", "corrected", "symmetric", "interface"])
def test_demo_matrices_are_what_assemble_returns(name):
    """The demo builds each model from the plain matrix without assembling twice; the
    result is the matrix of a direct ``nlfem.assemble(basis, model, interface=, surface=)``."""
    import nlfem

    with pytest.warns(UserWarning, match="curvature radius") if demo.MODELS[name][1] \
            else _no_warning():
        sp = demo.specimen(6)
        K = nlfem.core.assembly.assemble(sp.basis, sp.model)
        cache = {}
        A, symmetric = demo.nonlocal_matrix(sp, name, K, cache=cache)
        _, variant, surface = demo.MODELS[name]
        B = nlfem.assemble(sp.basis, sp.model,
                           interface=None if variant is None else nlfem.Interface(sp.gamma, variant),
                           surface=surface)
    assert abs(A - B).max() <= 1e-12 * abs(B).max()
    assert symmetric == (abs(B - B.T).max() <= 1e-12 * abs(B).max())


def _no_warning():
    import contextlib

    return contextlib.nullcontext()


def test_files(medium):
    res, out = medium
    png, vtu, js = (out / f"nlfem-demo.{s}" for s in ("png", "vtu", "json"))
    assert res.files == [png, vtu, js]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    m = meshio.read(vtu)
    assert {"u_local", "u_plain", "u_recommended", "plain_minus_local",
            "recommended_minus_local"} <= set(m.point_data)
    assert {"material_id", "region_band", "region_faces"} <= set(m.cell_data)
    sp = res.specimen
    assert np.allclose(m.point_data["u_recommended"],
                       res.fields["recommended"][sp.basis.nodal_dofs].T)
    s = json.loads(js.read_text())
    for name in ("local", "plain", "recommended"):
        assert s["models"][name]["differences"] == pytest.approx(
            res.summary["models"][name]["differences"], rel=1e-12)
    assert s["pick"] == res.summary["pick"] and s["pick"].startswith("pick: corrected interface")
    assert s["specimen"]["region_elements"] == {k: int(v.size) for k, v in sp.regions.items()}


def test_differences_are_the_measured_ones(medium):
    """Plain LPS ≈ 8.5 % and the recommended model ≈ 4.0 % from local FE in the cube (n = 12),
    as stored by benchmarks/demo_study.py, and the recommended one is ≥ 1.8× closer."""
    res, _ = medium
    s = res.summary
    assert claim(s, 12)
    m = s["models"]
    assert m["plain"]["symmetric"] and not m["recommended"]["symmetric"]
    assert m["plain"]["solver"] == "cg" and m["recommended"]["solver"] == "gmres"
    # the pick line quotes the numbers of the table
    d, dp = m["recommended"]["differences"], m["plain"]["differences"]
    for x in (d["body"], dp["body"]):
        assert f"{100 * x:.2f} %" in s["pick"] and f"{100 * x:.2f} %" in s["table"]
    assert f"{dp['body'] / d['body']:.1f}x closer" in s["pick"]


def test_claim_fails_when_the_nonlocal_matrix_is_halved(monkeypatch, tmp_path):
    """Mutation twin: the same claim (at n = 6, against the stored n = 6 numbers) holds for
    the real demo and fails when the assembled LPS matrix is scaled by 0.5."""
    real = demo.run_demo("small", progress=False, write=False)
    assert claim(real.summary, 6, gain=None)
    original = nlfem.core.assembly.assemble
    monkeypatch.setattr(nlfem.core.assembly, "assemble",
                        lambda *a, **k: 0.5 * original(*a, **k))
    halved = demo.run_demo("small", progress=False, write=False)
    assert not claim(halved.summary, 6, gain=None)
    # the plain solution doubles, so its difference to local FE is about 1 + 2 · 14 %
    assert halved.summary["models"]["plain"]["differences"]["body"] > 1.0


def test_cli(capsys, tmp_path):
    assert cli.main(["demo", "-q", "--size", "small", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("nlfem demo: a stiff sphere")
    assert any(line.strip().startswith("plain LPS") for line in out)
    assert any(line.startswith("pick: ") for line in out)
    assert [line for line in out if line.startswith("wrote ")] == [
        f"wrote {tmp_path / n}" for n in ("nlfem-demo.png", "nlfem-demo.vtu", "nlfem-demo.json")]


def test_help_names_the_options(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    text = capsys.readouterr().out
    for opt in ("--size", "--model", "--out", "small", "medium", "large", "recommended"):
        assert opt in text


@pytest.mark.parametrize("argv, expect", [
    (["demo", "--case", "composite", "--n", "3"], "--n: an option of --case cube"),
    (["demo", "--case", "cube", "--n", "0"], "--n: must be a positive integer"),
])
def test_bad_input_is_one_line(capsys, argv, expect):
    assert cli.main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nlfem: error: ") and expect in err[0]


def test_output_folder_that_is_a_file(capsys, tmp_path):
    f = tmp_path / "taken"
    f.write_text("")
    assert cli.main(["demo", "-q", "--size", "small", "-o", str(f)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"output folder {f} is a file" in err[0]


def test_bad_arguments():
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["demo", "--size", "huge"])
    with pytest.raises(ValueError, match="unknown demo model 'x'"):
        demo.run_demo(model="x", write=False)
    with pytest.raises(ValueError, match="multiple of 6"):
        demo.specimen(7)
