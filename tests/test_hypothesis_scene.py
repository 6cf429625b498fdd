"""Property tests (hypothesis): mutated input either works or gives a one-line ValueError.

* the scene parser: any mutated scene dict parses or raises ``SceneError`` (a
  ``ValueError``) with a one-line message naming a field; also for the free-surface model,
  the region and the surface loads (``[model] surface``, ``[model] region``,
  ``[[load.traction]]``, ``[[load.pressure]]``);
* ``nlfem run`` with random ``--set`` overrides of a tiny scene: exit status 0, or 1 with
  exactly one line ``nlfem: error: ...`` (never a traceback); a few examples of it with
  surface models, regions, tractions and pressures on a scene with free faces run in the
  default suite;
* ``nlfem.LPS`` and ``nlfem.assemble`` arguments: a model/matrix with finite entries, or
  a one-line ``ValueError``.

Examples are kept small (tiny meshes, few examples) so the file runs in well under a minute.
"""
import copy
import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import nlfem  # noqa: E402
from nlfem.app import cli  # noqa: E402
from nlfem.app.scene import Scene, SceneError, parse_scene  # noqa: E402

from core_helpers import box_mesh, vector_basis  # noqa: E402

FAST = settings(max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

BASE = {
    "title": "tiny",
    "mesh": {"generator": "box", "n": 2, "pad": "auto", "element": "P1"},
    "materials": {"all": {"E": 1.0, "nu": 0.25}},
    "horizon": {"delta_over_h": 1.0},
    "model": {"variant": "plain"},
    "constraints": {"layer": 2.0, "where": "boundary", "value": "exact"},
    "load": {"solution": "cubic"},
    "quadrature": {"strategy": "rays", "options": {}},
    "solver": {"method": "auto"},
    "output": {"formats": ["vtu"], "summary": True},
}

PATHS = [("title",), ("mesh",), ("mesh", "generator"), ("mesh", "n"), ("mesh", "pad"),
         ("mesh", "element"), ("mesh", "size"), ("mesh", "jitter"), ("mesh", "file"),
         ("mesh", "radius"), ("materials",), ("materials", "all"), ("materials", "all", "E"),
         ("materials", "all", "nu"), ("materials", "all", "lam"), ("materials", "soft"),
         ("horizon",), ("horizon", "delta_over_h"), ("horizon", "delta"), ("model", "variant"),
         ("constraints", "layer"), ("constraints", "where"), ("constraints", "value"),
         ("constraints", "subdomain"), ("load",), ("load", "solution"), ("load", "body_force"),
         ("quadrature", "strategy"), ("quadrature", "options"),
         ("quadrature", "options", "directions"), ("quadrature", "options", "outer_order"),
         ("solver", "method"), ("output", "formats"), ("output", "name"),
         ("output", "summary"), ("bogus",), ("mesh", "bogus")]

WORDS = st.sampled_from(["box", "box_interface", "sphere_inclusion", "P1", "P2", "P3", "rays",
                         "indicator", "exact", "zero", "boundary", "xmin", "auto", "cg",
                         "plain", "alali-gunzburger", "cubic", "vtu", "all", "", "a/b",
                         "corrected", "symmetric", "none", "xmax", "2delta", "on", "value"])
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-3, 4),
                    st.floats(-2.0, 4.0, allow_nan=False), st.sampled_from([math.nan, math.inf]),
                    WORDS)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4),
                   st.dictionaries(WORDS, SCALARS, max_size=2))


def _mutate(data, path, value, delete):
    node = data
    for key in path[:-1]:
        if not isinstance(node, dict):
            return data
        node = node.setdefault(key, {})
    if not isinstance(node, dict):
        return data
    if delete:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return data


MUTATIONS = st.lists(st.tuples(st.sampled_from(PATHS), VALUES, st.booleans()), min_size=1,
                     max_size=3)


def _one_line(msg):
    assert msg and "\n" not in msg and "Traceback" not in msg, msg


@FAST
@given(MUTATIONS)
def test_mutated_scene_parses_or_names_the_problem(mutations):
    data = copy.deepcopy(BASE)
    for path, value, delete in mutations:
        data = _mutate(data, path, value, delete)
    try:
        scene = parse_scene(data)
    except (SceneError, FileNotFoundError) as err:
        _one_line(str(err))
        return
    assert isinstance(scene, Scene)


