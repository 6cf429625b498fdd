"""The layers of ``nlfem/``: every import runs down, only public names cross packages, and a
public name means one thing.

The layers, lowest first (:data:`LAYERS`): a module may import from its own layer and from
the layers below it, never from one above.  Every ``import`` statement counts, at module
level and inside functions (an import moved into a function still runs upwards), and so
does the parent package an import runs (``from ..interface.geometry import X`` executes
``nlfem/interface/__init__.py``); the walker is :func:`test_imports.import_graph`.  An
upward import is allowed only where :data:`UPWARD_EXCEPTIONS` lists it with its reason.

Across packages (``nlfem.core``, ``nlfem.interface``, ..., and each top-level module such
as ``nlfem.loads`` on its own) a module imports only the public names of another, those in
its ``__all__``: ``from nlfem.X import name`` and ``X.name`` on an imported module ``X``.
Internal modules are exempt: a ``_``-named module (``nlfem.core._legacy``,
``nlfem.surface._kernels``) and the numba kernel modules of :data:`INTERNAL_MODULES`.

One name, one thing: a name in the ``__all__`` of two modules is the same object in both,
except where :data:`SAME_CONCEPT` lists a distributed mirror of a serial function.
"""
from __future__ import annotations

import ast
import importlib
import pathlib

import pytest

from test_imports import PACKAGE, _resolve_base, import_graph, module_files

#: the layers of nlfem, lowest first: (name, module prefixes); a module belongs to the layer of
#: its longest matching prefix (``"nlfem"`` matches the package's ``__init__`` only)
LAYERS = [
    # the engine: model, quadrature, mesh, geometry, kernels, registries, assembly, factors;
    # and the old-path aliases and renamed-name warnings, which import nothing of nlfem
    ("core", ["nlfem.core", "nlfem._compat"]),
    # what the models and the solve build on: local FE, loads and constraint layers, error
    # norms, the matrix-free operator, the solver strategies, the reconstructions and the
    # manufactured fields
    ("foundations", ["nlfem.fe", "nlfem.loads", "nlfem.norms", "nlfem.matrix_free",
                     "nlfem.solvers", "nlfem.reconstruction", "nlfem.manufactured"]),
    # strong-form operators at points (the corrected interface model re-exports one)
    ("pointwise", ["nlfem.pointwise"]),
    # material interfaces: geometry of Γ and the interface models
    ("interface", ["nlfem.interface"]),
    # free-surface models and the local–nonlocal coupling (neither imports the other)
    ("surface and coupling", ["nlfem.surface", "nlfem.coupling"]),
    # nlfem/__init__.py: the top-level names; importing it registers every model
    ("package", ["nlfem"]),
    # assembly and solve on PETSc ranks
    ("distributed", ["nlfem.distributed"]),
    # condensation, checks and the solver strategy (nlfem.solve.solve)
    ("solve", ["nlfem.solve"]),
    # scenes, studies, files, the command line; the distributed run of a scene is one too
    ("application", ["nlfem.app", "nlfem.distributed.run"]),
    ("entry point", ["nlfem.__main__"]),
]

#: (importing module, imported module) -> why this upward import is allowed; keep it short
UPWARD_EXCEPTIONS: dict[tuple[str, str], str] = {}

#: internal modules without ``__all__`` whose names other packages may import
INTERNAL_MODULES = {
    "nlfem.core.kernels": "the numba kernels of the assembly (walk_ray, basis_values, ...), "
                          "shared by the ray kernels of the interface and surface models",
    "nlfem.interface.kernels": "the numba kernels of the interface forms",
}

#: (module, name) -> the serial module whose ``name`` it mirrors on PETSc ranks
SAME_CONCEPT = {
    ("nlfem.distributed.assembly", "assemble"): "nlfem.core.assembly",
    ("nlfem.distributed", "assemble"): "nlfem.core.assembly",
    ("nlfem.distributed.solver", "solve"): "nlfem.solve",
    ("nlfem.distributed", "solve"): "nlfem.solve",
    ("nlfem.distributed.run", "run"): "nlfem.app.run",
}

