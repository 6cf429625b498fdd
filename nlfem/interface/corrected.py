r"""A corrected interface model: ``variant="corrected"`` (nonlocal fluctuation + local reconstruction).

Why
---
For a continuous, piecewise-affine field ``u`` with gradient jump ``a ⊗ n`` across a
plane Γ, the LPS operator is ``O(1/δ)`` on the whole layer ``|d| < 2δ`` (the
dilatation reaches ``2δ``), and the published operator ``L*`` of Alali & Gunzburger
has the wrong limit on Γ (``δ L* u → 45/32 [σ]n − 333/1600 (λ₊+λ₋)[div u] n``,
``docs/verification.md``) and does not vanish at the other depths of ``Γ_δ``.

The operator
------------
For ``x`` with ``|d(x)| < 2δ`` let ``Π_x u`` be the weighted least-squares
projection of ``u`` over ``B_R(x)`` (``R = max(2δ, |d(x)| + δ)``) onto the
15-dimensional space of **continuous piecewise-affine fields kinked at Γ**

.. math::
    V = \{\, y \mapsto c + G\,(y - x) + a\,d_+(y) \,\},\qquad d_+ = \max(d, 0),

(``d`` the signed distance to Γ; for a plane ``∇u`` jumps by ``a ⊗ n``), or, with
``degree=2`` (the default), onto the 42-dimensional space ``V₂`` of continuous
piecewise quadratics kinked at Γ (``V`` plus ``ξ_iξ_j`` and ``d_+ ξ_j``, ``ξ = y − x``);
``G = ∇Π_x u`` on the − side and ``a`` are then taken at the closest point of Γ.  Then

.. math::
    L^*_c u(x) = L\big(u - \Pi_x u\big)(x) + N_x(\Pi_x u)(x)
        + \frac{\kappa}{\delta}\,[\sigma(\Pi_x u)]\,n ,\qquad |d(x)| < 2\delta,

and ``L*_c = L`` elsewhere, with ``N_x = μ Δ + (λ+μ)∇div`` the one-sided Navier
operator at ``x`` (zero for ``degree=1``; constant for the quadratic fit), ``κ = 1/4`` (so that ``(κ/δ) 1_{|d|<2δ}`` has unit
integral across the band: the band average of the surface delta, see below) and

.. math::
    [\sigma(\Pi_x u)]n = (\lambda_+ - \lambda_-)\,\mathrm{tr}\,G\,n + (\mu_+ - \mu_-)(G + G^T)n
        + \lambda_+ (a\cdot n)\,n + \mu_+ (a + (a\cdot n)\,n).

Every field of ``V`` is reproduced by the projection, so ``L*_c u = (κ/δ)[σ(u)]n``
exactly for continuous piecewise-affine ``u`` at every depth ``|d| < 2δ``: it
vanishes for the exact bimaterial solutions (``[σ]n = 0``, with or without
``[div u]``) and is a non-zero multiple of ``[σ]n`` otherwise; ``L*_c u = −b``
therefore imposes traction continuity up to ``O(δ)`` through the reconstruction,
while ``L(u − Π_x u)`` carries the smooth (``N u``-like) part.  The space ``V`` is
used instead of two independent one-sided affine fits because its members are
continuous (they lie in the finite-element space, which makes the discrete form
below exact) and they are exactly the local solutions of the transmission problem
with unknown traction.

Weak form (``nlfem.assemble(..., variant="corrected")``, P1)
-----------------------------------------------------------
In the weak form the traction term is taken in its exact distributional form:
``(κ/δ) 1_{|d|<2δ} [σ(Π u)]n`` (with ``κ = 1/4`` it integrates to ``[σ]n`` across the
band) is the band average of ``[σ(Π u)]n δ_Γ = N(Π u)``, the local Navier operator
of the kinked reconstruction, and ``−∫ N(Π u)·v`` is the local elasticity form
``∫ σ(Π u) : ε(v)``.  Row ``i = 3g + k`` of the LPS matrix ``K`` is
``a_h(u, φ_g e_k) ≈ −∫ L u · φ_g e_k``; for every vertex ``g`` with
``|d(x_g)| < 2δ + h`` (the rows whose stencil reaches Γ; ``h`` the largest edge; on a
curved Γ ``|d(x_g)| < 2δ``, see :func:`corrected_nodes`) it is replaced by

.. math::
    a_h\big(u - \Pi^{(g)} u,\ \varphi_g e_k\big)
        + a_{\rm loc}\big(\Pi^{(g)} u,\ \varphi_g e_k\big),\qquad
    a_{\rm loc}(w, v) = \int \sigma(w) : \varepsilon(v)\,dx ,

i.e. ``K[i] − (K − K_loc)[i] P^{(g)}`` with ``K_loc`` the scikit-fem P1 elasticity
matrix (:func:`nlfem.fe.local_stiffness`) and ``P^{(g)} u`` the nodal values of
``Π^{(g)} u ∈ V``: the least-squares fit to the nodal values of ``u`` at the
vertices in ``B_{R_g}(x_g)`` (the discrete analogue of ``Π_x``, one fit per test
function), evaluated at every vertex of the row's stencil.  The nonlocal operator
acts on the fluctuation, the local one on the reconstruction, so

* ``Π^{(g)} u = u`` for ``u ∈ V``, and ``K_loc`` is exact for continuous
  piecewise-affine fields on a conforming mesh: the interpolant of an exact
  piecewise-linear bimaterial solution satisfies these rows to round-off (rows
  farther from Γ are plain LPS rows, exact for affine fields on
  translation-invariant meshes);
* next to a free surface the local form keeps the traction-free condition for the
  reconstructed part (subtracting ``K Π u`` alone would remove it: ``K(I − Π)``
  annihilates every affine field).

The load is the ordinary body force ``∫ b·φ`` on every row (``L*_c u = −b``
everywhere).  The matrix is **non-symmetric**.

Curved Γ: ``d`` is the exact signed distance of the interface object, ``n_g`` its
normal at the closest point, ``V`` is then exact only to ``O(R²/ρ)`` (curvature
radius ``ρ``); the default degree there is 1 (:func:`default_degree`), and the model
needs ``2δ`` well below ``ρ`` (measured in ``docs/interfaces.md``).

Where the pieces live
---------------------
The reconstruction (the space ``V``, the fits, ``[σ(Π u)]n`` and ``N(Π u)``) is
:mod:`nlfem.reconstruction`, shared with the pointwise operator ``L*_c``
(:func:`nlfem.pointwise.operators.evaluate_corrected`); both sit below this module,
which re-exports their public names (``KAPPA``, ``DEGREE``, ``kinked_basis``, ...,
``evaluate_corrected``).  Importing it registers ``variant="corrected"`` with
:func:`nlfem.core.registry.register` (``import nlfem`` does).
"""
from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .._compat import renamed as _renamed
from ..core.assembly import assemble
from ..core.dofs import element_degree
from ..core.mesh import mesh_data
from ..core.model import LPS
from ..core.quadrature import Quadrature
from ..core.registry import InterfaceVariant, register
from ..fe import local_stiffness
from ..pointwise.operators import evaluate_corrected
from ..reconstruction import (DEGREE, KAPPA, fit_radius, gradient_maps, kinked_basis,
                              kinked_basis_size, navier_of_fit, point_fit, traction_jump_matrix)
