r"""Material-interface models of Alali & Gunzburger (paper §5) as extra weak forms.

The paper's interface model (eqs. interface_model, L*, L_Gamma) replaces the LPS
operator ``L`` by ``L* = L + 1_{Γ_δ} L_Γδ`` with (``ξ = y − x``, ``ζ = z − y``,
``m = |B_δ|``, ``c = λ − μ``, ``𝒢`` the nonlocal gradient, ``θ = tr 𝒢``)

.. math::
    L_{\Gamma_\delta} u = L_1 u + \tfrac14 L_d' u + L_2 u ,\qquad
    L_1 u(x) = -\frac{15}{m}\int_{B_\delta(x)} \mu(x)\frac{\xi\otimes\xi}{|\xi|^4}(u(y)-u(x))\,dy,

.. math::
    L_d' u(x) = \frac{3}{m}\int_{B_\delta(x)} \frac{\xi}{|\xi|^2}\,c(y)\,\theta_u(y)\,dy ,\qquad
    L_2 u(x) = \frac54\,\frac{3}{m}\Big[n(x)\cdot\int_{B_\delta(x)}\mu(y)\,
        \mathcal G_u(y)\frac{\xi}{|\xi|^2}\,dy\Big]\,n(x)

(eqs. L*decompose2, Ldel_d_3, L*decompose3), and imposes ``L* u = 0`` on the band
``Γ_δ = {x : dist(x, Γ) < δ}`` (eq. interface_model_sys_2).

Weak form
---------
``variant="alali-gunzburger"`` adds to the LPS matrix the **non-symmetric** form

.. math::
    a_\Gamma(u, v) = -\int_{\Gamma_w} (L_{\Gamma_\delta} u)(x)\cdot v(x)\,dx
        = a_1 + a_2 + a_3 ,

with band half-width ``w`` (``δ`` as published, or e.g. ``2δ``).  Every double
integral is rewritten by Fubini with the *outer* variable ``y`` (outer quadrature
points of the elements within ``w + δ`` of Γ) and the *inner* variable ``x`` on rays
from ``y`` clipped exactly to the band:

* ``a_1 = 15/m Σ_y W_y Σ_rays ω ∫ 1_{Γ_w}(x) μ(x) (v(x)·e)(e·(u(y) − u(x))) dr``;
* ``a_2 = ¼ ∫ c(y) θ_u(y) θ̃_v(y) dy``, ``θ̃_v(y) = 3/m ∫_{B_δ(y)} 1_{Γ_w}(x) v(x)·(x−y)/|x−y|² dx``;
* ``a_3 = 5/4 ∫ μ(y) 𝒢_u(y) : H_v(y) dy``,
  ``H_v(y) = 3/m ∫_{B_δ(y)} 1_{Γ_w}(x) (v(x)·n(x)) n(x) ⊗ (x−y)/|x−y|² dx``.

``θ_u`` and ``𝒢_u`` are the sparse maps of :mod:`nlfem.core.factors` (the same ray rule as
the core form), ``θ̃`` and ``H`` come from :func:`nlfem.interface.kernels.band_weights`,
so ``a_2`` and ``a_3`` are products of sparse factors (``Θ̃ᵀ diag(W c) D`` and
``Σ_s kron(T_sᵀ diag(W μ) G, E_s)``) and the band indicator is exact along every
ray (no ``O(h/δ)`` indicator error on outer points).  The balls are truncated by the
mesh boundary as in the core form, and ``θ``, ``𝒢`` use differences ``u(z) − u(y)``
(equal to eq. Ldel_d_3 where ``B_δ(y)`` is inside the mesh, which holds wherever a
test function of a free dof lives when the constraint layer is ``2δ`` wide).

Interface condition (discrete reading)
--------------------------------------
``L* u = b`` on ``Ω \ Γ_w`` and ``L* u = 0`` on ``Γ_w`` is read as
``a(u, v) + a_Γ(u, v) = ∫_{Ω \ Γ_w} b·v dx`` for every free test function ``v``
(:func:`interface_load`): the load is tested only outside the band.  The
discrete solution satisfies it to the solver residual (checked in the tests).
"""
from __future__ import annotations

