"""Surface loads and named supports in scenes: ``[[load.traction]]``, ``[[load.pressure]]`` and
``constraints.where`` by boundary name (issue 17, part 1).

The truths are independent of the code under test: the exact solution of uniaxial tension of
a bar with Poisson ratio 0 (``u_x = t/E (x − x_L)``, ``u_y = u_z = 0``, which is affine on the
free part and lies in the P1 and P2 spaces, so local FE reproduces it to round-off), the areas
of the faces of a box, and the load vectors of :mod:`nlfem.loads` assembled directly.
"""
import json
import math
import tomllib
from dataclasses import replace

import meshio
import numpy as np
import pytest
import skfem

from nlfem.app import meshes
from nlfem.app.cli import main
from nlfem.app.scene import SceneError, SurfaceLoad, parse_scene, scene_to_dict
from nlfem.app.study import Progress, dof_components, run, set_up
from nlfem.loads import boundary_names, pressure_load, traction_load
from nlfem.loads import body_force

E, T = 2.0, 0.1          # Young's modulus, traction on xmax

BAR = """
title = "bar pulled on xmax"
[mesh]
generator = "box"
n = 2
size = [1.0, 0.5, 0.5]
element = "{element}"
[materials.all]
E = 2.0
nu = 0.0
[horizon]
delta_over_h = 1.2
[constraints]
layer = 1.0
where = ["xmin"]
[[load.traction]]
on = "xmax"
value = [0.1, 0.0, 0.0]
[output]
name = "bar"
"""


def scene(text=BAR, element="P1", **tables):
    data = tomllib.loads(text.format(element=element))
    data.update(tables)
    return parse_scene(data)


def minimal(**tables):
    data = {"mesh": {"generator": "box", "n": 2, "size": [1.0, 0.5, 0.5]},
            "materials": {"all": {"E": E, "nu": 0.0}}, "horizon": {"delta_over_h": 1.2},
            "constraints": {"layer": 1.0, "where": ["xmin"]}}
    data.update(tables)
    return parse_scene(data)


def uniaxial(basis, x_left, t=T):
    """``u_x = t/E (x − x_L)⁺``, ``u_y = u_z = 0`` at the dofs of ``basis``."""
    comp = dof_components(basis)
    x = basis.doflocs[0]
    return np.where(comp == 0, t / E * np.maximum(x - x_left, 0.0), 0.0)


def layer_end(h, width):
    """The first vertex plane x = k h of a structured mesh with no vertex of the layer
    ``x < width`` beyond it: elements with a vertex in the layer reach up to it."""
    return math.ceil(width / h - 1e-9) * h


# --------------------------------------------------------------------------- parsing
def test_parse_surface_loads():
    s = scene()
    assert s.load.traction == (SurfaceLoad("traction", ("xmax",), (0.1, 0.0, 0.0)),)
    assert s.load.pressure == () and s.load.body_force is None and s.load.solution is None
    s = minimal(load={"body_force": [0, 0, -1],
                      "traction": [{"on": ["xmax", "ymax", "xmax"], "value": [1, 2, 3]},
                                   {"on": "zmax", "value": [0, 0, 1.5]}],
                      "pressure": [{"on": "clamp", "value": 2}]})
    assert s.load.body_force == (0.0, 0.0, -1.0)
    assert [t.on for t in s.load.traction] == [("xmax", "ymax"), ("zmax",)]
    assert s.load.pressure == (SurfaceLoad("pressure", ("clamp",), 2.0),)
    assert [x.kind for x in s.load.surface] == ["traction", "traction", "pressure"]
    # named supports: any names; a value per name
    s = minimal(constraints={"where": ["xmin", "clamp"], "value": {"clamp": [0, 0, 0.1]}})
    assert s.constraints.where == ("xmin", "clamp")
    assert s.constraints.value == (("clamp", (0.0, 0.0, 0.1)),)
    # old scenes are unchanged
    assert minimal(load={"solution": "affine"}, constraints={}).load.surface == ()


