"""The import graph of ``nlfem/`` has no cycle, counting every import statement.

The graph is built from the modules' ASTs, not by importing them:

* every ``import`` / ``from ... import`` counts, at module level *and* inside
  functions (an import moved into a function to dodge a cycle is still an edge);
* relative imports are resolved against the importing module's package;
* ``from pkg import name`` is an edge to ``pkg.name`` when that is a submodule,
  else to ``pkg``; an import of a name below a module (``import a.b`` where ``b``
  is an attribute) is an edge to the longest prefix that is a module;
* importing ``pkg.sub.mod`` also runs ``pkg/sub/__init__.py``: an edge goes to
  every intermediate parent package of the target too — except those that are
  ancestors of the importing module itself (they are imported before it runs, so
  the edge would be a self-loop of the import system), which excludes the root
  package ``nlfem`` (an ancestor of every module).  Naming a package directly
  (``from . import name`` with ``name`` defined in ``__init__``) is an ordinary edge.

Dynamic imports (``importlib.import_module`` with a string: the lazy
``nlfem.__getattr__`` and the old-path aliases of :mod:`nlfem._compat`) are not
statements and so not edges.
"""
from __future__ import annotations

import ast
import pathlib
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "nlfem"


def module_files(package_dir: pathlib.Path) -> dict[str, tuple[pathlib.Path, bool]]:
    """``{dotted module name: (file, is_package)}`` for every ``.py`` file under ``package_dir``."""
    package_dir = pathlib.Path(package_dir)
    mods = {}
    for f in sorted(package_dir.rglob("*.py")):
        if "__pycache__" in f.parts:
            continue
        parts = list(f.relative_to(package_dir.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        mods[".".join(parts)] = (f, is_pkg)
    return mods


def _resolve_base(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    """The absolute module named by ``from <base> import ...`` in ``module``."""
    if not node.level:
        return node.module or ""
    package = module if is_pkg else module.rpartition(".")[0]
    parts = package.split(".")
    if node.level - 1 > len(parts) - 1:
        raise ValueError(f"{module}: relative import beyond the top-level package "
                         f"(line {node.lineno})")
    parts = parts[:len(parts) - (node.level - 1)]
    return ".".join(parts + ([node.module] if node.module else []))


def _targets(module: str, is_pkg: bool, tree: ast.AST, mods) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import statement of ``tree`` (inside functions too)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_base(module, is_pkg, node)
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub if sub in mods else base, node.lineno))
    return out


def import_graph(package_dir, parents: bool = True) -> dict[str, dict[str, int]]:
    """``{module: {imported module: first line}}`` over the modules of one package.

    ``parents``: also the intermediate parent packages of each target (module
    docstring; ancestors of the importing module excluded).  Imports of modules
    outside the package are dropped.
    """
    mods = module_files(package_dir)
    graph: dict[str, dict[str, int]] = {m: {} for m in mods}
    for m, (f, is_pkg) in mods.items():
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for target, line in _targets(m, is_pkg, tree, mods):
            while target and target not in mods:         # a name below a module
                target = target.rpartition(".")[0]
            if not target:
                continue                                 # outside the package
            found = [target]
            if parents:
                parts = target.split(".")
                for k in range(1, len(parts)):
                    parent = ".".join(parts[:k])
                    if not (m == parent or m.startswith(parent + ".")):
                        found.append(parent)
            for t in found:
                if t != m:
                    graph[m].setdefault(t, line)
    return graph


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One cycle ``[a, b, ..., a]`` of the graph, or ``None`` (iterative depth-first search)."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    for start in sorted(graph):
        if colour[start] != WHITE:
            continue
        path = [start]
        stack = [iter(sorted(graph[start]))]
        colour[start] = GREY
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                colour[path.pop()] = BLACK
                stack.pop()
                continue
            if colour.get(nxt, BLACK) == GREY:
                return path[path.index(nxt):] + [nxt]
            if colour.get(nxt) == WHITE:
                colour[nxt] = GREY
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def describe(graph, cycle) -> str:
    """The cycle with the line of each import, for the failure message."""
    return "\n".join(f"  {a} -> {b}  (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:]))


def reachable(graph, start: str) -> set[str]:
    """Every module imported by ``start``, directly or not."""
    seen, todo = set(), [start]
    while todo:
        for t in graph[todo.pop()]:
            if t not in seen:
                seen.add(t)
                todo.append(t)
    return seen


# --------------------------------------------------------------------------- nlfem itself
@pytest.mark.parametrize("parents", [False, True], ids=["plain", "with-parent-packages"])
def test_nlfem_import_graph_has_no_cycle(parents):
    graph = import_graph(PACKAGE, parents=parents)
    assert "nlfem.interface.corrected" in graph and "nlfem.core.assembly" in graph
    assert sum(len(v) for v in graph.values()) > 50          # the walker sees the imports
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle in nlfem/:\n" + describe(graph, cycle)


def test_layers():
    """The reconstruction sits below the pointwise operators and the corrected weak form."""
    graph = import_graph(PACKAGE)
    # the reconstruction imports nothing of nlfem but the core
    assert all(t.startswith("nlfem.core") for t in reachable(graph, "nlfem.reconstruction"))
    below_pointwise = reachable(graph, "nlfem.pointwise") | reachable(graph, "nlfem.pointwise.operators")
    assert "nlfem.interface.corrected" not in below_pointwise
    assert "nlfem.reconstruction" in reachable(graph, "nlfem.pointwise.operators")
    assert "nlfem.reconstruction" in reachable(graph, "nlfem.interface.corrected")
    # the core builds on nothing above it
    for m in graph:
        if m.startswith("nlfem.core"):
            assert all(t.startswith("nlfem.core") for t in reachable(graph, m)), m
    # the interface forms do not reach the corrected model (it registers itself)
    assert "nlfem.interface.corrected" not in reachable(graph, "nlfem.interface.forms")
    # the root package registers it
    assert "nlfem.interface.corrected" in graph["nlfem"]


# --------------------------------------------------------------------------- the walker can fail
def _write(root: pathlib.Path, files: dict[str, str]) -> pathlib.Path:
    for rel, text in files.items():
        f = root / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))
    return root / next(iter(files)).split("/")[0]