from numbers import Real

import numpy as np
import scipy.sparse as sp

from . import kernels as _interface_kernels
from ..core import kernels as _kernels
from ..core.assembly import check_walks, reach
from ..core.dofs import element_degree, scalar_dofs
from ..core.mesh import mesh_data, outer_elements
from ..core.quadrature import Quadrature, outer_points
from ..core.registry import InterfaceVariant, register
from ..core.model import (LPS, ball_volume, coefficient_at_points, coefficient_at_vertices,
                    coefficient_per_element)
from ..core.quadrature import direction_rule, gauss_legendre_01
from ..core.threads import default_threads

__all__ = ["VARIANTS", "interface_matrix", "interface_load", "check_interface",
           "resolve_halfwidth", "band_elements", "band_dofs", "side_materials",
           "outer_basis_matrix"]

#: variants :func:`nlfem.assemble` accepts (``"interface"`` is an alias of ``"alali-gunzburger"``)
VARIANTS = ("plain", "alali-gunzburger", "interface")
_ALIASES = {"interface": "alali-gunzburger"}

# symmetric 3×3 basis for the components (00, 11, 22, 01, 02, 12)
_E = np.zeros((6, 3, 3))
for _s, (_i, _j) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
    _E[_s, _i, _j] = 1.0
    _E[_s, _j, _i] = 1.0


def _canonical(variant: str) -> str:
    v = _ALIASES.get(variant, variant)
    if v not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; allowed: {', '.join(VARIANTS)} "
                         "(the paper's natural condition L u = 0 on Γ has no weak-form "
                         "reading, see docs/interfaces.md)")
    return v


def resolve_halfwidth(halfwidth, delta: float) -> float:
    """Band half-width ``w``: ``None``/``"delta"`` → δ (as published), ``"2delta"`` → 2δ, or a number."""
    if halfwidth is None or halfwidth == "delta":
        return float(delta)
    if halfwidth == "2delta":
        return 2.0 * float(delta)
    if isinstance(halfwidth, bool) or not isinstance(halfwidth, Real):
        raise ValueError(f"band_halfwidth must be None, 'delta', '2delta' or a positive number, "
                         f"got {halfwidth!r}")
    w = float(halfwidth)
    if not (np.isfinite(w) and w > 0):
        raise ValueError(f"band half-width must be > 0, got {halfwidth!r}")
    return w


def _vertex_geometry(mesh, interface):
    d = np.asarray(interface.signed_distance(mesh.p), dtype=float)
    n = np.asarray(interface.normal_at(mesh.p), dtype=float)
    if d.shape != (mesh.p.shape[1],) or n.shape != mesh.p.shape:
        raise ValueError("interface.signed_distance / normal_at returned wrong shapes")
    if np.any(np.isnan(d)) or not np.all(np.isfinite(n)):       # ±inf: beyond a cutoff
        raise ValueError("the interface geometry is not finite at some mesh vertices")
    return d, n