from . import kernels as _kernels
from .forms import check_interface

__all__ = ["KAPPA", "DEGREE", "corrected_matrix", "fit_radius", "corrected_nodes", "evaluate_corrected",
           "is_planar", "default_degree", "check_curvature",
           "navier_of_fit", "kinked_basis", "gradient_maps", "kinked_basis_size",
           "traction_jump_matrix", "check_band", "corrected_system"]


def is_planar(interface) -> bool:
    """Whether Γ is a plane (constant normal): the fits are then exact for every kinked field."""
    return bool(getattr(interface, "constant_normal", False))


def default_degree(interface) -> int:
    """Reconstruction degree used when ``degree=None``: 2 on a plane, 1 on a curved Γ.

    On a plane V₂ (kinked quadratics) is exact for the kink and gives the local P1
    error in the bar study; on a curved Γ the kink of the solution is not a
    polynomial in ``d_+`` over a fit ball of radius ``2δ`` comparable to the
    curvature radius, and the quadratic fit extrapolates it badly onto the row's
    stencil (sphere of radius 0.25, exact radial solution, δ = 1.5h = 0.15: difference
    to local FE in the band 10.3 % with degree 2, 3.3 % with degree 1;
    ``benchmarks/corrected_study.py --part sphere-exact``).
    """
    return 2 if is_planar(interface) else 1


