r"""Mirrored ray weights: the LPS form with the balls cut by the boundary completed by their antipodes.

The ray rule of :func:`nlfem.assemble` integrates the horizon ball around an outer
point ``x`` along the directions ``e_d`` of an antipodally symmetric spherical rule
(weights ``ω_d``); each ray stops at ``ℓ_d(x) = min(δ, distance to ∂Ω̂ along e_d)``.
For an affine field ``u(y) = G y`` both inner integrands are ``r²`` times an even
function of ``e`` (the bond term ``[e·(u(y)−u(x))]² = r²(e·Ge)²`` of the shear form
and ``r e·(u(y)−u(x)) = r² e·Ge`` of the dilatation), so ray ``d`` contributes
``ℓ_d³/3`` times that function and the pair ``(e_d, −e_d)`` contributes
``(ℓ_d³ + ℓ_{−d}³)/3`` of it, against ``2δ³/3`` in a full ball.  The mirrored rule
replaces ``ω_d`` by ``ω_d s_d(x)`` with

.. math::
    s_{\pm d}(x) = \frac{2\delta^3\,\ell_{\mp d}}{\ell_{\pm d}^3\,(\ell_d + \ell_{-d})}
    \qquad(\text{mode 1, the default}),

which matches both the even moment (``Σ s ℓ³ = 2δ³``) and the first odd one
(``s_d ℓ_d⁴ = s_{−d} ℓ_{−d}⁴``: the cross term ``r³ (e·Ge)(H:eee)`` of a quadratic field
cancels in each pair, as in a full ball), or with ``s_{±d} = 2δ³/(ℓ_d³ + ℓ_{−d}³)``
(mode 0, even moments only).  Uncut pairs keep ``s = 1``.  Consequences, for every
outer point and every affine field: the dilatation is ``θ_u(x) = tr G`` and the
shear and dilatation energy densities are those of the full ball, i.e. the
discrete energy density is the local ``½ σ(u):ε(u)``.  Every term is still a
positive multiple of ``b bᵀ`` with ``b·r = 0`` for rigid ``r``: the matrix stays
symmetric, positive semi-definite, with the rigid motions as its kernel.

:func:`mirrored_matrix` returns the change ``K_s − K`` (``weights="full"``: shear and
dilatation; ``"shear"``: the shear form only, cheaper, the dilatation stays truncated)
from one extra ray pass over the outer points whose ball is cut (JIT kernel
:func:`nlfem.surface._kernels.mirrored_difference`), accumulated into the reach ×
reach block pattern of those elements: memory proportional to the result.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.assembly import block_pattern, setup
from ..core.dofs import element_degree
from ..core.quadrature import Quadrature
from ..core.rayweights import PairWeights
from ..core.model import (ball_volume, coefficient_at_points, coefficient_at_vertices,
                          coefficient_per_element)
from ..core.quadrature import direction_rule
from ..core.threads import default_threads, run_partitioned
from ..core import kernels as _core_kernels
from . import _kernels
from .band import surface_band_elements

__all__ = ["WEIGHTS", "DEFAULT_WEIGHTS", "MODE", "antipodes", "blocks_to_csr", "mirrored_matrix",
           "pair_weights"]

#: the ray weightings a surface model can use: the paper's ("plain"), mirrored on the
#: shear form only, mirrored on shear and dilatation ("full")
WEIGHTS = ("plain", "shear", "full")
#: the default weighting of both surface models
DEFAULT_WEIGHTS = "full"
#: the default pair factor (1: even and first odd moment; 0: even moments only)
MODE = 1
#: the pair rule of :class:`nlfem.core.rayweights.PairWeights` for each ``mode``
_RULE_OF_MODE = {1: "odd", 0: "even", -1: "double"}


def antipodes(dirs) -> np.ndarray:
    """Index of ``−e_d`` for every direction ``e_d``; ValueError when the rule is not antipodal."""
    dirs = np.asarray(dirs, dtype=float)
    opp = np.argmin(dirs @ dirs.T, axis=1)
    if not np.allclose(dirs[opp], -dirs, atol=1e-12):
        raise ValueError("mirrored ray weights need an antipodally symmetric direction rule "
                         "(Quadrature(directions=(n_theta, n_phi)) with even n_phi)")
    return opp.astype(np.int64)


def _coefficients(model, mesh, X):
    """μ at the element vertices (ne, 4) and λ − μ at the outer points (ne, nq)."""
    ne, nq = X.shape[0], X.shape[1]
    muv = coefficient_at_vertices(model.mu, mesh, "mu")
    Xc = np.transpose(X, (2, 0, 1))

    def at_q(spec, name):
        arr = coefficient_per_element(spec, ne, name)
        if arr is not None:
            return np.repeat(np.asarray(arr, float)[:, None], nq, axis=1)
        return coefficient_at_points(spec, Xc, name)

    return (np.ascontiguousarray(muv, dtype=float),
            np.ascontiguousarray(at_q(model.lam, "lam") - at_q(model.mu, "mu"), dtype=float))


def pair_weights(basis, model, quadrature, weights: str = DEFAULT_WEIGHTS, facets=None,
                 mode: int = MODE) -> PairWeights | None:
    """The mirrored ray weights as :class:`~nlfem.core.rayweights.PairWeights` for the one ray
    pass of :func:`nlfem.assemble`: the band elements take the pair factors (``mode``) on the
    shear form (``weights="shear"``) or on both forms (``"full"``); None for ``"plain"``.
    The result equals ``K +`` :func:`mirrored_matrix` to round-off.
    """
    quad = quadrature or Quadrature()
    if weights not in WEIGHTS:
        raise ValueError(f"unknown ray weights {weights!r}; allowed: {', '.join(WEIGHTS)}")
    if weights == "plain":
        return None
    if quad.strategy != "rays":
        raise ValueError("mirrored ray weights need the ray quadrature (strategy='rays')")
    antipodes(direction_rule(quad.resolved(element_degree(basis))[1])[0])
    return PairWeights(surface_band_elements(basis.mesh, model.horizon, facets),
                       _RULE_OF_MODE[mode],
                       shear=True, dilatation=weights == "full")


def blocks_to_csr(bptr, bind, out, N) -> sp.csr_matrix:
    """CSR of the 3×3 blocks ``out[9p:9p+9]`` (row-major) on the block pattern ``bptr, bind``.

    The core's layout routines (:func:`nlfem.core.kernels.blocks_to_csr`, ``csr_structure``):
    ``out`` is reordered in place, no sort; explicit zeros (pattern entries no changed bond
    reached) are dropped.
    """
    nnz = out.size
    itype = np.int32 if nnz < 2 ** 31 - 1 else np.int64
    _core_kernels.blocks_to_csr(out, bptr)
    indptr = np.empty(3 * (bptr.size - 1) + 1, itype)
    indices = np.empty(nnz, itype)
    _core_kernels.csr_structure(bptr, bind, indptr, indices)
    M = sp.csr_matrix((N, N))
    M.data, M.indices, M.indptr = out, indices, indptr
    M.has_sorted_indices = True
    M.eliminate_zeros()
    return M


def mirrored_matrix(basis, model, quadrature: Quadrature | None = None, elements=None,
                    weights: str = DEFAULT_WEIGHTS, mode: int = MODE, threads: int | None = None,
                    facets=None, parts: bool = False) -> sp.csr_matrix:
    r"""``K_s − K``: the change of the LPS matrix under the mirrored ray weights ``s_d(x)``.

    Parameters
    ----------
    basis, model, quadrature
        As for :func:`nlfem.assemble` (``strategy="rays"``, an antipodal direction rule).
    elements
        The outer elements to treat (default :func:`nlfem.surface.band.surface_band_elements`);
        points whose pairs are all uncut contribute nothing.
    weights
        ``"full"`` (shear and dilatation), ``"shear"`` (shear form only) or ``"plain"``
        (no change: the zero matrix).
    mode
        1: ``s_{±d} = 2δ³ ℓ_{∓d}/(ℓ_{±d}³ (ℓ_d + ℓ_{−d}))``; 0: ``s = 2δ³/(ℓ_d³ + ℓ_{−d}³)``
        (module docstring); −1 (a check): ``s = 2``.
    threads
        Worker threads (default: the CPUs available); each keeps its own block buffer.
    facets
        Free boundary facets for the default element selection (default: all).
    parts
        Also return ``{"points": outer points changed, "elements": elements treated}``.

    Returns
    -------
    scipy.sparse.csr_matrix
        Symmetric; ``(K_s − K) r = 0`` for the rigid motions.
    """
    quad = quadrature or Quadrature()
    if weights not in WEIGHTS:
        raise ValueError(f"unknown ray weights {weights!r}; allowed: {', '.join(WEIGHTS)}")
    if quad.strategy != "rays":
        raise ValueError("mirrored ray weights need the ray quadrature (strategy='rays')")
    if mode not in (0, 1, -1):
        raise ValueError(f"mode must be 0 or 1, got {mode!r}")
    mesh = basis.mesh
    delta = model.horizon
    N = basis.N
    els = surface_band_elements(mesh, delta, facets) if elements is None else \
        np.unique(np.asarray(elements, np.int64))
    if weights == "plain" or els.size == 0:
        return (sp.csr_matrix((N, N)), {"points": 0, "elements": 0}) if parts else \
            sp.csr_matrix((N, N))
    nthreads = max(1, int(threads or default_threads()))
    su = setup(basis, delta, quad, els, threads=nthreads, morton=False)
    r = su.rays()
    opp = antipodes(r.dirs)
    muv, cq = _coefficients(model, mesh, su.X)
    with_dil = bool(np.any(cq != 0.0)) and weights == "full"
    g = su.groups
    bptr, bind = block_pattern(su.nsdofs, g.lptr, g.lsets, g.lptr, g.lsets, True, nthreads)
    bptr, bind = bptr.astype(np.int64), bind.astype(np.int64)
    B = ball_volume(delta)
    nloc = r.edofs.shape[1]
    npair = nloc * (nloc + 1) // 2
    ne = els.size
    nw = min(nthreads, ne)
    bufs = [dict(out=np.zeros(9 * bind.size), YY=np.zeros((mesh.t.shape[1], npair, 6)),
                 loc_of=-np.ones(su.nsdofs, np.int64)) for _ in range(nw)]
    size = max(8, min(256, ne // (8 * nw) + 1))
    jobs = [(a, min(ne, a + size)) for a in range(0, ne, size)]

    def work(w, job):
        a, b = job
        buf = bufs[w]
        lptr = g.lptr[a:b + 1] - g.lptr[a]
        lsets = g.lsets[g.lptr[a]:g.lptr[b]]
        return _kernels.mirrored_difference(
            g.gel[a:b], r.A, r.nbr, r.edofs, r.deg, r.lamq, r.X, r.dirs, r.dw, opp, r.gx, r.gw,
            r.delta, r.maxseg, su.W, cq, muv, 15.0 / (2.0 * B), 3.0 / B, with_dil, lptr, lsets,
            bptr, bind, int(mode), buf["out"], buf["YY"], buf["loc_of"], 1e-12)

    # a fixed job list per worker: each buffer sums the same jobs in the same order on
    # every run, so the result is the same bit for bit (jobs handed out as threads become
    # free would change which buffer sums which element from run to run)
    counts = run_partitioned([jobs[w::nw] for w in range(nw)], work, False,
                             "nlfem: mirrored weights")
    miss = 0
    for buf in bufs:
        touched = np.flatnonzero(np.any(buf["YY"] != 0.0, axis=(1, 2))).astype(np.int64)
        miss += _kernels.scatter_pairs(buf["YY"], r.edofs, touched, bptr, bind, buf["out"])
    out = bufs[0]["out"]
    for buf in bufs[1:]:
        out += buf["out"]
    changed, fails, full = (sum(c[k] for c in counts) for k in range(3))
    miss += sum(c[3] for c in counts)
    if fails or full or miss:
        raise RuntimeError(f"internal error in the mirrored-weight pass: {fails} lost walks, "
                           f"{full} full segment buffers, {miss} blocks outside the pattern")
    M = blocks_to_csr(bptr, bind, out, N)
    if parts:
        return M, {"points": int(changed), "elements": int(ne)}
    return M
