r"""The surface-corrected LPS model: ``assemble(basis, model, surface="corrected")``.

Why
---
Near a free face the LPS ball is cut off: for an affine field ``u`` the plain row
``K[i] u`` of a vertex within ``2δ + h`` of the boundary is not the local traction
``∫_{∂Ω} σ(u) n · φ_i ds``, so the nonlocal body is softer there than the local one
(the peridynamic "surface effect": a bar in uniaxial tension misses its affine
solution by 43 % at ``h = 1/8, δ = 2h``).  A free face is an interface with void,
and the corrected interface model (:mod:`nlfem.interface.corrected`) shows the cure:
nonlocal operator on the fluctuation, local elasticity on a reconstruction.

The model
---------
For every scalar dof ``g`` (position ``x_g``) within ``w`` of the free boundary
(default ``w = 2δ + h``: the rows whose stencil reaches the boundary through the
dilatation; ``h`` the longest edge) let ``Π^{(g)} u`` be the least-squares fit of
the nodal values of ``u`` at the dofs in ``B_R(x_g)`` (``R = 2δ``, the reach of
``L``; the ball is truncated by the mesh, the fit is one-sided) onto the scaled
monomials of degree ``≤ p`` (``p = 2`` by default, 1 or 3 on request; lowered where
the dofs of the ball do not determine it),

.. math::
    \Pi^{(g)} u = \sum_f c_f\, b_f\big((y - x_g)/R\big),\qquad
    c = C^{(g)} u|_{J_g},\quad C^{(g)} = (F_g^T F_g)^{-1} F_g^T ,

``F_g`` the basis matrix at the dofs ``J_g`` of the ball.  Row ``i = 3g + k`` becomes

.. math::
    a_s\big(u - \Pi^{(g)}u,\ \varphi_g e_k\big) + a_{\rm loc}\big(\Pi^{(g)}u,\ \varphi_g e_k\big),
    \qquad\text{i.e.}\qquad K_s[i] - (K_s - K_{\rm loc})[i]\,P^{(g)},

``K_s`` the LPS matrix with mirrored ray weights on the cut balls
(:mod:`nlfem.surface.weights`; ``weights="plain"``: ``K_s = K``, the plain rows),
``K_loc`` the scikit-fem elasticity matrix with the same λ, μ
(:func:`nlfem.fe.local_stiffness`) and ``P^{(g)} = B_g C^{(g)}`` the values of the
fit at the dofs of the row's stencil (``B_g`` the basis there).  Computed as
``((K_s − K_loc)[i] B_g) C^{(g)}``: one pass over the stored entries of the replaced
rows (:func:`row_moments`, JIT) gives the ``3 × 3 nb`` moments ``Z_g``, then
``Z_g (F_gᵀ F_g)^{-1} F_gᵀ`` lands on the dofs of the fit ball.  Memory is
proportional to the result.

Why ``K_s`` and not ``K``: both pass the patch test, but on the plain rows the
correction ``(K − K_loc)[i] P^{(g)}`` is as large as the row itself near the surface,
and for fields whose wavelength is comparable to the fit ball the fit is
anti-correlated with the field, so the local term turns negative: on a thin
cantilever the generalized eigenvalues of ``(K_c, K_loc)`` reach real parts of −0.85
with plain weights, against +0.17 with mirrored ones (``docs/surfaces.md``).

Why the patch test holds
------------------------
``P^{(g)} u = u`` on the stencil for every polynomial ``u`` of degree ``≤ p``, so a
replaced row acts on an affine field as the local row: ``K_c[i] u = K_loc[i] u =
∫ σ(u) : ε(φ_i) = ∫_{∂Ω} σ(u) n · φ_i`` (integrate by parts, ``div σ = 0``), which is
exactly the consistent traction load :func:`nlfem.loads.traction_load` builds.  The
rows that are not replaced are plain LPS rows whose balls lie in the mesh; those
are exact for affine fields on translation-invariant meshes (``docs/patch_test.md``).
On jittered meshes they are not (the outer rule does not integrate the shifted test
functions exactly); ``Surface("corrected", width=float("inf"))`` replaces every row
and then every affine field satisfies every row to round-off.

What is not symmetric
---------------------
The row of ``φ_g`` uses its own fit ``P^{(g)}`` and the local form only on the
reconstruction: ``K_c`` is not symmetric (``K_c ≠ K_cᵀ`` on the replaced rows) and
does not derive from an energy.  It annihilates the rigid motions (``K_s r = 0`` and
``K_loc r = 0`` and ``P^{(g)} r = r``).  A symmetric alternative is
:mod:`nlfem.surface.symmetric`.

Composition
-----------
* ``interface=Interface(Γ, "corrected")``: the interface rows (``|d(x_g)| < 2δ + h``)
  keep the interface model's row and get no mirrored weights: their kinked
  reconstruction contains the affine and quadratic fields and is fitted over the mesh
  vertices, so these rows already act as the local row on every field of the kinked
  space.  This needs the interface passed to the form (``interface=``).  Other interface
  variants: the formula is applied to their rows.
* ``region=`` (splice coupling, :func:`nlfem.coupling.splice.splice_surface`): the
  nonlocal rows are passed (``rows=``), with the local stiffness of the splice
  (``K_local=``) and its outer elements (``elements=``: the mirrored pass runs on the
  band elements among them only); the local rows of the spliced matrix are kept as they
  are, and the replaced rows are those of the fully nonlocal ``K_c``.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..core.mesh import mesh_data
from ..core.options import Surface
from ..interface.corrected import corrected_nodes
from ..fe import local_stiffness
from . import _kernels
from .band import surface_band_elements, surface_dofs
from .weights import DEFAULT_WEIGHTS, mirrored_matrix, pair_weights

__all__ = ["DEGREE", "FIT_RADIUS", "EXPONENTS", "monomials", "basis_size", "polynomial_fits",
           "row_moments", "correction", "keep_rows", "interface_rows", "mirrored_elements",
           "corrected_form"]

#: default degree of the reconstruction (quadratic where the fit ball determines it)
DEGREE = 2
#: fit radius in units of δ (the reach of the LPS operator)
FIT_RADIUS = 2.0
#: relative eigenvalue threshold of the Gram matrix ``Fᵀ F`` below which a fit of that
#: degree counts as undetermined (cond(F) > 1e6)
GRAM_RCOND = 1e-12

#: exponents of the scaled monomials, affine first, then quadratic, then cubic
EXPONENTS = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1),
                      (2, 0, 0), (0, 2, 0), (0, 0, 2), (1, 1, 0), (1, 0, 1), (0, 1, 1),
                      (3, 0, 0), (0, 3, 0), (0, 0, 3), (2, 1, 0), (2, 0, 1), (1, 2, 0),
                      (0, 2, 1), (1, 0, 2), (0, 1, 2), (1, 1, 1)], dtype=np.int64)


def basis_size(degree: int) -> int:
    """Scalar polynomials of degree ≤ ``degree`` in 3D: 4, 10 or 20."""
    return {1: 4, 2: 10, 3: 20}[int(degree)]


def monomials(xi, R, degree: int) -> np.ndarray:
    r"""Scaled monomial basis ``(ξ/R)^α``, ``|α| ≤ degree``, at offsets ``xi = y − x`` (3, N): (nb, N).

    Ordered by degree (:data:`EXPONENTS`), so the first ``basis_size(k)`` rows are
    the basis of degree ``k``.
    """
    z = np.asarray(xi, dtype=float) / np.asarray(R, dtype=float)
    ex = EXPONENTS[:basis_size(degree)]
    return np.stack([z[0] ** a * z[1] ** b * z[2] ** c for a, b, c in ex])


def polynomial_fits(X, centres, R, degree: int = DEGREE, rcond: float = GRAM_RCOND,
                    grow=None, max_grow: int = 3):
    r"""Least-squares polynomial fits over balls: the fit pairs and their normal-equation data.

    For every centre ``c`` (index into the points ``X`` (3, n)) the points ``J_c`` within
    ``R`` of ``X[:, c]`` are fitted by the scaled monomials (:func:`monomials`) of degree
    ``degree``, or of degree 1 where the quadratic Gram matrix is singular
    (``λ_min < rcond λ_max``).  A ball that does not determine even the affine fit is
    widened by ``grow`` (up to ``max_grow`` times), else ``ValueError``.

    Returns
    -------
    dict
        ``ptr`` (ncentres + 1), ``nbr`` (pairs: point index), ``F`` (pairs, nb) basis at
        the pairs, ``Ginv`` (ncentres, nb, nb) inverse Gram matrices (degree-1 centres:
        zero outside the leading 4 × 4 block), ``deg`` (ncentres,) degree used, ``R``
        (ncentres,) radius used.  The fit of centre ``c`` is
        ``coeff = Ginv[c] Σ_{j ∈ J_c} F[j] u_j``.
    """
    X = np.asarray(X, dtype=float)
    centres = np.asarray(centres, dtype=np.int64)
    nb = basis_size(degree)
    R = np.full(centres.size, float(R)) if np.ndim(R) == 0 else np.asarray(R, float).copy()
    tree = cKDTree(X.T)
    nbrs = list(tree.query_ball_point(X[:, centres].T, R * (1 + 1e-12)))
    deg = np.zeros(centres.size, np.int64)
    for attempt in range(max_grow + 1):
        sizes = np.array([len(j) for j in nbrs], dtype=np.int64)
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        nbr = np.concatenate([np.asarray(j, dtype=np.int64) for j in nbrs]) if ptr[-1] else \
            np.zeros(0, np.int64)
        owner = np.repeat(np.arange(centres.size), sizes)
        F = monomials(X[:, nbr] - X[:, centres[owner]], R[owner], degree).T      # (pairs, nb)
        G = np.zeros((centres.size, nb, nb))
        _gram(G, owner, F)
        Ginv = np.zeros_like(G)
        deg[:] = 0
        for d_ in range(degree, 0, -1):
            m = basis_size(d_)
            todo = np.flatnonzero(deg == 0)
            if todo.size == 0:
                break
            ev = np.linalg.eigvalsh(G[todo][:, :m, :m])
            ok = todo[ev[:, 0] >= rcond * ev[:, -1]]
            if ok.size:
                Ginv[ok, :m, :m] = np.linalg.inv(G[ok][:, :m, :m])
                deg[ok] = d_
        bad = np.flatnonzero(deg == 0)
        if bad.size == 0:
            return dict(ptr=ptr, nbr=nbr, F=F, Ginv=Ginv, deg=deg, R=R)
        if grow is None or attempt == max_grow:
            c = centres[bad[0]]
            raise ValueError(
                f"the fit ball of radius {R[bad[0]]:.4g} around the dof at "
                f"{np.array2string(X[:, c], precision=4)} holds {sizes[bad[0]]} dofs, which do "
                "not determine an affine fit; the mesh is too coarse for the horizon "
                "(use δ ≥ h)")
        R[bad] += grow
        for k in bad:
            nbrs[k] = tree.query_ball_point(X[:, centres[k]], R[k] * (1 + 1e-12))


def _gram(G, owner, F):
    _kernels.gram(G, np.ascontiguousarray(owner), np.ascontiguousarray(F))


def row_moments(K, K_loc, rows, centres, X, R, degree: int) -> np.ndarray:
    r"""``Z[r] = (K − K_loc)[rows[r]] B`` as (nrows, 3, nb): the moments of the replaced rows.

    ``B[3j + l, (l, f)] = b_f((X_j − X_c)/R)`` with ``c = centres[r]`` (scalar dof of the row's
    centre, ``X`` the scalar dof locations (3, n)) and ``R`` per row.  One pass over the
    stored entries of those rows (JIT), no copy of them.
    """
    K = sp.csr_matrix(K)
    K_loc = sp.csr_matrix(K_loc)
    Z = np.zeros((len(rows), 3, basis_size(degree)))
    _kernels.row_moments(np.asarray(rows, np.int64), np.asarray(centres, np.int64),
                 K.indptr.astype(np.int64), K.indices.astype(np.int64), K.data,
                 K_loc.indptr.astype(np.int64), K_loc.indices.astype(np.int64), K_loc.data,
                 np.ascontiguousarray(X, dtype=float), np.asarray(R, float),
                 EXPONENTS[:basis_size(degree)].copy(), Z)
    return Z


def correction(K, K_loc, X, nodes, fits, degree: int = DEGREE) -> sp.csr_matrix:
    r"""``M`` with ``(K + M)[i] = K[i] − (K − K_loc)[i] P^{(g)}`` on the rows of ``nodes``.

    ``M[3g + k, 3j + l] = −Σ_f Y_g[k, l, f] F_{g j f}`` for ``j`` in the fit ball of ``g``,
    with ``Y_g = Z_g G_g^{-1}`` (:func:`row_moments`, :func:`polynomial_fits`).
    """
    N = K.shape[0]
    nodes = np.asarray(nodes, np.int64)
    nb = basis_size(degree)
    rows = (3 * nodes[:, None] + np.arange(3)[None, :]).ravel()
    Rr = np.repeat(fits["R"], 3)
    Z = row_moments(K, K_loc, rows, np.repeat(nodes, 3), X, Rr, degree)   # (3n, 3, nb)
    Z = Z.reshape(nodes.size, 3, 3, nb)
    Y = np.einsum("gklf,gfe->gkle", Z, fits["Ginv"])                         # (n, 3, 3, nb)
    ptr, nbr, F = fits["ptr"], fits["nbr"], fits["F"]
    owner = np.repeat(np.arange(nodes.size), np.diff(ptr))
    vals = -np.einsum("pklf,pf->pkl", Y[owner], F)                           # (pairs, 3, 3)
    r = 3 * nodes[owner][:, None, None] + np.arange(3)[None, :, None]
    c = 3 * nbr[:, None, None] + np.arange(3)[None, None, :]
    r, c = np.broadcast_to(r, vals.shape).ravel(), np.broadcast_to(c, vals.shape).ravel()
    M = sp.csr_matrix((vals.ravel(), (r, c)), shape=(N, N))
    return M


def interface_rows(basis, model, interface) -> np.ndarray:
    """Scalar dofs whose rows the interface model ``"corrected"`` replaced (none otherwise).

    ``interface``: an :class:`nlfem.Interface` (or None);
    :func:`nlfem.interface.corrected.corrected_nodes` gives the rows.
    """
    if interface is None or getattr(interface, "variant", "plain") != "corrected":
        return np.zeros(0, np.int64)
    return np.asarray(corrected_nodes(basis.mesh, interface.geometry, model.horizon), np.int64)


def keep_rows(M, scalar_rows) -> sp.csr_matrix:
    """``M`` with only the rows of the scalar dofs ``scalar_rows`` (all three components) kept."""
    M = sp.csr_matrix(M)
    keep = np.zeros(M.shape[0] // 3, bool)
    keep[np.asarray(scalar_rows, np.int64)] = True
    return (sp.diags(np.repeat(keep, 3).astype(float)) @ M).tocsr()


def mirrored_elements(basis, delta: float, facets=None, elements=None):
    """The outer elements of the mirrored pass: the band elements, among ``elements`` if given.

    ``elements``: indices or a boolean mask of the outer elements the caller's rows need
    (the ``outer_elements`` of the splice coupling's :class:`nlfem.coupling.splice.CouplingPlan`);
    None: every band element (:func:`nlfem.surface.band.surface_band_elements`).
    """
    band = surface_band_elements(basis.mesh, delta, facets)
    if elements is None:
        return band
    el = np.asarray(elements)
    el = np.flatnonzero(el) if el.dtype == bool else el.astype(np.int64).ravel()
    return np.intersect1d(band, el)


def _replaced(basis, model, surface: Surface, interface, rows=None) -> tuple:
    """``(nodes, own)``: the rows the model replaces and the rows it may change."""
    nodes = surface_dofs(basis, model.horizon, surface.width, surface.facets)
    own = np.arange(basis.N // 3) if rows is None else np.unique(np.asarray(rows, np.int64))
    own = np.setdiff1d(own, interface_rows(basis, model, interface))
    return np.intersect1d(nodes, own), own


def corrected_weights(basis, model, surface: Surface | str = "corrected", *, interface=None,
                      quadrature=None):
    """The mirrored ray weights ``K_s`` is built with, for the one ray pass of
    :func:`nlfem.assemble` (None when ``weights="plain"`` or no row is replaced).  Every
    row takes them, the rows a corrected interface rebuilds too (as for
    :func:`nlfem.surface.symmetric.symmetric_weights`)."""
    if isinstance(surface, str):
        surface = Surface(surface)
    nodes, _ = _replaced(basis, model, surface, interface)
    if nodes.size == 0:
        return None
    return pair_weights(basis, model, quadrature, surface.weights or DEFAULT_WEIGHTS,
                        surface.facets)


def corrected_form(basis, model, surface: Surface | str = "corrected", *, K, quadrature=None,
                   options=None, interface=None, rows=None, K_local=None, elements=None,
                   parts: bool = False, weighted: bool = False):
    r"""The surface-corrected matrix ``K_c``: rows near the free boundary replaced.

    ``K_c[i] = K_s[i] − (K_s − K_loc)[i] P^{(g)}`` for ``i = 3g + k`` with ``g`` within
    ``surface.width`` (default ``2δ + h``) of the free boundary, ``K_s = K`` +
    :func:`nlfem.surface.weights.mirrored_matrix` (``K_s = K`` with ``weights="plain"``)
    (module docstring).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble` (P1 or P2 vector Lagrange elements).
    surface
        :class:`nlfem.Surface` (``variant="corrected"``; ``width``: rows within it are
        replaced, ``float("inf")`` for all; ``degree``: 1, 2 (default) or 3, lowered
        where the fit ball does not determine it; ``radius``: fit radius in units of δ
        (default 2); ``facets``: the free boundary facets (default all boundary facets);
        ``weights``: ``"full"`` (default), ``"shear"`` or ``"plain"``).
    K
        The assembled LPS matrix (plain, with an interface form added, or spliced).
    quadrature, options
        As passed by :func:`nlfem.assemble` (the quadrature of the mirrored pass; threads).
    interface
        The :class:`nlfem.Interface` of the assembly, if any: with variant ``"corrected"``
        its rows are kept as they are (module docstring, composition).
    rows
        Scalar dofs whose rows belong to the nonlocal model (``region=`` coupling: the
        spliced matrix's nonlocal rows); the other rows are kept as they are.
        Default: all.
    K_local
        The local stiffness with the same λ, μ, if already assembled.
    elements
        The outer elements whose mirrored weights are computed, if not all (indices or a
        mask; the band elements among them are treated): they must hold every outer
        point within δ of the supports of ``rows`` (the splice's outer elements do), so
        that those rows are exact.  Default: every band element.
    parts
        Also return ``{"nodes", "degrees", "radius"}`` (replaced scalar dofs, the degree
        of each fit, its radius).
    weighted
        ``K`` was assembled with :func:`corrected_weights` (one ray pass): it is ``K_s``.

    Returns
    -------
    scipy.sparse.csr_matrix
        ``K_c`` (non-symmetric; annihilates the rigid motions).
    """
    if isinstance(surface, str):
        surface = Surface(surface)
    delta = model.horizon
    degree = DEGREE if surface.degree is None else int(surface.degree)
    weights = surface.weights or DEFAULT_WEIGHTS
    nodes, own = _replaced(basis, model, surface, interface, rows)
    K = sp.csr_matrix(K)
    if nodes.size == 0:
        return (K.copy(), {"nodes": nodes, "degrees": nodes, "radius": np.zeros(0)}) if parts \
            else K.copy()
    if weights != "plain" and not weighted:
        els = None if elements is None else mirrored_elements(basis, delta, surface.facets,
                                                               elements)
        dK = mirrored_matrix(basis, model, quadrature, elements=els, weights=weights,
                             threads=getattr(options, "threads", None), facets=surface.facets)
        if own.size < basis.N // 3:
            dK = keep_rows(dK, own)
        K = (K + dK).tocsr()
    if K_local is None:
        K_local = local_stiffness(basis, model.lam, model.mu)
    X = np.ascontiguousarray(basis.doflocs[:, ::3])
    h = mesh_data(basis.mesh).h
    radius = (FIT_RADIUS if surface.radius is None else float(surface.radius)) * delta
    fits = polynomial_fits(X, nodes, radius, degree, grow=h)
    Kc = (K + correction(K, K_local, X, nodes, fits, degree)).tocsr()
    Kc.sum_duplicates()
    if parts:
        return Kc, {"nodes": nodes, "degrees": fits["deg"], "radius": fits["R"]}
    return Kc
