"""The linear state-based peridynamic (LPS) material model and its coefficients.

A model is a small immutable description of *what* to integrate: the horizon
``delta`` and the Lamé coefficients ``lam`` (λ) and ``mu`` (μ).  It knows
nothing about meshes or quadrature; :func:`coefficient_at_points`,
:func:`coefficient_at_vertices` turn a coefficient specification into numbers
where the engine needs them.

The operator is ``L = Ls + Ld`` of the paper (eqs. Ldel_s_2, Ldel_d_2) with
influence ``w = 1/|ξ|²`` and weight ``m = |B_δ| = 4/3 π δ³``.
"""
from __future__ import annotations

from dataclasses import dataclass
from numbers import Real
from typing import Callable, Union

import numpy as np

__all__ = ["LPS", "Coefficient", "ball_volume", "check_number_or_callable", "coefficient_at_points",
           "coefficient_per_element", "coefficient_at_vertices", "lame_from_young", "validate_on_mesh"]

Coefficient = Union[float, np.ndarray, Callable[[np.ndarray], np.ndarray]]


def ball_volume(delta: float) -> float:
    """Volume ``|B_δ| = 4/3 π δ³`` of the full horizon ball (the paper's m for r = 2)."""
    return 4.0 / 3.0 * np.pi * delta ** 3


def lame_from_young(E: float, nu: float) -> tuple[float, float]:
    """Lamé parameters ``(λ, μ)`` from Young's modulus ``E`` and Poisson ratio ``ν``.

    ``λ = E ν / ((1 + ν)(1 − 2ν))``, ``μ = E / (2 (1 + ν))``.
    """
    if not (np.isfinite(E) and E > 0):
        raise ValueError(f"Young's modulus must be finite and positive, got E={E!r}")
    if not (np.isfinite(nu) and -1.0 < nu < 0.5):
        raise ValueError(f"Poisson ratio must lie in (-1, 0.5), got nu={nu!r}")
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def check_number_or_callable(name: str, value):
    """``value`` as a finite float, or unchanged when it is a callable ``f(x)``.

    The one validator of "a number or a callable" coefficients (LPS λ, μ, the
    phases of :class:`nlfem.core.materials.TwoPhase`).  ``bool`` is not a number
    here; anything else gives ``ValueError`` naming ``name`` and the value.
    """
    if callable(value):
        return value
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number or a callable f(x), got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"coefficient {name} must be finite, got {value!r}")
    return v


