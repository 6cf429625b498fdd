"""``nlfem study --variants``: plain / published / corrected on one mesh per horizon.

The scene is a tiny bimaterial bar (``box_interface``, Γ the plane x = 1, 648
tetrahedra, h = 1/6) pulled at both ends, solved on a fixed mesh for δ = 0.25
and 0.2.  The numbers are checked against independent computations: the
single-variant study, ``run`` on the same mesh with an error restricted by
hand to the band |x − 1| < 2δ, and the observed orders recomputed from the
rows of each variant.
"""
import csv
import math
from dataclasses import replace

import numpy as np
import pytest

import nlfem.app.convergence as study_mod   # where study() looks up run, build_mesh
from nlfem.app.cli import main
from nlfem.app.scene import SceneError, parse_scene
from nlfem.app.study import (COLUMNS, build_mesh, make_basis, run, scene_for_delta, study,
                             study_markdown)
from nlfem.norms import l2_error

VARIANTS = ("plain", "alali-gunzburger", "corrected")
DELTAS = (0.25, 0.2)

BAR = """
title = "bimaterial bar"
[mesh]
generator = "box_interface"
n = 3
size = [2.0, 0.5, 0.5]
axis = "x"
position = 1.0
names = ["soft", "stiff"]
[materials.soft]
E = 1.0
nu = 0.3
[materials.stiff]
E = 4.0
nu = 0.3
[horizon]
delta_over_h = 1.5
[model]
variant = "{variant}"
[constraints]
layer = 2.0
where = ["xmin", "xmax"]
value = {{ xmin = [0.0, 0.0, 0.0], xmax = [0.02, 0.0, 0.0] }}
[output]
name = "bar"
"""


def bar_scene(variant="plain"):
    import tomllib

    return parse_scene(tomllib.loads(BAR.format(variant=variant)))


def with_variant(scene, variant):
    return replace(scene, model=replace(scene.model, variant=variant))


@pytest.fixture(scope="module")
def compared():
    """The three-variant study, recording the meshes that were built and handed to run."""
    built, passed = [], []
    real_build, real_run = study_mod.build_mesh, study_mod.run

    def counting_build(scene):
        m = real_build(scene)
        built.append(m)
        return m

    def recording_run(scene, *args, mesh=None, **kwargs):
        passed.append((scene.model.variant, mesh))
        return real_run(scene, *args, mesh=mesh, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study_mod, "build_mesh", counting_build)
        mp.setattr(study_mod, "run", recording_run)
        res = study(bar_scene(), DELTAS, progress=False, refine=False, write=False,
                    variants=list(VARIANTS))
    return res, built, passed


def rows_of(res, variant):
    return [r for r in res.rows if r["variant"] == variant]


def test_rows_per_variant_and_delta(compared):
    res, built, passed = compared
    assert [(r["delta"], r["variant"]) for r in res.rows] == \
        [(d, v) for d in DELTAS for v in VARIANTS]
    assert res.columns[:2] == ("delta", "variant")
    assert {"err_band", "rate_band"} <= set(res.columns)
    # one mesh per δ, the same object for the three variants of that δ
    assert len(built) == len(DELTAS)
    assert [v for v, _ in passed] == [v for _ in DELTAS for v in VARIANTS]
    for i, m in enumerate(built):
        assert all(mesh is m for _, mesh in passed[3 * i:3 * i + 3])
    # the variants really differ, the local solution does not
    for d in DELTAS:
        errs = [r["err_nonlocal"] for r in res.rows if r["delta"] == d]
        assert min(errs) > 0 and max(errs) > 1.5 * min(errs)
        assert all(r["h"] == pytest.approx(1 / 6) for r in res.rows)


def test_plain_rows_equal_the_single_variant_study(compared):
    res, _, _ = compared
    single = study(bar_scene(), DELTAS, progress=False, refine=False, write=False)
    assert single.columns == COLUMNS and single.variants is None
    assert all("variant" not in r and "err_band" not in r for r in single.rows)
    plain = rows_of(res, "plain")
    assert len(single.rows) == len(plain) == len(DELTAS)
    for a, b in zip(plain, single.rows):
        for key in ("err_nonlocal", "diff_nonlocal_local", "rate", "rate_diff"):
            if b[key] is None:
                assert a[key] is None
            else:
                assert abs(a[key] - b[key]) <= 1e-12 * abs(b[key]), key
    md = study_markdown(single)
    assert "Variants" not in md and "err_band" not in md


def test_scene_variant_without_list_gets_band_but_no_variant_column(compared):
    res, _, _ = compared
    one = study(bar_scene("corrected"), DELTAS, progress=False, refine=False, write=False)
    assert "variant" not in one.columns and "err_band" in one.columns
    for a, b in zip(one.rows, rows_of(res, "corrected")):
        assert abs(a["err_nonlocal"] - b["err_nonlocal"]) <= 1e-12 * b["err_nonlocal"]
        assert abs(a["err_band"] - b["err_band"]) <= 1e-12 * b["err_band"]


