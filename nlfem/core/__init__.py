"""The core: the LPS model, quadrature rules, mesh topology, the ray kernels and the assembly.

Nothing here imports the interface, pointwise or application layers; they build
on it.  ``nlfem.core.assembly.register_variant`` is how the interface layer adds
its forms to :func:`nlfem.assemble`.
"""
from .model import LPS, ball_volume, lame_from_young
from .assembly import Quadrature, assemble, register_variant, variants

__all__ = ["LPS", "ball_volume", "lame_from_young", "Quadrature", "assemble", "register_variant",
           "variants"]
