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
:func:`nlfem.core.registry.register`, each declaring what it can do: ``"corrected"`` and
``"symmetric"`` rebuild given rows (``region=``, MPI ranks); ``"exact"`` corrects the
moments of whole cells, so it works on the whole mesh only.
"""
from ..core.registry import InterfaceVariant, SurfaceModel, register
from .corrected import corrected_form, corrected_weights
from .exact import exact_form, exact_weights, glued_form, glued_system
from .symmetric import symmetric_form, symmetric_weights

__all__ = ["corrected_form", "symmetric_form", "exact_form", "SURFACES"]

#: the surface models this package registers
SURFACES = ("corrected", "symmetric", "exact")

register(SurfaceModel("corrected", corrected_form, ray_weights=corrected_weights,
                      takes_rows=True, takes_local_stiffness=True, takes_elements=True))
register(SurfaceModel("symmetric", symmetric_form, ray_weights=symmetric_weights,
                      takes_rows=True, takes_elements=True, symmetric=True))
# the exact model's cells need the whole mesh: not in a region, not on ranks
register(SurfaceModel("exact", exact_form, ray_weights=exact_weights, symmetric=True,
                      in_region=False, on_ranks=False))
# Interface(Γ, "exact"): the sides glued at Γ, each with the exact model (the whole matrix)
register(InterfaceVariant("exact", glued_form, system=glued_system, builds_matrix=True,
                          in_region=False))