@pytest.mark.parametrize("tables, field", [
    ({"loads": {"traction": [{"on": "xmax", "value": [1, 0, 0]}]}}, "loads: unknown table"),
    ({"load": {"solution": "affine", "traction": [{"on": "xmax", "value": [1, 0, 0]}]}},
     "load.traction: surface loads cannot be combined with the manufactured solution"),
    ({"load": {"solution": "cubic", "pressure": [{"on": "xmax", "value": 1}]}},
     "load.pressure: surface loads cannot"),
    ({"load": {"traction": {"on": "xmax", "value": [1, 0, 0]}}}, "load.traction: wrong type"),
    ({"load": {"traction": [{"on": "xmax", "value": [1, 0]}]}}, "load.traction[0].value"),
    ({"load": {"traction": [{"on": "xmax", "value": [1, 0, math.inf]}]}},
     "load.traction[0].value"),
    ({"load": {"traction": [{"on": "xmax", "value": [0, 0, 1]},
                            {"on": [], "value": [1, 0, 0]}]}}, "load.traction[1].on"),
    ({"load": {"traction": [{"on": 3, "value": [1, 0, 0]}]}}, "load.traction[0].on"),
    ({"load": {"traction": [{"on": ["xmax", ""], "value": [1, 0, 0]}]}}, "load.traction[0].on"),
    ({"load": {"traction": [{"value": [1, 0, 0]}]}}, "load.traction[0].on: missing"),
    ({"load": {"pressure": [{"on": "xmax"}]}}, "load.pressure[0].value: missing"),
    ({"load": {"pressure": [{"on": "xmax", "value": [1, 0, 0]}]}}, "load.pressure[0].value"),
    ({"load": {"pressure": [{"on": "xmax", "value": math.nan}]}}, "load.pressure[0].value"),
    ({"load": {"pressure": [{"on": "xmax", "value": 1, "side": "in"}]}},
     "load.pressure[0].side: unknown key"),
    ({"load": {"shear": []}}, "load.shear: unknown key"),
    ({"constraints": {"where": []}}, "constraints.where"),
    ({"constraints": {"where": ["xmin", 2]}}, "constraints.where"),
    ({"constraints": {"where": "xmin"}}, "constraints.where"),
    ({"constraints": {"where": ["xmin"], "value": {}}}, "constraints.value: empty table"),
    ({"constraints": {"where": ["clamp"], "value": {"xmin": [0, 0, 0]}}},
     "constraints.value.xmin: unknown name"),
    ({"constraints": {"where": ["clamp"], "value": {"clamp": [0, 0]}}}, "constraints.value.clamp"),
])
def test_parse_errors_name_the_field(tables, field):
    with pytest.raises(SceneError) as err:
        minimal(**tables)
    msg = str(err.value)
    assert msg.startswith(field), msg
    assert "\n" not in msg


def test_scene_to_dict_round_trip():
    """The dict view holds every field: without its ``None`` entries it parses back to the scene."""
    def strip(d):
        return {k: strip(v) if isinstance(v, dict) else v for k, v in d.items() if v is not None}

    scenes = [
        scene(),
        minimal(load={"body_force": [0, 0, -1],
                      "traction": [{"on": ["xmax", "ymax"], "value": [1, 2, 3]}],
                      "pressure": [{"on": "zmax", "value": -0.5}, {"on": "ymin", "value": 2}]},
                constraints={"layer": 1.5, "where": ["xmin", "clamp"],
                             "value": {"clamp": [0, 0, 0.1], "xmin": [0.0, 1.0, 0.0]}}),
        minimal(load={"solution": "cubic"}, constraints={"value": "exact"}),
    ]
    for s in scenes:
        d = scene_to_dict(s)
        json.dumps(d)                                    # plain JSON types only
        d.pop("source")
        back = parse_scene(strip(d))
        assert back == replace(s, output=back.output), (back, s)
    assert scene_to_dict(scenes[1])["load"]["pressure"] == [{"on": ["zmax"], "value": -0.5},
                                                            {"on": ["ymin"], "value": 2.0}]


