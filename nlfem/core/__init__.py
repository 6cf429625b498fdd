"""The core: the LPS model, quadrature rules, mesh topology, geometry, the ray kernels and the assembly.

Nothing here imports the interface, pointwise or application layers; they build
on it.  :mod:`nlfem.core.registry` (``register`` with an ``InterfaceVariant``, ``SurfaceModel``,
``RegionKind`` or ``SolverStrategy``) is how those layers, and a user, add their models.
"""
from .model import LPS, ball_volume, lame_from_young
from .quadrature import Quadrature
from .assembly import assemble
from .registry import register_variant, variants

__all__ = ["LPS", "ball_volume", "lame_from_young", "Quadrature", "assemble", "register_variant",
           "variants"]