def check_curvature(interface, delta: float) -> None:
    """Warn when ``2δ`` reaches the curvature radius of Γ (``interface.curvature_radius()``).

    The reconstruction is kinked at Γ over balls of radius ``2δ``; once that is as
    large as the curvature radius the ball holds most of a curved Γ and the model
    loses to plain LPS (tutorial 5's sphere, radius 0.25: 6.9 % against 5.8 % at
    2δ = 0.44, equal at 2δ = 0.31, better below; ``docs/interfaces.md``).
    """
    get = getattr(interface, "curvature_radius", None)
    rc = get() if callable(get) else None
    if rc is not None and np.isfinite(rc) and 2.0 * delta >= rc:
        warnings.warn(f"variant 'corrected': 2δ = {2 * delta:.4g} reaches the curvature radius "
                      f"of Γ (≈ {rc:.4g}); the kinked reconstruction over balls of radius 2δ "
                      "cannot follow Γ and the model may be less accurate than plain LPS; use "
                      f"δ < {rc / 2:.4g} (docs/interfaces.md, curved Γ)", stacklevel=3)


def corrected_nodes(mesh, interface, delta: float, d=None) -> np.ndarray:
    """Vertices whose rows the corrected model replaces.

    On a plane: ``|d(x_g)| < 2δ + h`` (every row whose stencil reaches Γ through the
    dilatation; needed for the round-off patch test).  On a curved Γ: ``|d(x_g)| < 2δ``
    (the rows whose own point lies in the band; the rows beyond see Γ only through the
    outermost dilatation tail, and their fit balls, ``R = |d| + δ ≥ 3δ``, would span a
    large part of a curved interface).  ``d``: the signed distances of the vertices, if
    already computed.
    """
    d = np.asarray(interface.signed_distance(mesh.p) if d is None else d, dtype=float)
    reach = 2.0 * delta + (mesh_data(mesh).h if is_planar(interface) else 0.0)
    return np.flatnonzero(np.abs(d) < reach)


#: replaced vertices whose fit balls are searched at a time in :func:`_fits`
FIT_CHUNK = 4096