def _check_spec(name: str, value) -> Coefficient:
    """A coefficient of :class:`LPS`: a number or callable (as above) or a per-element array."""
    if callable(value) or isinstance(value, (Real, np.floating, np.integer, bool)):
        return check_number_or_callable(name, value)
    if value is None or isinstance(value, (str, bytes)):
        raise ValueError(f"coefficient {name} must be a number, a per-element array or a "
                         f"callable f(x), got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"coefficient {name} must be a number, a per-element array or a "
                         f"callable f(x), got {value!r}") from None
    if arr.ndim == 0:
        return check_number_or_callable(name, float(arr))
    if arr.ndim != 1:
        raise ValueError(
            f"coefficient {name} given as an array must have one value per mesh element "
            f"(shape (nelems,)), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"coefficient {name} is an empty array; give one value per mesh element")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"coefficient {name} contains non-finite values")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LPS:
    r"""Linear state-based peridynamic solid (paper §2, eqs. Ldel_s_2, Ldel_d_2).

    .. math::
        L v = L_s v + L_d v,\qquad
        (L_s v)(x) = \frac{15}{|B_\delta|}\int_{B_\delta(x)} (\mu(x)+\mu(y))
            \frac{\xi\otimes\xi}{|\xi|^4}(v(y)-v(x))\,dy,

    and ``L_d`` built from the dilatation
    ``θ_v(x) = 3/|B_δ| ∫_{B_δ(x)} ξ·(v(y)−v(x))/|ξ|² dy`` weighted by ``λ − μ``.

    Parameters
    ----------
    horizon
        The horizon δ > 0 (absolute length).
    lam, mu
        Lamé coefficients λ, μ: a float, an array with one value per mesh
        element, or a vectorised callable ``f(x)`` with ``x`` of shape
        ``(3, ...)`` returning an array of shape ``x.shape[1:]``.

    Notes
    -----
    Validation that needs a mesh (array lengths, positivity of callables)
    happens when the coefficients are evaluated on one.
    """

    horizon: float
    lam: Coefficient
    mu: Coefficient

    def __post_init__(self):
        d = self.horizon
        if isinstance(d, bool) or not isinstance(d, (Real, np.floating, np.integer)):
            raise ValueError(f"horizon must be a positive number, got {d!r}")
        if not np.isfinite(d) or d <= 0:
            raise ValueError(f"horizon must be finite and > 0, got delta={d!r}")
        object.__setattr__(self, "horizon", float(d))
        object.__setattr__(self, "lam", _check_spec("lam", self.lam))
        object.__setattr__(self, "mu", _check_spec("mu", self.mu))
        lam, mu = self.lam, self.mu
        if isinstance(mu, float) and not (mu > 0):
            raise ValueError(f"shear modulus mu must be > 0, got mu={mu!r}")
        if isinstance(lam, float) and isinstance(mu, float):
            _validate_values(lam, mu, where="")

    @property
    def delta(self) -> float:
        """Alias of :attr:`horizon`."""
        return self.horizon

    @property
    def ball_volume(self) -> float:
        """``|B_δ| = 4/3 π δ³``."""
        return ball_volume(self.horizon)

    def lam_at(self, x: np.ndarray) -> np.ndarray:
        """λ at points ``x`` of shape ``(3, ...)`` (floats and callables only)."""
        return coefficient_at_points(self.lam, x, "lam")

    def mu_at(self, x: np.ndarray) -> np.ndarray:
        """μ at points ``x`` of shape ``(3, ...)`` (floats and callables only)."""
        return coefficient_at_points(self.mu, x, "mu")


def _validate_values(lam, mu, where: str) -> None:
    lam = np.asarray(lam, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if not np.all(np.isfinite(mu)):
        raise ValueError(f"shear modulus mu is not finite{where}")
    if not np.all(np.isfinite(lam)):
        raise ValueError(f"Lamé coefficient lam is not finite{where}")
    if np.any(mu <= 0):
        raise ValueError(f"shear modulus mu must be > 0{where}, got min mu={mu.min():.6g}")
    kappa = lam + 2.0 * mu / 3.0
    if np.any(kappa <= 0):
        raise ValueError(
            f"bulk modulus kappa = lam + 2 mu/3 must be > 0{where}, got min kappa={kappa.min():.6g}")


def coefficient_at_points(spec: Coefficient, x: np.ndarray, name: str = "coefficient") -> np.ndarray:
    """Evaluate a float or callable coefficient at points ``x`` (shape ``(3, ...)``)."""
    x = np.asarray(x, dtype=float)
    if isinstance(spec, float):
        return np.full(x.shape[1:], spec)
    if callable(spec):
        val = np.asarray(spec(x), dtype=float)
        if val.shape != x.shape[1:]:
            try:
                val = np.broadcast_to(val, x.shape[1:]).copy()
            except ValueError:
                raise ValueError(
                    f"callable coefficient {name} returned shape {val.shape}, "
                    f"expected {x.shape[1:]} for points of shape {x.shape}") from None
        if not np.all(np.isfinite(val)):
            raise ValueError(f"callable coefficient {name} returned non-finite values")
        return val
    raise ValueError(f"coefficient {name} is a per-element array; it cannot be evaluated "
                     "at arbitrary points without a mesh")


def coefficient_per_element(spec: Coefficient, nelems: int, name: str) -> np.ndarray | None:
    """Per-element values for an array spec (validated length); None for other kinds."""
    if isinstance(spec, np.ndarray):
        if spec.shape != (nelems,):
            raise ValueError(f"coefficient {name} has shape {spec.shape}, expected one value "
                             f"per mesh element, shape ({nelems},)")
        return spec
    return None


def coefficient_at_vertices(spec: Coefficient, mesh, name: str) -> np.ndarray:
    """Coefficient values at the 4 vertices of every element, shape ``(nelems, 4)``.

    Floats are constant, per-element arrays are constant on each element, and
    callables are evaluated at the vertices *as seen from inside each element*
    (each vertex moved by 1e-9 of the way to the centroid), so they enter the
    inner integrals as their element-wise P1 interpolant (O(h²) for smooth
    coefficients) and a coefficient that jumps across element faces (a material
    interface resolved by the mesh) keeps its one-sided values.
    """
    ne = mesh.t.shape[1]
    if isinstance(spec, float):
        return np.full((ne, 4), spec)
    arr = coefficient_per_element(spec, ne, name)
    if arr is not None:
        return np.repeat(arr[:, None], 4, axis=1)
    pv = mesh.p[:, mesh.t]                                  # (3, 4, ne)
    pts = pv + 1e-9 * (pv.mean(axis=1, keepdims=True) - pv)
    vals = coefficient_at_points(spec, pts, name)           # (4, ne)
    return vals.T.copy()


def validate_on_mesh(model: LPS, lam_values, mu_values) -> None:
    """Check positivity/finiteness of evaluated coefficients (raises ValueError)."""
    _validate_values(lam_values, mu_values, where=" on the mesh")