# --------------------------------------------------------------------------- the bar
@pytest.mark.parametrize("element", ["P1", "P2"])
def test_bar_in_tension_local_solution_is_exact(element):
    """Held on xmin by the layer, pulled on xmax, free elsewhere, ν = 0: local FE is exact."""
    res = run(scene(element=element), progress=False, write=False)
    h, width = res.h, 1.0 * res.delta
    assert h == pytest.approx(0.25) and res.delta == pytest.approx(0.3)
    x_left = layer_end(h, width)                          # 0.5: the layer holds x <= 0.5
    assert x_left == pytest.approx(0.5)
    cons = res.basis.doflocs[0][res.constrained]
    assert cons.max() == pytest.approx(x_left)            # the layer is where it should be
    assert np.all(res.basis.doflocs[0][~res.constrained] > x_left)
    exact = uniaxial(res.basis, x_left)
    assert np.max(np.abs(res.u_local - exact)) < 1e-10 * (T / E)
    # the loaded end moves t/E (1 − x_L) = 0.025
    end = (res.basis.doflocs[0] > 1 - 1e-12) & (dof_components(res.basis) == 0)
    assert np.allclose(res.u_local[end], T / E * (1 - x_left), rtol=1e-10)
    # the nonlocal solution (plain LPS, free surfaces) runs and differs; the summary says so
    assert np.all(np.isfinite(res.u_nonlocal)) and np.all(res.u_nonlocal[res.constrained] == 0)
    s = res.summary
    e = s["errors"]
    assert e["l2_local"] > 0 and e["l2_nonlocal"] > 0
    assert e["relative_nonlocal_minus_local"] == pytest.approx(
        e["l2_nonlocal_minus_local"] / e["l2_local"])
    assert 0.01 < e["relative_nonlocal_minus_local"] < 10
    assert "l2_nonlocal_vs_exact" not in e                # no manufactured solution
    (load,) = s["loads"]
    assert load["kind"] == "traction" and load["on"] == ["xmax"]
    assert load["area"] == pytest.approx(0.25, rel=1e-12)
    assert load["force"] == pytest.approx([T * 0.25, 0.0, 0.0], rel=1e-12, abs=1e-15)
    assert s["scene"]["load"]["traction"] == [{"on": ["xmax"], "value": [0.1, 0.0, 0.0]}]


def test_pressure_on_a_face():
    """p on xmax is the traction −p n = (−p, 0, 0): compression, u_x = −p/E (x − x_L)."""
    p = 0.3
    s = minimal(load={"pressure": [{"on": "xmax", "value": p}]})
    mesh = meshes.box(2, size=[1.0, 0.5, 0.5])
    pb = set_up(s, mesh, Progress(False))
    assert np.allclose(pb.f, pressure_load(pb.basis, "xmax", p), rtol=0, atol=1e-15)
    assert np.allclose(pb.f, traction_load(pb.basis, "xmax", [-p, 0.0, 0.0]), rtol=0, atol=1e-15)
    assert np.array_equal(pb.f_nl, pb.f)                  # the same load for the nonlocal model
    assert pb.loads[0]["force"] == pytest.approx([-p * 0.25, 0, 0], abs=1e-15)
    res = run(s, progress=False, write=False, mesh=mesh)
    assert np.max(np.abs(res.u_local - uniaxial(res.basis, 0.5, t=-p))) < 1e-10 * p / E


def test_two_tractions_on_two_faces_sum():
    t1, t2, b = [0.1, 0.0, 0.2], [0.0, -0.3, 0.05], [0.0, 0.0, -1.0]
    s = minimal(load={"body_force": b, "traction": [{"on": "xmax", "value": t1},
                                                    {"on": "ymax", "value": t2}]})
    pb = set_up(s, meshes.box(2, size=[1.0, 0.5, 0.5]), Progress(False))
    basis = pb.basis
    F1, F2 = traction_load(basis, "xmax", t1), traction_load(basis, "ymax", t2)
    Fb = body_force(basis, lambda x: np.broadcast_to(np.reshape(b, (3,) + (1,) * (x.ndim - 1)),
                                                     x.shape))
    assert np.allclose(pb.f, F1 + F2 + Fb, rtol=0, atol=1e-14)
    assert np.array_equal(pb.f_nl, pb.f)
    # resultants: t × the area of the face (xmax: 0.5 × 0.5, ymax: 1 × 0.5); body: b × volume
    areas = [0.25, 0.5]
    for rec, t, a in zip(pb.loads, (t1, t2), areas):
        assert rec["area"] == pytest.approx(a, rel=1e-12)
        assert rec["force"] == pytest.approx([a * c for c in t], rel=1e-12, abs=1e-15)
    comp = dof_components(basis)
    total = [pb.f[comp == k].sum() for k in range(3)]
    assert total == pytest.approx([0.25 * t1[k] + 0.5 * t2[k] + 0.25 * b[k] for k in range(3)],
                                  rel=1e-12, abs=1e-15)
    # one entry with two names is the load on their union
    s2 = minimal(load={"traction": [{"on": ["xmax", "ymax"], "value": t1}]})
    pb2 = set_up(s2, basis.mesh, Progress(False))
    assert np.allclose(pb2.f, F1 + traction_load(basis, "ymax", t1), rtol=0, atol=1e-14)
    assert pb2.loads[0]["area"] == pytest.approx(0.75, rel=1e-12)


