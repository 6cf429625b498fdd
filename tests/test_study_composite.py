"""``nlfem study`` on a particle composite (the ``inclusions`` generator, Gmsh).

The scene is examples/composite_inclusions.toml made tiny with ``--set`` (two spheres,
h = 0.4 / h_interface = 0.1, δ tied to the mesh by ``horizon.delta_over_h``).  Truths:
the generator parameters of each study point (δ / r and the grading scaled by the same
factor), the mesh the study reports (rebuilt here: the same seed gives the same mesh),
and ``err_band`` recomputed by hand from a run on that mesh, the band B taken from the
facets between the matrix and *any* inclusion found here from the subdomains (both
spheres must be in it).
"""
import csv
import os
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("gmsh")

from nlfem.app.cli import main  # noqa: E402
from nlfem.app.meshes import mesh_size  # noqa: E402
from nlfem.app.scene import apply_overrides, parse_scene  # noqa: E402
from nlfem.app.study import build_mesh, make_basis, run, scene_for_delta  # noqa: E402
from nlfem.core.geometry import distance_to_facets  # noqa: E402
from nlfem.norms import l2_error  # noqa: E402

EXAMPLE = os.path.join(os.path.dirname(__file__), os.pardir, "examples",
                       "composite_inclusions.toml")
RATIO = 0.5
DELTAS = (0.2, 0.16)                                       # h = 0.4, 0.32
SETS = [f"horizon={{delta_over_h={RATIO}}}", "mesh.h=0.4", "mesh.h_interface=0.1",
        "model.variant=\"plain\""]


def tiny_scene():
    import tomllib

    with open(EXAMPLE, "rb") as f:
        return parse_scene(apply_overrides(tomllib.load(f), SETS))


def test_scene_for_delta_scales_the_graded_inclusions_mesh():
    sc = tiny_scene()
    for d in DELTAS:
        kw = scene_for_delta(sc, d, refine=True).mesh.kwargs
        h = d / RATIO
        assert kw["h"] == pytest.approx(h, rel=1e-15)
        assert kw["h_interface"] == pytest.approx(0.1 * h / 0.4, rel=1e-15)
        assert kw["fine_width"] == 0.15                    # absolute: the shell keeps its width
        assert "n" not in kw
    # no h_interface in the scene: only h changes (the generator's default h/2 follows)
    bare = replace(sc, mesh=replace(sc.mesh, params=tuple(
        (k, v) for k, v in sc.mesh.params if k != "h_interface")))
    kw = scene_for_delta(bare, 0.1, refine=True).mesh.kwargs
    assert kw["h"] == pytest.approx(0.2) and "h_interface" not in kw


def test_study_cli_on_an_inclusions_scene_with_the_band_of_every_inclusion(tmp_path):
    """This crashed (``inclusions() got an unexpected keyword argument 'n'``); with
    ``--variants plain`` the band error used to be left out for more than two subdomains."""
    args = ["study", EXAMPLE, "--delta", *map(str, DELTAS), "--variants", "plain",
            "-o", str(tmp_path), "-q"]
    for s in SETS:
        args += ["--set", s]
    assert main(args) == 0
    with open(tmp_path / "composite_inclusions_study.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    sc = tiny_scene()
    for d, row in zip(DELTAS, rows):
        mesh = build_mesh(scene_for_delta(sc, d, refine=True))
        h = mesh_size(mesh)
        assert int(row["nelems"]) == mesh.t.shape[1]
        assert float(row["h"]) == pytest.approx(h, rel=1e-12)
        assert float(row["delta"]) == pytest.approx(RATIO * h, rel=1e-12)
    assert int(rows[1]["nelems"]) > int(rows[0]["nelems"])   # refined
    # err_band of the finer point, by hand
    d = DELTAS[1]
    sp = scene_for_delta(sc, d, refine=True)
    mesh = build_mesh(sp)
    r = run(sp, progress=False, write=False, mesh=mesh)
    sub = {k: np.asarray(v) for k, v in mesh.subdomains.items()}
    assert sorted(sub) == ["inclusion1", "inclusion2", "matrix"]
    label = np.zeros(mesh.t.shape[1], dtype=int)
    for i, name in enumerate(("inclusion1", "inclusion2"), start=1):
        label[sub[name]] = i
    t0, t1 = mesh.f2t
    inner = t1 >= 0
    gamma = np.flatnonzero(inner & (label[t0] != label[np.where(inner, t1, 0)]))
    cen = mesh.p[:, mesh.t].mean(axis=1)
    band = np.flatnonzero(distance_to_facets(cen, mesh, gamma) < 2 * r.delta)
    for i in (1, 2):                                      # B surrounds both spheres
        assert np.isin(band, sub[f"inclusion{i}"]).any()
    assert 0 < band.size < mesh.t.shape[1]
    eb = make_basis(mesh, "P1", intorder=4)
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    expect = (l2_error(eb, r.u_nonlocal - r.u_local, zero, elements=band)
              / l2_error(eb, r.u_local, zero, elements=band))
    assert expect > 1e-4                                  # a real difference, not round-off
    assert float(rows[1]["err_band"]) == pytest.approx(expect, rel=1e-9)
    assert rows[1]["rate_band"] not in ("", None)