def test_rates_are_per_variant(compared):
    res, _, _ = compared
    for v in VARIANTS:
        r0, r1 = rows_of(res, v)
        assert r0["rate"] is None and r0["rate_band"] is None
        lx = math.log(DELTAS[1] / DELTAS[0])
        expect = math.log(r1["err_nonlocal"] / r0["err_nonlocal"]) / lx
        assert r1["rate"] == pytest.approx(expect, rel=1e-12)
        expect_b = math.log(r1["err_band"] / r0["err_band"]) / lx
        assert r1["rate_band"] == pytest.approx(expect_b, rel=1e-12)


@pytest.mark.parametrize("variant", ["corrected", "plain"])
def test_band_error_against_run_on_the_same_mesh(compared, variant):
    """err_band = ‖u_δ − u_loc‖_B / ‖u_loc‖_B, B = {T : |x_c(T) − 1| < 2δ} (Γ: x = 1)."""
    res, _, _ = compared
    d = DELTAS[1]
    sc = scene_for_delta(bar_scene(), d, refine=False)
    mesh = build_mesh(sc)
    r = run(with_variant(sc, variant), progress=False, write=False, mesh=mesh)
    xc = mesh.p[0, mesh.t].mean(axis=0)
    band = np.flatnonzero(np.abs(xc - 1.0) < 2 * r.delta)
    assert 0 < band.size < mesh.t.shape[1]
    eb = make_basis(mesh, "P1", intorder=4)
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    expect = (l2_error(eb, r.u_nonlocal - r.u_local, zero, elements=band)
              / l2_error(eb, r.u_local, zero, elements=band))
    row = [x for x in rows_of(res, variant) if x["delta"] == d][0]
    assert expect > 1e-3                       # a real difference, not round-off
    assert abs(row["err_band"] - expect) <= 1e-12 * expect
    # the whole-body error of the row is the same solve's
    whole = l2_error(eb, r.u_nonlocal - r.u_local, zero)
    assert abs(row["err_nonlocal"] - whole) <= 1e-10 * whole


def test_bad_variant_names():
    sc = bar_scene()
    with pytest.raises(SceneError, match=r"unknown variant 'natural'; choose from .*corrected"
                       ) as ei:
        study(sc, DELTAS, progress=False, refine=False, write=False,
              variants=["plain", "natural"])
    assert "\n" not in str(ei.value)
    with pytest.raises(SceneError, match="not the string 'corrected'"):
        study(sc, DELTAS, progress=False, write=False, variants="corrected")
    with pytest.raises(SceneError, match="at least one variant"):
        study(sc, DELTAS, progress=False, write=False, variants=[])
    with pytest.raises(SceneError, match="'plain' is given twice"):
        study(sc, DELTAS, progress=False, write=False, variants=["plain", "corrected", "plain"])


def test_variant_on_a_mesh_without_two_subdomains(monkeypatch):
    """A box without padding has no subdomains: the existing one-line error, before any solve."""
    import tomllib

    sc = parse_scene(tomllib.loads("""
[mesh]
generator = "box"
n = 3
pad = 0
[materials.all]
E = 1.0
nu = 0.3
[horizon]
delta = 0.3
[constraints]
layer = 1.0
"""))
    assert not build_mesh(sc).subdomains

    def no_solve(*a, **k):
        raise AssertionError("solved before the check")

    monkeypatch.setattr(study_mod, "run", no_solve)
    with pytest.raises(SceneError) as ei:
        study(sc, [0.3], progress=False, write=False, variants=["plain", "corrected"])
    msg = str(ei.value)
    assert msg == ("model.variant: 'corrected' needs a mesh with exactly two subdomains "
                   "(the two materials); this mesh has 0")


def call(capsys, *argv):
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_writes_md_csv_png_with_variant_column(capsys, tmp_path, compared):
    res, _, _ = compared
    (tmp_path / "bar.toml").write_text(BAR.format(variant="plain"))
    rc, out, err = call(capsys, "study", "-q", tmp_path / "bar.toml", "-o", tmp_path / "o",
                        "--fixed-mesh", "--delta", *DELTAS, "--variants", "plain", "corrected")
    assert rc == 0, err
    md = (tmp_path / "o" / "bar_study.md").read_text()
    assert "| delta | variant | h |" in md and "err_band" in md
    assert "Variants: plain, corrected" in md and "|d| < 2 delta" in md
    rows = list(csv.DictReader(open(tmp_path / "o" / "bar_study.csv")))
    assert [(float(r["delta"]), r["variant"]) for r in rows] == \
        [(d, v) for d in DELTAS for v in ("plain", "corrected")]
    for r in rows:      # the same numbers as the study in Python
        ref = [x for x in res.rows if x["delta"] == float(r["delta"])
               and x["variant"] == r["variant"]][0]
        assert abs(float(r["err_nonlocal"]) - ref["err_nonlocal"]) <= 1e-12 * ref["err_nonlocal"]
        assert abs(float(r["err_band"]) - ref["err_band"]) <= 1e-12 * ref["err_band"]
    png = tmp_path / "o" / "bar_study.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a bad name: one line, exit status 1, nothing solved or written
    rc, out, err = call(capsys, "study", "-q", tmp_path / "bar.toml", "-o", tmp_path / "bad",
                        "--delta", "0.25", "--variants", "plain", "natural")
    assert rc == 1
    assert err.strip().splitlines() == [err.strip()]
    assert "--variants: unknown variant 'natural'" in err
    assert not (tmp_path / "bad").exists()
