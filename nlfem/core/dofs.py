"""The scikit-fem vector bases nlfem accepts and their dof layout."""
from __future__ import annotations

import numpy as np

__all__ = ["element_degree", "scalar_dofs"]


def element_degree(basis) -> int:
    """1 or 2 for ``ElementVector(ElementTetP1/P2)``; ValueError otherwise."""
    import skfem

    el = basis.elem
    if not isinstance(el, skfem.ElementVector):
        raise ValueError("nlfem.assemble needs a vector basis: "
                         "skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1() or ElementTetP2()))")
    inner = el.elem
    if type(inner) is skfem.ElementTetP1 and el.dim == 3:
        return 1
    if type(inner) is skfem.ElementTetP2 and el.dim == 3:
        return 2
    raise ValueError(f"unsupported element {type(inner).__name__} (dim {el.dim}); "
                     "use ElementVector(ElementTetP1()) or ElementVector(ElementTetP2()) in 3D")


def scalar_dofs(basis) -> np.ndarray:
    """Scalar basis-function ids per element, shape ``(nelems, nloc)``.

    scikit-fem numbers the vector dofs of ``ElementVector`` as ``3 g + k``
    (component k of scalar function g); this returns the g's and checks the layout.
    """
    ed = basis.element_dofs
    g = ed[0::3] // 3
    for k in range(3):
        if not np.array_equal(ed[k::3], 3 * g + k):
            raise ValueError("unexpected dof layout of the vector basis")  # pragma: no cover
    return np.ascontiguousarray(g.T.astype(np.int64))
