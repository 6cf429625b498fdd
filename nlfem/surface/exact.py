r"""The exact symmetric surface model: ``assemble(basis, model, surface="exact")``.

Symmetric, positive semi-definite with exactly the rigid motions in its kernel, *and*
exact for affine fields row by row (the free-surface patch test), in one ray pass.

The construction (docs/surfaces.md, "surface='exact'").  Split the mirrored LPS matrix
``K_s = Σ_T K_T`` by outer elements ``T``.  With ``U`` the six affine strain modes,
``B_T = Uᵀ K_T`` (6 rows: the stress moments of T's outer points) and ``C_T = Uᵀ K_T U``:

.. math::
    K_T = \underbrace{K_T - B_T^\top C_T^{-1} B_T}_{\succeq 0,\ \text{kills affine}}
          + B_T^\top C_T^{-1} B_T ,

the energy of the fluctuation off T's best affine fit plus the energy of the fit.  The
model keeps the first and corrects the moments of the second,
``B̃_T = B_T + H_T``:

.. math::
    a_h = K_s + \sum_T \big(\tilde B_T^\top C_T^{-1} \tilde B_T - B_T^\top C_T^{-1} B_T\big),

with ``H_T`` zero on every affine field (so ``B̃_T U = C_T``) and
``Σ_T H_Tᵀ = R = (K_loc − K_s) U`` (the symmetric model's patch-test defect).  Then
``a_h U = K_s U + Σ_T H_Tᵀ = K_loc U``: every row of every affine field is the local
row, i.e. the traction load.  ``a_h`` is a sum of positive semi-definite terms (for
``λ ≥ μ``), its kernel the rigid motions.  The compatibility ``Uᵀ R = 0`` is the
energy exactness of the mirrored weights (``Uᵀ K_s U = Uᵀ K_loc U``).

``H_T`` is the least-squares (in ``Σ_T ‖H_T‖²/|T|``) solution, supported on the patch
``J'_T`` (T and its face neighbours): ``H_T = |T| Λ_{J'} P⊥_T`` with ``P⊥_T`` the
projection off the affine functions on the patch and ``Λ`` the solution of the sparse
scalar system ``L Λ = R``, ``L = Σ_T |T| P⊥_T`` (18 right-hand sides).  The cells T are
the outer elements within ``width`` (default ``2δ + h``) of the free boundary: the rows
of ``R`` lie there (on jittered meshes plain LPS rows farther in carry a small quadrature
defect, which ``width=inf`` removes as well).  The moments ``B_T`` come out of the same
ray pass that assembles ``K_s`` (:class:`nlfem.core.rayweights.PairWeights` ``moments=``).
"""
from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from ..core.assembly import assemble, lps_matrix
from ..core.dofs import scalar_dofs
from ..core.mesh import barycentric_maps, element_volumes, face_neighbours, mesh_data
from ..core.options import Surface
from ..core.quadrature import quadrature_of
from ..core.rayweights import PairWeights
from ..core.threads import default_threads, run_partitioned
from ..fe import local_stiffness
from ..interface.forms import check_interface
from . import _exact_kernels as _k
from .band import surface_distance
from .weights import pair_weights

__all__ = ["exact_form", "exact_weights", "strain_modes", "affine_loads", "glued_matrix"]

#: the largest defect (relative) left on rows no cell reaches before the default band widens
DEFECT_TOL = 1e-12
#: the strain modes' order (the kernels'): 00, 11, 22, 01, 02, 12, ``A_01 = (E_01 + E_10)/2``
MODES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _resolve(surface) -> Surface:
    if isinstance(surface, str):
        surface = Surface(surface)
    for name in ("degree", "radius"):
        if getattr(surface, name) is not None:
            raise ValueError(f"surface 'exact' has no {name} (it fits nothing)")
    if surface.weights not in (None, "full"):
        raise ValueError("surface 'exact' is built on the mirrored weights on both forms "
                         f"(weights='full'); got weights={surface.weights!r}")
    return surface