def test_walker_finds_a_cycle_hidden_in_a_function(tmp_path):
    pkg = _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from .b import g\n",
        "pkg/b.py": """
            import numpy as np

            def g():
                from . import a          # the dodge: still an edge
                return a
        """,
        "pkg/c.py": "from pkg.a import *\n",
    })
    graph = import_graph(pkg, parents=False)
    assert graph["pkg.a"] == {"pkg.b": 1}
    assert graph["pkg.b"] == {"pkg.a": 5}
    cycle = find_cycle(graph)
    assert cycle is not None and set(cycle) == {"pkg.a", "pkg.b"}
    assert cycle[0] == cycle[-1] and len(cycle) == 3
    assert "pkg.a -> pkg.b  (line 1)" in describe(graph, cycle)
    (pkg / "b.py").write_text("def g():\n    return 1\n")
    assert find_cycle(import_graph(pkg, parents=False)) is None


def test_walker_resolves_relative_and_from_imports(tmp_path):
    pkg = _write(tmp_path, {
        "pkg/__init__.py": "VALUE = 1\n",
        "pkg/sub/__init__.py": "from .m import f\n",
        "pkg/sub/m.py": """
            from .. import VALUE             # a name of pkg/__init__: edge to pkg
            from ..other import thing        # a name of pkg.other
            from ..sub import n              # a submodule
            import pkg.other.thing           # a name below a module: edge to pkg.other
            import os.path                   # outside the package: no edge
        """,
        "pkg/sub/n.py": "",
        "pkg/other.py": "thing = 2\n",
    })
    graph = import_graph(pkg, parents=False)
    assert set(graph["pkg.sub.m"]) == {"pkg", "pkg.other", "pkg.sub.n"}
    assert set(graph["pkg.sub"]) == {"pkg.sub.m"}
    assert graph["pkg"] == {} and graph["pkg.other"] == {}


def test_walker_counts_parent_packages(tmp_path):
    """``other`` imports ``pkg.sub.m2``, which runs ``pkg/sub/__init__.py``, which imports ``m1``,
    which imports ``other``: a cycle only when the parent package counts."""
    pkg = _write(tmp_path, {
        "pkg/__init__.py": "from . import sub\n",        # the root: never a parent edge
        "pkg/sub/__init__.py": "from .m1 import f\n",
        "pkg/sub/m1.py": "from ..other import g\n\ndef f():\n    return g\n",
        "pkg/sub/m2.py": "from . import leaf\nVALUE = 1\n",  # own parent package: no edge
        "pkg/sub/leaf.py": "",
        "pkg/other.py": "def g():\n    from .sub.m2 import VALUE\n",
    })
    plain = import_graph(pkg, parents=False)
    assert find_cycle(plain) is None
    strict = import_graph(pkg, parents=True)
    assert "pkg.sub" in strict["pkg.other"] and "pkg.sub" not in strict["pkg.sub.m2"]
    assert "pkg" not in strict["pkg.other"]
    cycle = find_cycle(strict)
    assert cycle is not None and set(cycle) == {"pkg.other", "pkg.sub", "pkg.sub.m1"}
