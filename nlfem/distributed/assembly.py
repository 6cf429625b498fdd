r"""Distributed assembly of the LPS form into a PETSc MPIAIJ matrix.

Every rank holds the mesh (replicated: O(N) memory, against O(N·nnz/row) for
the matrix) and

1. takes its elements from the partition (:func:`nlfem.distributed.partition.rcb_partition`
   by default) and builds its halo submesh (:mod:`nlfem.distributed.halo`);
2. assembles the contributions of its own outer points on that submesh with the
   serial kernels, ``K_r = nlfem.assemble(sub_basis, model_r, elements=own)``,
   which the partition property makes exact: ``Σ_r K_r = K``;
3. maps them to global dofs and to PETSc's contiguous numbering
   (:class:`nlfem.distributed.partition.Layout`) and adds them into an MPIAIJ
   matrix (block size 3) with ``ADD_VALUES``; PETSc moves the rows that other
   ranks own at ``assemblyEnd``.  The preallocation of each row is the sum of the
   per-rank counts of that row (exact on rows one rank touches, an upper bound
   on the rows two ranks share; ``MAT_FINAL_ASSEMBLY`` compacts the storage to
   the exact pattern).

Local–nonlocal coupling (``region=R``, :mod:`nlfem.coupling.splice`): the spliced
matrix ``K = P_N K_nl + (I − P_N) K_loc`` is assembled row block by row block:

* ``P_N K_nl``: rank r assembles the outer points of the elements it owns **among
  those the nonlocal rows N need** (:func:`nlfem.coupling.splice.outer_elements_for`
  evaluated on its own elements only; every needed outer element is assembled once,
  on its owner), on the halo submesh of those elements, and adds the rows of N;
* ``(I − P_N) K_loc``: rank r assembles the scikit-fem local stiffness
  (:func:`nlfem.fe.local_stiffness`) on a submesh of the elements touching the
  rows it owns outside N, and adds exactly those rows.

Interface variants (every registered :class:`nlfem.core.registry.InterfaceVariant`
that declares ``on_ranks``; the others are refused): no rank assembles a form on the
whole mesh.

* ``on_ranks="elements"`` (:func:`nlfem.interface.forms.interface_matrix`,
  ``"alali-gunzburger"``): the form is a sum over outer points: rank r calls it with its
  own elements (``elements=``) and adds the result (the rows of N with a region);
* ``on_ranks="rows"`` (:func:`nlfem.interface.corrected.corrected_matrix`,
  ``"corrected"``; the rows it may rebuild: its declared ``replaced_nodes``) replaces rows using the assembled rows of ``K``: after the
  matrix above is assembled, rank r reads the replaced rows it owns (with a region,
  those in N) back from PETSc, calls the form with those rows, ``K=`` them and
  (``needs_local_stiffness``) ``K_local=`` their local stiffness (assembled on the elements touching them), and
  adds the result (``MatAXPY``, the pattern grows by the fit stencils).

Surface models (``surface=``, :mod:`nlfem.surface`; every registered
:class:`nlfem.core.registry.SurfaceModel` that declares ``on_ranks``) come last, as in :func:`nlfem.core.assembly.add_models`: rank r reads back
the rows it owns (with a region, those in N) within the surface width of the free
boundary, and calls the form with ``rows=`` its own rows, ``K=`` those rows and, as the
model declares, ``K_local=`` their local stiffness and ``elements=`` the band elements whose outer
points reach its rows; the change on its rows is added (``MatAXPY``).  The mirrored
ray pass is thus split by rows: a band element near a cut between ranks is treated by
each rank whose rows it reaches.
"""
from __future__ import annotations

import inspect
import resource
import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import skfem

import dataclasses

from ..core._legacy import legacy_arguments, warn_legacy
from ..core.assembly import lps_matrix
from ..core.dofs import element_degree, scalar_dofs
from ..core.mesh import outer_elements_for
from ..core.model import LPS
from ..core.options import as_surface
from ..core.quadrature import outer_rule
from ..core.registry import check_region, interface_variant, refuse, region_kind, \
    surface_model, surface_weights