def _fits(mesh, interface, delta, nodes, d, degree):
    """Least-squares fits onto V for every vertex in ``nodes``, packed: ``((Jptr, Jidx, Pdat,
    degs), R)``; node ``k`` fits over the vertices ``Jidx[Jptr[k]:Jptr[k+1]]`` (sorted) with
    ``P_k`` (nb × |J|, row-major at ``nb Jptr[k]`` in ``Pdat``), ``degs[k]`` the degree used
    (0: no fit, an empty ball)."""
    p = mesh.p
    tol = 1e-9 * mesh_data(mesh).h
    dp = np.maximum(d, 0.0)
    R = fit_radius(d[nodes], delta)
    nb = kinked_basis_size(degree)
    tree = cKDTree(p.T)
    hmax = mesh_data(mesh).h
    planar = is_planar(interface)                       # planes: no widening
    degs = np.zeros(nodes.size, dtype=np.int64)
    sizes = np.zeros(nodes.size, dtype=np.int64)
    Js, Ps = [], []
    for c0 in range(0, nodes.size, FIT_CHUNK):
        chunk = nodes[c0:c0 + FIT_CHUNK]
        nbrs = tree.query_ball_point(p[:, chunk].T, R[c0:c0 + chunk.size] * (1 + 1e-12))
        cJ, cP = [], []
        for kk, g in enumerate(chunk):
            k = c0 + kk
            J = np.asarray(nbrs[kk], dtype=np.int64)
            side_p, side_m = np.any(d[J] > tol), np.any(d[J] < -tol)
            grow = 0
            while not (side_p and side_m) and grow < 3 and not planar:
                # curved Γ (convex side): widen the ball by h until it sees both phases
                grow += 1
                J = np.asarray(tree.query_ball_point(p[:, g], (R[k] + hmax) * (1 + 1e-12)),
                               dtype=np.int64)
                R[k] += hmax
                side_p, side_m = np.any(d[J] > tol), np.any(d[J] < -tol)
            outer = abs(d[g]) >= 2.0 * delta  # sees Γ only through the outermost dilatation tail
            if not (side_p and side_m) and outer:
                continue
            if not (side_p and side_m):
                which = "+" if not side_p else "−"
                raise ValueError(
                    f"Γ is too close to the mesh boundary for the one-sided fits: the fit ball "
                    f"of radius R = max(2δ, |d| + δ) = {R[k]:.4g} around the vertex "
                    f"{np.array2string(p[:, g], precision=4)} (distance {d[g]:+.4g} to Γ) holds "
                    f"no mesh vertex on the {which} side; the mesh must extend at least "
                    f"{R[k] - abs(d[g]):.4g} beyond Γ on each side within {2 * delta:.4g} + h "
                    "of Γ")
            J = np.sort(J)
            # quadratic where the ball's vertices determine it, else kinked affine
            P, deg, (s_min, s_max) = point_fit(p[:, J] - p[:, [g]], dp[J], R[k], degree)
            if deg == 0:
                if outer:
                    continue
                raise ValueError(
                    f"Γ is too close to the mesh boundary (or the mesh too coarse) for the "
                    f"one-sided fits: the vertices within R = {R[k]:.4g} of "
                    f"{np.array2string(p[:, g], precision=4)} (distance {d[g]:+.4g} to Γ) do "
                    f"not determine even the kinked affine fit (singular values "
                    f"{s_min:.1e}/{s_max:.1e}); the mesh must extend at least "
                    f"{R[k] - abs(d[g]):.4g} beyond Γ on each side, with vertices off Γ and "
                    "off a single plane")
            degs[k], sizes[k] = deg, J.size
            cJ.append(J)
            cP.append(P.ravel())
        if cJ:
            Js.append(np.concatenate(cJ))
            Ps.append(np.concatenate(cP))
        del nbrs, cJ, cP
    Jptr = np.zeros(nodes.size + 1, dtype=np.int64)
    np.cumsum(sizes, out=Jptr[1:])
    Jidx = np.concatenate(Js) if Js else np.zeros(0, dtype=np.int64)
    del Js
    Pdat = np.concatenate(Ps) if Ps else np.zeros(0)
    del Ps
    assert Pdat.size == nb * Jidx.size
    return (Jptr, Jidx, Pdat, degs), R


