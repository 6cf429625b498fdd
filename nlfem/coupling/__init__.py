r"""Local–nonlocal coupling: ``nlfem.assemble(basis, model, region=R)``.

The nonlocal (LPS) model is used only where a scene needs it (near material
interfaces, defects); the classical (local) elasticity of scikit-fem with the same
λ(x), μ(x) is used elsewhere, joined by the splice construction
(:mod:`nlfem.coupling.splice`).  Regions (:mod:`nlfem.coupling.regions`): a boolean
element mask, element indices, a callable ``x ↦ bool``, :func:`near` (a shell
around an interface) or :func:`box_region`.

Importing this package registers :func:`splice_matrix` as the region kind ``"splice"``
(:class:`nlfem.core.registry.RegionKind`: every region, with interface variants and
surface models, on MPI ranks too).
"""
from .._compat import renamed as _renamed
from ..core.registry import RegionKind, register
from .regions import Box, Near, Region, box_region, element_mask, near, nonlocal_dofs
from .splice import CouplingPlan, check_constraints, outer_elements_for, plan, row_mask, \
    splice, splice_matrix, splice_surface

register(RegionKind("splice", splice_matrix, on_ranks=True))

__all__ = ["Region", "Near", "Box", "near", "box_region", "element_mask", "nonlocal_dofs", "plan",
           "CouplingPlan", "splice_matrix", "check_constraints", "outer_elements_for", "row_mask", "splice",
           "splice_surface"]

#: release 0.2's spelling (``box`` is also the box mesh of :func:`nlfem.app.meshes.box`)
__getattr__ = _renamed(__name__, globals(), {"box": "box_region"})
