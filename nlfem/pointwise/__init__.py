"""Strong-form LPS operators at points (:func:`evaluate`), their quadrature
(:mod:`nlfem.pointwise.quadrature`) and the closed-form local limits
(:mod:`nlfem.pointwise.elasticity`) that the paper's claims are checked against.
"""
from .operators import (DOUBLE_LEVELS, GAMMA, OPERATORS, SINGLE_LEVELS, dilatation, evaluate,
                        evaluate_corrected, interface_limits, nonlocal_gradient, psi)

__all__ = ["OPERATORS", "evaluate", "evaluate_corrected", "nonlocal_gradient", "dilatation",
           "interface_limits", "GAMMA", "psi", "SINGLE_LEVELS", "DOUBLE_LEVELS"]