# --------------------------------------------------------------------------- named supports
def write_bar_msh(path):
    """The 1 × 0.5 × 0.5 box (h = 0.25) as a Gmsh file with the physical surfaces ``clamp``
    (x = 0) and ``pull`` (x = 1) and the physical volume ``bar``."""
    m = meshes.box(2, size=[1.0, 0.5, 0.5])
    bf = np.flatnonzero(m.f2t[1] < 0)
    mid = m.p[:, m.facets[:, bf]].mean(axis=1)
    clamp, pull = bf[np.isclose(mid[0], 0.0)], bf[np.isclose(mid[0], 1.0)]
    tri = np.hstack([m.facets[:, clamp], m.facets[:, pull]]).T
    tags = np.r_[np.full(clamp.size, 1), np.full(pull.size, 2)]
    vol = np.full(m.t.shape[1], 3)
    meshio.Mesh(m.p.T, [("tetra", m.t.T), ("triangle", tri)],
                cell_data={"gmsh:physical": [vol, tags], "gmsh:geometrical": [vol, tags]},
                field_data={"clamp": np.array([1, 2]), "pull": np.array([2, 2]),
                            "bar": np.array([3, 3])}).write(path, file_format="gmsh22",
                                                            binary=False)
    return path


def test_gmsh_physical_surfaces_as_support_and_load(tmp_path):
    msh = write_bar_msh(tmp_path / "bar.msh")
    text = BAR.replace('generator = "box"\nn = 2\nsize = [1.0, 0.5, 0.5]\n',
                       'file = "bar.msh"\n').replace('["xmin"]', '["clamp"]') \
        .replace('on = "xmax"', 'on = "pull"')
    data = tomllib.loads(text.format(element="P1"))
    s = parse_scene(data, base_dir=tmp_path)
    assert s.mesh.file == msh
    res = run(s, progress=False, write=False)
    assert {"clamp", "pull"} <= set(boundary_names(res.mesh))
    assert np.max(np.abs(res.u_local - uniaxial(res.basis, 0.5))) < 1e-10 * T / E
    assert res.summary["loads"][0]["area"] == pytest.approx(0.25, rel=1e-12)
    # the same problem by box-face names: the same layer, the same solutions
    ref = run(scene(), progress=False, write=False)
    assert np.array_equal(res.constrained, ref.constrained)
    assert np.allclose(res.u_local, ref.u_local, rtol=0, atol=1e-14)
    assert np.allclose(res.u_nonlocal, ref.u_nonlocal, rtol=0, atol=1e-12)
    # an unknown name lists the mesh's boundary names
    bad = parse_scene({**data, "constraints": {"layer": 1.0, "where": ["clamp", "top"]}},
                      base_dir=tmp_path)
    with pytest.raises(SceneError) as err:
        run(bad, progress=False, write=False)
    assert str(err.value) == ("constraints.where: unknown boundary name 'top'; available: "
                              "xmin, xmax, ymin, ymax, zmin, zmax, clamp, pull")


def test_two_layers_each_with_its_own_value():
    """Held at 0 on xmin and pulled by g = 0.01 on xmax (ν = 0): u_x linear in between."""
    g = 0.01
    for where, value in ((["xmin", "xmax"], {"xmax": [g, 0, 0]}),
                         (["xmin", "xmax"], {"xmin": [0, 0, 0], "xmax": [g, 0, 0]})):
        s = minimal(constraints={"layer": 1.0, "where": where, "value": value},
                    mesh={"generator": "box", "n": 2, "size": [2.0, 0.5, 0.5]})
        res = run(s, progress=False, write=False)
        comp, x = dof_components(res.basis), res.basis.doflocs[0]
        xl, xr = 0.5, 1.5                       # the layers hold x <= 0.5 and x >= 1.5
        assert np.all((x[res.constrained] <= xl + 1e-12) | (x[res.constrained] >= xr - 1e-12))
        ux = g * np.clip((x - xl) / (xr - xl), 0.0, 1.0)
        exact = np.where(comp == 0, ux, 0.0)
        assert np.max(np.abs(res.u_local - exact)) < 1e-10 * g
        assert np.max(np.abs(res.u_nonlocal[res.constrained] - exact[res.constrained])) == 0


