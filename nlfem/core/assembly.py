r"""Assembly of the LPS weak form: :func:`assemble`.

For u, v in a vector P1/P2 space on the meshed region Ω̂ and ξ = y − x
(paper §2, eqs. Ldel_s_2 and Ldel_d_2 with w = 1/|ξ|², m = |B_δ|):

.. math::
    a(u,v) = a_s(u,v) + a_d(u,v),\qquad
    a_s(u,v) = \frac{15}{2|B_\delta|}\int_{\hat\Omega}\int_{\hat\Omega\cap B_\delta(x)}
        (\mu(x)+\mu(y))\,\frac{[\xi\cdot(u(y)-u(x))][\xi\cdot(v(y)-v(x))]}{|\xi|^4}\,dy\,dx,

.. math::
    a_d(u,v) = \int_{\hat\Omega} (\lambda-\mu)(x)\,\theta_u(x)\,\theta_v(x)\,dx,\qquad
    \theta_u(x) = \frac{3}{|B_\delta|}\int_{\hat\Omega\cap B_\delta(x)}
        \frac{\xi\cdot(u(y)-u(x))}{|\xi|^2}\,dy ,

so that ``a(u, v) = −∫ v·(L u)`` for v vanishing on a constraint layer.  Balls
are truncated by the mesh boundary (free surfaces, line of sight along each
ray); ``|B_δ|`` stays the full-ball volume.

Where the work happens
----------------------
* the set-up of one assembly (outer points and weights, directions, radial rule,
  element groups, reach sets, segment capacity): :class:`Setup`, built by
  :func:`setup`, which runs pass 1 (:func:`reach`: every ray walked through the mesh
  by :func:`nlfem.core.kernels.walk_ray`, giving the exact reach sets);
* the block sparsity pattern from the reach sets: :func:`block_pattern`;
* pass 2, :func:`nlfem.core.kernels.assemble_rays`: the shear form (bond vectors
  expanded into x–x, x–y and y–y blocks) and the dilatation form (the θ rows ``D(x)``
  of a group's outer points kept densely over its reach set, ``K_d = Dᵀ diag(W (λ−μ)) D``
  formed row by row and added, never stored), on threads that own contiguous parts of
  the groups (:func:`_accumulate`), straight into the CSR arrays of the result.

What it composes lives beside it in the core: :class:`~nlfem.core.quadrature.Quadrature`
(:mod:`nlfem.core.quadrature`), the per-mesh cache :func:`~nlfem.core.mesh.mesh_data`
(:mod:`nlfem.core.mesh`), the dof layout (:mod:`nlfem.core.dofs`), the registered interface
variants, surface models and region handler (:mod:`nlfem.core.registry`) and release 0.1's
flat keywords (``nlfem.core._legacy``); the names of release 0.2 are still importable from
here.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import kernels as _kernels
from ._legacy import legacy_arguments, warn_legacy
from .dofs import element_degree, scalar_dofs
from .mesh import MeshData, mesh_data, outer_elements
from .model import LPS, ball_volume, coefficient_at_points, coefficient_at_vertices, \
    coefficient_per_element, validate_on_mesh
from .options import Interface, Options, Surface, as_options, as_surface
from .quadrature import Quadrature, direction_rule, gauss_legendre_01, outer_points
from .rayweights import PAIR_RULES, PairWeights
from .registry import (check_region, interface_form, interface_system, interface_variant,
                       region_kind, surface_model, surface_weights)
from .threads import chunks, default_threads, run_partitioned, run_threads

# release 0.2 listed these here; they live in the modules of their concepts now (the
# registries, Quadrature, the mesh cache, the dof layout, the 0.1 keywords) and mean the
# same things
from .options import as_interface  # noqa: F401
from .quadrature import DILATATION_RULES, STRATEGIES, quadrature_of  # noqa: F401
from .registry import (_SURFACE_FORMS, _VARIANT_FORMS, register_region,  # noqa: F401
                       register_surface, register_variant, surfaces, variants)
from ._legacy import _LEGACY  # noqa: F401
from .mesh import _MESH_CACHE, _MESH_CACHE_SIZE, _fingerprint  # noqa: F401

__all__ = ["assemble", "lps_matrix", "add_models", "Setup", "setup", "reach", "check_walks",
           "block_pattern", "write_counts"]

#: ``setup`` warns when elements smaller than δ / GRADING_WARN sit in a mesh with elements > δ
GRADING_WARN = 30.0

#: neighbouring outer elements (Morton order) whose dilatation rows pass 2 forms as one dense
#: product over the union of their reach sets when λ ≠ μ (``Options(group_size=)``); the
#: pattern stays that of each element's own set, and each block is written once per group
#: (issue 18 §3: 12³ cells, P1, CPU time of one thread: δ = 3h 1.8×, δ = 2h 1.25× faster than
#: groups of one; P2 at 5³, δ = 2h: 1.15×)
DEFAULT_GROUP_SIZE = 8
#: the most elements one group may hold (one bit each in the kernels' reach masks)
MAX_GROUP_SIZE = 62

def _coefficients(model: LPS, mesh, X):
    """μ at element vertices (ne, 4) and λ − μ at the outer points (ne, nq), validated."""
    ne = mesh.t.shape[1]
    muv = coefficient_at_vertices(model.mu, mesh, "mu")
    lamv = coefficient_at_vertices(model.lam, mesh, "lam")
    Xc = np.transpose(X, (2, 0, 1))                    # (3, ne, nq)

    def at_q(spec, name):
        arr = coefficient_per_element(spec, ne, name)
        if arr is not None:
            return np.repeat(arr[:, None], X.shape[1], axis=1)
        return coefficient_at_points(spec, Xc, name)

    lamq, muq = at_q(model.lam, "lam"), at_q(model.mu, "mu")
    validate_on_mesh(model, np.concatenate([lamv.ravel(), lamq.ravel()]),
                     np.concatenate([muv.ravel(), muq.ravel()]))
    return np.ascontiguousarray(muv), np.ascontiguousarray(lamq - muq)


def element_groups(mesh, size: int, elements=None):
    """Groups of ``size`` neighbouring elements (Morton order of the centroids).

    Returns ``(gptr, gel)``: the elements of group ``k`` are ``gel[gptr[k]:gptr[k+1]]``.
    ``elements`` (sorted indices) restricts the groups to those elements.
    """
    ne = mesh.t.shape[1]
    c = mesh.p[:, mesh.t].mean(axis=1)
    lo = c.min(axis=1, keepdims=True)
    span = np.maximum(c.max(axis=1, keepdims=True) - lo, 1e-300)
    q = np.minimum((((c - lo) / span) * 1023).astype(np.int64), 1023)
    code = np.zeros(ne, dtype=np.int64)
    for bit in range(10):
        for d in range(3):
            code |= ((q[d] >> bit) & 1) << (3 * bit + d)
    gel = np.argsort(code, kind="stable").astype(np.int64)
    if elements is not None:
        keep = np.zeros(ne, dtype=bool)
        keep[elements] = True
        gel = gel[keep[gel]]
    n = gel.size
    gptr = np.append(np.arange(0, n, size), n).astype(np.int64)
    return gptr, gel


def reach(md: MeshData, edofs, X, dirs, delta, nsdofs, gptr, gel, nthreads=None,
          progress=False, chunk=None):
    """Pass 1: sorted scalar dofs reached by the rays of every element group (CSR ``ptr, sets``).

    Returns ``(ptr, sets, capacity)``: ``capacity`` is the number of segments the
    longest of these walks needs, so that later passes over the same rays (the
    assembly, the gradient and band weights) never fill their segment buffers.  A
    walk that fills the buffers here is retried with doubled buffers.
    """
    ngroups = gptr.shape[0] - 1
    nthreads = nthreads or default_threads()
    jobs = chunks(ngroups, nthreads, chunk)
    marks = [np.zeros(nsdofs, np.int64) for _ in range(nthreads)]
    start = segment_capacity(md, delta)
    lost = [0]

    def run(wid, job):
        g0, g1 = job
        cap = int(gptr[g1] - gptr[g0]) * max(64, 4 * edofs.shape[1])
        maxseg = start
        while True:
            ptr = np.zeros(g1 - g0 + 1, np.int64)
            buf = np.empty(cap, np.int64)
            used, nl, nfull, maxn = _kernels.local_sets(g0, g1, gptr, gel, md.A, md.nbr, edofs, X,
                                                        dirs, delta, marks[wid], ptr, buf, maxseg)
            if used < 0:
                cap *= 2
            elif nfull:
                maxseg *= 2
            else:
                lost[0] += nl
                return ptr[:-1], buf[:used].copy(), used, maxn

    res = run_threads(jobs, run, nthreads, progress, "nlfem: horizon search")
    if lost[0]:
        raise RuntimeError(f"{lost[0]} rays could not be walked through the mesh "
                           "(broken connectivity or an extremely thin element)")
    cnt = np.concatenate([np.diff(np.append(ptr, used)) for ptr, _, used, _ in res])
    lptr = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
    lsets = np.concatenate([r[1] for r in res]).astype(np.int64)
    capacity = max([1] + [r[3] for r in res])
    return lptr, lsets, capacity


def check_walks(lost: int, full: int, miss: int = 0) -> None:
    """Raise when a kernel lost a ray walk, filled its segment buffers or missed the pattern."""
    if lost:
        raise RuntimeError(f"{lost} rays could not be walked through the mesh "
                           "(broken connectivity or an extremely thin element)")
    if full:
        raise RuntimeError(f"internal error: {full} ray walks needed more segments than the "
                           "horizon search measured")
    if miss:
        raise RuntimeError(f"internal error: {miss} blocks fell outside the sparsity pattern")


def segment_capacity(md: MeshData, delta: float) -> int:
    """First guess of the segments one ray walk needs (``reach`` doubles it when short)."""
    return int(min(200000, 64 + 16 * np.ceil(delta / md.inradius)))


def block_pattern(nsdofs, own_ptr, own_sets, lptr, lsets, full: bool, nthreads: int = 1,
                  keep=None):
    """Block sparsity (3×3 blocks on scalar dofs) of the nonlocal form.

    ``full``: all pairs within each group's reach set (the dilatation couples
    everything a ball sees); otherwise own dofs × reach set and its transpose
    (shear form only).  ``own_ptr, own_sets``: the own dofs of each group.
    The rows are built in ranges of about equal work on ``nthreads`` threads and
    concatenated in order (the same pattern for any thread count).  ``keep``: boolean
    mask of the block rows wanted (None: all); the other rows are empty.
    """
    ng = lptr.shape[0] - 1
    if full:
        rptr, rsets = lptr, lsets
        rows = lsets
        els = np.repeat(np.arange(ng), np.diff(lptr))
    else:
        rptr, rsets = own_ptr, own_sets
        rows = np.concatenate([rsets, lsets])
        els = np.concatenate([np.repeat(np.arange(ng), np.diff(own_ptr)),
                              ng + np.repeat(np.arange(ng), np.diff(lptr))])
    if keep is not None:
        wanted = keep[rows]
        rows, els = rows[wanted], els[wanted]
    order = np.argsort(rows, kind="stable")
    inc_el = np.ascontiguousarray(els[order].astype(np.int64))
    inc_ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=nsdofs))]).astype(np.int64)
    # work of a row ~ the reach entries it scans: cut the rows into ranges of equal work
    len_c, len_r = np.diff(lptr), np.diff(rptr)
    size = np.where(inc_el < ng, len_c[np.minimum(inc_el, ng - 1)], len_r[np.maximum(inc_el - ng, 0)])
    cum = np.concatenate([[0], np.cumsum(size)])[inc_ptr]
    nparts = max(1, 4 * int(nthreads)) if nsdofs > 1000 else 1
    cuts = np.searchsorted(cum, cum[-1] * np.arange(1, nparts) / nparts)
    bounds = np.unique(np.concatenate([[0], cuts, [nsdofs]])).astype(np.int64)
    jobs = list(zip(bounds[:-1], bounds[1:]))

    def build(_w, job):
        return _kernels.build_pattern(job[0], job[1], nsdofs, rptr, rsets, lptr, lsets, inc_ptr,
                                      inc_el, not full)

    parts = run_threads(jobs, build, nthreads, False, "pattern") if len(jobs) > 1 else \
        [build(0, jobs[0])]
    indptr = np.concatenate([[0], np.cumsum(np.concatenate([p[0] for p in parts]))])
    indices = np.concatenate([p[1] for p in parts])
    return indptr.astype(np.int64), indices


def write_counts(setup: "Setup", dilatation=True, group_size=None) -> dict:
    """Scattered additions into K that pass 2 of a ray assembly makes, counted from the reach sets.

    What :func:`nlfem.core.kernels.assemble_rays` and :func:`~nlfem.core.kernels.scatter_yy`
    add into the block data, one ``+=`` of one float each (``nloc`` scalar dofs per
    element, ``r_T`` the size of element T's reach set, ``U_G`` the union of the sets
    of the elements of group G, :func:`pass2_groups`):

    * ``shear_rows``: every outer element T adds its rows (own dof × its reach set,
      3×3 blocks) and their mirrored blocks: ``2 · 9 · nloc · r_T``;
    * ``yy``: the per-element y–y blocks, every element of the mesh (outer or not):
      ``9 nloc²``;
    * ``dilatation``: ``Dᵀ diag(W (λ−μ)) D`` once per group, 9 additions for every pair
      (i, j) of ``U_G`` that one element of G with λ ≠ μ reaches both of — ``(3 r_T)²``
      per element for groups of one.

    ``setup``: a :class:`Setup` with groups of one element (``setup(..., group_size=1)``,
    what :func:`assemble` builds); ``group_size``: the elements per pass-2 group
    (default: ``DEFAULT_GROUP_SIZE`` with the dilatation, 1 without, as
    :func:`assemble`).  ``dilatation``: ``True`` (λ ≠ μ everywhere), ``False`` (λ = μ
    everywhere: no dilatation form) or the ``(ne, nq)`` values of λ − μ at the outer
    points (an element takes part where one of its values is not zero).  A Setup built
    with ``group_size > 1`` (groups that share one reach set) is counted as if each
    element reached its whole group's set.  The counts do not depend on the thread
    count; the final addition of the workers' private rows (contiguous, only with
    several threads) is not counted.  Returns a dict of ints: ``shear_rows``, ``yy``,
    ``dilatation``, ``shear`` (= rows + yy) and ``total``.
    """
    g = setup.groups
    ne, nloc = setup.edofs.shape
    r = np.diff(g.lptr).astype(np.int64)                 # reach-set size per group
    m = np.diff(g.gptr).astype(np.int64)                 # outer elements per group
    if dilatation is True:
        act = np.ones(g.gel.size, bool)
    elif dilatation is False or dilatation is None:
        act = np.zeros(g.gel.size, bool)
    else:
        c = np.asarray(dilatation)
        if c.ndim != 2 or c.shape[0] != ne:
            raise ValueError(f"dilatation must be True, False or the (ne, nq) values of λ − μ, "
                             f"got shape {c.shape}")
        act = (c != 0.0).any(axis=1)[g.gel]              # per outer element (in group order)
    shear_rows = int(18 * nloc * np.dot(m, r))
    yy = int(9 * nloc * nloc * ne)
    if np.all(m == 1):                                   # the elements' own sets
        size = (DEFAULT_GROUP_SIZE if act.any() else 1) if group_size is None else group_size
        size = max(1, min(int(size), MAX_GROUP_SIZE))
        n = g.gel.size
        gptr = np.append(np.arange(0, n, size), n).astype(np.int64)
        dil = 9 * int(_kernels.dilatation_pairs(gptr, g.lptr, g.lsets, act, setup.nsdofs))
    else:                                                # groups sharing one set
        active = np.add.reduceat(act.astype(np.int64), g.gptr[:-1]) > 0
        dil = int(9 * np.dot(r[active], r[active]))
    return dict(shear_rows=shear_rows, yy=yy, dilatation=dil, shear=shear_rows + yy,
                total=shear_rows + yy + dil)


def worker_parts(groups, nworkers: int):
    """Split the groups (Morton order) into ``nworkers`` contiguous parts of about equal work.

    The work of a group is estimated by (elements × reach) + reach², the ray work and the
    dilatation block.  Returns the group boundaries ``[0, b1, ..., ngroups]``.
    """
    ng = groups.gptr.shape[0] - 1
    nreach = np.diff(groups.lptr).astype(float)
    work = np.diff(groups.gptr) * nreach + nreach ** 2 / 8.0
    cum = np.concatenate([[0.0], np.cumsum(work)])
    cuts = np.searchsorted(cum, cum[-1] * np.arange(1, nworkers) / nworkers)
    return np.unique(np.concatenate([[0], np.clip(cuts, 0, ng), [ng]])).astype(np.int64)


def _accumulate(basis, rays, forms, groups, bptr, bind, nthreads, progress, chunk, pairs,
                own_sets=None, keep=None):
    """Pass 2 on threads, straight into one CSR matrix (block order, reordered in place).

    Every worker owns a contiguous part of the groups (:func:`worker_parts`).  Worker 0
    adds into the result itself; every other worker adds the block rows that only its
    reach sets touch into the result too, and the rows it shares with another worker
    into a private buffer of just those rows, added into the result at the end.  So no
    thread holds a copy of the matrix and no two threads write the same entry.
    ``keep``: mask of the block rows wanted (None: all); the others are marked
    ``SKIP`` and nothing is formed or written for them.
    """
    nsdofs = basis.N // 3
    ne, nloc = rays.edofs.shape
    npair = nloc * (nloc + 1) // 2
    nnz = 9 * int(bptr[-1])
    itype = np.int32 if nnz < 2 ** 31 - 1 else np.int64
    data = np.zeros(nnz)
    cuts = worker_parts(groups, nthreads)
    nworkers = cuts.shape[0] - 1
    # rows each worker's reach sets touch; rows touched by several workers are shared
    touched = []
    count = np.zeros(nsdofs, np.int32)
    for w in range(nworkers):
        rows = np.unique(groups.lsets[groups.lptr[cuts[w]]:groups.lptr[cuts[w + 1]]])
        if keep is not None:
            rows = rows[keep[rows]]
        touched.append(rows)
        count[rows] += 1
    targets = []
    empty = np.zeros(0)
    for w in range(nworkers):
        boff = np.full(nsdofs, _kernels.NOT_MINE, np.int64)
        if keep is not None:
            boff[~keep] = _kernels.SKIP
        rows = touched[w]
        if w == 0:
            boff[rows] = bptr[rows]
            targets.append(_kernels.Target(bptr, bind, boff, data, empty))
            continue
        mine = rows[count[rows] == 1]
        boff[mine] = bptr[mine]
        both = rows[count[rows] > 1]
        lens = bptr[both + 1] - bptr[both]
        boff[both] = -3 - np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        targets.append(_kernels.Target(bptr, bind, boff, data, np.zeros(9 * int(lens.sum()))))
    del touched, count
    eptr, esets = own_sets if own_sets is not None else (groups.lptr, groups.lsets)
    YYs = [np.zeros((ne, npair, 6)) for _ in range(nworkers)]
    locs = [-np.ones(nsdofs, np.int64) for _ in range(nworkers)]
    jobs = [[(g0, min(g0 + size, cuts[w + 1])) for g0 in range(cuts[w], cuts[w + 1], size)]
            for w in range(nworkers)
            for size in [chunk or max(8, min(512, (cuts[w + 1] - cuts[w]) // 16 + 1))]]

    def run(wid, job):
        if pairs is None:
            return _kernels.assemble_rays(job[0], job[1], rays, forms, groups, targets[wid],
                                          YYs[wid], locs[wid], eptr, esets)
        return _kernels.assemble_pairs(job[0], job[1], rays, forms, groups, pairs[0], pairs[1],
                                       targets[wid], YYs[wid], locs[wid])

    stats = run_partitioned(jobs, run, progress, "nlfem: assembly")
    check_walks(*np.sum(stats, axis=0))
    YY = YYs[0]
    for w in range(1, nworkers):
        _kernels.add_private(targets[w])
        targets[w] = None
        YY += YYs[w]
        YYs[w] = None
    boff = bptr[:-1].copy()
    if keep is not None:
        boff[~keep] = _kernels.SKIP
    full = _kernels.Target(bptr, bind, boff, data, np.zeros(0))
    check_walks(0, 0, _kernels.scatter_yy(YY, rays.edofs, full))
    YYs.clear()
    del YY
    _kernels.blocks_to_csr(data, bptr)
    indptr = np.empty(3 * nsdofs + 1, itype)
    indices = np.empty(nnz, itype)
    _kernels.csr_structure(bptr, bind, indptr, indices)
    n = 3 * nsdofs
    K = sp.csr_matrix((n, n))
    K.data, K.indices, K.indptr = data, indices, indptr   # no copy, no re-check of sortedness
    K.has_sorted_indices = True
    K.eliminate_zeros()     # pattern entries no bond reached (group reach sets)
    return K


def _candidate_elements(mesh, X, delta):
    """Elements that may hold a quadrature point within δ of one of T's (KD-tree, CSR)."""
    from scipy.spatial import cKDTree

    c = mesh.p[:, mesh.t].mean(axis=1).T
    rad = np.sqrt(((X - c[:, None, :]) ** 2).sum(axis=2)).max()
    tree = cKDTree(c)
    lists = tree.query_ball_point(c, delta + 2 * rad)
    cnt = np.array([len(v) for v in lists])
    cptr = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
    cand = np.concatenate([np.sort(np.asarray(v, dtype=np.int64)) for v in lists])
    return cptr, cand


