"""Old public paths keep working with a DeprecationWarning, and every spelling the docs use resolves.

The old module paths are those of the flat layout (``git log`` shows the renames
``nlfem/{ => app}/scene.py``, ...); :data:`nlfem._compat.MOVED` is the table.
"""
from __future__ import annotations

import ast
import importlib
import pathlib
import re
import subprocess
import sys
import warnings

import pytest

import nlfem
from nlfem._compat import MOVED

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: the renames of the restructure (a6acfa6), written out here so that the table cannot drift
EXPECTED = {
    "nlfem.cli": "nlfem.app.cli", "nlfem.io": "nlfem.app.io", "nlfem.meshes": "nlfem.app.meshes",
    "nlfem.scene": "nlfem.app.scene", "nlfem.study": "nlfem.app.study",
    "nlfem.assembly": "nlfem.core.assembly", "nlfem.factors": "nlfem.core.factors",
    "nlfem.materials": "nlfem.core.materials", "nlfem.neighbours": "nlfem.core.mesh",
    "nlfem.model": "nlfem.core.model", "nlfem.quadrature": "nlfem.core.quadrature",
    "nlfem.geometry": "nlfem.interface.geometry", "nlfem.elasticity": "nlfem.pointwise.elasticity",
}


def test_table_covers_the_renames():
    assert MOVED == EXPECTED


@pytest.fixture
def fresh(monkeypatch):
    """Forget every old path (sys.modules entry and attribute of nlfem) for the test's duration."""
    for old in MOVED:
        monkeypatch.delitem(sys.modules, old, raising=False)
        monkeypatch.delitem(vars(nlfem), old.rpartition(".")[2], raising=False)
    return monkeypatch


def _a_public_name(module) -> str:
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    return names[0]


def _one_warning(record, new: str):
    dep = [w for w in record if issubclass(w.category, DeprecationWarning)]
    assert len(dep) == 1, [str(w.message) for w in record]
    assert new in str(dep[0].message) and "deprecated" in str(dep[0].message)
    return dep[0]


@pytest.mark.parametrize("old,new", sorted(MOVED.items()))
def test_import_statement(fresh, old, new):
    """``import nlfem.geometry`` and ``import nlfem.geometry as g``."""
    target = importlib.import_module(new)
    ns: dict = {}
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        exec(f"import {old} as alias\nimport {old}\nroot = {old}", ns)
    assert ns["alias"] is target and ns["root"] is target
    _one_warning(rec, new)                          # once: then it is in sys.modules
    assert sys.modules[old] is target
    assert target.__name__ == new and target.__spec__.name == new    # the new module, untouched


@pytest.mark.parametrize("old,new", sorted(MOVED.items()))
def test_from_import(fresh, old, new):
    """``from nlfem.geometry import Sphere`` yields the very object of the new path."""
    target = importlib.import_module(new)
    name = _a_public_name(target)
    ns: dict = {}
    with pytest.warns(DeprecationWarning, match=re.escape(new)):
        exec(f"from {old} import {name}", ns)
    assert ns[name] is getattr(target, name)


@pytest.mark.parametrize("old,new", sorted(MOVED.items()))
def test_attribute_of_the_package(fresh, old, new):
    """``nlfem.geometry.Sphere`` after ``import nlfem``, and ``from nlfem import geometry``."""
    target = importlib.import_module(new)
    short = old.rpartition(".")[2]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        got = getattr(nlfem, short)
    w = _one_warning(rec, new)
    assert got is target
    assert w.filename == __file__                   # attributed to the caller, not to nlfem
    ns: dict = {}
    with pytest.warns(DeprecationWarning, match=re.escape(new)):
        exec(f"from nlfem import {short}", ns)
    assert ns[short] is target


@pytest.mark.parametrize("old,new", sorted(MOVED.items()))
def test_import_module(fresh, old, new):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        got = importlib.import_module(old)
    w = _one_warning(rec, new)
    assert got is importlib.import_module(new)
    assert w.filename == __file__


