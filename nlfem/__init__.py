"""nlfem: nonlocal (peridynamic) weak forms on tetrahedral finite-element meshes.

Built on scikit-fem.  The main entry points are :class:`LPS` (the material
model), :func:`assemble` (the sparse stiffness matrix of the LPS weak form)
and :mod:`nlfem.pointwise` (strong-form operators at points).
"""
from .model import LPS, lame_from_young, ball_volume

__all__ = ["LPS", "lame_from_young", "ball_volume"]

try:  # optional pieces are imported lazily-safe so that a partial tree still imports
    from .geometry import Plane  # noqa: F401
    __all__.append("Plane")
except ImportError:  # pragma: no cover
    pass
try:
    from .assembly import assemble  # noqa: F401
    __all__.append("assemble")
except ImportError:  # pragma: no cover
    pass

__version__ = "0.1.0"