def strain_modes(basis) -> np.ndarray:
    """``(N, 6)``: the affine strain modes ``u = A_m x`` at the dofs (order :data:`MODES`)."""
    xs = basis.doflocs[:, ::3].T
    U = np.zeros((basis.N, 6))
    for m, (i, j) in enumerate(MODES):
        if i == j:
            U[3 * np.arange(len(xs)) + i, m] = xs[:, i]
        else:
            U[3 * np.arange(len(xs)) + i, m] = 0.5 * xs[:, j]
            U[3 * np.arange(len(xs)) + j, m] = 0.5 * xs[:, i]
    return U


def _band(basis, model, surface: Surface) -> np.ndarray | None:
    """The outer elements with a vertex within ``width`` of the free boundary (default
    ``2δ + h``, ``h`` the longest edge); None for ``width=inf`` (all)."""
    w = 2.0 * model.horizon + mesh_data(basis.mesh).h if surface.width is None \
        else float(surface.width)
    if not np.isfinite(w):
        return None
    d = surface_distance(basis, surface.facets, cutoff=w)
    return np.flatnonzero((d[scalar_dofs(basis)] < w).any(axis=1)).astype(np.int64)


def exact_weights(basis, model, surface: Surface | str = "exact", *, interface=None,
                  quadrature=None):
    """The one ray pass of the exact model: the mirrored weights (as ``"symmetric"``) and
    the stress moments recorded in the same pass (of the band for a finite ``width``, of
    every element otherwise: the default width widens to all when it must)."""
    surface = _resolve(surface)
    _check_interface(interface)
    sym = pair_weights(basis, model, quadrature, "full", surface.facets)
    cells = _band(basis, model, surface) if surface.width is not None else None
    if cells is None:
        cells = np.arange(basis.mesh.t.shape[1], dtype=np.int64)
    return PairWeights(sym.elements, sym.rule, sym.shear, sym.dilatation, moments=cells)


def _check_interface(interface):
    if interface is not None and getattr(interface, "variant", "plain") not in ("plain",
                                                                                "exact"):
        raise ValueError("surface 'exact' with an interface variant is not implemented, "
                         "except with Interface(Γ, 'exact') (the sides glued at Γ, each with "
                         "the exact model; or use surface='corrected' or 'symmetric' with "
                         "Interface(Γ, 'corrected'))")


def exact_form(basis, model, surface: Surface | str = "exact", *, K, quadrature=None,
               options=None, interface=None, rows=None, elements=None, weighted=False,
               info: dict | None = None):
    r"""The exact symmetric model's matrix (module docstring).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble`.
    surface
        :class:`nlfem.Surface` with ``variant="exact"``; ``width`` (default ``2δ + h``,
        ``inf``: every element) and ``facets`` (the free boundary facets, default all).
    K
        The assembled matrix.  When ``weighted`` is the
        :class:`~nlfem.core.rayweights.PairWeights` of :func:`exact_weights` that assembled
        it, ``K`` is ``K_s`` and its moments are read from it; otherwise ``K_s`` and the
        moments are assembled here (one ray pass).
    info
        A dict that receives diagnostics: ``cells``, ``defect`` (largest ``|R|`` on rows no
        cell reaches, relative to the largest), ``residual`` of the moment system.

    Returns
    -------
    scipy.sparse.csr_matrix
        Symmetric, ``A r = 0`` for the rigid motions, ``A U = K_loc U`` for the affine
        fields on every row the cells reach.
    """
    surface = _resolve(surface)
    _check_interface(interface)
    if rows is not None or elements is not None:
        raise ValueError("surface 'exact' is not implemented inside a region= coupling "
                         "(use 'symmetric' or 'corrected' there)")
    if interface is not None and interface.variant == "exact":
        return sp.csr_matrix(K)          # Interface(Γ, "exact") built it with the surface model
    quad = quadrature_of(quadrature)
    w = weighted if isinstance(weighted, PairWeights) and weighted.record else None
    if w is None:
        w = exact_weights(basis, model, surface, quadrature=quad)
        K = lps_matrix(basis, model, quad, options=options, weights=w)
    Ks = sp.csr_matrix(K)
    U = strain_modes(basis)
    R = affine_loads(basis, model, U) - Ks @ U
    sel, extended = _cells(basis, model, surface, w.record, R)
    if info is not None:
        info["extended"] = extended
    return _corrected_energy(basis, Ks, U, R, w.record, sel, info)


