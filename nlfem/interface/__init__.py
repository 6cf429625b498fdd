"""Material interfaces: geometry of Γ (planes, spheres, level sets, mesh facets) and the
interface models added to the LPS form (``nlfem.assemble(..., interface=, variant=)``).

Importing this package registers its variants with :func:`nlfem.core.registry.register`;
``variant="corrected"`` is registered by :mod:`nlfem.interface.corrected` (imported by
``import nlfem``), which builds on :mod:`nlfem.fe` (local FE) and :mod:`nlfem.pointwise`
and is not imported here.
"""
from .geometry import FacetInterface, LevelSet, Plane, Sphere
from .forms import (VARIANTS, band_dofs, band_elements, check_interface, interface_load,
                    interface_matrix, outer_basis_matrix, resolve_halfwidth, side_materials)

__all__ = ["Plane", "Sphere", "LevelSet", "FacetInterface", "VARIANTS", "interface_matrix",
           "interface_load", "check_interface", "resolve_halfwidth", "band_elements", "band_dofs",
           "side_materials", "outer_basis_matrix"]