MODULES = module_files(PACKAGE)


def layer_of(module: str) -> int:
    """Index into :data:`LAYERS` of ``module`` (KeyError when no prefix matches)."""
    best, found = -1, None
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            match = module == p if p == "nlfem" else (module == p or module.startswith(p + "."))
            if match and len(p) > best:
                best, found = len(p), k
    if found is None:
        raise KeyError(module)
    return found


def unit_of(module: str) -> str:
    """The package a module belongs to for the public-name rule: ``nlfem.<first part>``."""
    return ".".join(module.split(".")[:2])


def is_internal(module: str) -> bool:
    return module in INTERNAL_MODULES or any(
        part.startswith("_") and not part.startswith("__") for part in module.split("."))


def public(module: str) -> set[str]:
    mod = importlib.import_module(module)
    names = getattr(mod, "__all__", None)
    assert names is not None, f"{module} has no __all__ (list its public names, or name it _...)"
    return set(names)


def cross_package_uses(module: str, path: pathlib.Path, is_pkg: bool):
    """``(imported module, name, line)`` for every name ``module`` takes from another module
    of nlfem: ``from X import name`` (not a submodule) and ``alias.name`` where ``alias`` is an
    imported module of nlfem (``from .. import solve as _solve``; ``import nlfem.app.io``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    aliases: dict[str, str] = {}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = _resolve_base(module, is_pkg, node)
            if base != "nlfem" and not base.startswith("nlfem."):
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in MODULES:
                    aliases[a.asname or a.name] = sub
                else:
                    out.append((base, a.name, node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "nlfem" or a.name.startswith("nlfem."):
                    if a.asname:
                        aliases[a.asname] = a.name
                    else:
                        aliases["nlfem"] = "nlfem"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and not isinstance(node.ctx, ast.Store):
            chain = []
            v = node
            while isinstance(v, ast.Attribute):
                chain.append(v.attr)
                v = v.value
            if not isinstance(v, ast.Name) or v.id not in aliases:
                continue
            target = aliases[v.id]
            chain.reverse()
            for k, attr in enumerate(chain):
                if f"{target}.{attr}" in MODULES:
                    target = f"{target}.{attr}"
                    continue
                if k == len(chain) - 1:          # the outermost attribute of this chain
                    out.append((target, attr, node.lineno))
                break
    return out


# --------------------------------------------------------------------------- the layers
def test_every_module_has_a_layer():
    missing = [m for m in MODULES if _try_layer(m) is None]
    assert not missing, f"modules outside every layer (add them to LAYERS): {missing}"


def _try_layer(m):
    try:
        return layer_of(m)
    except KeyError:
        return None


def test_imports_run_down_the_layers():
    graph = import_graph(PACKAGE, parents=True)
    assert sum(len(v) for v in graph.values()) > 50           # the walker sees the imports
    bad = []
    for m, targets in sorted(graph.items()):
        for t, line in sorted(targets.items()):
            if layer_of(t) > layer_of(m) and (m, t) not in UPWARD_EXCEPTIONS:
                bad.append(f"  {m} (layer {LAYERS[layer_of(m)][0]!r}) imports {t} (layer "
                           f"{LAYERS[layer_of(t)][0]!r}), line {line}")
    assert not bad, "imports that run up the layers:\n" + "\n".join(bad)


def test_upward_exceptions_are_real():
    """Every listed exception is an import the code still makes (a stale one is removed)."""
    graph = import_graph(PACKAGE, parents=True)
    for (m, t) in UPWARD_EXCEPTIONS:
        assert t in graph[m] and layer_of(t) > layer_of(m), (m, t)


def test_the_layers_catch_an_upward_import(tmp_path):
    """The check can fail: a lazy import of the solve from a model, inside a function."""
    pkg = tmp_path / "nlfem"
    (pkg / "interface").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "solve.py").write_text("def solve():\n    return 1\n")
    (pkg / "interface" / "__init__.py").write_text("")
    (pkg / "interface" / "forms.py").write_text("def f():\n    from ..solve import solve\n"
                                                "    return solve()\n")
    graph = import_graph(pkg, parents=True)
    assert graph["nlfem.interface.forms"] == {"nlfem.solve": 2}
    assert layer_of("nlfem.solve") > layer_of("nlfem.interface.forms")


def test_the_models_import_the_local_stiffness_from_below():
    """interface/, surface/, coupling/ and distributed/ take local FE from nlfem.fe, not from
    nlfem.solve (which re-exports it for release 0.2)."""
    graph = import_graph(PACKAGE, parents=False)
    for m in graph:
        if m.startswith(("nlfem.interface", "nlfem.surface", "nlfem.coupling",
                         "nlfem.distributed")) and m != "nlfem.distributed.run":
            assert "nlfem.solve" not in graph[m], m
    assert "nlfem.fe" in graph["nlfem.interface.corrected"]
    assert "nlfem.fe" in graph["nlfem.coupling.splice"]


# --------------------------------------------------------------------------- public names
def test_only_public_names_cross_packages():
    bad = []
    for m, (path, is_pkg) in sorted(MODULES.items()):
        for target, name, line in cross_package_uses(m, path, is_pkg):
            if target not in MODULES or unit_of(target) == unit_of(m) or is_internal(target) \
                    or name.startswith("__"):
                continue
            if name not in public(target):
                bad.append(f"  {m}:{line}: {target}.{name} (not in {target}.__all__)")
    assert not bad, ("names imported across packages that are not public (add them to the "
                     "__all__ if they are user API, else move them into an internal module):\n"
                     + "\n".join(bad))


def test_the_public_name_walker_sees_both_spellings(tmp_path):
    pkg = tmp_path / "nlfem"
    (pkg / "app").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "solve.py").write_text("")
    (pkg / "app" / "__init__.py").write_text("")
    f = pkg / "app" / "run.py"
    f.write_text("from ..solve import layer_dofs\nfrom .. import solve as _s\n\n"
                 "def g():\n    return _s.local_stiffness, _s.x.y\n")
    global MODULES
    saved, MODULES = MODULES, module_files(pkg)
    try:
        uses = cross_package_uses("nlfem.app.run", f, False)
    finally:
        MODULES = saved
    assert ("nlfem.solve", "layer_dofs", 1) in uses
    assert ("nlfem.solve", "local_stiffness", 5) in uses
    assert ("nlfem.solve", "x", 5) in uses                 # _s.x.y: x is the module's name,
    assert not any(n == "y" for _, n, _ in uses)           # y an attribute of x


def test_every_public_module_declares_its_names():
    for m in MODULES:
        if m == "nlfem.__main__" or is_internal(m):
            continue
        public(m)


def test_one_public_name_is_one_thing():
    """No two modules' ``__all__`` give the same name to different objects (a distributed
    mirror of a serial function is the same concept: :data:`SAME_CONCEPT`)."""
    objects: dict[str, list] = {}
    for m in sorted(MODULES):
        if m == "nlfem.__main__" or is_internal(m):
            continue
        mod = importlib.import_module(m)
        for name in mod.__all__:
            objects.setdefault(name, []).append((m, getattr(mod, name)))
    clashes = []
    for name, found in sorted(objects.items()):
        serial = {id(o): (m, o) for m, o in found if (m, name) not in SAME_CONCEPT}
        if len(serial) > 1:
            clashes.append(f"  {name}: " + ", ".join(sorted(m for m, _ in found)))
        for m, o in found:
            if (m, name) in SAME_CONCEPT:
                origin = importlib.import_module(SAME_CONCEPT[m, name])
                assert getattr(origin, name) is not o, (m, name)   # a mirror, not the same
                assert name in origin.__all__, (m, name)
    assert not clashes, "public names that mean different things:\n" + "\n".join(clashes)


@pytest.mark.parametrize("key", sorted(SAME_CONCEPT))
def test_same_concept_pairs_exist(key):
    module, name = key
    assert name in importlib.import_module(module).__all__
