"""Old module paths of the flat layout, kept working with a :class:`DeprecationWarning`.

Up to the restructure into ``nlfem.core``, ``nlfem.interface``, ``nlfem.pointwise``
and ``nlfem.app`` every module sat directly in ``nlfem`` (``nlfem.geometry``,
``nlfem.scene``, ...).  :data:`MOVED` maps each old path to its new one; the old
spelling then yields *the very same module object* as the new one, and every way
of reaching it warns once per call site, naming the new path:

* ``import nlfem.geometry`` and ``from nlfem.geometry import Sphere``: the
  meta-path finder :class:`MovedModuleFinder` (installed by ``import nlfem``)
  answers for the old name, warns, and puts the new module in its place in
  :data:`sys.modules`;
* ``nlfem.geometry.Sphere`` after ``import nlfem`` and ``from nlfem import
  geometry``: ``nlfem.__getattr__`` calls :func:`moved_module`.

``nlfem.interface`` and ``nlfem.pointwise`` became packages under their old
names and need no alias.  The table is the one place to add a future move.

Names renamed inside a module (release 0.3: one public name, one thing) keep their old
spelling through the module's ``__getattr__``, made by :func:`renamed`, which warns and
names the new spelling.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import os
import sys
import warnings

__all__ = ["MOVED", "MovedModuleFinder", "install", "moved_module", "renamed"]

#: old module path → new module path (earlier releases had a flat layout)
MOVED = {
    "nlfem.cli": "nlfem.app.cli",
    "nlfem.io": "nlfem.app.io",
    "nlfem.meshes": "nlfem.app.meshes",
    "nlfem.scene": "nlfem.app.scene",
    "nlfem.study": "nlfem.app.study",
    "nlfem.assembly": "nlfem.core.assembly",
    "nlfem.factors": "nlfem.core.factors",
    "nlfem.materials": "nlfem.core.materials",
    "nlfem.neighbours": "nlfem.core.mesh",
    "nlfem.model": "nlfem.core.model",
    "nlfem.quadrature": "nlfem.core.quadrature",
    "nlfem.geometry": "nlfem.interface.geometry",
    "nlfem.elasticity": "nlfem.pointwise.elasticity",
}

# frames that stand between the user's code and the warning: this module, the package's
# __getattr__ and importlib (its frozen bootstrap frames are skipped by `warnings` itself)
_HERE = os.path.dirname(os.path.abspath(__file__))
_INTERNAL = {os.path.join(_HERE, "_compat.py"), os.path.join(_HERE, "__init__.py"),
             os.path.abspath(importlib.__file__)}


def _is_bootstrap(filename: str) -> bool:
    # the rule of CPython's `warnings` for frames it does not count in `stacklevel`
    return "importlib" in filename and "_bootstrap" in filename


def _warn(old: str, new: str) -> None:
    """Issue the DeprecationWarning for ``old``, attributed to the first frame outside nlfem's
    import plumbing (so that the default filters show it in ``__main__`` scripts)."""
    level = 1
    frame = sys._getframe(0)
    while frame is not None and (_is_bootstrap(frame.f_code.co_filename)
                                 or os.path.abspath(frame.f_code.co_filename) in _INTERNAL):
        frame = frame.f_back
        if frame is not None and not _is_bootstrap(frame.f_code.co_filename):
            level += 1
    warnings.warn(f"{old} is deprecated since nlfem 0.2 and will be removed in 0.3: it moved to "
                  f"{new} (CHANGELOG.md)", DeprecationWarning, stacklevel=level)


def moved_module(old: str):
    """The module that ``old`` (a key of :data:`MOVED`) moved to, with the DeprecationWarning.

    Returns ``None`` when ``old`` is not an old path.
    """
    new = MOVED.get(old)
    if new is None:
        return None
    _warn(old, new)
    return importlib.import_module(new)


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Meta-path finder and loader for the old paths of :data:`MOVED`.

    ``find_spec`` answers only for an old path; ``exec_module`` warns, imports the
    new module and replaces the placeholder in :data:`sys.modules` with it, so the
    import statement binds the new module itself (its ``__name__`` and ``__spec__``
    stay those of the new path).
    """

    def find_spec(self, fullname, path=None, target=None):
        """A spec for ``fullname`` if it is an old path, else ``None``."""
        if fullname in MOVED:
            return importlib.machinery.ModuleSpec(fullname, self)
        return None

    def create_module(self, spec):
        """Default module creation (the placeholder is replaced in :meth:`exec_module`)."""
        return None

    def exec_module(self, module):
        """Warn and put the new module in ``sys.modules`` under the old name."""
        old = module.__spec__.name
        _warn(old, MOVED[old])
        sys.modules[old] = importlib.import_module(MOVED[old])


def install() -> None:
    """Put one :class:`MovedModuleFinder` first on :data:`sys.meta_path` (idempotent)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModuleFinder())


def renamed(module: str, namespace: dict, names: dict):
    """A module ``__getattr__`` for the old spellings of renamed names.

    ``names`` maps each old name to the new one, both of module ``module`` (whose globals
    are ``namespace``): reading the old name warns (``DeprecationWarning`` naming the new
    spelling, attributed to the caller's line) and gives the new name's object; any other
    missing name raises ``AttributeError`` as usual.
    """
    def __getattr__(name):
        new = names.get(name)
        if new is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(f"{module}.{name} is deprecated since nlfem 0.3 and will be removed in "
                      f"0.4: it is now {module}.{new} (CHANGELOG.md)", DeprecationWarning,
                      stacklevel=2)
        return namespace[new]

    return __getattr__