def _candidate_dofs(edofs, cptr, cand, gel):
    """Sorted scalar dofs of the candidate elements of each (single-element) group."""
    sets = [np.unique(edofs[cand[cptr[T]:cptr[T + 1]]]) for T in gel]
    lptr = np.concatenate([[0], np.cumsum([len(v) for v in sets])]).astype(np.int64)
    return lptr, np.concatenate(sets).astype(np.int64)


@dataclass(frozen=True)
class Setup:
    """Everything the passes over one mesh and quadrature read, built once per assembly.

    :func:`setup` makes it (mesh topology, outer points, directions, radial rule,
    element groups, their reach sets from pass 1 and the segment capacity the walks
    need); :func:`assemble`, :func:`nlfem.core.factors.gradient_map` and the interface
    forms read it instead of rebuilding any of it.
    """

    mesh_data: MeshData
    degree: int
    edofs: np.ndarray        # (ne, nloc) scalar dofs per element
    nsdofs: int              # scalar dofs (basis.N // 3)
    X: np.ndarray            # (ne, nq, 3) outer points
    W: np.ndarray            # (ne, nq) outer weights
    bary: np.ndarray         # (nq, 4) barycentric coordinates of the outer rule
    dirs: np.ndarray         # (nd, 3) ray directions
    dir_weights: np.ndarray  # (nd,)
    radial: tuple            # (nodes, weights) of the Gauss rule on [0, 1] per segment
    delta: float
    groups: _kernels.Groups  # element groups (gptr, gel) and reach sets (lptr, lsets)
    capacity: int            # segments the longest walk needs

    def rays(self) -> _kernels.Rays:
        """The bundle of arrays the ray kernels read."""
        md = self.mesh_data
        return _kernels.Rays(md.A, md.nbr, self.edofs, self.degree, self.bary, self.X, self.dirs,
                             self.dir_weights, self.radial[0], self.radial[1], float(self.delta),
                             int(self.capacity))


