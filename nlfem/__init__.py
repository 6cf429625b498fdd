"""nlfem: nonlocal (peridynamic) weak forms on tetrahedral finite-element meshes.

Built on scikit-fem.  The main entry points are :class:`LPS` (the material
model), :func:`assemble` (the sparse stiffness matrix of the LPS weak form),
:mod:`nlfem.solve` (constraint layers, loads, solvers, local FE comparison),
:mod:`nlfem.factors` (the dilatation map and nonlocal gradient as sparse
factors), :mod:`nlfem.pointwise` (strong-form operators at points) and
:mod:`nlfem.interface` (material-interface models).
"""
import importlib

from .model import LPS, ball_volume, lame_from_young
from .geometry import Plane
from .assembly import assemble

__all__ = ["LPS", "Plane", "assemble", "ball_volume", "lame_from_young"]
__version__ = "0.1.0"

_SUBMODULES = {"pointwise", "solve", "factors", "interface", "geometry", "manufactured",
               "materials", "elasticity", "quadrature", "neighbours", "assembly", "scene",
               "study", "io", "meshes", "model"}


def __getattr__(name):
    """Import submodules on first use (``nlfem.pointwise.evaluate`` works after ``import nlfem``)."""
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'nlfem' has no attribute {name!r}")