def check_interface(mesh, interface, delta: float | None = None, halfwidth: float | None = None,
                    conforming: bool = True):
    """Validate an interface against a mesh; returns signed distances and normals at the vertices.

    Raises ``ValueError`` when Γ misses the mesh (all vertices on one side), when
    the mesh does not conform to Γ (``conforming``: an element has vertices strictly
    on both sides, so its material would be ambiguous), or when the band ``Γ_w``
    covers the whole body.
    """
    if not (hasattr(interface, "signed_distance") and hasattr(interface, "normal_at")):
        raise ValueError("interface must be an nlfem.Plane, LevelSet, Sphere or FacetInterface, "
                         f"got {type(interface).__name__}")
    md = mesh_data(mesh)
    d, n = _vertex_geometry(mesh, interface)
    tol = 1e-8 * md.h
    if not (np.any(d < -tol) and np.any(d > tol)):
        raise ValueError("the interface misses the mesh: all mesh vertices lie on one side of "
                         f"Γ (signed distances in [{d.min():.4g}, {d.max():.4g}])")
    if conforming:
        dt = d[mesh.t]
        cut = (dt.min(axis=0) < -tol) & (dt.max(axis=0) > tol)
        if np.any(cut):
            raise ValueError(f"the mesh does not conform to the interface: {int(cut.sum())} "
                             "elements are cut by Γ (their material would be ambiguous); use a "
                             "mesh whose facets contain Γ (e.g. nlfem.app.meshes.box_interface)")
    if halfwidth is not None:
        if np.all(np.abs(d) < halfwidth):
            raise ValueError(f"the band Γ_w (half-width {halfwidth:g}) is wider than the body: "
                             "every mesh vertex is inside it")
    return d, n


def band_elements(mesh, interface, halfwidth: float) -> np.ndarray:
    """Elements meeting ``Γ_w``: the P1 interpolant of the signed distance has ``|d| < w`` somewhere.

    The package's one definition of the band's elements (on a conforming mesh: an
    element with a vertex closer than ``w`` to Γ; :func:`nlfem.app.meshes.interface_band`
    gives the same set from material ids).
    """
    d, _ = _vertex_geometry(mesh, interface)
    dt = d[mesh.t]
    lo, hi = dt.min(axis=0), dt.max(axis=0)
    return np.flatnonzero((hi > -halfwidth) & (lo < halfwidth))


def band_dofs(basis, interface, halfwidth: float) -> np.ndarray:
    """Vector dofs of the elements meeting ``Γ_w`` (the rows where the interface condition acts)."""
    els = band_elements(basis.mesh, interface, halfwidth)
    return np.unique(basis.element_dofs[:, els].ravel())


def side_materials(mesh, interface, plus, minus):
    """Per-element ``(λ, μ)`` arrays: ``plus = (λ₊, μ₊)`` where the element is on the + side.

    The side of an element is the sign of the signed distance at its centroid; the
    mesh must conform to Γ (see :func:`check_interface`).
    """
    check_interface(mesh, interface)
    c = mesh.p[:, mesh.t].mean(axis=1)
    s = interface.side(c)
    lam = np.where(s, float(plus[0]), float(minus[0]))
    mu = np.where(s, float(plus[1]), float(minus[1]))
    return lam, mu


def _basis_values(lamq: np.ndarray, deg: int) -> np.ndarray:
    """Scalar basis values at reference barycentrics ``lamq`` (nq, 4) → (nq, nloc)."""
    if deg == 1:
        return lamq.copy()
    L = lamq
    cols = [L[:, i] * (2 * L[:, i] - 1) for i in range(4)]
    cols += [4 * L[:, a] * L[:, b] for a, b in zip(_kernels.EDGE_A, _kernels.EDGE_B)]
    return np.stack(cols, axis=1)