def setup(basis, delta: float, quadrature: Quadrature | None = None, elements=None,
          group_size: int = 1, threads: int | None = None, progress: bool = False,
          chunk: int | None = None, morton: bool = True, points=None) -> Setup:
    """Build the :class:`Setup` of a ray assembly (runs pass 1, the horizon search).

    ``elements`` restricts the outer elements; ``group_size`` neighbouring elements
    (Morton order of the centroids, or the given order with ``morton=False`` and
    groups of one) share one reach set.  ``points``: the ``outer_points`` of the
    quadrature's outer rule when the caller has them already.
    """
    quad = quadrature or Quadrature()
    mesh = basis.mesh
    md = mesh_data(mesh)
    deg = element_degree(basis)
    if not (np.isfinite(delta) and delta > 0):
        raise ValueError(f"horizon delta must be a positive number, got {delta!r}")
    if delta > md.extent:
        raise ValueError(f"horizon delta={delta:g} is larger than the mesh "
                         f"(largest bounding-box side {md.extent:g})")
    if md.h > delta and md.hmin < delta / GRADING_WARN:
        warnings.warn(f"element sizes range from {md.hmin:.3g} to {md.h:.3g} with horizon "
                      f"delta={delta:.3g}: elements far smaller than delta next to elements "
                      "larger than delta are under-resolved by the direction rule (measured "
                      "error 200x local FE in docs/reliability.md); grade the mesh more gently "
                      "or use more directions", RuntimeWarning, stacklevel=3)
    order, qdirs, ng = quad.resolved(deg)
    X, Wq, lamq = points if points is not None else outer_points(mesh, order)
    edofs = scalar_dofs(basis)
    nsdofs = basis.N // 3
    dirs, dw = direction_rule(qdirs)
    dirs, dw = np.ascontiguousarray(dirs), np.ascontiguousarray(dw)
    gx, gw = gauss_legendre_01(ng)
    outer = outer_elements(mesh, elements)
    if morton:
        gptr, gel = element_groups(mesh, group_size, outer)
    else:
        gel = np.arange(mesh.t.shape[1], dtype=np.int64) if outer is None else outer
        gptr = np.arange(gel.size + 1, dtype=np.int64)
    lptr, lsets, cap = reach(md, edofs, X, dirs, delta, nsdofs, gptr, gel,
                             threads or default_threads(), progress, chunk)
    return Setup(md, deg, edofs, nsdofs, X, Wq, lamq, dirs, dw, (gx, gw), float(delta),
                 _kernels.Groups(gptr, gel, lptr, lsets), int(cap))