def affine_loads(basis, model, U) -> np.ndarray:
    """``K_loc U``: the local elasticity's loads of the strain modes ``U`` (their traction
    loads), in closed form for P1 with λ, μ constant per element (``∫_T σ(A_m) : ∇φ``),
    else from :func:`nlfem.fe.local_stiffness`."""
    import skfem

    mesh, el = basis.mesh, basis.elem
    p1 = (isinstance(el, skfem.ElementVector) and type(el.elem) is skfem.ElementTetP1
          and basis.N == 3 * mesh.p.shape[1] and getattr(basis, "tind", None) is None)
    ne = mesh.t.shape[1]
    coef = []
    for spec in (model.lam, model.mu):
        if p1 and np.ndim(spec) == 0 and not callable(spec):
            coef.append(np.full(ne, float(spec)))
        elif p1 and not callable(spec) and np.shape(spec) == (ne,):
            coef.append(np.asarray(spec, dtype=float))
        else:
            return local_stiffness(basis, model.lam, model.mu) @ U
    lam, mu = coef
    G = barycentric_maps(mesh)[:, :, 1:]                  # (ne, 4, 3): ∇φ_a
    vol = element_volumes(mesh)
    out = np.zeros((basis.N, 6))
    for m, (i, j) in enumerate(MODES):
        A = np.zeros((3, 3))
        A[i, j] = A[j, i] = 1.0 if i == j else 0.5
        S = lam[:, None, None] * np.trace(A) * np.eye(3) + 2.0 * mu[:, None, None] * A
        f = vol[:, None, None] * np.einsum("tcd,tad->tac", S, G)     # (ne, 4, 3)
        dofs = 3 * mesh.t.T[:, :, None] + np.arange(3)
        np.add.at(out[:, m], dofs.ravel(), f.ravel())
    return out