# the free-surface model, the region and the surface loads: a valid base with all four, and
# mutations that reach their structured values (tables, arrays of tables) often enough
BASE_LOADS = copy.deepcopy(BASE)
BASE_LOADS["constraints"] = {"layer": 2.0, "where": ["xmin"], "value": "zero"}
BASE_LOADS["load"] = {"body_force": [0.0, 0.0, -0.1],
                      "traction": [{"on": "xmax", "value": [0.1, 0.0, 0.0]}],
                      "pressure": [{"on": "ymax", "value": 0.2}]}
BASE_LOADS["model"] = {"variant": "plain", "surface": "corrected",
                       "region": {"box": [0.5, -1.0, -1.0, 2.0, 2.0, 2.0]}}

NAMES = st.sampled_from(["xmax", "xmin", "ymax", "top", "", "boundary", ["xmax", "zmax"],
                         ["xmax", 3], 3, None])
VEC3 = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3)
TRACTIONS = st.one_of(st.lists(st.fixed_dictionaries(
    {"on": NAMES, "value": st.one_of(VEC3, SCALARS, st.lists(SCALARS, max_size=4))}), max_size=2),
    VALUES)
PRESSURES = st.one_of(st.lists(st.fixed_dictionaries(
    {"on": NAMES, "value": st.one_of(st.floats(-1.0, 1.0, allow_nan=False), SCALARS, VEC3)}),
    max_size=2), VALUES)
REGIONS = st.one_of(
    st.fixed_dictionaries({"box": st.one_of(st.lists(st.floats(-1.0, 2.0, allow_nan=False),
                                                     min_size=6, max_size=6), VALUES)}),
    st.fixed_dictionaries({"near_interface": st.sampled_from(["2delta", "4delta", 0.3, -1.0,
                                                              "x", None])}),
    st.fixed_dictionaries({"subdomains": st.lists(st.sampled_from(["all", "soft", ""]),
                                                  max_size=2)}),
    st.dictionaries(st.sampled_from(["box", "near_interface", "subdomains", "bogus"]),
                    VALUES, max_size=2),
    VALUES)
SURFACES = st.one_of(st.sampled_from(["none", "corrected", "symmetric", "bogus", "", "Corrected"]),
                     VALUES)
MODEL_LOAD_MUTATIONS = st.lists(st.one_of(
    st.tuples(st.just(("model", "surface")), SURFACES, st.booleans()),
    st.tuples(st.just(("model", "region")), REGIONS, st.booleans()),
    st.tuples(st.just(("load", "traction")), TRACTIONS, st.booleans()),
    st.tuples(st.just(("load", "pressure")), PRESSURES, st.booleans()),
    st.tuples(st.sampled_from([("load", "body_force"), ("load", "solution"),
                               ("constraints", "where"), ("model", "variant"), ("load",),
                               ("model",)]), VALUES, st.booleans())), min_size=1, max_size=3)


def test_scene_with_surface_region_and_loads_parses():
    """The base of the property test below is valid (so mutations start from a real scene)."""
    scene = parse_scene(copy.deepcopy(BASE_LOADS))
    assert isinstance(scene, Scene)


@FAST
@given(MODEL_LOAD_MUTATIONS)
def test_mutated_surface_region_and_loads_parse_or_name_the_problem(mutations):
    data = copy.deepcopy(BASE_LOADS)
    for path, value, delete in mutations:
        data = _mutate(data, path, value, delete)
    try:
        scene = parse_scene(data)
    except (SceneError, FileNotFoundError) as err:
        _one_line(str(err))
        return
    assert isinstance(scene, Scene)


