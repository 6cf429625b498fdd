"""Write docs/api.md, the API reference, from the docstrings of nlfem.

Usage: ``python docs/gen_api.py [OUTPUT]`` (default ``docs/api.md``).

No plugins: :mod:`inspect` collects the public names (``__all__``) of each
module, and a small converter turns numpydoc sections into Markdown.
"""
from __future__ import annotations

import importlib
import inspect
import re
import sys
from pathlib import Path

MODULES = ["nlfem",
           "nlfem.core.model", "nlfem.core.materials", "nlfem.core.quadrature", "nlfem.core.mesh",
           "nlfem.core.dofs", "nlfem.core.geometry", "nlfem.core.threads", "nlfem.core.options",
           "nlfem.core.registry", "nlfem.core.assembly", "nlfem.core.factors",
           "nlfem.fe", "nlfem.loads", "nlfem.norms", "nlfem.matrix_free",
           "nlfem.interface.geometry", "nlfem.interface.forms", "nlfem.interface.corrected",
           "nlfem.reconstruction", "nlfem.surface", "nlfem.surface.corrected",
           "nlfem.surface.symmetric", "nlfem.surface.weights", "nlfem.surface.band",
           "nlfem.pointwise.operators", "nlfem.pointwise.elasticity",
           "nlfem.solve", "nlfem.solvers", "nlfem.manufactured",
           "nlfem.app.scene", "nlfem.app.meshes", "nlfem.app.io", "nlfem.app.problem",
           "nlfem.app.run", "nlfem.app.accuracy", "nlfem.app.convergence", "nlfem.app.progress",
           "nlfem.app.demo", "nlfem.app.cli"]
LIST_SECTIONS = {"Parameters", "Returns", "Raises", "Attributes", "Yields", "Other Parameters"}


def _inline(text: str) -> str:
    """RST inline markup → Markdown."""
    text = re.sub(r":(?:func|class|mod|meth|data|attr|obj|exc):`~?([^`]+)`", r"`\1`", text)
    text = text.replace("``", "`")
    return text


def render(doc: str | None) -> str:
    """A numpydoc docstring as Markdown."""
    if not doc:
        return "*No docstring.*\n"
    lines = inspect.cleandoc(doc).splitlines()
    out: list[str] = []
    section = None
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"-{3,}", nxt.strip()) and len(nxt.strip()) >= \
                len(line.strip()) - 1:
            section = line.strip()
            out += ["", f"**{section}**", ""]
            i += 2
            continue
        stripped = line.strip()
        # literal blocks: ".. math::", "::" endings and doctests
        if stripped.startswith(".. math::") or stripped.endswith("::"):
            if not stripped.startswith(".."):
                out.append(_inline(line[:-1] if line.endswith("::") else line))
            i += 1
            block = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith((" ", "\t"))):
                block.append(lines[i])
                i += 1
            body = inspect.cleandoc("\n".join(block))
            out += ["", "```text", body, "```", ""]
            continue
        if stripped.startswith(">>>"):
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i].strip())
                i += 1
            out += ["", "```python", *block, "```", ""]
            continue
        if section in LIST_SECTIONS and stripped and not line.startswith((" ", "\t")):
            name, _, kind = stripped.partition(" : ")
            desc = []
            i += 1
            while i < len(lines) and lines[i].startswith((" ", "\t")):
                desc.append(lines[i].strip())
                i += 1
            entry = f"- **{_inline(name)}**" + (f" ({_inline(kind)})" if kind else "")
            if desc:
                entry += " — " + _inline(" ".join(desc))
            out.append(entry)
            continue
        if section in LIST_SECTIONS and not stripped:
            i += 1
            continue
        if line.startswith(("    ", "\t")) and section not in LIST_SECTIONS:
            block = []
            while i < len(lines) and (lines[i].startswith(("    ", "\t")) or not lines[i].strip()):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            out += ["", "```text", inspect.cleandoc("\n".join(block)), "```", ""]
            continue
        out.append(_inline(line))
        i += 1
    text = "\n".join(out)
    return re.sub(r"\n{3,}", "\n\n", text).strip() + "\n"


def _signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return "(...)"


def document(modname: str) -> str:
    """The Markdown section of one module (empty if it does not import)."""
    try:
        mod = importlib.import_module(modname)
    except Exception:  # a module of the core may not exist yet
        return ""
    names = list(getattr(mod, "__all__", []))
    parts = [f"## `{modname}`", "", render(mod.__doc__)]
    for name in names:
        obj = getattr(mod, name, None)
        if obj is None or inspect.ismodule(obj):
            continue
        qual = f"{modname}.{name}"
        if inspect.isclass(obj):
            parts += [f"### class `{qual}`", "", f"```python\n{name}{_signature(obj)}\n```", "",
                      render(obj.__doc__)]
            for mname, meth in inspect.getmembers(obj):
                if mname.startswith("_") or mname not in obj.__dict__:
                    continue
                if isinstance(inspect.getattr_static(obj, mname), property):
                    parts += [f"- property **{mname}** — {_inline(_first(meth.__doc__))}"]
                elif inspect.isfunction(meth):
                    parts += [f"#### `{name}.{mname}{_signature(meth)}`", "", render(meth.__doc__)]
            parts.append("")
        elif callable(obj):
            parts += [f"### `{qual}{_signature(obj)}`", "", render(obj.__doc__)]
        else:
            parts += [f"### `{qual}`", "", f"A constant of type `{type(obj).__name__}`.", ""]
    return "\n".join(parts) + "\n"


def _first(doc) -> str:
    return (inspect.cleandoc(doc).splitlines() or [""])[0] if doc else ""


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root))
    out = Path(argv[0]) if argv else root / "docs" / "api.md"
    head = ["# API reference", "",
            "Generated from the docstrings by `python docs/gen_api.py`; every function and "
            "class listed here is importable as shown.", ""]
    body = [document(m) for m in MODULES]
    toc = [f"- [`{m}`](#{m.replace('.', '')})" for m, b in zip(MODULES, body) if b]
    out.write_text("\n".join(head + toc + [""]) + "\n".join(b for b in body if b))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
