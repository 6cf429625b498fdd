"""Free-surface models: ``nlfem.assemble(basis, model, surface=...)``.

* ``"corrected"`` (:mod:`nlfem.surface.corrected`): rows near the free boundary replaced
  by ``K[i] − (K − K_loc)[i] P^{(g)}`` (nonlocal operator on the fluctuation, local
  elasticity on a polynomial reconstruction); passes the free-surface patch test,
  non-symmetric;
* ``"symmetric"`` (:mod:`nlfem.surface.symmetric`): the LPS energy with mirrored ray
  weights on the balls cut by the boundary (exact energy density for affine fields),
  symmetric with exact rigid modes;
* ``"exact"`` (:mod:`nlfem.surface.exact`): the symmetric model's energy with the
  moments of its affine part corrected so that every row is exact for affine fields:
  symmetric, positive semi-definite, exact rigid modes *and* the patch test.

Importing this package registers the models with
:func:`nlfem.core.registry.register_surface`.
"""
from ..core.registry import register_surface, register_variant
from .corrected import corrected_form, corrected_weights
from .exact import exact_form, exact_weights, glued_form, glued_system
from .symmetric import symmetric_form, symmetric_weights

__all__ = ["corrected_form", "symmetric_form", "exact_form", "SURFACES"]

#: the surface models this package registers
SURFACES = ("corrected", "symmetric", "exact")

register_surface("corrected", corrected_form, ray_weights=corrected_weights)
register_surface("symmetric", symmetric_form, ray_weights=symmetric_weights)
register_surface("exact", exact_form, ray_weights=exact_weights)
# Interface(Γ, "exact"): the sides glued at Γ, each with the exact model
register_variant("exact", glued_form, system=glued_system, builds_matrix=True)
