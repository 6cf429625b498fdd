"""nlfem: nonlocal (peridynamic) weak forms on tetrahedral finite-element meshes.

Built on scikit-fem.  The main entry points are :class:`LPS` (the material
model), :func:`assemble` (the sparse stiffness matrix of the LPS weak form),
:mod:`nlfem.solve` (constraint layers, loads, solvers, local FE comparison),
:mod:`nlfem.core.factors` (the dilatation map and nonlocal gradient as sparse
factors), :mod:`nlfem.pointwise` (strong-form operators at points) and
:mod:`nlfem.interface` (material-interface geometry and models).

Layout: ``nlfem.core`` (model, quadrature, mesh topology, kernels, assembly,
factors), ``nlfem.interface``, ``nlfem.pointwise``, ``nlfem.solve``,
``nlfem.manufactured`` and ``nlfem.app`` (scenes, studies, CLI, files).
"""
import importlib

from .core.model import LPS, ball_volume, lame_from_young
from .core.assembly import assemble
from .interface import Plane  # also registers the interface variants with assemble
from .coupling import near  # also registers region= with assemble

__all__ = ["LPS", "Plane", "assemble", "near", "ball_volume", "lame_from_young"]
__version__ = "0.1.0"

_SUBMODULES = {"core", "interface", "pointwise", "coupling", "solve", "manufactured", "app",
               "distributed"}


def __getattr__(name):
    """Import subpackages on first use (``nlfem.pointwise.evaluate`` works after ``import nlfem``)."""
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'nlfem' has no attribute {name!r}")