def assemble(basis, model: LPS, quadrature: Quadrature | str | None = None, *,
             interface: Interface | None = None, surface: Surface | str | None = None,
             region=None, elements=None, options: Options | None = None,
             **deprecated) -> sp.csr_matrix:
    r"""Stiffness matrix of the LPS weak form, ``v @ K @ u == a(u, v)``.

    Parameters
    ----------
    basis
        ``skfem.Basis(mesh, skfem.ElementVector(E))`` on a ``skfem.MeshTet`` with
        ``E = ElementTetP1()`` or ``ElementTetP2()``.
    model
        :class:`nlfem.LPS` (horizon δ, λ, μ): what to model in the bulk.
    quadrature
        How to integrate: a :class:`Quadrature` (strategy, outer order, directions,
        radial points), or the strategy's name (``"rays"``, the default, or
        ``"indicator"``).
    interface
        A material interface and its model: :class:`nlfem.Interface` ``(geometry,
        variant, band_halfwidth)``.  ``variant="plain"`` is the LPS form above;
        ``"corrected"`` (recommended) and ``"alali-gunzburger"`` add the interface forms
        on the elements meeting the band and return a **non-symmetric** matrix
        (:mod:`nlfem.interface`, ``docs/interfaces.md``).
    surface
        The free-surface model: ``None``/``"none"`` (default, the paper's model: balls
        truncated by the boundary), a registered name such as ``"corrected"``, or a
        :class:`nlfem.Surface` (:mod:`nlfem.surface`).
    region
        Where the nonlocal model is used (local–nonlocal coupling, :mod:`nlfem.coupling`);
        ``None`` (default) is nonlocal everywhere.
    elements
        Indices (or a boolean mask) of the outer elements whose outer points
        contribute (default: all).  The matrices of a partition of the elements
        sum to the full matrix; each is symmetric and annihilates rigid motions.
    options
        How to run: :class:`nlfem.Options` (threads, progress bars, work-unit sizes);
        they change nothing beyond round-off.
    **deprecated
        Release 0.1's flat keywords (``strategy``, ``outer_order``, ``directions``,
        ``radial_points``, ``threads``, ``progress``, ``chunk``, ``group_size``,
        ``variant``, ``band_halfwidth``) still work for this release, with a
        ``DeprecationWarning`` naming the new spelling.

    Returns
    -------
    scipy.sparse.csr_matrix
        In scikit-fem's dof numbering (``skfem.condense`` / ``skfem.solve`` work
        unchanged).  Symmetric for the plain model (the interface and surface
        variants named above are not); ``K r = 0`` for the six rigid motions (every
        bond contribution is a rank-one ``b bᵀ`` with ``b·r = 0``).

    Notes
    -----
    Shear form (eq. Ldel_s_2): each ray point ``y = x + r e`` contributes
    ``15/(2|B_δ|) W ω g (μ(x)+μ(y)) b bᵀ`` with ``b = e ⊗ (φ(y) − φ(x))``
    (the ``r²`` of the volume element cancels ``|ξ|²/|ξ|⁴``).  Dilatation
    (eq. Ldel_d_2): ``K_d = Σ_x W (λ−μ)(x) D(x) D(x)ᵀ`` with
    ``D(x)·u = θ_u(x)``; skipped when ``λ = μ`` everywhere.  With shared outer
    and inner points ``a(u,u) ≥ Σ_x W κ θ_u(x)²`` for a homogeneous material
    (Cauchy–Schwarz on the ray rule), so the discrete form is coercive whenever
    ``κ = λ + 2μ/3 > 0``.

    Examples
    --------
    >>> import numpy as np, skfem, nlfem
    >>> mesh = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    >>> basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    >>> K = nlfem.assemble(basis, nlfem.LPS(0.7, 1.0, 1.0), options=nlfem.Options(threads=1))
    >>> K.shape
    (192, 192)
    """
    if deprecated:
        warn_legacy(deprecated)
    quad, iface, opts = legacy_arguments(deprecated, quadrature, interface, options)
    surf = as_surface(surface)
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    variant = None if iface is None else interface_variant(iface.variant)   # unknown names
    smodel = None if surf is None else surface_model(surf.variant)          # fail before any work
    if region is not None:
        kind = region_kind(region)
        check_region(kind, variant, smodel)
        if elements is not None:
            raise ValueError("region= and elements= cannot be combined (the region chooses the "
                             "outer elements)")
        return kind.handler(basis, model, region, quadrature=quad, interface=iface,
                            surface=surf, options=opts)
    modelled = (iface is not None and iface.variant != "plain") or surf is not None
    if modelled and elements is not None:
        raise ValueError("elements= with an interface variant or a surface model is not supported")
    if variant is not None and variant.builds_matrix:
        return variant.system(
            basis, model, iface.geometry, None, None, variant=iface.variant,
            halfwidth=iface.band_halfwidth, quadrature=quad, surface=surf, options=opts)
    weights = surface_weights(basis, model, surf, iface, quad)
    K = lps_matrix(basis, model, quad, elements, opts, weights=weights)
    return add_models(basis, model, K, quad, iface, surf, opts, overwrite=True,
                      weighted=weights if weights is not None else False)


