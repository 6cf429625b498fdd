r"""Splice coupling of the nonlocal (LPS) and the local (Navier) model.

With ``N`` the nonlocal rows (scalar dofs of the region's elements, all three
components) and ``P_N`` the diagonal selection of those rows, the coupled matrix is

.. math::
    K = P_N\,K_{\mathrm{nl}} + (I - P_N)\,K_{\mathrm{loc}},\qquad
    (K_{\mathrm{loc}})_{ij} = \int_\Omega \lambda\,\operatorname{tr}\varepsilon(\varphi_j)
        \operatorname{tr}\varepsilon(\varphi_i) + 2\mu\,\varepsilon(\varphi_j):\varepsilon(\varphi_i)\,dx

(the splice method, Jiang & Glusa 2024): every row is the equation of one model
tested with one basis function, and the nonlocal rows reach across the coupling
surface into the local dofs, which act as their volume constraint.  Both models
are consistent for the fields they reproduce exactly, so the coupled system is
too (no ghost forces): for a homogeneous medium, ``K I u = F`` row by row for
affine ``u`` (and for cubic ``u`` wherever each model is nodally exact).  ``K``
is **not symmetric**.

Only the nonlocal work the rows ``N`` need is done: row ``g`` of the LPS form gets
contributions from the outer points ``x`` with ``φ_g(x) ≠ 0`` (x–x and x–y shear
terms) and from those whose ball ``B_δ(x)`` meets ``supp φ_g`` (y–y terms, the
dilatation), so assembling with the outer points of the elements within ``δ`` of
``⋃_{g∈N} supp φ_g`` gives rows ``N`` exactly (:func:`outer_elements_for`).

With an interface variant (``variant="alali-gunzburger"``, ``interface=Γ``) the
interface form ``a_Γ`` of :func:`nlfem.interface.forms.interface_matrix` is
assembled once and its rows ``N`` are added; the band ``Γ_w`` must lie inside the
region (its rows are interface equations), which is checked.

With a surface model (``surface="corrected"`` or ``"symmetric"``, :mod:`nlfem.surface`)
the registered surface form is applied last, to the spliced matrix, on the rows ``N``
only (``rows=``), with the local stiffness already built (``K_local=``) and the outer
elements of the plan (``elements=``): rows ``N`` are those of the fully nonlocal matrix
with the same surface (and interface) model, the other rows stay local (the local form
has no surface effect to correct).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..core.assembly import add_models, lps_matrix
from ..core.dofs import element_degree, scalar_dofs
from ..core.mesh import element_radius, outer_elements_for
from ..core.options import Interface, Options, Surface, as_options, as_surface
from ..core.quadrature import Quadrature, outer_points
from ..core.registry import check_region, interface_system, interface_variant, refuse, \
    surface_model, surface_weights
from ..fe import local_stiffness
from ..interface.forms import band_dofs, resolve_halfwidth
from .regions import unwrap, element_mask, nonlocal_dofs

__all__ = ["CouplingPlan", "plan", "outer_elements_for", "splice_matrix", "check_constraints",
           "surface_keywords", "row_mask", "splice", "splice_surface"]


@dataclass(frozen=True)
class CouplingPlan:
    """What a region needs on a mesh.

    Attributes
    ----------
    region_elements
        Boolean mask of the nonlocal elements ``Ω_n``.
    nonlocal_rows
        Sorted scalar dofs whose rows come from the nonlocal form.
    outer_elements
        Sorted elements whose outer points are assembled (within ``δ`` of the rows' supports).
    share, outer_share
        Fraction of the elements in ``Ω_n`` and of the elements assembled nonlocally;
        ``outer_share`` is the predicted nonlocal assembly cost relative to the fully
        nonlocal model (the cost is proportional to the outer points assembled).
    """

    region_elements: np.ndarray
    nonlocal_rows: np.ndarray
    outer_elements: np.ndarray
    share: float
    outer_share: float


def plan(basis, model, region, quadrature: Quadrature | None = None) -> CouplingPlan:
    """Resolve ``region`` on ``basis``: nonlocal elements, rows and the outer elements to assemble."""
    mesh = basis.mesh
    deg = element_degree(basis)
    quad = quadrature or Quadrature()
    order = quad.resolved(deg)[0]
    mask = element_mask(mesh, region)
    edofs = scalar_dofs(basis)
    rows = nonlocal_dofs(edofs, mask)
    is_row = np.zeros(basis.N // 3, dtype=bool)
    is_row[rows] = True
    support = is_row[edofs].any(axis=1)
    X, _, _ = outer_points(mesh, order)
    outer = outer_elements_for(mesh, support, model.horizon, X)
    ne = mesh.t.shape[1]
    return CouplingPlan(region_elements=mask, nonlocal_rows=rows, outer_elements=outer,
                        share=float(mask.sum() / ne), outer_share=float(outer.size / ne))


def row_mask(basis, rows: np.ndarray) -> np.ndarray:
    """Vector-dof mask (length ``basis.N``) of the scalar dofs ``rows`` (all 3 components)."""
    m = np.zeros(basis.N, dtype=bool)
    for k in range(3):
        m[3 * rows + k] = True
    return m


def _constraint_sides(mesh, facets: np.ndarray, full: np.ndarray) -> np.ndarray:
    """Mask of the boundary ``facets`` with ``full`` set that are sides of a constraint.

    A fully constrained boundary facet ``F`` is a side when a boundary facet ``G`` that
    is not fully constrained (``~full``) lies on the same smooth piece of the surface
    (outward unit normals ``n_F · n_G ≥ cos 30°``) with ``|c_F − c_G| ≤ 2ρ_e + 2ρ_f``
    (centroids ``c``; ``ρ_e``, ``ρ_f`` the largest centroid-to-vertex distances of the
    elements and of ``facets``): the constraint ends along the surface within one
    element of ``F`` (see :func:`check_constraints`).
    """
    from scipy.spatial import cKDTree

    side = np.zeros(facets.size, dtype=bool)
    if full.all() or not full.any():
        return side
    tri = mesh.p[:, mesh.facets[:, facets]]                         # (3, 3 verts, nf)
    a = tri[:, 0].T
    n = np.cross(tri[:, 1].T - a, tri[:, 2].T - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    el = mesh.f2t[0, facets]                                        # the element behind
    inward = mesh.p[:, mesh.t[:, el]].mean(axis=1).T - a            # towards its centroid
    n[(n * inward).sum(axis=1) > 0] *= -1                           # outward
    cent = tri.mean(axis=1).T
    rho_f = float(np.sqrt(((tri - tri.mean(axis=1, keepdims=True)) ** 2).sum(axis=0)).max())
    reach = 2 * float(element_radius(mesh).max()) + 2 * rho_f
    F, G = np.flatnonzero(full), np.flatnonzero(~full)
    near = cKDTree(cent[F]).query_ball_tree(cKDTree(cent[G]), reach)
    cos30 = np.sqrt(3) / 2
    for i, cand in zip(F, near):
        if cand and (n[G[cand]] @ n[i] >= cos30).any():
            side[i] = True
    return side


def check_constraints(basis, model, rows: np.ndarray, constrained, X=None) -> None:
    """Raise when a free nonlocal row needs ``u`` beyond a prescribed boundary.

    A nonlocal row that is free (a component not prescribed) evaluates ``u`` on the
    balls ``B_δ(x)`` of the outer points ``x`` of its support; if such a ball reaches
    through a prescribed facet (``x`` lies in front of the facet, closer than δ to its
    plane), the data there are only a surface condition and ``u`` beyond it is
    undefined: a nonlocal row needs a *volume* constraint of width δ.  Balls that
    leave the mesh through a free surface are the free-surface truncation of the
    nonlocal model and allowed.

    The prescribed boundary is the set of boundary facets ``F`` all of whose vertex
    dofs are in ``constrained``, less the *sides* of the constraint: ``F`` is a side
    when a boundary facet ``G`` with a free vertex dof lies on the same smooth piece of
    the surface (outward normals ``n_F · n_G ≥ cos 30°``) within one element size of
    it (centroid distance ``|c_F − c_G| ≤ 2ρ_e + 2ρ_f``, ``ρ_e``, ``ρ_f`` the largest
    centroid-to-vertex distances of the elements and of the boundary facets).  That is
    where a constraint ends along the surface: a volume-constraint layer on ``xmin``
    (:func:`nlfem.loads.layer_dofs_on`) constrains every facet of the side faces
    ``ymin``, ``zmin``, ... up to one element past its width ``w``, and the free rows
    just beyond the layer lie in front of those facets; their balls leave the body
    through the side face, a free surface.  The face the layer was laid on stays
    prescribed (the free surface it meets has other normals), so a layer thinner
    than δ there is refused; elsewhere in the side faces a free ball cannot reach
    (its outer points lie at least ``w`` from ``xmin``).
    ``X``: outer points ``(nelems, nq, 3)`` (default: the degree-2 rule).
    """
    from scipy.spatial import cKDTree

    mesh = basis.mesh
    D = np.asarray(constrained, dtype=np.int64).ravel()
    if D.size and (D.min() < 0 or D.max() >= basis.N):
        raise ValueError(f"region constrained dofs must lie in [0, {basis.N}), got "
                         f"{D.min()}..{D.max()}")
    fixed = np.zeros(basis.N, dtype=bool)
    fixed[D] = True
    free_rows = rows[~fixed[3 * rows[:, None] + np.arange(3)].all(axis=1)]
    if free_rows.size == 0:
        return
    bf = mesh.boundary_facets()
    fv = mesh.facets[:, bf]                                         # (3, nbf)
    nd = basis.nodal_dofs                                           # (3, nverts)
    full = fixed[nd[:, fv]].all(axis=(0, 1))                        # every vertex dof fixed
    if not full.any():
        return
    dir_f = bf[full & ~_constraint_sides(mesh, bf, full)]
    if dir_f.size == 0:
        return
    edofs = scalar_dofs(basis)
    is_free_row = np.zeros(basis.N // 3, dtype=bool)
    is_free_row[free_rows] = True
    if X is None:
        X = outer_points(mesh, 2)[0]
    delta = model.horizon
    tri = mesh.p[:, mesh.facets[:, dir_f]]                         # (3, 3 verts, nf)
    a, b, c = tri[:, 0].T, tri[:, 1].T, tri[:, 2].T
    nrm = np.cross(b - a, c - a)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    cent = tri.mean(axis=1).T
    rad = float(np.sqrt(((tri - tri.mean(axis=1, keepdims=True)) ** 2).sum(axis=0)).max())
    tree = cKDTree(cent)
    els = np.flatnonzero(is_free_row[edofs].any(axis=1))
    pts = X[els].reshape(-1, 3)
    owner = np.repeat(els, X.shape[1])
    bad_el = np.zeros(mesh.t.shape[1], dtype=bool)
    for k, cand in enumerate(tree.query_ball_point(pts, delta + rad)):
        if not cand or bad_el[owner[k]]:
            continue
        f = np.asarray(cand)
        q = pts[k]
        dist = np.abs(((q - a[f]) * nrm[f]).sum(axis=1))
        proj = q - ((q - a[f]) * nrm[f]).sum(axis=1)[:, None] * nrm[f]
        v0, v1, v2 = b[f] - a[f], c[f] - a[f], proj - a[f]
        d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
        d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
        den = d00 * d11 - d01 * d01
        v = (d11 * d20 - d01 * d21) / den
        w = (d00 * d21 - d01 * d20) / den
        inside = (v >= -1e-9) & (w >= -1e-9) & (v + w <= 1 + 1e-9)
        if np.any(inside & (dist < delta * (1 - 1e-12))):
            bad_el[owner[k]] = True
    if bad_el.any():
        nbad = int(is_free_row[np.unique(edofs[bad_el])].sum())
        raise ValueError(f"region: {nbad} free nonlocal rows have horizons (delta={delta:g}) that "
                         "reach past the prescribed boundary, where u is undefined; widen the "
                         "constraint layer to at least delta there or keep the region delta away "
                         "from it")


def splice_matrix(basis, model, region, *, quadrature: Quadrature | None = None,
                  interface: Interface | None = None, surface: Surface | str | None = None,
                  options: Options | None = None, local=None) -> sp.csr_matrix:
    r"""The spliced local–nonlocal matrix ``P_N K_nl + (I − P_N) K_loc`` (handler of ``region=``).

    Called by :func:`nlfem.assemble` with ``region=R``.  ``K_nl`` is the LPS matrix of
    the outer elements of :func:`plan` only, formed on the rows ``N`` only
    (:func:`nlfem.core.assembly.lps_matrix` with ``rows=``: memory and dilatation work
    in proportion to the region's rows), with the interface variant's form added
    through the variant registry (:func:`nlfem.core.registry.interface_form`: every
    registered variant, ``"corrected"`` included); ``K_loc`` is
    :func:`nlfem.fe.local_stiffness` with the model's λ, μ, or ``local`` when the
    caller has assembled it already (e.g. for the local FE solution it compares with:
    nothing assembled twice).  A surface model (``surface``) is applied last, on the
    rows ``N`` only (:func:`splice_surface`): the local rows stay ``K_loc`` rows.

    Returns
    -------
    scipy.sparse.csr_matrix
        **Non-symmetric** (unless the region covers every row).  ``K r = 0`` for
        the rigid motions ``r`` (both forms annihilate them row by row, and so do the
        surface models).
    """
    quad = quadrature or Quadrature()
    surface = as_surface(surface)
    # what the models declare they cannot do in a region fails before any work
    check_region(None, None if interface is None else interface_variant(interface.variant),
                 None if surface is None else surface_model(surface.variant))
    pl = plan(basis, model, region, quad)
    _, constrained = unwrap(region)
    if constrained is not None:
        check_constraints(basis, model, pl.nonlocal_rows, constrained,
                          outer_points(basis.mesh, quad.resolved(element_degree(basis))[0])[0])
    rows = row_mask(basis, pl.nonlocal_rows)
    weights = surface_weights(basis, model, surface, interface, quad)   # set in the one pass
    K_nl = lps_matrix(basis, model, quad, pl.outer_elements, options, rows=pl.nonlocal_rows,
                      weights=weights)
    if interface is not None and interface.variant != "plain":
        if interface.geometry is None:
            raise ValueError(f"variant {interface.variant!r} needs an interface (nlfem.Plane, ...)")
        w = resolve_halfwidth(interface.band_halfwidth, model.horizon)
        band = band_dofs(basis, interface.geometry, w)
        outside = band[~rows[band]]
        if outside.size:
            raise ValueError(f"region must contain the interface band Γ_w (half-width {w:g}): "
                             f"{outside.size // 3 or 1} of its dofs are local rows; enlarge the "
                             "region (e.g. near(interface, r) with r > w + h)")
    if local is None:
        local = local_stiffness(basis, model.lam, model.mu)
    elif local.shape != (basis.N, basis.N):
        raise ValueError(f"local must be the {basis.N} x {basis.N} local stiffness of the basis, "
                         f"got shape {local.shape}")
    K = None
    if interface is not None and interface.variant != "plain":
        # a variant that builds K + form itself also takes the local rows: one matrix, built once
        K = interface_system(basis, model, interface, quad, K_nl, local, local_rows=~rows,
                             overwrite=True)
        if K is None:
            K_nl = add_models(basis, model, K_nl, quad, interface, K_local=local)
    if K is None:
        K = splice(K_nl, local, rows)
    if surface is not None:
        K = splice_surface(basis, model, surface, K, pl, local, quadrature=quad,
                           interface=interface, options=options, weighted=weights is not None)
    return K


def surface_keywords(surface: Surface, use: str = "combined with region=",
                     capability: str = "in_region") -> tuple:
    """The registered form of ``surface`` and which of ``K_local=``, ``elements=`` it takes
    (what its :class:`nlfem.core.registry.SurfaceModel` declares).

    For a caller that applies the form to some rows only (``region=``; the ranks of
    :mod:`nlfem.distributed` with ``capability="on_ranks"``): ValueError when the model
    takes no ``rows=`` (it would rebuild every row) or declares it cannot work there, the
    message naming the model and ending "``use``".
    """
    m = surface_model(surface.variant)
    if not m.takes_rows:
        raise ValueError(f"surface model {surface.variant!r} takes no rows= (the rows it "
                         f"rebuilds), so it cannot be {use}")
    refuse(m, capability, f"be {use}")
    return m.form, tuple(k for k, on in (("K_local", m.takes_local_stiffness),
                                         ("elements", m.takes_elements)) if on)


def splice_surface(basis, model, surface: Surface | str, K, pl: CouplingPlan, local, *,
                   quadrature: Quadrature | None = None, interface: Interface | None = None,
                   options: Options | None = None, weighted: bool = False) -> sp.csr_matrix:
    """The surface model ``surface`` applied to the spliced matrix ``K`` on the rows ``N`` only.

    Calls the registered form (:class:`nlfem.core.registry.SurfaceModel`) with
    ``rows=pl.nonlocal_rows`` (the other rows are kept: they are the local rows of the
    splice), and, where the form takes them, ``K_local=local`` (the local stiffness of
    the splice, not assembled again) and ``elements=pl.outer_elements`` (the outer
    elements the rows ``N`` need); ``interface`` is passed through as
    :func:`nlfem.core.assembly.add_models` does (rows the interface model replaced keep
    its row).  ValueError for a form that takes no ``rows=``; ``surface="none"``: ``K``.
    ``weighted``: the rows ``N`` of ``K`` were assembled with the model's ray weights
    (:func:`nlfem.core.registry.surface_weights`), passed on to the form.
    """
    surface = as_surface(surface)
    if surface is None:
        return sp.csr_matrix(K)
    form, optional = surface_keywords(surface)
    kw = {"rows": pl.nonlocal_rows}
    if "K_local" in optional:
        kw["K_local"] = local
    if "elements" in optional:
        kw["elements"] = pl.outer_elements
    if interface is not None:
        kw["interface"] = interface
    if weighted:
        kw["weighted"] = True
    return sp.csr_matrix(form(basis, model, surface, K=sp.csr_matrix(K),
                              quadrature=quadrature or Quadrature(),
                              options=as_options(options), **kw))


def splice(K_nl, K_loc, rows: np.ndarray) -> sp.csr_matrix:
    """``P K_nl + (I − P) K_loc`` with ``P = diag(rows)`` (``rows``: vector-dof mask).

    When ``K_nl`` stores nothing outside the rows (``lps_matrix(rows=)``), ``P K_nl`` is
    ``K_nl`` itself and is not copied (the nonlocal rows are most of the memory).
    """
    rows = np.asarray(rows, dtype=bool)
    if rows.all():
        return sp.csr_matrix(K_nl)
    K_nl = sp.csr_matrix(K_nl)
    stored_outside = np.diff(K_nl.indptr)[~rows].any()
    A = sp.diags(rows.astype(float)) @ K_nl if stored_outside else K_nl
    K = (A + sp.diags((~rows).astype(float)) @ sp.csr_matrix(K_loc)).tocsr()
    K.eliminate_zeros()
    return K
