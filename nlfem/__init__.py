"""nlfem: nonlocal (peridynamic) weak forms on tetrahedral finite-element meshes.

Built on scikit-fem.  The main entry points are :class:`LPS` (the material
model), :func:`assemble` (the sparse stiffness matrix of the LPS weak form),
:mod:`nlfem.loads` (loads and constraint layers), :mod:`nlfem.solve` (condensation and
the solver strategies of :mod:`nlfem.solvers`), :mod:`nlfem.fe` (the local FE comparison),
:mod:`nlfem.core.factors` (the dilatation map and nonlocal gradient as sparse
factors), :mod:`nlfem.pointwise` (strong-form operators at points) and
:mod:`nlfem.interface` (material-interface geometry and models).  :func:`register` adds a
user's :class:`InterfaceVariant`, :class:`SurfaceModel`, :class:`RegionKind` or
:class:`SolverStrategy` (:mod:`nlfem.core.registry`), as the built-in ones are added.

Layout, lowest layer first (``tests/test_layers.py``): ``nlfem.core`` (model, quadrature,
mesh, geometry, kernels, registries, assembly, factors); ``nlfem.fe``, ``nlfem.loads``,
``nlfem.norms``, ``nlfem.matrix_free``, ``nlfem.solvers``, ``nlfem.reconstruction``,
``nlfem.manufactured``; ``nlfem.pointwise``; ``nlfem.interface``; ``nlfem.surface`` and
``nlfem.coupling``; ``nlfem.distributed``; ``nlfem.solve``; ``nlfem.app`` (scenes, studies,
CLI, files).
The module paths of the earlier flat layout still work and warn (:mod:`nlfem._compat`):
``nlfem.geometry`` is now ``nlfem.interface.geometry``, ``nlfem.scene`` now ``nlfem.app.scene``, ...
"""
import importlib

from . import _compat
from .core.model import LPS, ball_volume, lame_from_young
from .core.assembly import assemble
from .core.quadrature import Quadrature
from .core.options import Interface, Options, Surface
from .core.registry import InterfaceVariant, RegionKind, SolverStrategy, SurfaceModel, register
from .interface import FacetInterface, LevelSet, Plane, Sphere  # registers its variants
from .interface import corrected as _corrected  # registers variant="corrected"
from .coupling import near  # also registers region= with assemble
from . import surface as _surface  # registers surface="corrected" / "symmetric" with assemble

__all__ = ["LPS", "Plane", "Sphere", "LevelSet", "FacetInterface", "assemble", "near",
           "ball_volume", "lame_from_young", "Quadrature", "Interface", "Surface", "Options",
           "register", "InterfaceVariant", "SurfaceModel", "RegionKind", "SolverStrategy"]
__version__ = "0.2.0"

_SUBMODULES = {"core", "interface", "pointwise", "coupling", "solve", "solvers", "loads",
               "surface", "manufactured", "app", "distributed", "reconstruction", "fe", "norms",
               "matrix_free"}

_compat.install()       # `import nlfem.geometry` and the other old paths: warn, then the new module


def __getattr__(name):
    """Import subpackages on first use (``nlfem.pointwise.evaluate`` works after ``import nlfem``).

    An old module name of the flat layout (``nlfem.geometry``, ...) gives the module it
    moved to, with a DeprecationWarning (:data:`nlfem._compat.MOVED`).
    """
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    moved = _compat.moved_module(f"{__name__}.{name}")
    if moved is not None:
        return moved
    raise AttributeError(f"module 'nlfem' has no attribute {name!r}")