def lps_matrix(basis, model: LPS, quadrature: Quadrature, elements=None,
               options: Options | None = None, rows=None,
               weights: PairWeights | None = None) -> sp.csr_matrix:
    """The LPS matrix (no interface or surface model) of the outer ``elements``.

    ``rows``: scalar dofs (indices into ``basis.N // 3``) whose rows (all three
    components) are wanted; the other rows are empty and nothing is formed for them
    (the splice coupling's nonlocal rows).  Each kept row is the row of the matrix
    without ``rows`` (for the same ``elements``).  ``weights``: pair factors on the ray
    weights (:class:`nlfem.core.rayweights.PairWeights`, ray quadrature only), set in
    the same pass.
    """
    opts = as_options(options)
    nthreads = opts.threads or default_threads()
    if rows is not None:
        rows = np.unique(np.asarray(rows, dtype=np.int64).ravel())
        if rows.size and (rows[0] < 0 or rows[-1] >= basis.N // 3):
            raise ValueError(f"rows must be scalar dofs in [0, {basis.N // 3}), got "
                             f"{rows[0]}..{rows[-1]}")
    if weights is not None and weights.empty:
        weights = None
    if quadrature.strategy == "indicator":
        if weights is not None:
            raise ValueError("ray weights need the ray quadrature (strategy='rays')")
        return _assemble_indicator(basis, model, quadrature, elements, nthreads, opts.progress,
                                   opts.chunk, rows)
    return _assemble_rays(basis, model, quadrature, elements, nthreads, opts.progress,
                          opts.chunk, opts.group_size, rows, weights)


def add_models(basis, model: LPS, K, quadrature: Quadrature, interface: Interface | None = None,
               surface: Surface | None = None, options: Options | None = None,
               K_local=None, overwrite: bool = False, weighted: bool = False) -> sp.csr_matrix:
    """``K`` with the interface variant's form added and the surface model applied.

    Interface first (the registered variant's matrix, reading ``K`` where the variant
    reuses it), then the surface model (its registered ``SurfaceModel``), which rebuilds the
    rows near the free boundary from the result.  ``overwrite``: ``K`` is handed over
    (a variant that builds ``K + form`` itself may reuse its memory).  ``weighted``: ``K``
    was assembled with the surface model's ray weights (:func:`surface_weights`; the
    :class:`PairWeights` object itself, or True), handed on to the surface form.  A plain
    ``K`` with an interface variant and a surface model that sets ray weights is assembled
    again with them (the interface rows are built on the weighted rows, as in
    :func:`assemble`), so that every caller gets the same model.  A variant that builds the
    whole matrix (``builds_matrix``) builds it here, with the surface model, ignoring ``K``.
    """
    builder = None if interface is None else interface_variant(interface.variant)
    if builder is not None and builder.builds_matrix:
        return builder.system(basis, model, interface.geometry, None, None,
                              variant=interface.variant, halfwidth=interface.band_halfwidth,
                              quadrature=quadrature, surface=surface,
                              options=as_options(options))
    if surface is not None and not weighted and interface is not None \
            and interface.variant != "plain" and K.shape == (basis.N, basis.N):
        weights = surface_weights(basis, model, surface, interface, quadrature)
        if weights is not None:
            K = lps_matrix(basis, model, quadrature, options=options, weights=weights)
            weighted = True
    if interface is not None:
        combined = interface_system(basis, model, interface, quadrature, K, K_local,
                                    overwrite=overwrite)
        if combined is not None:
            K = combined
        else:
            extra = interface_form(basis, model, interface, quadrature, K=K, K_local=K_local)
            if extra is not None:
                K = (K + extra).tocsr()
    if surface is not None:
        extra = {"interface": interface} if interface is not None else {}   # rows near Γ too
        if weighted:
            extra["weighted"] = weighted      # the PairWeights of the pass (or True)
        K = surface_model(surface.variant).form(basis, model, surface, K=sp.csr_matrix(K),
                                          quadrature=quadrature, options=as_options(options),
                                          **extra)
    return K


def _assemble_rays(basis, model, quad, elements, nthreads, progress, chunk, group_size,
                   rows=None, weights=None):
    """The ray quadrature (``strategy="rays"``, the default) of :func:`assemble`."""
    mesh = basis.mesh
    mesh_data(mesh)                                    # mesh checks first
    pts = outer_points(mesh, quad.resolved(element_degree(basis))[0])
    muv, cq = _coefficients(model, mesh, pts[0])
    with_dil = bool(np.any(cq != 0.0))
    su = setup(basis, model.horizon, quad, elements, 1, nthreads, progress, chunk, points=pts)
    B = ball_volume(model.horizon)
    forms = _kernels.Forms(su.W, cq, muv, 15.0 / (2.0 * B), 3.0 / B, with_dil,
                           quad.dilatation == "element")
    if weights is not None:
        forms = forms._replace(pair_el=weights.mask(mesh.t.shape[1]),
                               pair_rule=PAIR_RULES[weights.rule],
                               pair_shear=bool(weights.shear), pair_dil=bool(weights.dilatation))
    groups, own_sets = pass2_groups(su, group_size if with_dil else 1)
    record = None
    if weights is not None and weights.moments is not None:
        forms, record = _moment_request(basis, forms, groups, own_sets, weights.moments)
    K = _finish(basis, su.rays(), forms, groups, with_dil, nthreads, progress, chunk, None,
                own_sets, rows)
    if record is not None:
        weights.record.clear()
        weights.record.update(record, data=forms.mom_out)
    return K


def _moment_request(basis, forms, groups, own_sets, elements):
    """Forms that record the stress moments of ``elements`` (the outer ones among them)."""
    ne = basis.mesh.t.shape[1]
    eptr, esets = own_sets
    pos = -np.ones(ne, np.int64)
    pos[groups.gel] = np.arange(groups.gel.size)
    els = elements[pos[elements] >= 0]
    sizes = eptr[pos[els] + 1] - eptr[pos[els]]
    slot = -np.ones(ne, np.int64)
    slot[els] = np.arange(els.size)
    ptr = np.concatenate([[0], np.cumsum(18 * sizes)]).astype(np.int64)
    cptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    cols = np.concatenate([esets[eptr[p]:eptr[p + 1]] for p in pos[els]]) if els.size \
        else np.zeros(0, np.int64)
    xs = np.ascontiguousarray(basis.doflocs[:, ::3].T, dtype=float)
    forms = forms._replace(mom_slot=slot, mom_xs=xs, mom_ptr=ptr, mom_out=np.zeros(int(ptr[-1])))
    return forms, dict(elements=els, ptr=ptr, cptr=cptr, cols=cols.astype(np.int64))


def pass2_groups(su: "Setup", group_size=None):
    """The groups pass 2 forms its rows over, and each element's own reach set.

    ``su`` has groups of one (the elements' own reach sets, in Morton order); groups of
    ``group_size`` consecutive elements (``DEFAULT_GROUP_SIZE`` for None) get the union of
    their sets, over which one dense dilatation product serves them all.  Returns
    ``(groups, (eptr, esets))``; the pattern is built from the elements' own sets, so it
    is the same for every group size.
    """
    g = su.groups
    size = DEFAULT_GROUP_SIZE if group_size is None else int(group_size)
    size = max(1, min(size, MAX_GROUP_SIZE))             # one mask bit per element
    if g.gptr.shape[0] - 1 != g.gel.shape[0]:
        raise ValueError("pass2_groups needs a Setup with groups of one element")
    own = (g.lptr, g.lsets)
    if size == 1:
        return g, own
    n = g.gel.size
    gptr = np.append(np.arange(0, n, size), n).astype(np.int64)
    uptr, usets = _kernels.group_unions(gptr, g.lptr, g.lsets, su.nsdofs)
    return _kernels.Groups(gptr, g.gel, uptr, usets), own


def _finish(basis, rays, forms, groups, with_dil, nthreads, progress, chunk, pairs,
            own_sets=None, rows=None):
    """Block pattern of the elements' reach sets, then pass 2 into it (:func:`_accumulate`).

    ``own_sets``: each element's own reach set ``(eptr, esets)`` (position in
    ``groups.gel``) when the groups hold several elements; None: the groups' sets.
    ``rows``: the scalar dofs whose rows are wanted (None: all); the others stay empty.
    """
    own = rays.edofs[groups.gel]                       # own dofs per element
    optr, osets = np.arange(0, own.size + 1, own.shape[1]), np.ascontiguousarray(own.ravel())
    if own_sets is None:
        own_sets = (groups.lptr, groups.lsets)
    lptr, lsets = own_sets
    ne, nloc = rays.edofs.shape
    if groups.gel.size < ne:
        # elements=: the y–y blocks land on the local pairs of every element a ray reaches,
        # outer or not; add one pattern group per element (own = reach = its dofs)
        loc = np.arange(1, ne + 1, dtype=np.int64) * nloc
        eds = np.ascontiguousarray(rays.edofs.ravel()).astype(np.int64)
        optr, osets = np.concatenate([optr, optr[-1] + loc]), np.concatenate([osets, eds])
        lptr, lsets = np.concatenate([lptr, lptr[-1] + loc]), np.concatenate([lsets, eds])
    keep = None
    if rows is not None:
        keep = np.zeros(basis.N // 3, dtype=bool)
        keep[rows] = True
    bptr, bind = block_pattern(basis.N // 3, optr, osets, lptr, lsets, with_dil, nthreads, keep)
    return _accumulate(basis, rays, forms, groups, bptr, bind, nthreads, progress, chunk, pairs,
                       own_sets, keep)


def _assemble_indicator(basis, model, quad, elements, nthreads, progress, chunk, rows=None):
    """The crude point-pair rule (``strategy="indicator"``), for comparison."""
    mesh = basis.mesh
    md = mesh_data(mesh)
    deg = element_degree(basis)
    delta = model.horizon
    if delta > md.extent:
        raise ValueError(f"horizon delta={delta:g} is larger than the mesh "
                         f"(largest bounding-box side {md.extent:g})")
    order = quad.resolved(deg)[0]
    X, Wq, lamq = outer_points(mesh, order)
    muv, cq = _coefficients(model, mesh, X)
    with_dil = bool(np.any(cq != 0.0))
    edofs = scalar_dofs(basis)
    B = ball_volume(delta)
    gptr, gel = element_groups(mesh, 1, outer_elements(mesh, elements))
    cptr, cand = _candidate_elements(mesh, X, delta)
    lptr, lsets = _candidate_dofs(edofs, cptr, cand, gel)
    empty = np.zeros((0, 3))
    rays = _kernels.Rays(md.A, md.nbr, edofs, deg, lamq, X, empty, np.zeros(0), np.zeros(0),
                         np.zeros(0), float(delta), 1)
    forms = _kernels.Forms(Wq, cq, muv, 15.0 / (2.0 * B), 3.0 / B, with_dil,
                           quad.dilatation == "element")
    return _finish(basis, rays, forms, _kernels.Groups(gptr, gel, lptr, lsets), with_dil, nthreads,
                   progress, chunk, (cptr, cand), None, rows)