# --------------------------------------------------------------------------- set-up errors
def test_setup_errors_are_one_line_and_name_the_field():
    mesh = meshes.box(2, size=[1.0, 0.5, 0.5])
    cases = [
        (minimal(load={"traction": [{"on": "xmax", "value": [1, 0, 0]},
                                    {"on": "top", "value": [1, 0, 0]}]}),
         "load.traction[1].on: unknown boundary name 'top'; available: xmin, xmax, ymin, ymax, "
         "zmin, zmax"),
        (minimal(load={"pressure": [{"on": ["xmax", "xmin"], "value": 1.0},
                                    {"on": "xmin", "value": 1.0}]}),
         "load.pressure[1].on: the load on 'xmin' acts only on prescribed dofs: a traction on a "
         "constrained face has no effect (free that face or move the load)"),
        (minimal(constraints={"layer": 1.0, "where": ["xmin", "side"]}),
         "constraints.where: unknown boundary name 'side'; available: xmin, xmax, ymin, ymax, "
         "zmin, zmax"),
    ]
    for s, msg in cases:
        with pytest.raises(SceneError) as err:
            set_up(s, mesh, Progress(False))
        assert str(err.value) == msg
    # the default layer around the whole boundary leaves no face to load
    s = minimal(constraints={"layer": 1.0}, load={"traction": [{"on": "xmax", "value": [1, 0, 0]}]},
                mesh={"generator": "box", "n": 6, "size": [2.0, 1.0, 1.0]})
    with pytest.raises(SceneError, match=r"^load.traction\[0\].on: the load on 'xmax' acts only"):
        set_up(s, meshes.box(6, size=[2.0, 1.0, 1.0]), Progress(False))


def test_empty_and_interior_boundary_groups():
    mesh = meshes.box(2, size=[1.0, 0.5, 0.5])
    inner = np.flatnonzero(mesh.f2t[1] >= 0)[:3]
    named = mesh.with_boundaries({"hole": np.array([], dtype=np.int64), "inner": inner})
    for where, start in ((["xmin", "hole"], "constraints.where: boundary group 'hole' is empty"),
                         (["inner"], "constraints.where: boundary group 'inner' holds 3 interior")):
        with pytest.raises(SceneError) as err:
            set_up(minimal(constraints={"layer": 1.0, "where": where}), named, Progress(False))
        assert str(err.value).startswith(start) and "\n" not in str(err.value)
    s = minimal(load={"traction": [{"on": "hole", "value": [1, 0, 0]}]})
    with pytest.raises(SceneError, match=r"^load.traction\[0\].on: boundary group 'hole' is empty"):
        set_up(s, named, Progress(False))
    # a box face with no facet on its plane (a rotated box): the empty facet set is named
    c, sn = math.cos(0.5), math.sin(0.5)
    rot = skfem.MeshTet(np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]]) @ mesh.p, mesh.t)
    s = minimal(constraints={"layer": 1.0, "where": ["xmin"]},
                load={"traction": [{"on": "xmax", "value": [1, 0, 0]}]})
    with pytest.raises(SceneError) as err:
        set_up(s, rot, Progress(False))
    assert str(err.value).startswith("load.traction[0].on: boundary 'xmax' is empty on this mesh")


# --------------------------------------------------------------------------- the example and CLI
def test_example_bar_traction_runs_from_the_cli(tmp_path, capsys):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "bar_traction.toml"
    s = parse_scene(tomllib.loads(example.read_text()))
    assert s.constraints.where == ("xmin",) and s.load.traction[0].on == ("xmax",)
    rc = main(["run", "-q", str(example), "-o", str(tmp_path), "--set", "mesh.n=2",
               "--set", "materials.all.nu=0.0"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    summary = json.loads((tmp_path / f"{s.output.name}.json").read_text())
    (load,) = summary["loads"]
    t = s.load.traction[0].value
    size = dict(s.mesh.params)["size"]
    assert load["area"] == pytest.approx(size[1] * size[2], rel=1e-12)
    assert load["force"] == pytest.approx([v * size[1] * size[2] for v in t], rel=1e-12,
                                          abs=1e-15)
    # a traction on the held face: one line, nothing written
    rc = main(["run", "-q", str(example), "-o", str(tmp_path / "bad"), "--set", "mesh.n=2",
               "--set", "load.traction=[{on = 'xmin', value = [1, 0, 0]}]"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert err[0].startswith("nlfem: error: load.traction[0].on: the load on 'xmin' acts only")
    assert not (tmp_path / "bad").exists() or not list((tmp_path / "bad").iterdir())