# tiny TOML values for ``--set`` (keys whose valid values keep the run small)
OVERRIDES = st.sampled_from([
    "mesh.n=1", "mesh.n=3", "mesh.n=0", "mesh.n=[2, 2, 3]", "mesh.n='x'", "mesh.element='P2'",
    "mesh.element='P3'", "mesh.jitter=0.2", "mesh.jitter=0.3", "mesh.pad=0", "mesh.pad=-1",
    "mesh.size=[1.0, 2.0, 1.0]", "mesh.size=0", "mesh.generator='box_interface'",
    "mesh.generator='nope'", "mesh.file='missing.msh'", "materials.all.nu=0.49",
    "materials.all.nu=0.5", "materials.all.E=-1", "materials.all={lam=1.0, mu=1.0}",
    "materials.all={lam=-1.0, mu=1.0}", "materials.soft={E=1.0, nu=0.3}",
    "horizon.delta_over_h=0.5", "horizon.delta_over_h=1.5", "horizon.delta_over_h=0",
    "horizon.delta=0.4", "horizon.delta=30.0", "model.variant='alali-gunzburger'",
    "model.variant='natural'", "constraints.layer=0.5", "constraints.layer=50.0",
    "constraints.where=['xmin', 'xmax']", "constraints.where=['top']",
    "constraints.value='zero'", "constraints.value=[0.0, 0.0, 1.0]",
    "constraints.subdomain='body'", "load.solution='quadratic'", "load.solution='quartic'",
    "load.body_force=[0.0, 0.0, -1.0]", "quadrature.strategy='indicator'",
    "quadrature.options={directions=[2, 4]}", "quadrature.options={directions=[0, 4]}",
    "quadrature.options={outer_order=1}", "quadrature.options={radial_points=0}",
    "quadrature.options={threads=1}", "quadrature.options={group_size=2}",
    "quadrature.options={bogus=1}", "solver.method='cg'", "solver.method='gmres'",
    "solver.method='magic'", "output.formats=['xdmf']", "output.summary=false",
    "output.name='a/b'", "bogus.key=1", "mesh.n=[1, 2]"] + [
    # free-surface models, regions and surface loads (a surface load needs load.solution
    # removed: with the manufactured solution it is a one-line error, which is also fine)
    "model.surface='corrected'", "model.surface='symmetric'", "model.surface='bogus'",
    "model.region={box=[0.5, -1.0, -1.0, 2.0, 2.0, 2.0]}",
    "model.region={box=[5.0, 5.0, 5.0, 6.0, 6.0, 6.0]}",
    "model.region={near_interface='2delta'}", "model.region={subdomains=['nope']}",
    "load.traction=[{on='xmax', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on='top', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on='xmin', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on='xmax', value=[0.1, 0.0]}]",
    "load.pressure=[{on='xmax', value=0.1}]", "load.pressure=[{on='ymax', value='x'}]",
    "constraints.where=['xmin']", "load.body_force=[0.0, 0.0, -0.1]"])

#: a tiny scene with free faces (held on xmin) where the surface models and loads apply
FREE_SCENE = ('[mesh]\ngenerator = "box"\nn = 3\n[materials.all]\nE = 1.0\nnu = 0.25\n'
              '[horizon]\ndelta_over_h = 1.0\n[constraints]\nlayer = 1.0\nwhere = ["xmin"]\n'
              'value = "zero"\n[load]\nbody_force = [0.0, 0.0, -0.1]\n')
FREE_OVERRIDES = st.sampled_from([
    "model.surface='corrected'", "model.surface='symmetric'", "model.surface='bogus'",
    "model.region={box=[0.5, -1.0, -1.0, 2.0, 2.0, 2.0]}",
    "model.region={box=[5.0, 5.0, 5.0, 6.0, 6.0, 6.0]}", "model.region={near_interface=0.3}",
    "load.traction=[{on='xmax', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on=['ymax', 'zmax'], value=[0.0, 0.1, 0.0]}]",
    "load.traction=[{on='top', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on='xmin', value=[0.1, 0.0, 0.0]}]",
    "load.traction=[{on='xmax', value=[0.1, 0.0]}]", "load.pressure=[{on='xmax', value=0.1}]",
    "load.pressure=[{on='ymax', value='x'}]", "load.pressure=[{on='zmin', value=[1.0]}]",
    "load.solution='cubic'", "model.variant='alali-gunzburger'"])