def check_band(basis, interface, delta: float, D) -> None:
    """Raise ``ValueError`` when the corrected band leaves a side of Γ without free plain rows.

    The interface rows (``|d| < 2δ + h``) must not reach the constraint layer ``D``
    across the whole of one phase: each side of Γ needs free vertices outside the band,
    otherwise the band has swallowed that phase up to the constraint layer (make Γ
    farther from the boundary, or δ smaller).
    """
    mesh = basis.mesh
    d = np.asarray(interface.signed_distance(mesh.p), dtype=float)
    free = np.ones(mesh.p.shape[1], bool)
    free[np.asarray(D, dtype=np.int64) // 3] = False
    w = 2.0 * delta + mesh_data(mesh).h
    for sgn, name in ((1, "+"), (-1, "−")):
        if not np.any(free & (sgn * d >= w)):
            raise ValueError(f"the corrected band |d| < 2δ + h = {w:.4g} reaches the constraint "
                             f"layer on the {name} side of Γ: no free vertex of that phase lies "
                             f"outside it; Γ must be at least {w:.4g} + the layer width inside "
                             "the free region")


def _prepare(basis, model, interface, variant, halfwidth, degree, rows):
    """Checks, the replaced vertices (those with a dof in ``rows``, default all) and their
    fits: ``(nodes, fits, R, d, degree)``."""
    if variant != "corrected":
        raise ValueError(f"the corrected model is variant 'corrected', got {variant!r}")
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    if interface is None:
        raise ValueError("variant 'corrected' needs an interface (nlfem.Plane, ...)")
    if halfwidth is not None:
        raise ValueError("variant 'corrected' has a fixed band (|d| < 2δ); band_halfwidth "
                         f"must be None, got {halfwidth!r}")
    if degree is None:
        degree = default_degree(interface)
    if degree not in (1, 2):
        raise ValueError(f"degree must be 1 or 2, got {degree!r}")
    if element_degree(basis) != 1:
        raise ValueError("variant 'corrected' supports P1 (ElementVector(ElementTetP1())) only")
    mesh = basis.mesh
    delta = model.horizon
    check_curvature(interface, delta)
    d_all, _ = check_interface(mesh, interface, delta, 2.0 * delta)
    d = np.asarray(d_all, dtype=float)
    N = basis.N
    nodes = corrected_nodes(mesh, interface, delta, d)
    if rows is not None:
        wanted = np.zeros(N // 3, dtype=bool)
        wanted[np.asarray(rows, dtype=np.int64).ravel() // 3] = True
        nodes = nodes[wanted[nodes]]
    if nodes.size == 0:
        empty = (np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0),
                 np.zeros(0, dtype=np.int64))
        return nodes, empty, np.zeros(0), d, degree
    fits, R = _fits(mesh, interface, delta, nodes, d, degree)
    return nodes, fits, R, d, degree


def corrected_matrix(basis, model: LPS, interface, variant: str = "corrected", halfwidth=None,
                     quadrature: Quadrature | None = None, K=None, K_local=None,
                     degree: int | None = None, parts: bool = False, rows=None):
    r"""The correction ``M = −(K − K_loc)_{rows} P`` with ``K + M`` the corrected system.

    See the module docstring (weak form).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble` (P1 only).
    interface
        :class:`nlfem.Plane` (exact) or a curved interface object; the mesh must conform.
    halfwidth
        Must be ``None``: the band of the corrected model is fixed (``|d| < 2δ`` for the
        traction term, ``2δ + h`` for the fluctuation rows).
    quadrature
        Quadrature of the LPS rows (as for :func:`nlfem.assemble`).
    K
        The plain LPS matrix, if already assembled (otherwise the needed rows are
        assembled from the outer elements near Γ with ``assemble(elements=)``).
    K_local
        The local P1 stiffness with the same λ, μ (:func:`nlfem.fe.local_stiffness`),
        if already assembled.
    degree
        Polynomial degree of the reconstruction space V (1: kinked affine, 15 fields;
        2: kinked quadratic, 42 fields; None: :func:`default_degree`, 2 on a plane and
        1 on a curved Γ).  A vertex whose fit ball does not
        determine the quadratic fit (e.g. a single layer of vertices beyond Γ) uses the
        affine one; both reproduce every continuous piecewise-affine field.
    parts
        Also return ``{"nodes", "rows", "degrees"}`` (the replaced vertices, their vector
        rows and the degree each fit used: 2 where the vertices in ``B_R`` determine the
        quadratic fit, else 1; 0: a vertex with ``2δ ≤ |d| < 2δ + h`` whose ball does
        not determine even the affine fit keeps its plain row, e.g. far corners on
        coarse meshes of curved Γ).
    rows
        Vector dofs whose rows are wanted (default: all): only the replaced vertices with
        a dof in ``rows`` are fitted and returned, and ``K`` / ``K_local`` need hold only
        their rows (:mod:`nlfem.distributed`: each rank passes the rows it owns).

    Returns
    -------
    scipy.sparse.csr_matrix
        ``M`` (N × N, non-zero only on the replaced rows): ``(K + M)[i] =
        K[i] (I − P^{(g)}) + K_loc[i] P^{(g)}``.
    """
    nodes, fits, R, d, degree = _prepare(basis, model, interface, variant, halfwidth, degree,
                                         rows)
    N = basis.N
    mesh = basis.mesh
    if nodes.size == 0:
        M = sp.csr_matrix((N, N))
        return (M, {"nodes": nodes, "rows": nodes, "degrees": nodes}) if parts else M
    delta = model.horizon
    if K is None:
        md = mesh_data(mesh)
        dt = np.abs(d[mesh.t]).min(axis=0)
        els = np.flatnonzero(dt < 3.0 * delta + 3.0 * md.h)
        K = assemble(basis, model, elements=els, quadrature=quadrature)
    if K_local is None:
        K_local = local_stiffness(basis, model.lam, model.mu)
    M = _corrected_rows(mesh, nodes, fits, R, d, degree, sp.csr_matrix(K),
                        sp.csr_matrix(K_local), with_k=False)
    if parts:
        rows = (3 * nodes[:, None] + np.arange(3)[None, :]).ravel()
        return M, {"nodes": nodes, "rows": rows, "degrees": fits[3]}
    return M


def corrected_system(basis, model: LPS, interface, K, K_local=None, *, local_rows=None,
                     degree: int | None = None, quadrature: Quadrature | None = None,
                     variant: str = "corrected", halfwidth=None,
                     overwrite_k: bool = False) -> sp.csr_matrix:
    r"""``K + M`` (:func:`corrected_matrix`) written row by row into one CSR matrix.

    Equal to ``K + corrected_matrix(basis, model, interface, K=K, K_local=K_local)``
    without forming ``M``: the memory is ``K`` and the result.  With ``local_rows``
    (vector-dof mask) those rows are taken from ``K_local`` instead and only the other
    rows are corrected: the splice coupling ``P_N (K + M) + (I − P_N) K_loc`` of
    :func:`nlfem.coupling.splice_matrix` in one step (``K`` need hold only the rows
    ``N = ~local_rows``).  ``K_local`` defaults to :func:`nlfem.fe.local_stiffness`.
    ``overwrite_k=True`` hands ``K`` over: where its arrays can grow in place the result is
    written into them (memory: the result alone), and ``K`` must not be used afterwards.
    """
    if K is None:
        raise ValueError("corrected_system needs the assembled LPS matrix K")
    rows = None if local_rows is None else np.flatnonzero(~np.asarray(local_rows, dtype=bool))
    nodes, fits, R, d, degree = _prepare(basis, model, interface, variant, halfwidth, degree,
                                         rows)
    if K_local is None:
        K_local = local_stiffness(basis, model.lam, model.mu)
    if nodes.size == 0 and local_rows is None:
        return sp.csr_matrix(K)
    return _corrected_rows(basis.mesh, nodes, fits, R, d, degree, sp.csr_matrix(K),
                           sp.csr_matrix(K_local), with_k=True, local_rows=local_rows,
                           overwrite_k=overwrite_k)


def _sorted_csr(A):
    if not A.has_sorted_indices:
        A = A.copy()
        A.sort_indices()
    return A


def _owner(a: np.ndarray):
    """The buffer that owns ``a`` when ``a`` is it or a prefix view of it (e.g. after
    scipy's ``prune``) and it can be grown in place; else None."""
    base = a if a.base is None else a.base
    if (isinstance(base, np.ndarray) and base.base is None and base.flags.owndata
            and base.ndim == 1 and base.dtype == a.dtype and base.flags.c_contiguous
            and a.ndim == 1 and a.ctypes.data == base.ctypes.data):
        return base
    return None


def _corrected_rows(mesh, nodes, fits, R, d, degree, K, L, with_k,
                    local_rows=None, overwrite_k=False) -> sp.csr_matrix:
    """The corrected rows (kernels in :mod:`nlfem.interface.kernels`): ``M`` alone
    (``with_k=False``) or ``K + M`` with the rows ``local_rows`` taken from ``L``; with
    ``overwrite_k`` into ``K``'s own arrays where every row of the result is at least as
    long as ``K``'s (the fill kernel writes backwards, never over an unread entry)."""
    N = K.shape[0]
    nb = kinked_basis_size(degree)
    K, L = _sorted_csr(K), _sorted_csr(L)
    Jptr, Jidx, Pdat, degs = fits
    keep = degs != 0
    Z = np.zeros((nodes.size, 3, 3, nb))
    _kernels.corrected_moments(nodes.astype(np.int64), np.asarray(R, dtype=float), mesh.p,
                               np.maximum(d, 0.0), degree, K.indptr, K.indices, K.data,
                               L.indptr, L.indices, L.data, Z)
    src = np.full(N, -1, dtype=np.int64)
    if local_rows is not None:
        src[np.asarray(local_rows, dtype=bool)] = -2
    for k in range(3):
        r = 3 * nodes[keep] + k
        free = src[r] == -1
        src[r[free]] = np.flatnonzero(keep)[free]
    counts = np.zeros(N, dtype=np.int64)
    _kernels.corrected_counts(src, K.indptr, K.indices, L.indptr, Jptr, Jidx, with_k, counts)
    total = int(counts.sum())
    idx = np.int32 if max(total, N) < np.iinfo(np.int32).max else np.int64
    optr = np.zeros(N + 1, dtype=idx)
    np.cumsum(counts, out=optr[1:])
    inplace = (overwrite_k and with_k and K.indices.dtype == idx and K.data.dtype == np.float64
               and bool(np.all(counts >= np.diff(K.indptr))))
    del counts
    Kp, Ki, Kd = K.indptr, K.indices, K.data
    oind = odat = None
    bi, bd = (_owner(Ki), _owner(Kd)) if inplace else (None, None)
    if bi is not None and bd is not None and bi is not bd:
        K.indices = K.data = None        # K is handed over: no view of the old buffers is kept
        del Ki, Kd
        bi.resize(total, refcheck=False)  # realloc: large blocks are remapped, not copied
        bd.resize(total, refcheck=False)
        Ki, Kd = oind, odat = bi, bd
    if oind is None:
        oind = np.empty(total, dtype=idx)
        odat = np.empty(total)
    _kernels.corrected_fill(src, Kp, Ki, Kd, L.indptr, L.indices, L.data,
                            Jptr, Jidx, Pdat, Z, with_k, optr, oind, odat)
    out = sp.csr_matrix((odat, oind, optr), shape=(N, N), copy=False)
    out.has_sorted_indices = True
    out.eliminate_zeros()         # in place: cancellations and fits that vanish on a column
    return out


def _replaced_nodes(basis, model, interface):
    """The scalar dofs whose rows the corrected variant may rebuild (on MPI ranks)."""
    return corrected_nodes(basis.mesh, interface, model.horizon)


# rows rebuilt from the assembled K and the local stiffness: on ranks, each rank its own rows
register(InterfaceVariant("corrected", corrected_matrix, system=corrected_system,
                          reuses_matrix=True, needs_local_stiffness=True, on_ranks="rows",
                          replaced_nodes=_replaced_nodes))

#: release 0.2's spellings of the reconstruction's names (:mod:`nlfem.reconstruction`)
__getattr__ = _renamed(__name__, globals(), {"basis_values": "kinked_basis",
                                             "basis_size": "kinked_basis_size"})
