r"""Per-ray weights a model sets in the one ray pass: :class:`PairWeights`.

The ray rule integrates the horizon ball around an outer point ``x`` along the
directions ``e_d`` (weights ``ω_d``) of an antipodally symmetric rule; each ray stops at
``ℓ_d(x) = min(δ, distance to ∂Ω̂ along e_d)``.  A model may change the weight of every
ray of a cut ball to ``ω_d s_d(x)``, with a *pair factor* ``s_d`` that depends on the
lengths of the ray and of its antipode, ``s_d = s(ℓ_d, ℓ_{−d})``.  The pass walks both
rays of every antipodal pair before it integrates either, so the factor costs nothing
beyond its formula: no second walk, no second matrix.

This is the hook the surface models use (:mod:`nlfem.surface`); a new model registers a
function returning :class:`PairWeights` with its surface form
(:class:`nlfem.core.registry.SurfaceModel` ``ray_weights=``).
The rules (:func:`nlfem.core.kernels.pair_factor`):

* ``"odd"`` — ``s_{±d} = 2δ³ ℓ_{∓d} / (ℓ_{±d}³ (ℓ_d + ℓ_{−d}))``: the even moment and the
  first odd moment of the pair are those of a full ball (the mirrored weights);
* ``"even"`` — ``s_{±d} = 2δ³/(ℓ_d³ + ℓ_{−d}³)``: the even moment only;
* ``"double"`` — ``s = 2`` (a check: the weighted form is twice the plain one).

Every term stays a positive multiple of ``b bᵀ``, so the matrix stays symmetric,
positive semi-definite, with the rigid motions in its kernel.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernels as _kernels

__all__ = ["PairWeights", "PAIR_RULES"]

#: the pair rules and their kernel codes
PAIR_RULES = {"odd": _kernels.PAIR_ODD, "even": _kernels.PAIR_EVEN,
              "double": _kernels.PAIR_DOUBLE}


@dataclass(frozen=True)
class PairWeights:
    """Pair factors on the ray weights of the outer points of ``elements``.

    Parameters
    ----------
    elements
        Indices of the outer elements whose points take the factors (the others keep
        ``ω_d``).  A point whose pairs are all uncut gets ``s = 1`` anyway.
    rule
        ``"odd"`` (default), ``"even"`` or ``"double"`` (module docstring).
    shear, dilatation
        Which form takes the factors (both by default).
    moments
        Outer elements whose stress moments ``B_T = (K_T U)ᵀ`` the same pass records
        (``U`` the six affine strain modes; :data:`nlfem.core.kernels.Forms`), or None.
        After the pass, :attr:`record` holds ``elements``, ``ptr`` (18 values per dof of
        each element's reach set), ``cptr``/``cols`` (the sets) and ``data``.
    """

    elements: np.ndarray
    rule: str = "odd"
    shear: bool = True
    dilatation: bool = True
    moments: np.ndarray | None = None
    record: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        if self.rule not in PAIR_RULES:
            raise ValueError(f"unknown pair rule {self.rule!r}; allowed: {', '.join(PAIR_RULES)}")
        object.__setattr__(self, "elements", np.unique(np.asarray(self.elements, np.int64)))
        if self.moments is not None:
            object.__setattr__(self, "moments", np.unique(np.asarray(self.moments, np.int64)))

    def mask(self, nelems: int) -> np.ndarray:
        """``(nelems,)`` int64, 1 where an element's points take the factors (kernel input)."""
        m = np.zeros(nelems, np.int64)
        m[self.elements] = 1
        return m

    @property
    def empty(self) -> bool:
        """True when no element takes the factors, or no form does, and nothing is recorded."""
        return (self.elements.size == 0 or not (self.shear or self.dilatation)) \
            and self.moments is None