@pytest.mark.slow
@settings(max_examples=30, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(OVERRIDES, min_size=1, max_size=3))
def test_nlfem_run_with_mutated_scene_runs_or_says_one_line(tmp_path_factory, capsys, overrides):
    tmp = tmp_path_factory.mktemp("run")
    scene = tmp / "tiny.toml"
    scene.write_text('[mesh]\ngenerator = "box"\nn = 2\npad = "auto"\n'
                     '[materials.all]\nE = 1.0\nnu = 0.25\n[horizon]\ndelta_over_h = 1.0\n'
                     '[load]\nsolution = "cubic"\n')
    argv = ["run", str(scene), "-o", str(tmp / "out"), "-q", "--force"]
    for o in overrides:
        argv += ["--set", o]
    capsys.readouterr()
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip()
    if rc == 0:
        assert (tmp / "out").is_dir()
        return
    assert rc == 1, (overrides, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlfem: error: "), (overrides, err)


def _run_or_one_line(tmp, capsys, text, overrides):
    scene = tmp / "tiny.toml"
    scene.write_text(text)
    argv = ["run", str(scene), "-o", str(tmp / "out"), "-q", "--force"]
    for o in overrides:
        argv += ["--set", o]
    capsys.readouterr()
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip()
    if rc == 0:
        assert (tmp / "out").is_dir()
        return rc
    assert rc == 1, (overrides, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlfem: error: "), (overrides, err)
    return rc


@settings(max_examples=5, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(FREE_OVERRIDES, min_size=1, max_size=3))
def test_nlfem_run_with_surface_models_regions_and_loads_runs_or_says_one_line(
        tmp_path_factory, capsys, overrides):
    """The default-suite sample of the run property, on a scene with free faces."""
    _run_or_one_line(tmp_path_factory.mktemp("free"), capsys, FREE_SCENE, overrides)


# --------------------------------------------------------------------------- LPS, assemble
NUMBERS = st.one_of(st.floats(-1.0, 3.0, allow_nan=False), st.integers(-1, 3),
                    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, True, None, "1.0",
                                     (1.0, 2.0), [[1.0]]]))


@FAST
@given(NUMBERS, NUMBERS, NUMBERS)
def test_lps_validates_its_arguments(horizon, lam, mu):
    try:
        model = nlfem.LPS(horizon, lam, mu)
    except ValueError as err:
        _one_line(str(err))
        return
    assert model.horizon > 0 and math.isfinite(model.horizon)


@pytest.fixture(scope="module")
def tiny_basis():
    return vector_basis(box_mesh(2))


# valid values repeated so that about a third of the examples assemble
SMALL_INT = st.sampled_from([None, None, None, 1, 2, 3, 0, -1, 1.5, "2", True])
DIRS = st.sampled_from([None, None, None, (2, 4), (1, 1), (0, 4), (2,), (2, 4, 1), "24",
                        (1.5, 2)])


@FAST
@given(horizon=st.sampled_from([0.3, 0.6, 2.0]),
       lam=st.sampled_from([1.0, 2.0, 1.0, 2.0, -0.5, -1.0, np.full(3, 1.0), np.full(48, 2.0),
                            lambda x: 1 + x[0], lambda x: np.nan * x[0]]),
       strategy=st.sampled_from(["rays", "rays", "rays", "indicator", "monte-carlo", 3]),
       outer_order=SMALL_INT, directions=DIRS, radial_points=SMALL_INT,
       threads=st.sampled_from([None, 1, 2]),
       variant=st.sampled_from(["plain", "plain", "plain", "natural"]),
       elements=st.sampled_from([None, None, None, [0, 1, 2], np.ones(48, bool), [], [47, 48],
                                 np.ones(5, bool), [0.5]]))
def test_assemble_validates_its_arguments(tiny_basis, horizon, lam, strategy, outer_order,
                                          directions, radial_points, threads, variant, elements):
    try:
        model = nlfem.LPS(horizon, lam, 1.0)
        quad = nlfem.Quadrature(strategy=strategy, outer_order=outer_order,
                                directions=directions, radial_points=radial_points)
        iface = nlfem.Interface(nlfem.Plane((1, 0, 0), (0.5, 0, 0)), variant)
        K = nlfem.assemble(tiny_basis, model, quad, interface=iface, elements=elements,
                           options=nlfem.Options(threads=threads))
    except ValueError as err:
        _one_line(str(err))
        return
    assert K.shape == (tiny_basis.N, tiny_basis.N)
    assert np.all(np.isfinite(K.data))