def outer_basis_matrix(basis, els, lamq, deg):
    """``Φ`` with ``Φ[k nq + q, g] = φ_g(x_{k,q})`` for the outer points of ``els`` (scalar dofs)."""
    edofs = scalar_dofs(basis)
    phi = _basis_values(lamq, deg)                       # (nq, nloc)
    nq, nloc = phi.shape
    rows = np.repeat(np.arange(els.size * nq), nloc)
    cols = np.repeat(edofs[els][:, None, :], nq, axis=1).ravel()
    vals = np.tile(phi.ravel(), els.size)
    return sp.csr_matrix((vals, (rows, cols)), shape=(els.size * nq, basis.N // 3))


def _at_points(spec, mesh, X, name):
    ne = mesh.t.shape[1]
    arr = coefficient_per_element(spec, ne, name)
    if arr is not None:
        return np.repeat(arr[:, None], X.shape[1], axis=1)
    return coefficient_at_points(spec, np.transpose(X, (2, 0, 1)), name)


def interface_matrix(basis, model: LPS, interface, variant: str = "alali-gunzburger",
                     halfwidth=None, quadrature: Quadrature | None = None, chunk: int = 1500,
                     parts: bool = False, elements=None):
    r"""The interface form ``a_Γ(u, v) = −∫_{Γ_w} L_Γδ u · v dx`` as a sparse matrix.

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble`.
    interface
        :class:`nlfem.Plane`, :class:`nlfem.interface.geometry.LevelSet`, :class:`nlfem.interface.geometry.Sphere`
        or :class:`nlfem.interface.geometry.FacetInterface`; the mesh must conform to it.
    variant
        ``"alali-gunzburger"`` (alias ``"interface"``): eq. L_Gamma as published;
        ``"plain"``: the zero matrix.
    halfwidth
        Band half-width ``w`` (:func:`resolve_halfwidth`; default δ).
    quadrature
        The core :class:`nlfem.core.quadrature.Quadrature` (outer order, directions, radial points).
    chunk
        Outer elements per batch (bounds the memory of the factors).
    parts
        Also return the three pieces ``{"L1": K1, "Ld": K2, "L2": K3}``.
    elements
        Indices (or a boolean mask) of the outer elements ``y`` whose contributions are
        assembled (default: all; only those within ``w + δ`` of Γ contribute).  Every
        term is a sum over the outer points ``y``, so the matrices of a partition of the
        elements sum to the full form (what :mod:`nlfem.distributed` uses: each rank
        passes its own elements).

    Returns
    -------
    scipy.sparse.csr_matrix
        **Non-symmetric**; ``v @ K @ u == a_Γ(u, v)``, in scikit-fem's dof numbering.

    Notes
    -----
    The normal ``n(x)`` and the signed distance inside each element are the P1
    interpolants of their vertex values (exact for planes; ``O(h²)`` for curved Γ);
    along every ray segment the band ``|d| < w`` is then an exact sub-interval.
    """
    variant = _canonical(variant)
    N = basis.N
    if variant == "plain":
        return sp.csr_matrix((N, N))
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    if interface is None:
        raise ValueError(f"variant {variant!r} needs an interface (nlfem.Plane, ...)")
    quad = quadrature or Quadrature()
    mesh = basis.mesh
    md = mesh_data(mesh)
    deg = element_degree(basis)
    delta = model.horizon
    w = resolve_halfwidth(halfwidth, delta)
    d, nrm = check_interface(mesh, interface, delta, w)
    dv = np.ascontiguousarray(d[mesh.t].T)                              # (ne, 4)
    nv = np.ascontiguousarray(np.transpose(nrm[:, mesh.t], (2, 1, 0)))  # (ne, 4, 3)
    order, qdirs, ng = quad.resolved(deg)
    X, Wq, lamq = outer_points(mesh, order)
    nq = lamq.shape[0]
    muv = np.ascontiguousarray(coefficient_at_vertices(model.mu, mesh, "mu"))
    muq = _at_points(model.mu, mesh, X, "mu")
    cq = _at_points(model.lam, mesh, X, "lam") - muq
    # outer elements: those within w + δ of Γ (P1 distance, conservative by the element size)
    dt = d[mesh.t]
    ext = np.sqrt(((mesh.p[:, mesh.t] - mesh.p[:, mesh.t].mean(axis=1, keepdims=True)) ** 2)
                  .sum(axis=0)).max(axis=0)
    reachd = w + delta
    els_all = np.flatnonzero((dt.max(axis=0) > -reachd - ext) & (dt.min(axis=0) < reachd + ext))
    if elements is not None:
        els_all = np.intersect1d(els_all, outer_elements(mesh, elements))
    edofs = scalar_dofs(basis)
    ns = N // 3
    dirs, dw = direction_rule(qdirs)
    dirs, dw = np.ascontiguousarray(dirs), np.ascontiguousarray(dw)
    gx, gw = gauss_legendre_01(ng)
    m = ball_volume(delta)
    cdil = 3.0 / m
    npair = edofs.shape[1] * (edofs.shape[1] + 1) // 2
    YY = np.zeros((mesh.t.shape[1], npair, 6))
    loc_of = -np.ones(ns, np.int64)
    constant_n = bool(getattr(interface, "constant_normal", False))
    K2 = sp.csr_matrix((N, N))
    S1 = [sp.csr_matrix((ns, ns)) for _ in range(6)]
    S3 = [sp.csr_matrix((ns, ns)) for _ in range(1 if constant_n else 6)]
    for c0 in range(0, els_all.size, chunk):
        els = np.ascontiguousarray(els_all[c0:c0 + chunk]).astype(np.int64)
        gptr = np.arange(els.size + 1, dtype=np.int64)
        lptr, lsets, maxseg = reach(md, edofs, X, dirs, delta, ns, gptr, els, default_threads())
        sizes = np.repeat(np.diff(lptr), nq)
        optr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        E = int(optr[-1])
        ocol = np.empty(E, np.int64)
        oval = np.empty(3 * E)
        check_walks(*_kernels.gradient_weights(els, md.A, md.nbr, edofs, deg, lamq, X, dirs, dw,
                                               gx, gw, delta, cdil, lptr, lsets, optr, ocol, oval,
                                               loc_of, maxseg))
        oTW = np.empty(6 * E)
        oTH = np.empty(3 * E)
        oTN = np.empty(18 * E)
        ocol2 = np.empty(E, np.int64)
        check_walks(*_interface_kernels.band_weights(els, md.A, md.nbr, edofs, deg, lamq, X, Wq,
                                                 dirs, dw, gx, gw, delta, w, dv, nv, muv, lptr,
                                                 lsets, optr, ocol2, oTW, oTH, oTN, YY, loc_of,
                                                 maxseg))
        M = els.size * nq
        rows = np.repeat(np.arange(M), sizes)
        Wp = Wq[els].ravel()

        def smat(vals):
            A_ = sp.csr_matrix((vals, (rows, ocol)), shape=(M, ns))
            A_.eliminate_zeros()
            return A_

        Gw = [smat(oval[j::3]) for j in range(3)]
        TH = [smat(cdil * oTH[j::3]) for j in range(3)]
        # a_2 = ¼ Θ̃ᵀ diag(W c) D, with D[p, 3g+j] = Gw_j[p, g] and Θ̃ likewise
        D = _interleave(Gw, ns)
        Tt = _interleave(TH, ns)
        K2 = K2 + 0.25 * (Tt.T @ sp.diags(Wp * cq[els].ravel()) @ D)
        # a_1 cross term: S1_s = TW_sᵀ diag(W) Φ
        Phi = outer_basis_matrix(basis, els, lamq, deg)
        WPhi = sp.diags(Wp) @ Phi
        for s in range(6):
            S1[s] = S1[s] + smat(oTW[s::6]).T @ WPhi
        # a_3: S3_s = Σ_j TN_{s,j}ᵀ diag(W μ) Gw_j (plane: TN_{s,j} = N_s TH_j)
        Wm = sp.diags(Wp * muq[els].ravel())
        WG = [Wm @ G for G in Gw]
        if constant_n:
            S3[0] = S3[0] + sum(TH[j].T @ WG[j] for j in range(3))
        else:
            for s in range(6):
                S3[s] = S3[s] + sum(smat(cdil * oTN[3 * s + j::18]).T @ WG[j] for j in range(3))
    c15 = 15.0 / m
    K1 = c15 * (sum(sp.kron(S1[s], _E[s], format="csr") for s in range(6)) - _pair_matrix(YY, edofs, N))
    if constant_n:
        n0 = np.asarray(interface.n, dtype=float)
        K3 = 1.25 * sp.kron(S3[0], np.outer(n0, n0), format="csr")
    else:
        K3 = 1.25 * sum(sp.kron(S3[s], _E[s], format="csr") for s in range(6))
    K = (K1 + K2 + K3).tocsr()
    K.eliminate_zeros()
    if parts:
        return K, {"L1": K1.tocsr(), "Ld": K2.tocsr(), "L2": K3.tocsr()}
    return K


def _interleave(mats, ns):
    """``[A_0, A_1, A_2]`` (each M × ns) → ``B`` (M × 3ns) with ``B[p, 3g + j] = A_j[p, g]``."""
    coo = [A.tocoo() for A in mats]
    rows = np.concatenate([c.row for c in coo])
    cols = np.concatenate([3 * c.col + j for j, c in enumerate(coo)])
    vals = np.concatenate([c.data for c in coo])
    return sp.csr_matrix((vals, (rows, cols)), shape=(mats[0].shape[0], 3 * ns))


def _pair_matrix(YY, edofs, N):
    """Assemble the symmetric per-element pair sums ``YY[T, (a ≤ b), s]`` into an N × N matrix."""
    ne, nloc = edofs.shape
    ia, ib = np.triu_indices(nloc)
    blk = np.einsum("tks,sij->tkij", YY, _E)                      # (ne, npair, 3, 3)
    keep = np.abs(YY).sum(axis=(1, 2)) > 0
    blk, ed = blk[keep], edofs[keep]
    ga, gb = ed[:, ia], ed[:, ib]                                  # (ne', npair)
    ii, jj = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    r = (3 * ga[..., None, None] + ii).ravel()
    c = (3 * gb[..., None, None] + jj).ravel()
    v = blk.ravel()
    off = (ia != ib)
    blk_o = blk[:, off]
    r2 = (3 * gb[:, off][..., None, None] + jj).ravel()
    c2 = (3 * ga[:, off][..., None, None] + ii).ravel()
    return sp.csr_matrix((np.concatenate([v, blk_o.ravel()]),
                          (np.concatenate([r, r2]), np.concatenate([c, c2]))), shape=(N, N))


def interface_load(basis, b, interface=None, halfwidth=None, delta: float | None = None,
                   variant: str = "alali-gunzburger", intorder: int = 4) -> np.ndarray:
    r"""Load vector of the interface model: ``F_i = ∫_{Ω \ Γ_w} b·φ_i dx`` (eq. interface_model_sys).

    The equation in ``Γ_w`` is ``L* u = 0`` (the load is not tested there).  For
    ``variant="plain"`` (or no interface) this is the ordinary body force
    ``∫ b·φ_i``.  The indicator is evaluated at the points of an ``intorder`` rule
    (exact when the band boundary ``|d| = w`` runs along element faces, as on
    grid-aligned meshes; otherwise an ``O(h)`` error on the cut elements).
    ``variant="corrected"`` (:mod:`nlfem.interface.corrected`) tests the load on
    every row, like ``"plain"``.
    """
    from skfem import Basis, LinearForm
    from skfem.helpers import dot

    variant = "plain" if variant == "corrected" else _canonical(variant)
    qb = Basis(basis.mesh, basis.elem, intorder=intorder)
    if variant == "plain" or interface is None:
        def fb(x):
            return np.asarray(b(x))
    else:
        if delta is None:
            raise ValueError("interface_load needs the horizon delta for the band Γ_w")
        w = resolve_halfwidth(halfwidth, delta)

        def fb(x):
            out = np.asarray(b(x), dtype=float)
            return np.where(interface.in_band(x, w)[None], 0.0, out)

    @LinearForm
    def load(v, wf):
        return dot(fb(wf.x), v)

    return load.assemble(qb)


# the plain model adds nothing; the Alali–Gunzburger form is a sum over outer elements
register(InterfaceVariant("plain", on_ranks="elements"))
for _name in VARIANTS[1:]:
    register(InterfaceVariant(_name, interface_matrix, on_ranks="elements"))
# variant="corrected" registers itself (nlfem.interface.corrected, imported by nlfem)