from ..core.threads import default_threads
from ..coupling.regions import element_mask, nonlocal_dofs, unwrap
from ..coupling.splice import check_constraints, surface_keywords
from ..interface.forms import band_dofs, resolve_halfwidth
from ..fe import local_stiffness
from ..surface.band import surface_band_elements, surface_dofs
from .backend import require_petsc
from .halo import Halo, check_halo_fits, dof_map, halo, submesh
from .partition import Layout, layout, rcb_partition

__all__ = ["DistributedMatrix", "assemble", "peak_memory_mib"]


def peak_memory_mib() -> float:
    """Peak resident memory of this process in MiB (``getrusage`` ``ru_maxrss``)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@dataclass
class DistributedMatrix:
    """A PETSc matrix assembled by :func:`assemble`, with its numbering.

    Attributes
    ----------
    mat
        ``petsc4py.PETSc.Mat`` (MPIAIJ, block size 3) in PETSc's numbering
        ``layout.perm``: scikit-fem dof ``i`` is PETSc row ``layout.perm[i]``.
    layout, halo
        The dof ownership and this rank's submesh (the halo of the outer elements it
        assembled; None when it assembled none, e.g. a rank far from a region).
    basis
        The global basis (scikit-fem numbering).
    stats
        This rank's figures: ``owned_elements`` (its part of the partition),
        ``outer_elements`` (those whose outer points it assembled: all it owns, or with a
        region those the nonlocal rows need), ``halo_elements``, ``halo_fraction``,
        ``local_elements`` (elements of its local stiffness submesh), ``local_nnz``
        (entries it contributed), ``offrank_nnz`` (those in rows other ranks own, sent by
        PETSc at assembly), ``rows`` (rows it owns), ``nnz`` (entries stored in them),
        ``nonlocal_rows`` (those in N),
        ``replaced_rows`` (rows rebuilt by a ``"rows"`` variant), times ``t_halo``,
        ``t_assemble``, ``t_local``, ``t_interface``, ``t_insert`` (wall seconds),
        ``cpu_assemble`` (CPU seconds of the kernels), ``threads`` and ``peak_mib``.
    symmetric
        False for the interface variants and for a region (the splice).
    """

    mat: object
    layout: Layout
    halo: Halo | None
    basis: object
    stats: dict = field(default_factory=dict)
    symmetric: bool = True

    @property
    def comm(self):
        return self.mat.getComm()

    def to_scipy(self, root: int = 0):
        """The whole matrix as ``scipy.sparse.csr_matrix`` in scikit-fem numbering on ``root``.

        Collective; returns None on the other ranks.  For tests and small problems.
        """
        MPI, _ = require_petsc()
        comm = self.comm.tompi4py()
        ip, ix, v = self.mat.getValuesCSR()
        lo, hi = self.mat.getOwnershipRange()
        parts = comm.gather((lo, hi, ip, ix, v), root=root)
        if comm.rank != root:
            return None
        N = self.basis.N
        parts.sort(key=lambda q: q[0])
        indptr = [np.zeros(1, np.int64)]
        off = 0
        for lo_, hi_, ip_, _, _ in parts:
            indptr.append(off + ip_[1:].astype(np.int64))
            off += int(ip_[-1])
        K = sp.csr_matrix((np.concatenate([q[4] for q in parts]),
                           np.concatenate([q[3] for q in parts]).astype(np.int64),
                           np.concatenate(indptr)), shape=(N, N))
        perm = self.layout.perm
        return K[perm][:, perm].tocsr()


def _restrict(spec, elements):
    """A coefficient spec restricted to the submesh elements (arrays are per element)."""
    if isinstance(spec, np.ndarray):
        return spec[elements]
    return spec


def form_restriction(form, variant: str) -> str:
    """How a form *could* be split over ranks, read from its signature: ``"elements"`` or
    ``"rows"`` (release 0.2's probe; the assembly reads the variant's declared
    :attr:`nlfem.core.registry.InterfaceVariant.on_ranks` instead).

    ``"elements"``: the form takes ``elements=`` (outer elements) and is a sum over
    them, so each rank passes its own; ``"rows"``: it takes ``rows=`` and ``K=`` and
    rebuilds those rows from the assembled ones, so each rank passes the rows it owns.
    ValueError for a form with neither keyword (it could only run on the whole mesh).
    """
    params = inspect.signature(form).parameters
    if "rows" in params and "K" in params:
        return "rows"
    if "elements" in params:
        return "elements"
    raise ValueError(f"variant {variant!r} cannot be assembled distributed: its form takes "
                     "neither elements= (a sum over outer elements) nor rows= with K= (rows "
                     "rebuilt from the assembled matrix)")


def replaced_nodes(variant: str, basis, model, geometry) -> np.ndarray:
    """Scalar dofs whose rows a ``"rows"`` variant may rebuild: what it declares
    (:attr:`nlfem.core.registry.InterfaceVariant.replaced_nodes`), all of them if nothing."""
    declared = interface_variant(variant).replaced_nodes
    if declared is not None:
        return np.asarray(declared(basis, model, geometry), dtype=np.int64)
    return np.arange(basis.N // 3)


def agreed(mcomm, fn):
    """``fn()`` on every rank; if it raises ValueError/RuntimeError on any, raise on all.

    Every rank raises the error of the lowest failing rank (so none waits in a
    collective call that the others never make).
    """
    try:
        out, err = fn(), None
    except (ValueError, RuntimeError) as exc:
        out, err = None, exc
    errs = mcomm.allgather(None if err is None else (type(err).__name__, str(err)))
    for e in errs:
        if e is not None:
            if err is not None and (type(err).__name__, str(err)) == e:
                raise err
            raise (ValueError if e[0] == "ValueError" else RuntimeError)(e[1])
    return out


def _outer_points_of(mesh, elements, order: int) -> np.ndarray:
    """Outer points ``(len(elements), nq, 3)`` of some elements (as :func:`outer_points`)."""
    lamq, _ = outer_rule(order)
    return np.ascontiguousarray(np.einsum("qb,cbe->eqc", lamq, mesh.p[:, mesh.t[:, elements]]))


def _vector_rows(nodes) -> np.ndarray:
    """Vector dofs ``3 g + k`` of scalar dofs ``g`` (sorted when ``nodes`` is)."""
    nodes = np.asarray(nodes, dtype=np.int64)
    return (3 * nodes[:, None] + np.arange(3)[None, :]).ravel()


def _rows_piece(K, rows_sk, cols_sk, perm, itype, keep=None):
    """Rows ``keep`` (positions, default all) of CSR ``K`` whose row ``i`` is dof
    ``rows_sk[i]`` and column ``j`` dof ``cols_sk[j]``, as a piece in PETSc numbering."""
    if keep is not None:
        K = K[keep]
        rows_sk = rows_sk[keep]
    K = sp.csr_matrix(K)
    K.eliminate_zeros()
    return perm[rows_sk], K.indptr, perm[cols_sk].astype(itype)[K.indices], K.data


def assemble(basis, model, quadrature=None, *, comm=None, partition=None, interface=None,
             surface=None, region=None, options=None, **deprecated) -> DistributedMatrix:
    r"""The matrix of :func:`nlfem.assemble` as a distributed PETSc matrix (collective).

    Parameters
    ----------
    basis, model
        As for :func:`nlfem.assemble`, the same on every rank (the whole mesh).
    comm
        ``petsc4py.PETSc.Comm`` (default ``PETSc.COMM_WORLD``).
    partition
        Rank of every element (default: recursive coordinate bisection,
        :func:`nlfem.distributed.partition.rcb_partition`).  ValueError when a
        rank gets no element.
    quadrature
        The quadrature (see :func:`nlfem.assemble`).
    interface
        :class:`nlfem.Interface` with any registered variant
        (:func:`nlfem.core.registry.variants`); each rank assembles the variant's form
        on its own elements or rows (module notes).
    region
        Where the nonlocal model is used (as for :func:`nlfem.assemble`): the spliced
        matrix ``P_N K_nl + (I − P_N) K_loc`` of :func:`nlfem.coupling.splice.splice_matrix`,
        each rank assembling the nonlocal work of its own elements that the rows N need
        and the local rows it owns.
    surface
        A free-surface model (as for :func:`nlfem.assemble`; every registered model that
        declares ``on_ranks``, i.e. ``"corrected"`` and ``"symmetric"``): applied last, each
        rank rebuilding the rows it owns (with a region, those in N) from the assembled
        ones (module notes).
    options
        :class:`nlfem.Options`; ``threads`` are per rank (default: the node's CPUs
        divided by the ranks on it).
    **deprecated
        Release 0.1's flat keywords, with a ``DeprecationWarning`` (as :func:`nlfem.assemble`).

    Returns
    -------
    DistributedMatrix
        ``mat`` equals the serial :func:`nlfem.assemble` with the same arguments up to
        round-off in the order of the sums (``K = Σ_r K_r``, ``K_r`` the serial form
        restricted to the outer points of rank r's elements, spliced and with the
        interface form as above).
    """
    MPI, PETSc = require_petsc()

    if deprecated:
        warn_legacy(deprecated)
    quad, iface, opts = legacy_arguments(deprecated, quadrature, interface, options)
    if not isinstance(model, LPS):
        raise ValueError(f"model must be an nlfem.LPS, got {type(model).__name__}")
    surf = as_surface(surface)
    if surf is not None:       # unknown names and models that cannot work on ranks fail here
        sform, s_optional = surface_keywords(surf, "assembled by nlfem.distributed",
                                             "on_ranks")
    variant = interface_variant(iface.variant) if iface is not None else None  # unknown names
    if variant is not None and variant.name != "plain":
        refuse(variant, "on_ranks", "be assembled on MPI ranks (nlfem.distributed)")
    form = variant.form if variant is not None else None
    if form is not None and iface.geometry is None:
        raise ValueError(f"variant {iface.variant!r} needs an interface (nlfem.Plane, ...)")
    kind = variant.on_ranks if form is not None else None
    if region is not None:
        rkind = region_kind(region)
        refuse(rkind, "on_ranks", "be assembled on MPI ranks (nlfem.distributed)")
        check_region(rkind, variant, None if surf is None else surface_model(surf.variant))
    deg = element_degree(basis)
    threads = opts.threads
    comm = comm or PETSc.COMM_WORLD
    mcomm = comm.tompi4py()
    rank, size = comm.getRank(), comm.getSize()
    mesh = basis.mesh
    delta = model.horizon
    N, ns = basis.N, basis.N // 3
    check_halo_fits(mesh, delta)
    if threads is None:     # share the node's CPUs among the ranks running on it
        node = mcomm.Split_type(MPI.COMM_TYPE_SHARED)
        threads = max(1, default_threads() // node.Get_size())
        node.Free()
    ropts = replace(opts, threads=threads)
    pint = PETSc.IntType
    t0 = time.perf_counter()
    part = rcb_partition(mesh, size) if partition is None else partition
    lay = layout(basis, part, size)
    perm = lay.perm
    own_el = np.flatnonzero(lay.part == rank)
    mine = lay.owner == rank                               # my scalar dofs
    edofs = scalar_dofs(basis)
    if region is None:
        is_n, outer = None, own_el
    else:
        is_n, outer = _coupling(basis, model, region, quad, deg, own_el, mine, iface, form,
                                mcomm)
    # 1. the nonlocal contributions of my outer elements (the rows of N with a region)
    hl, pieces, local_nnz = None, [], 0
    # the surface model's ray weights, set in the same pass (band of the whole mesh: the
    # submesh's cut through the partition is no free surface; the halo holds every ray)
    weights = agreed(mcomm, lambda: surface_weights(basis, model, surf, iface, quad))
    sub_weights = None
    if outer.size:
        hl = halo(mesh, outer, delta)
        sub_basis = skfem.Basis(hl.submesh, basis.elem)
        gdof = dof_map(sub_basis, basis, hl.elements)
        sub_model = LPS(delta, _restrict(model.lam, hl.elements), _restrict(model.mu, hl.elements))
        if weights is not None:
            in_band = weights.mask(mesh.t.shape[1])[hl.elements] != 0
            sub_weights = dataclasses.replace(weights, elements=np.flatnonzero(in_band))
    t1, c1 = time.perf_counter(), time.process_time()
    if outer.size:
        # with a region only the rows of N are formed (lps_matrix rows=: submesh scalar dofs)
        sub_rows = None if is_n is None else np.flatnonzero(is_n[gdof[0::3] // 3])
        Ks = lps_matrix(sub_basis, sub_model, quad, hl.owned_local, ropts, rows=sub_rows,
                        weights=sub_weights).tocsr()
        keep = None if is_n is None else np.flatnonzero(is_n[gdof // 3])
        pieces.append(_piece(Ks, perm[gdof], pint) if keep is None else
                      _rows_piece(Ks, gdof, gdof, perm, pint, keep))
        del Ks
    t2, c2 = time.perf_counter(), time.process_time()
    # 2. the rows a "rows" variant rebuilds (mine; in N with a region), local rows outside N
    replaced = np.zeros(ns, dtype=bool)
    if kind == "rows":
        replaced[agreed(mcomm, lambda: replaced_nodes(iface.variant, basis, model,
                                                      iface.geometry))] = True
        replaced &= mine if is_n is None else mine & is_n
    local = np.zeros(ns, dtype=bool) if is_n is None else mine & ~is_n
    K_loc_replaced, nloc_el = None, 0
    if (local | replaced).any():
        KL, gl, nloc_el = _local_on(basis, model, local | replaced)
        if local.any():
            pieces.append(_rows_piece(KL, gl, gl, perm, pint, np.flatnonzero(local[gl // 3])))
        if replaced.any():
            K_loc_replaced = _global_rows(KL, gl, replaced, N)
        del KL
    t3 = time.perf_counter()
    # 3. a form that is a sum over outer elements: my elements (the rows of N with a region)
    if kind == "elements":
        w = iface.band_halfwidth
        Kf = agreed(mcomm, lambda: form(basis, model, iface.geometry, variant=iface.variant,
                                        halfwidth=w, quadrature=quad, elements=own_el))
        Kf = sp.csr_matrix(Kf)
        ids = np.arange(N)
        keep = None if is_n is None else np.flatnonzero(is_n[ids // 3])
        pieces.append(_rows_piece(Kf, ids, ids, perm, pint, keep))
        del Kf
    t4 = time.perf_counter()
    local_nnz = sum(int(ptr[-1]) for _, ptr, _, _ in pieces)
    lo, hi = lay.row_range(rank)
    offrank = sum(int(np.diff(ptr)[(rows < lo) | (rows >= hi)].sum())
                  for rows, ptr, _, _ in pieces)
    A = _insert(PETSc, comm, pieces, lay, rank, N)
    del pieces
    t5 = time.perf_counter()
    # 4. a form that rebuilds rows from the assembled ones: my rows, read back from PETSc
    nrep = 0
    if kind == "rows":
        nrep = _rebuild_rows(PETSc, comm, mcomm, A, basis, model, iface, form, quad, lay,
                             rank, np.flatnonzero(replaced), K_loc_replaced)
    t6 = time.perf_counter()
    # 5. the surface model: my rows (in N with a region) rebuilt from the assembled ones
    nsurf = 0
    if surf is not None:
        own = np.flatnonzero(mine if is_n is None else mine & is_n)
        nsurf = _surface_rows(PETSc, comm, mcomm, A, basis, model, surf, sform, s_optional,
                              iface, quad, lay, rank, own, ropts, weights is not None)
    t7 = time.perf_counter()
    nnz_rows = int(A.getInfo(PETSc.Mat.InfoType.LOCAL)["nz_used"])
    stats = {"rank": rank, "ranks": size, "owned_elements": int(own_el.size),
             "outer_elements": int(outer.size),
             "halo_elements": int(hl.elements.size - outer.size) if hl is not None else 0,
             "halo_fraction": float(hl.halo_fraction) if hl is not None else 0.0,
             "local_elements": nloc_el, "local_nnz": local_nnz,
             "offrank_nnz": offrank, "rows": int(hi - lo), "nnz": nnz_rows,
             "nonlocal_rows": 3 * int(mine.sum() if is_n is None else (mine & is_n).sum()),
             "replaced_rows": 3 * nrep, "surface_rows": 3 * nsurf, "threads": int(threads),
             "t_halo": t1 - t0, "t_assemble": t2 - t1, "cpu_assemble": c2 - c1,
             "t_local": t3 - t2, "t_interface": (t4 - t3) + (t6 - t5), "t_insert": t5 - t4,
             "t_surface": t7 - t6,
             "peak_mib": peak_memory_mib()}
    symmetric = (iface is None or iface.variant == "plain") and (is_n is None or is_n.all()) \
        and (surf is None or surface_model(surf.variant).symmetric)
    return DistributedMatrix(mat=A, layout=lay, halo=hl, basis=basis, stats=stats,
                             symmetric=symmetric)


def _coupling(basis, model, region, quad, deg, own_el, mine, iface, form, mcomm):
    """``(is_n, outer)``: the nonlocal rows N (scalar-dof mask) and my outer elements N needs.

    The checks of :func:`nlfem.coupling.splice.splice_matrix` run on every rank: the
    interface band inside the region (the same mesh-wide test everywhere) and the
    constraint layer of the free nonlocal rows (each rank its own rows, the errors agreed).
    """
    mesh = basis.mesh
    ns = basis.N // 3
    edofs = scalar_dofs(basis)
    is_n = np.zeros(ns, dtype=bool)
    is_n[nonlocal_dofs(edofs, element_mask(mesh, region))] = True
    if form is not None:
        w = resolve_halfwidth(iface.band_halfwidth, model.horizon)
        band = band_dofs(basis, iface.geometry, w)
        outside = band[~is_n[band // 3]]
        if outside.size:
            raise ValueError(f"region must contain the interface band Γ_w (half-width {w:g}): "
                             f"{outside.size // 3 or 1} of its dofs are local rows; enlarge the "
                             "region (e.g. near(interface, r) with r > w + h)")
    order = quad.resolved(deg)[0]
    _, constrained = unwrap(region)
    if constrained is not None:
        mine_n = np.flatnonzero(mine & is_n)
        touch = np.zeros(ns, dtype=bool)
        touch[mine_n] = True
        X = np.zeros((mesh.t.shape[1], outer_rule(order)[0].shape[0], 3))
        near = np.flatnonzero(touch[edofs].any(axis=1))     # the only X the check reads
        X[near] = _outer_points_of(mesh, near, order)
        agreed(mcomm, lambda: check_constraints(basis, model, mine_n, constrained, X))
        del X
    support = is_n[edofs].any(axis=1)
    X_own = _outer_points_of(mesh, own_el, order)
    return is_n, own_el[outer_elements_for(mesh, support, model.horizon, X_own)]


def _rebuild_rows(PETSc, comm, mcomm, A, basis, model, iface, form, quad, lay, rank, nodes,
                  K_loc):
    """Add the rows a ``"rows"`` variant rebuilds at my ``nodes`` to ``A`` (collective).

    The assembled rows are read back (``MatCreateSubMatrices``), handed to the form in
    scikit-fem numbering (``K=``, ``K_local=`` where it takes it, ``rows=``) and its
    result added with ``MatAXPY`` (different pattern: the fits reach farther than ``K``).
    Returns the number of nodes rebuilt here.
    """
    N = basis.N
    pint = PETSc.IntType
    rows = _vector_rows(nodes)
    K = _read_rows(PETSc, A, lay, rows, N)
    kw = dict(variant=iface.variant, halfwidth=iface.band_halfwidth, quadrature=quad, K=K,
              rows=rows)
    if interface_variant(iface.variant).needs_local_stiffness:
        kw["K_local"] = K_loc if K_loc is not None else sp.csr_matrix((N, N))
    M = agreed(mcomm, lambda: form(basis, model, iface.geometry, **kw))
    del K
    ids = np.arange(N)
    piece = _rows_piece(sp.csr_matrix(M), ids, ids, lay.perm, pint, rows)
    Mp = _insert(PETSc, comm, [piece], lay, rank, N)
    A.axpy(1.0, Mp, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    Mp.destroy()
    return int(nodes.size)


def _read_rows(PETSc, A, lay: Layout, rows, N: int) -> sp.csr_matrix:
    """Rows ``rows`` (scikit-fem dofs) of the assembled ``A`` as an N × N CSR matrix in
    scikit-fem numbering, the other rows empty (``MatCreateSubMatrices``; collective)."""
    pint = PETSc.IntType
    rows = np.asarray(rows, dtype=np.int64)
    prow = lay.perm[rows]
    order = np.argsort(prow)
    rows, prow = rows[order], prow[order]
    isr = PETSc.IS().createGeneral(prow.astype(pint), comm=PETSc.COMM_SELF)
    isc = PETSc.IS().createStride(N, 0, 1, comm=PETSc.COMM_SELF)
    (S,) = A.createSubMatrices(isr, isc)
    ip, ix, v = S.getValuesCSR()
    for obj in (S, isr, isc):
        obj.destroy()
    sk_of = np.argsort(lay.perm)                            # scikit-fem dof of each PETSc dof
    return sp.csr_matrix((v, (np.repeat(rows, np.diff(ip)), sk_of[ix])), shape=(N, N))


def _local_on(basis, model, touch):
    """``(KL, gl, nelems)``: the local stiffness on the submesh of the elements touching the
    scalar dofs ``touch`` (a mask), ``gl`` the global dof of each submesh dof."""
    els = np.flatnonzero(touch[scalar_dofs(basis)].any(axis=1))
    sub, _ = submesh(basis.mesh, els)
    sb = skfem.Basis(sub, basis.elem)
    gl = dof_map(sb, basis, els)
    return local_stiffness(sb, _restrict(model.lam, els), _restrict(model.mu, els)), gl, \
        int(els.size)


def _global_rows(KL, gl, rows, N: int) -> sp.csr_matrix:
    """The rows of the scalar dofs ``rows`` (a mask) of a submesh matrix ``KL`` (global dofs
    ``gl``) as an N × N CSR matrix in scikit-fem numbering, the other rows empty."""
    r = np.flatnonzero(rows[gl // 3])
    KLr = KL[r].tocoo()
    return sp.csr_matrix((KLr.data, (gl[r][KLr.row], gl[KLr.col])), shape=(N, N))


def _local_rows(basis, model, nodes) -> sp.csr_matrix:
    """The local stiffness rows of the scalar dofs ``nodes`` (all three components), N × N in
    scikit-fem numbering, assembled on the elements touching them only."""
    N = basis.N
    if len(nodes) == 0:
        return sp.csr_matrix((N, N))
    touch = np.zeros(N // 3, dtype=bool)
    touch[nodes] = True
    KL, gl, _ = _local_on(basis, model, touch)
    return _global_rows(KL, gl, touch, N)


def _surface_rows(PETSc, comm, mcomm, A, basis, model, surf, form, optional, iface, quad,
                  lay, rank, own, opts, weighted=False) -> int:
    """Apply the surface model to my rows ``own`` (scalar dofs) of ``A`` (collective).

    The rows the form reads (those within ``surf.width`` of the free boundary) are read
    back from PETSc; the form is called with ``rows=own``, ``K=`` those rows and, where
    it takes them, ``K_local=`` their local stiffness and ``elements=`` the band elements
    with an outer point within δ of the supports of ``own`` (so that these rows get
    every mirrored ray they have in the serial form); the change it makes to my rows
    is added (``MatAXPY``).  ``weighted``: ``A`` was assembled with the model's ray
    weights (one pass), passed on to the form.  Returns the number of rows (scalar dofs)
    it may rebuild.
    """
    N, ns = basis.N, basis.N // 3
    delta = model.horizon
    read = np.intersect1d(own, surface_dofs(basis, delta, surf.width, surf.facets)) \
        if own.size else own
    K = _read_rows(PETSc, A, lay, _vector_rows(read), N)
    kw = dict(K=K, quadrature=quad, options=opts, rows=own)
    if iface is not None:
        kw["interface"] = iface
    if weighted:
        kw["weighted"] = True
    if own.size and "K_local" in optional:
        kw["K_local"] = _local_rows(basis, model, read)
    if own.size and "elements" in optional and not weighted:
        support = np.zeros(ns, dtype=bool)
        support[own] = True
        support = support[scalar_dofs(basis)].any(axis=1)
        band = surface_band_elements(basis.mesh, delta, surf.facets)
        X = _outer_points_of(basis.mesh, band, quad.resolved(element_degree(basis))[0])
        kw["elements"] = band[outer_elements_for(basis.mesh, support, delta, X)] \
            if band.size else band

    def rebuilt():
        if own.size == 0:
            return sp.csr_matrix((N, N))
        return sp.csr_matrix(form(basis, model, surf, **kw)) - K

    M = agreed(mcomm, rebuilt)
    del K
    ids = np.arange(N)
    piece = _rows_piece(M, ids, ids, lay.perm, PETSc.IntType, _vector_rows(own))
    Mp = _insert(PETSc, comm, [piece], lay, rank, N)
    A.axpy(1.0, Mp, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    Mp.destroy()
    return int(read.size)


def _piece(K, rowmap, itype):
    """CSR ``K`` as ``(rows, indptr, cols, values)``, rows and columns renumbered by ``rowmap``.

    The columns are built in PETSc's integer type (4 bytes per entry for 32-bit PETSc).
    """
    return rowmap, K.indptr, rowmap.astype(itype)[K.indices], K.data


def _row_counts(rows, ptr, cols, bounds, chunk=1 << 20):
    """Entries per row in the row owner's diagonal block and off it (row blocks of ~chunk)."""
    dcount = np.zeros(rows.size)
    row_owner = np.searchsorted(bounds, rows, side="right") - 1
    r0 = 0
    while r0 < rows.size:
        r1 = int(np.searchsorted(ptr, ptr[r0] + chunk, side="right"))
        r1 = min(max(r1, r0 + 1), rows.size)
        seg = slice(ptr[r0], ptr[r1])
        row_of = np.repeat(np.arange(r0, r1), np.diff(ptr[r0:r1 + 1]))
        diag = (np.searchsorted(bounds, cols[seg], side="right") - 1) == row_owner[row_of]
        dcount[r0:r1] = np.bincount(row_of - r0, weights=diag, minlength=r1 - r0)
        r0 = r1
    return dcount, np.diff(ptr) - dcount


