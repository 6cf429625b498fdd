"""Scene parsing and validation (no assembly)."""
import math
from pathlib import Path

import numpy as np
import pytest

from nlfem.app.scene import (MANUFACTURED, SceneError, apply_overrides, load_scene, parse_scene,
                         scene_to_dict)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def base(**tables):
    data = {"mesh": {"generator": "box", "n": 4},
            "materials": {"all": {"E": 1.0, "nu": 0.25}},
            "horizon": {"delta_over_h": 1.0}}
    data.update(tables)
    return data


def test_defaults():
    s = parse_scene(base())
    assert s.mesh.generator == "box" and s.mesh.kwargs == {"n": 4} and s.mesh.element == "P1"
    assert s.horizon.delta_over_h == 1.0 and s.horizon.delta is None
    assert s.horizon.value(0.25) == 0.25
    assert s.model.variant == "plain"
    assert s.constraints.layer == 2.0 and s.constraints.where == "boundary"
    assert s.constraints.value == "zero"
    assert s.quadrature.strategy == "rays" and s.solver.method == "auto"
    assert s.output.formats == ("vtu",) and s.output.summary
    assert s.homogeneous


def test_frozen():
    s = parse_scene(base())
    with pytest.raises(Exception):
        s.title = "x"  # type: ignore[misc]


def test_e_nu_to_lame():
    s = parse_scene(base())
    m = s.materials[0]
    assert math.isclose(m.lam, 0.4) and math.isclose(m.mu, 0.4)


def test_manufactured_defaults_to_exact_layer_data():
    s = parse_scene(base(load={"solution": "cubic"}))
    assert s.constraints.value == "exact"
    assert s.load.manufactured is MANUFACTURED["cubic"]


def test_face_values():
    s = parse_scene(base(constraints={"where": ["xmin", "xmax"],
                                      "value": {"xmax": [0.1, 0, 0]}}))
    assert s.constraints.where == ("xmin", "xmax")
    assert s.constraints.value == (("xmax", (0.1, 0.0, 0.0)),)


def test_quadrature_options_pass_through():
    s = parse_scene(base(quadrature={"strategy": "rays", "options": {"directions": [4, 8]}}))
    assert dict(s.quadrature.options) == {"directions": (4, 8)}
    with pytest.raises(SceneError, match="quadrature.options.progress"):
        parse_scene(base(quadrature={"options": {"progress": True}}))


@pytest.mark.parametrize("tables, field", [
    ({"horizon": {"delta": 0}}, "horizon.delta"),
    ({"horizon": {"delta": float("nan")}}, "horizon.delta"),
    ({"horizon": {}}, "horizon"),
    ({"mesh": {"generator": "box", "n": 0}}, "mesh.n"),
    ({"mesh": {"generator": "box", "n": True}}, "mesh.n"),
    ({"mesh": {"generator": "box", "size": [1, 2]}}, "mesh.size"),
    ({"mesh": {"generator": "box", "pad": -1}}, "mesh.pad"),
    ({"mesh": {"generator": "box_interface", "axis": "w"}}, "mesh.axis"),
    ({"mesh": {"generator": "box_interface", "names": ["a", "a"]}}, "mesh.names"),
    ({"mesh": {"generator": "sphere_inclusion", "radius": -1.0}}, "mesh.radius"),
    ({"mesh": {"generator": "box", "file": "x.msh"}}, "mesh"),
    ({"materials": {}}, "materials"),
    ({"materials": {"all": 3}}, "materials.all"),
    ({"materials": {"all": {"E": 1.0, "nu": 0.3, "mu": 1.0}}}, "materials.all"),
    ({"materials": {"all": {"E": 1.0, "nu": 0.3}, "b": {"E": 1.0, "nu": 0.3}}}, "materials.all"),
    ({"model": {"variant": "magic"}}, "model.variant"),
    ({"load": {"solution": "quartic"}}, "load.solution"),
    ({"load": {"solution": "cubic", "body_force": [0, 0, 1]}}, "load"),
    ({"constraints": {"layer": -1}}, "constraints.layer"),
    ({"constraints": {"where": "faces"}}, "constraints.where"),
    ({"constraints": {"where": ["xmin"], "subdomain": "a"}}, "constraints"),
    ({"constraints": {"value": {"xmin": [0, 0, 0]}}}, "constraints.value"),
    ({"constraints": {"where": ["xmin"], "value": {"ymin": [0, 0, 0]}}}, "constraints.value.ymin"),
    ({"solver": {"method": "magic"}}, "solver.method"),
    ({"solver": {"tol": 1e-3}}, "solver.tol"),
    ({"output": {"name": "a/b"}}, "output.name"),
    ({"output": {"summary": "yes"}}, "output.summary"),
    ({"title": 5}, "title"),
])
def test_errors_name_the_field(tables, field):
    with pytest.raises(SceneError) as err:
        parse_scene(base(**tables))
    msg = str(err.value)
    assert msg.startswith(field), msg
    assert "\n" not in msg


def test_missing_mesh_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="mesh.file"):
        parse_scene(base(mesh={"file": "nope.msh"}), base_dir=tmp_path)


def test_relative_mesh_file(tmp_path):
    (tmp_path / "m.msh").write_text("x")
    s = parse_scene(base(mesh={"file": "m.msh"}), base_dir=tmp_path)
    assert s.mesh.file == tmp_path / "m.msh"


def test_overrides():
    d = apply_overrides(base(), ["mesh.n=6", "mesh.element=P2", "load.body_force=[0, 0, -1]",
                                 "output.formats=['vtu', 'xdmf']"])
    s = parse_scene(d)
    assert s.mesh.kwargs["n"] == 6 and s.mesh.element == "P2"
    assert s.load.body_force == (0.0, 0.0, -1.0)
    assert s.output.formats == ("vtu", "xdmf")
    with pytest.raises(SceneError, match="--set"):
        apply_overrides(base(), ["mesh.n"])


def test_example_scenes_parse():
    files = sorted(EXAMPLES.glob("*.toml"))
    assert len(files) >= 5
    for f in files:
        s = load_scene(f)
        assert s.output.name == f.stem
        d = scene_to_dict(s)
        assert d["mesh"]["element"] in ("P1", "P2")


@pytest.mark.parametrize("name", sorted(MANUFACTURED))
def test_manufactured_navier(name):
    """N u by central differences equals the closed form (λ, μ arbitrary)."""
    sol = MANUFACTURED[name]
    lam, mu = 1.3, 0.7
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, size=(3, 5))
    eps = 1e-3

    def d2(i, j):
        ei, ej = np.eye(3)[i][:, None] * eps, np.eye(3)[j][:, None] * eps
        return (sol.u(x + ei + ej) - sol.u(x + ei - ej) - sol.u(x - ei + ej)
                + sol.u(x - ei - ej)) / (4 * eps ** 2)

    lap = sum(d2(j, j) for j in range(3))
    graddiv = np.stack([sum(d2(i, j)[j] for j in range(3)) for i in range(3)])
    expect = mu * lap + (lam + mu) * graddiv
    assert np.allclose(sol.navier(x, lam, mu), expect, atol=1e-6)
    assert np.allclose(sol.body_force(lam, mu)(x), -expect, atol=1e-6)