def _cells(basis, model, surface, rec, R):
    """The positions (in the record) of the cells the model corrects, and whether the
    default band was widened to every element.

    Every row of ``R`` must lie in a cell's patch: ``Σ_T H_T`` is orthogonal to the affine
    fields, so a defect left on rows no patch reaches would spoil the rows it does reach
    too.  The default band holds every row of the free-surface defect; on meshes whose
    plain LPS rows carry a quadrature defect of their own (jittered, unstructured) the
    rows farther in do too, and the default widens to every element."""
    everything = np.arange(rec["elements"].size)
    band = _band(basis, model, surface)
    if band is None:
        return everything, False
    edofs = scalar_dofs(basis)
    nbr = face_neighbours(basis.mesh)
    els = np.union1d(band, nbr[band][nbr[band] >= 0])
    reached = np.zeros(basis.N // 3, bool)
    reached[edofs[els]] = True
    Rs = np.abs(R).reshape(-1, 18).max(axis=1)
    defect = Rs[~reached].max(initial=0.0) / (Rs.max() or 1.0)
    have = rec["elements"]
    if defect <= DEFECT_TOL:
        return np.flatnonzero(np.isin(have, band)), False
    if surface.width is not None:
        warnings.warn(f"surface 'exact' with width={surface.width:g}: rows no cell reaches "
                      f"carry a defect of {defect:.2g} (relative) of their own, so the model "
                      "is not exact for affine fields; use the default width or width=inf",
                      RuntimeWarning, stacklevel=4)
        return everything, False
    return everything, True


def _corrected_energy(basis, Ks, U, R, rec, sel, info):
    mesh = basis.mesh
    ns = basis.N // 3
    sel = np.ascontiguousarray(sel, dtype=np.int64)
    cells = np.ascontiguousarray(rec["elements"][sel])
    cptr, cols, bptr, bdata = rec["cptr"], rec["cols"], rec["ptr"], rec["data"]
    edofs = scalar_dofs(basis)
    nbr = np.ascontiguousarray(face_neighbours(mesh))
    xs = np.ascontiguousarray(basis.doflocs[:, ::3].T)
    vol = element_volumes(mesh)
    # C_T = B_T U (6×6)
    nc = cells.size
    cinv = np.linalg.inv(_k.cell_grams(sel, cptr, cols, bptr, bdata, U))
    # the patches and L = Σ |T| P⊥_T
    psz = _k.patch_sizes(cells, edofs, nbr)
    pptr = np.concatenate([[0], np.cumsum(psz)]).astype(np.int64)
    pidx = np.empty(pptr[-1], np.int64)
    pval = np.empty(int((psz ** 2).sum()))
    _k.patch_projections(cells, edofs, nbr, xs, vol, pptr, pidx, pval)
    rr, cc = _k.patch_coo(pptr, pidx, pval)
    L = sp.csr_matrix((pval, (rr, cc)), shape=(ns, ns))
    del rr, cc
    act = np.unique(pidx)
    Rs = R.reshape(ns, 18)                               # (scalar dof, 3 c × 6 m)
    out = np.ones(ns, bool)
    out[act] = False
    scale = np.abs(Rs).max() or 1.0
    defect = float(np.abs(Rs[out]).max() / scale) if out.any() else 0.0
    Lam = np.zeros((ns, 18))
    Lam[act] = _solve_consistent(L[act][:, act], Rs[act], xs[act])
    residual = float(np.abs(L @ Lam - Rs)[act].max() / scale)
    # H_T = |T| Λ_{J'}ᵀ P⊥_T, 18 values per patch dof
    hdata = _k.patch_moments(pptr, pidx, pval, Lam)
    hflat = np.ascontiguousarray(hdata.ravel())
    # the update on its own block pattern (the cells' patch × reach-set pairs), then K_s + E
    # (measured faster than adding it straight into K_s's longer rows)
    S1 = sp.csr_matrix((np.ones(pidx.size), pidx, pptr), shape=(nc, ns))
    S2 = sp.csr_matrix((np.ones(cols.size), cols, cptr), shape=(rec["elements"].size, ns))[sel]
    M = (S1.T @ ((S1 + S2) > 0)).tocsr()                  # patch × (patch ∪ reach set)
    pat = (M + M.T).tocsr()                               # and reach set × patch
    pat.sort_indices()
    bptr_e, bind_e = pat.indptr.astype(np.int64), pat.indices.astype(np.int64)
    data = np.zeros((bind_e.size, 3, 3))
    # on threads, each writing its own block rows (balanced by the pattern's blocks)
    nthreads = max(1, min(default_threads(), 8))
    cuts = np.searchsorted(bptr_e, np.linspace(0, bptr_e[-1], nthreads + 1)[1:-1])
    bounds = np.concatenate([[0], cuts, [ns]]).astype(np.int64)
    miss = sum(run_partitioned(
        [[(int(bounds[w]), int(bounds[w + 1]))] for w in range(nthreads)],
        lambda w, job: _k.energy_update(sel, cptr, cols, bptr, bdata, pptr, pidx, hflat, cinv,
                                        bptr_e, bind_e, data, job[0], job[1]),
        False, "nlfem: exact surface model"))
    if miss:
        raise RuntimeError(f"exact surface model: {miss} blocks outside the update's pattern")
    E = sp.bsr_matrix((data, bind_e, bptr_e), shape=Ks.shape).tocsr()
    A = (Ks + E).tocsr()
    if info is not None:
        info.update(cells=int(nc), defect=defect, residual=residual)
    return A


def _solve_consistent(L, R, x) -> np.ndarray:
    """A solution of the consistent singular system ``L Λ = R`` (kernel: the affine
    functions on each connected part): 4 affinely independent dofs per part pinned to 0."""
    n = L.shape[0]
    ncomp, label = connected_components(L, directed=False)
    pin = []
    for c in range(ncomp):
        idx = np.flatnonzero(label == c)
        pin.extend(_affine_frame(idx, x))
    keep = np.setdiff1d(np.arange(n), pin)
    out = np.zeros((n, R.shape[1]))
    if keep.size:
        lu = spla.splu(sp.csc_matrix(L[keep][:, keep]), permc_spec="MMD_AT_PLUS_A",
                       diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        out[keep] = lu.solve(np.ascontiguousarray(R[keep]))
    return out


def _affine_frame(idx, x) -> list:
    """Up to 4 points of ``idx`` spanning 3D (greedy: farthest point, line, plane)."""
    p = x[idx]
    chosen = [0]
    d = np.linalg.norm(p - p[0], axis=1)
    chosen.append(int(np.argmax(d)))
    for _ in range(2):
        A = p[chosen] - p[chosen[0]]
        Q, _ = np.linalg.qr(A[1:].T)
        r = (p - p[chosen[0]]) - ((p - p[chosen[0]]) @ Q) @ Q.T
        chosen.append(int(np.argmax(np.linalg.norm(r, axis=1))))
    return [int(idx[i]) for i in dict.fromkeys(chosen)]


# --------------------------------------------------------------------------- interfaces
def glued_matrix(basis, model, geometry, surface=None, quadrature=None, options=None):
    r"""``Interface(Γ, "exact")``: the two sides glued at Γ, each with the exact model.

    Bonds do not cross Γ.  Each side ``Ω±`` (the elements by the side of their centroid;
    the mesh must conform to Γ) is a body of its own whose boundary contains Γ, assembled
    with ``surface="exact"`` on the facets of Γ (and on its free boundary facets too when
    ``surface`` is ``"exact"``), in the dof numbering of ``basis``: the two matrices are
    added, the dofs on Γ shared.  So the sum is symmetric, positive semi-definite with the
    rigid motions of the whole body in its kernel, and for every continuous field that is
    affine on each side ``A u = K_loc u`` (``K_loc`` with the two materials): each side
    returns its own local rows, whose sum is the local row, the interface traction
    ``∫_Γ [σ] n · φ`` included (zero for the bimaterial solutions).

    ``model``'s λ, μ may be numbers, per-element arrays or callables.
    """
    import skfem
    from scipy.spatial import cKDTree

    surf = None if surface is None else (Surface(surface) if isinstance(surface, str)
                                         else surface)
    if surf is not None and (surf.variant != "exact" or surf.facets is not None):
        raise ValueError("Interface(..., 'exact') takes surface=None or 'exact' (default "
                         "facets), got " + repr(surface))
    mesh = basis.mesh
    check_interface(mesh, geometry)
    ne = mesh.t.shape[1]
    plus = geometry.side(mesh.p[:, mesh.t].mean(axis=1))
    tree = cKDTree(basis.doflocs[:, ::3].T)
    h = mesh_data(mesh).h
    rows, cols, vals = [], [], []
    for side in (True, False):
        els = np.flatnonzero(plus == side)
        sub = mesh.restrict(els)
        sb = skfem.Basis(sub, basis.elem)
        sm = type(model)(model.horizon, _restrict(model.lam, els, ne),
                         _restrict(model.mu, els, ne))
        bf = sub.boundary_facets()
        mid = sub.p[:, sub.facets[:, bf]].mean(axis=1)
        on_gamma = np.abs(geometry.signed_distance(mid)) <= 1e-8 * h
        facets = bf if surf is not None else bf[on_gamma]
        width = None if surf is None else surf.width
        A = assemble(sb, sm, quadrature, surface=Surface("exact", width=width, facets=facets),
                     options=options).tocoo()
        dist, g = tree.query(sb.doflocs[:, ::3].T)
        if dist.max() > 1e-9 * h:
            raise RuntimeError("Interface 'exact': a dof of a side is not a dof of the mesh")
        vec = (3 * g[:, None] + np.arange(3)).ravel()
        rows.append(vec[A.row])
        cols.append(vec[A.col])
        vals.append(A.data)
    N = basis.N
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(N, N))


def _restrict(spec, els, ne):
    """A coefficient of the model on the elements ``els`` (per-element arrays restricted)."""
    if callable(spec) or np.ndim(spec) == 0:
        return spec
    a = np.asarray(spec)
    if a.shape[0] != ne:
        raise ValueError("Interface 'exact' takes λ, μ as numbers, per-element arrays or "
                         f"callables; got an array of length {a.shape[0]} for {ne} elements")
    return a[els]


def glued_system(basis, model, geometry, K, K_local=None, *, local_rows=None, variant="exact",
                 halfwidth=None, quadrature=None, overwrite_k=False, surface=None,
                 options=None):
    """The registry's ``system`` of ``Interface(Γ, "exact")`` (:func:`glued_matrix`; ``K``
    is not used: the sides are assembled on their own)."""
    if local_rows is not None:
        raise ValueError("Interface 'exact' is not implemented inside a region= coupling")
    return glued_matrix(basis, model, geometry, surface, quadrature, options)


def glued_form(basis, model, geometry, **kw):
    raise ValueError("Interface 'exact' builds the whole matrix (nlfem.assemble), it is no "
                     "form added to K")