def _insert(PETSc, comm, pieces, lay: Layout, rank: int, N: int):
    """An MPIAIJ matrix (bs 3) with this rank's contributions added (PETSc numbering).

    ``pieces``: ``(rows, indptr, cols, values)`` in PETSc numbering (rows may be any
    rank's).  Row ``i`` is preallocated with the sum over ranks and pieces of the
    entries they add to it, split into the owner's diagonal and off-diagonal block.
    """
    lo, hi = lay.row_range(rank)
    nloc = hi - lo
    bounds = 3 * lay.start
    pint = PETSc.IntType
    vecs = [PETSc.Vec().createMPI((nloc, N), comm=comm) for _ in range(2)]
    for v in vecs:
        v.set(0.0)
    for rows, ptr, cols, _ in pieces:
        if rows.size == 0:
            continue
        dcount, ocount = _row_counts(rows, ptr, cols, bounds)
        vecs[0].setValues(rows.astype(pint), dcount, addv=PETSc.InsertMode.ADD_VALUES)
        vecs[1].setValues(rows.astype(pint), ocount, addv=PETSc.InsertMode.ADD_VALUES)
    counts = []
    for v in vecs:
        v.assemblyBegin()
        v.assemblyEnd()
        counts.append(np.rint(v.getArray()).astype(pint))
        v.destroy()
    d = np.minimum(counts[0], nloc).astype(pint)
    o = np.minimum(counts[1], N - nloc).astype(pint)
    A = PETSc.Mat().create(comm=comm)
    A.setSizes(((nloc, N), (nloc, N)), bsize=3)
    A.setType(PETSc.Mat.Type.AIJ)
    A.setPreallocationNNZ((d, o))
    A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
    for rows, ptr, cols, vals in pieces:
        if rows.size:
            A.setValuesIJV(ptr.astype(pint), cols, vals,
                           addv=PETSc.InsertMode.ADD_VALUES, rowmap=rows.astype(pint))
    A.assemblyBegin()
    A.assemblyEnd()
    return A