def test_geometry_sphere_of_the_earlier_docs(fresh):
    """The spelling that broke a user script: ``nlfem.geometry.Sphere(...)``."""
    from nlfem.interface.geometry import Sphere
    with pytest.warns(DeprecationWarning, match=r"nlfem\.interface\.geometry"):
        s = nlfem.geometry.Sphere((0.5, 0.5, 0.5), 0.25)
    assert isinstance(s, Sphere)
    assert nlfem.Sphere is Sphere


def test_top_level_geometry_names():
    from nlfem.interface import geometry
    for name in ("Plane", "Sphere", "LevelSet", "FacetInterface"):
        assert getattr(nlfem, name) is getattr(geometry, name)
        assert name in nlfem.__all__


def test_current_paths_do_not_warn():
    code = ("import warnings; warnings.simplefilter('error')\n"
            "import nlfem, nlfem.interface, nlfem.pointwise, nlfem.interface.geometry\n"
            "import nlfem.app.scene, nlfem.core.mesh, nlfem.pointwise.elasticity\n"
            "from nlfem.interface import outer_basis_matrix\n"
            "from nlfem.pointwise import SINGLE_LEVELS, DOUBLE_LEVELS, evaluate_corrected\n"
            "from nlfem.interface.corrected import evaluate_corrected as e, KAPPA, kinked_basis\n"
            "import nlfem.reconstruction as r\n"
            "assert e is evaluate_corrected and KAPPA == r.KAPPA and kinked_basis is r.kinked_basis\n"
            "import nlfem.fe, nlfem.loads, nlfem.norms, nlfem.matrix_free, nlfem.core.geometry\n"
            "import nlfem.core.registry, nlfem.core.dofs, nlfem.core.quadrature, nlfem.solve\n"
            "from nlfem.solve import solve, layer_dofs, local_stiffness, l2_error\n"
            "from nlfem.core.assembly import assemble, Quadrature, register_variant, mesh_data\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr


def test_unknown_attribute_still_raises():
    with pytest.raises(AttributeError, match="no attribute 'no_such_module'"):
        nlfem.no_such_module
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("nlfem.no_such_module")


def test_warning_shows_in_a_user_script(tmp_path):
    """Under the default filters a DeprecationWarning shows only when attributed to ``__main__``:
    each spelling's warning names the script's own line."""
    script = tmp_path / "old_script.py"
    script.write_text("import nlfem\n"
                      "s = nlfem.geometry.Sphere((0, 0, 0), 1.0)\n"
                      "import nlfem.scene\n"
                      "from nlfem.neighbours import check_mesh\n"
                      "from nlfem import study\n"
                      "print(type(s).__module__)\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "nlfem.interface.geometry"
    for line, new in ((2, "nlfem.interface.geometry"), (3, "nlfem.app.scene"),
                      (4, "nlfem.core.mesh"), (5, "nlfem.app.study")):
        assert f"{script}:{line}: DeprecationWarning" in r.stderr, r.stderr
        assert new in r.stderr


# --------------------------------------------------------------------------- the docs' spellings
DOC_FILES = sorted([*ROOT.glob("docs/**/*.md"), ROOT / "README.md",
                    *(p for p in ROOT.glob("examples/**/*") if p.is_file()
                      and p.suffix in (".py", ".md", ".toml"))])
DOTTED = re.compile(r"(?<![\w.])nlfem(?:\.[A-Za-z_]\w*)+")
FROM_IMPORT = re.compile(r"from\s+(nlfem(?:\.\w+)*)\s+import\s+(\([^)]*\)|[^\n]+)")


def doc_spellings(text: str) -> set[str]:
    """Dotted ``nlfem.…`` names and the names of ``from nlfem… import a, b as c`` in ``text``."""
    found = set(DOTTED.findall(text))
    for base, names in FROM_IMPORT.findall(text):
        names = names.split("#")[0].strip("()\\ \t")
        for part in names.split(","):
            name = part.strip().strip("()\\` ").split(" as ")[0].strip()
            if re.fullmatch(r"[A-Za-z_]\w*", name):
                found.add(f"{base}.{name}")
            elif name not in ("", "*"):
                raise AssertionError(f"cannot read the import {base!r}: {part!r}")
    return found


def resolve(dotted: str):
    """The object a dotted name denotes: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        try:
            obj = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name is not None and not name.startswith(e.name):
                raise                                   # a dependency is missing, not the name
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_doc_spelling_reader():
    text = ("see `nlfem.solve.layer_dofs`, nlfem.Plane; not mynlfem.x\n"
            "```python\nfrom nlfem.app.study import (make_basis,\n    run as r)\n"
            "from nlfem import lame_from_young  # comment\nimport nlfem.app.io\n```\n")
    assert doc_spellings(text) == {"nlfem.solve.layer_dofs", "nlfem.Plane", "nlfem.app.study",
                                   "nlfem.app.study.make_basis", "nlfem.app.study.run",
                                   "nlfem.lame_from_young", "nlfem.app.io"}
    assert resolve("nlfem.solve.layer_dofs") is importlib.import_module("nlfem.solve").layer_dofs
    with pytest.raises(AttributeError):
        resolve("nlfem.solve.no_such_function")


def test_every_spelling_the_docs_use_resolves():
    """Every ``nlfem.…`` name of docs/, README.md and examples/ denotes an object; an old path
    (if a page still shows one) must resolve through the alias to the object of its new path."""
    spellings: dict[str, set] = {}
    for f in DOC_FILES:
        for name in doc_spellings(f.read_text(encoding="utf-8")):
            spellings.setdefault(name, set()).add(str(f.relative_to(ROOT)))
    assert len(spellings) > 100, "the reader found too few names"
    bad = []
    for name, where in sorted(spellings.items()):
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            try:
                obj = resolve(name)
            except (ImportError, AttributeError) as e:
                bad.append(f"{name} ({', '.join(sorted(where))}): {type(e).__name__}: {e}")
                continue
        dep = [w for w in rec if issubclass(w.category, DeprecationWarning)]
        old = next((o for o in MOVED if name == o or name.startswith(o + ".")), None)
        if old is not None:
            assert obj is resolve(MOVED[old] + name[len(old):]), name
        else:
            assert not dep, f"{name}: {[str(w.message) for w in dep]}"
    assert not bad, "names in the docs that do not resolve:\n" + "\n".join(bad)


def test_example_imports_parse():
    """The examples' import statements (parsed, not regex-read) are among the checked names."""
    for f in ROOT.glob("examples/*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        text_names = doc_spellings(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("nlfem"):
                for a in node.names:
                    assert f"{node.module}.{a.name}" in text_names, (f.name, a.name)


def test_docs_show_old_paths_only_beside_the_new_ones():
    """An old path may appear in the docs only on a line that also names its new path (a
    migration note such as ``nlfem.geometry → nlfem.interface.geometry``), never alone as
    the spelling to use (the earlier docs' ``geometry.Sphere(...)`` broke a user script)."""
    stale = []
    for f in DOC_FILES:
        for k, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            for name in doc_spellings(line):
                old = next((o for o in MOVED if name == o or name.startswith(o + ".")), None)
                if old is not None and MOVED[old] not in line:
                    stale.append(f"{f.relative_to(ROOT)}:{k}: {name} (now {MOVED[old]})")
    assert not stale, "docs teach a deprecated path:\n" + "\n".join(stale)


# --------------------------------------------------------------------------- release 0.3
#: release 0.2's ``__all__`` of the modules that were split by concept, and where each name
#: lives now (written out here so that the table cannot drift); the old spelling still gives
#: the very same object, silently: the name means the same thing
MOVED_NAMES = {
    "nlfem.solve": {
        "layer_dofs": "nlfem.loads", "boundary_distance": "nlfem.core.geometry",
        "body_force": "nlfem.loads", "local_stiffness": "nlfem.fe", "solve": "nlfem.solve",
        "l2_error": "nlfem.norms", "linf_error": "nlfem.norms", "interpolate": "nlfem.fe",
        "rigid_modes": "nlfem.fe", "MatrixFreeOperator": "nlfem.matrix_free",
        "matrix_free_operator": "nlfem.matrix_free",
        "factorization_estimate": "nlfem.solvers", "iterative_estimate": "nlfem.solvers",
        "available_memory": "nlfem.solvers", "COST_MODEL": "nlfem.solvers",
        "traction_load": "nlfem.loads", "pressure_load": "nlfem.loads",
        "boundary_facets": "nlfem.loads", "boundary_names": "nlfem.loads",
        "layer_dofs_on": "nlfem.loads", "check_not_constrained": "nlfem.loads"},
    "nlfem.core.assembly": {
        "assemble": "nlfem.core.assembly", "Setup": "nlfem.core.assembly",
        "setup": "nlfem.core.assembly", "register_variant": "nlfem.core.registry",
        "register_region": "nlfem.core.registry", "variants": "nlfem.core.registry",
        "register_surface": "nlfem.core.registry", "surfaces": "nlfem.core.registry",
        "interface_form": "nlfem.core.registry", "interface_system": "nlfem.core.registry",
        "quadrature_of": "nlfem.core.quadrature", "legacy_arguments": "nlfem.core._legacy",
        "lps_matrix": "nlfem.core.assembly", "add_models": "nlfem.core.assembly",
        "warn_legacy": "nlfem.core._legacy", "Interface": "nlfem.core.options",
        "Surface": "nlfem.core.options", "Options": "nlfem.core.options",
        "outer_elements": "nlfem.core.mesh", "Quadrature": "nlfem.core.quadrature",
        "outer_points": "nlfem.core.quadrature", "scalar_dofs": "nlfem.core.dofs",
        "element_degree": "nlfem.core.dofs", "MeshData": "nlfem.core.mesh",
        "mesh_data": "nlfem.core.mesh"},
    "nlfem.interface.geometry": {
        "Plane": "nlfem.interface.geometry", "LevelSet": "nlfem.interface.geometry",
        "Sphere": "nlfem.interface.geometry", "FacetInterface": "nlfem.interface.geometry",
        "TriangleSet": "nlfem.core.geometry", "distance_to_facets": "nlfem.core.geometry",
        "point_triangle_distance": "nlfem.core.geometry"},
}

#: (module, release 0.2 name) -> new name: names that meant two things (issue 28)
RENAMED = {
    ("nlfem.reconstruction", "basis_values"): "kinked_basis",
    ("nlfem.reconstruction", "basis_size"): "kinked_basis_size",
    ("nlfem.interface.corrected", "basis_values"): "kinked_basis",
    ("nlfem.interface.corrected", "basis_size"): "kinked_basis_size",
    ("nlfem.surface.band", "boundary_distance"): "surface_distance",
    ("nlfem.surface.band", "band_elements"): "surface_band_elements",
    ("nlfem.app.accuracy", "band_elements"): "error_band_elements",
    ("nlfem.app.study", "band_elements"): "error_band_elements",
    ("nlfem.app.problem", "Problem"): "SceneProblem",
    ("nlfem.app.study", "Problem"): "SceneProblem",
    ("nlfem.coupling.regions", "box"): "box_region",
    ("nlfem.coupling", "box"): "box_region",
    ("nlfem.solvers", "run"): "run_strategy",
}


@pytest.mark.parametrize("old,name", sorted((m, n) for m, names in MOVED_NAMES.items()
                                            for n in names))
def test_names_of_split_modules_still_import(old, name):
    """``from nlfem.solve import local_stiffness`` (and every other name of the 0.2 ``__all__``
    of the split modules) gives the object of its new home, without a warning."""
    home = importlib.import_module(MOVED_NAMES[old][name])
    assert name in home.__all__ or home.__name__.rpartition(".")[2].startswith("_")
    ns: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exec(f"from {old} import {name}", ns)
        got = getattr(importlib.import_module(old), name)
    assert ns[name] is getattr(home, name) and got is ns[name]


def test_split_modules_list_their_own_names():
    """The split modules' ``__all__`` is what they define now (the user API of the module)."""
    import nlfem.core.assembly as A
    import nlfem.solve as S
    assert set(S.__all__) == {"solve", "PRECONDITIONERS", "CONDENSE_COPY_NNZ"}
    assert "legacy_arguments" not in A.__all__ and "Quadrature" not in A.__all__
    assert {"assemble", "lps_matrix", "add_models", "Setup", "setup"} <= set(A.__all__)


@pytest.mark.parametrize("module,old", sorted(RENAMED))
def test_renamed_names_warn_and_give_the_new_object(module, old):
    new = RENAMED[module, old]
    mod = importlib.import_module(module)
    assert new in mod.__all__ and old not in mod.__all__
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        got = getattr(mod, old)
    w = _one_warning(rec, f"{module}.{new}")
    assert w.filename == __file__                   # attributed to the caller's line
    assert got is getattr(mod, new)
    ns: dict = {}
    with pytest.warns(DeprecationWarning, match=re.escape(f"{module}.{new}")):
        exec(f"from {module} import {old}", ns)
    assert ns[old] is got


def test_renamed_names_keep_their_old_behaviour():
    """The old spelling is the new function: the same results (one example per rename)."""
    import numpy as np
    from nlfem import reconstruction as r
    with pytest.warns(DeprecationWarning):
        assert r.basis_size(2) == r.kinked_basis_size(2) == 14
    xi = np.array([[0.1, -0.2], [0.3, 0.0], [0.0, 0.5]])
    with pytest.warns(DeprecationWarning):
        assert np.array_equal(r.basis_values(xi, np.array([0.0, 0.2]), 1.0, 2),
                              r.kinked_basis(xi, np.array([0.0, 0.2]), 1.0, 2))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        r.no_such_name
    import nlfem.coupling as C
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        C.no_such_name


def test_renamed_warning_shows_in_a_user_script(tmp_path):
    script = tmp_path / "old_names.py"
    script.write_text("import nlfem\n"
                      "from nlfem.surface.band import band_elements\n"
                      "r = nlfem.coupling.box((0, 0, 0), (1, 1, 1))\n"
                      "print(type(r).__name__)\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "Region"
    for line, new in ((2, "nlfem.surface.band.surface_band_elements"),
                      (3, "nlfem.coupling.box_region")):
        assert f"{script}:{line}: DeprecationWarning" in r.stderr, r.stderr
        assert new in r.stderr


# --------------------------------------------------------------------------- the 0.2 registries
@pytest.fixture
def saved_registries():
    """Restore every registry table of :mod:`nlfem.core.registry` afterwards."""
    from nlfem.core import registry
    names = ("_VARIANT_FORMS", "_SURFACE_FORMS", "_SOLVERS", "_SOLVER_ALIASES")
    saved = {n: dict(getattr(registry, n)) for n in names}
    regions = list(registry._REGION_HANDLER)
    yield registry
    for n, value in saved.items():
        getattr(registry, n).clear()
        getattr(registry, n).update(value)
    registry._REGION_HANDLER[:] = regions


def test_register_variant_of_0_2_warns_and_builds_the_variant(saved_registries):
    registry = saved_registries

    def by_elements(basis, model, geometry, *, variant, halfwidth, quadrature, elements=None):
        return None

    def by_rows(basis, model, geometry, *, variant, halfwidth, quadrature, K=None,
                K_local=None, rows=None):
        return None

    with pytest.warns(DeprecationWarning, match=r"register_variant\(name, form, \.\.\.\) is "
                                                r"deprecated; use nlfem\.register\(nlfem\."
                                                r"InterfaceVariant\(") as rec:
        registry.register_variant("test-el", by_elements)
    assert rec[0].filename == __file__                       # points at the caller
    v = registry.interface_variant("test-el")
    assert isinstance(v, nlfem.InterfaceVariant) and v.form is by_elements
    assert v.on_ranks == "elements" and not v.reuses_matrix and v.in_region
    with pytest.warns(DeprecationWarning):
        registry.register_variant("test-rows", by_rows, reuses_matrix=True, system=by_rows)
    v = registry.interface_variant("test-rows")
    assert v.on_ranks == "rows" and v.needs_local_stiffness and v.system is by_rows
    with pytest.warns(DeprecationWarning):
        registry.register_variant("test-whole", by_rows, system=by_rows, builds_matrix=True)
    v = registry.interface_variant("test-whole")
    assert v.builds_matrix and v.on_ranks is None and not v.in_region


def test_register_surface_of_0_2_warns_and_reads_the_keywords_once(saved_registries):
    registry = saved_registries

    def bare(basis, model, surface, *, K, quadrature, options):
        return K

    def rows_only(basis, model, surface, *, K, quadrature, options, rows=None):
        return K

    def everything(basis, model, surface, *, K, quadrature, options, **kw):
        return K

    with pytest.warns(DeprecationWarning, match=r"register_surface\(name, form, \.\.\.\) is "
                                                r"deprecated; use nlfem\.register\(nlfem\."
                                                r"SurfaceModel\("):
        registry.register_surface("test-bare", bare, ray_weights=everything)
    with pytest.warns(DeprecationWarning):
        registry.register_surface("test-rows", rows_only)
    with pytest.warns(DeprecationWarning):
        registry.register_surface("test-all", everything)
    s = registry.surface_model("test-bare")
    assert s.ray_weights is everything and not (s.takes_rows or s.in_region or s.on_ranks)
    s = registry.surface_model("test-rows")
    assert s.takes_rows and s.in_region and s.on_ranks and not s.takes_local_stiffness
    s = registry.surface_model("test-all")
    assert s.takes_rows and s.takes_local_stiffness and s.takes_elements


def test_register_region_of_0_2_warns_and_replaces_the_splice(saved_registries):
    registry = saved_registries
    from nlfem.coupling import splice_matrix

    def handler(basis, model, region, **kw):
        return "handled"

    with pytest.warns(DeprecationWarning, match=r"register_region\(handler\) is deprecated; "
                                                r"use nlfem\.register\(nlfem\.RegionKind\("):
        registry.register_region(splice_matrix)              # the same handler again: fine
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="a region handler "
                                                                           "is registered already"):
        registry.register_region(handler)
    with pytest.warns(DeprecationWarning):
        registry.register_region(handler, replace=True)
    kind = registry.region_kind(object())
    assert kind.name == "splice" and kind.handler is handler and not kind.on_ranks


def test_solver_decorator_of_0_2_warns_and_builds_the_strategy(saved_registries):
    registry = saved_registries
    from nlfem import solvers

    with pytest.warns(DeprecationWarning, match=r"nlfem\.solvers\.register\('test-deco', fn\) "
                                                r"is deprecated; use nlfem\.register\(nlfem\."
                                                r"SolverStrategy\(") as rec:
        @solvers.register("test-deco", aliases=("test-deco-alias",))
        def deco(problem, options):
            return problem.b, {}
    assert rec[0].filename == __file__
    s = registry.solver_strategy("test-deco-alias")
    assert isinstance(s, nlfem.SolverStrategy) and s.run is deco and s.name == "test-deco"
    assert solvers.get("test-deco") == ("test-deco", deco)
    solvers.unregister("test-deco")
    assert "test-deco-alias" not in solvers.methods(aliases=True)


def test_the_built_in_models_register_without_the_old_spellings():
    """``import nlfem`` registers every built-in model through the protocol: no warning."""
    code = ("import warnings; warnings.simplefilter('error')\n"
            "import nlfem, nlfem.coupling, nlfem.surface, nlfem.solvers\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=str(ROOT))
    assert proc.returncode == 0, proc.stderr[-2000:]
