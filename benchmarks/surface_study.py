"""The surface models (``surface="corrected"``, ``"symmetric"``) against plain LPS and local FE.

Issue 17, part 2.  Parts (numbers into ``benchmarks/surface_study.json``, tables into
``docs/surfaces.md`` between ``<!-- surfaces:start -->`` and ``<!-- surfaces:end -->``
with ``--write``):

* **bar**: the free-surface patch test.  Bar [0, 1] × [0, 0.5]², meshed from
  x = −2δ (the constraint layer x < 0 carries the exact solution), traction
  (σ₀, 0, 0) on the far face, every other face free, E = 1, ν = 0.3, δ = 2h; the
  exact solution is affine (uniaxial stress, lateral contraction −ν σ₀/E).  Meshes:
  structured, jittered (interior vertices moved by up to 0.2 h in each coordinate)
  and oblique (the far face is the plane x = 1 + 0.3 y: the mesh sheared).
* **cantilever**: 2 × 0.5 × 0.5, clamped by the layer x ≤ 0 (u = 0), transverse end
  traction (0, 0, −τ) on x = 2, δ = 2h.  Relative L² difference on the body to local
  P1 on the same mesh and to a fine local P2 reference (h = 1/16), rates in h.
* **plate**: a plate 2 × 1 × 0.25 with a cylindrical hole (radius 0.2) through its
  thickness (Gmsh, :func:`plate_mesh`), clamped by the layer x ∈ [−2δ, 0] (u = 0),
  traction (1, 0, 0) on x = 2, all other faces and the hole free, δ = 2h, h = 1/8 …
  1/20: plain LPS, ``"corrected"`` and ``"symmetric"`` against local P1 on the same mesh
  and local P2 on the finest (issue 17, acceptance test 2).
* **composite**: tutorial 5's inclusion (unit cube, sphere of radius 0.25, E = 10 in
  1, ν = 0.3; :func:`composite_mesh`) clamped by the slab z ∈ [−2δ, 0], traction
  (0, 0, −0.02) on z = 1, lateral faces free, δ = 1.5 h: plain LPS, the corrected
  interface alone and with ``surface="corrected"``, and the same without the
  inclusion, against local P1 and local P2, in the cube and in the band |d| < 2δ
  (issue 17, acceptance test 4).
* **cube**: the first six elastic eigenvalues (7th–12th) of the free unit cube at
  δ = 2h, generalized problem ``K v = ω² M v`` with the P1 mass matrix; relative to
  local P1 on the same mesh and to local P2 on the same mesh (≈ the continuum).
* **cost**: the correction's time against the plain assembly on the free cube at
  12³ and 16³ cells, δ = 2h (issue 17, acceptance test 5); every size in fresh
  processes (``--processes``, default 3), timed by the rule of ``benchmarks/timing.py``
  (≈ 4 min a process at 16³ on 2 idle cores).

    python benchmarks/surface_study.py --write            # all parts (indicative times)
    python benchmarks/surface_study.py --part bar cube    # some parts; the others' JSON reused
    python benchmarks/surface_study.py --quick            # the smallest cases only

Run the parts one at a time (``--part plate --write``).  Measured on 2 shared cores:
plate 455 s (load ≈ 2) to 709 s, composite 754 s (both with a load average ≈ 7).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem

import nlfem
import nlfem.app.meshes
import nlfem.loads
import nlfem.surface  # noqa: F401  (registers the surface models)
from nlfem.core.options import Surface
from nlfem.fe import interpolate, local_stiffness
from nlfem.solve import solve

ROOT = pathlib.Path(__file__).resolve().parents[1]
JSON = pathlib.Path(__file__).with_suffix(".json")
DOC = ROOT / "docs" / "surfaces.md"
START, END = "<!-- surfaces:start -->", "<!-- surfaces:end -->"
E, NU = 1.0, 0.3
LAM, MU = nlfem.lame_from_young(E, NU)

#: the models compared: name → Surface (None: plain LPS)
MODELS = {"plain": None,
          "corrected": Surface("corrected"),
          "corrected, plain weights": Surface("corrected", weights="plain"),
          "corrected, all rows": Surface("corrected", width=float("inf")),
          "symmetric": Surface("symmetric"),
          "exact": Surface("exact")}
#: the models a run computes (``--models``; default all): rows of the others are kept from
#: the stored JSON
SELECTED = list(MODELS)


def selected():
    """``(name, Surface)`` of the models this run computes."""
    return [(k, v) for k, v in MODELS.items() if k in SELECTED]


# --------------------------------------------------------------------------- meshes
def box_mesh(lengths, h, x0=0.0, jitter=0.0, shear=0.0, seed=0):
    """Tetrahedral box [x0, Lx] × [0, Ly] × [0, Lz] of spacing ``h`` (init_tensor).

    ``jitter``: interior vertices moved by uniform(−jitter h, jitter h) per coordinate;
    ``shear``: x += shear · y · (x − x0)/(Lx − x0), so that the face x = Lx becomes
    the plane x = Lx + shear · y while x = x0 stays.
    """
    Lx, Ly, Lz = lengths
    grids = [np.linspace(x0, Lx, int(round((Lx - x0) / h)) + 1),
             np.linspace(0, Ly, int(round(Ly / h)) + 1), np.linspace(0, Lz, int(round(Lz / h)) + 1)]
    m = skfem.MeshTet.init_tensor(*grids)
    p = m.p.copy()
    if jitter:
        inner = np.ones(p.shape[1], bool)
        inner[m.boundary_nodes()] = False
        rng = np.random.default_rng(seed)
        p[:, inner] += jitter * h * rng.uniform(-1, 1, (3, int(inner.sum())))
    if shear:
        p[0] = p[0] + shear * p[1] * (p[0] - x0) / (Lx - x0)
    return skfem.MeshTet(p, m.t)


def _gmsh_tets(name, build, h):
    """Mesh the OCC model that ``build(occ)`` creates with Gmsh (size ``h``, as
    :func:`nlfem.app.meshes.sphere_inclusion`); ``build`` returns ``{subdomain: [volume
    tags]}`` after fragmenting, and these become the subdomains of the ``MeshTet``."""
    import gmsh

    started = gmsh.isInitialized()
    if not started:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add(name)
        groups = build(gmsh.model.occ)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.5 * h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        p = coords.reshape(-1, 3).T
        index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        index[tags.astype(np.int64)] = np.arange(tags.size)
        blocks, sub, offset = [], {}, 0
        for group, vtags in groups.items():
            elems = []
            for vt in vtags:
                etypes, _, enodes = gmsh.model.mesh.getElements(3, vt)
                for et, en in zip(etypes, enodes):
                    assert et == 4, f"gmsh element type {et}"
                    elems.append(index[en.astype(np.int64)].reshape(-1, 4).T)
            t = np.hstack(elems)
            blocks.append(t)
            sub[group] = np.arange(offset, offset + t.shape[1])
            offset += t.shape[1]
        gmsh.model.remove()
    finally:
        if not started:
            gmsh.finalize()
    t = np.hstack(blocks)
    used = np.unique(t)
    remap = np.full(p.shape[1], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    mesh = skfem.MeshTet(np.ascontiguousarray(p[:, used]), np.ascontiguousarray(remap[t]))
    return mesh.with_subdomains(sub)


#: the plate with a hole: L × W × T, hole of radius PLATE_R through the thickness at (L/2, W/2)
PLATE = (2.0, 1.0, 0.25)
PLATE_R = 0.2


def plate_mesh(h, layer):
    """The plate [0, L] × [0, W] × [0, T] with a cylindrical hole through its thickness,
    and the slab [−layer, 0) × [0, W] × [0, T] (subdomains ``"body"`` and ``"layer"``; the
    mesh conforms to x = 0; no layer when ``layer = 0``)."""
    L, W, T = PLATE

    def build(occ):
        body = occ.addBox(0, 0, 0, L, W, T)
        hole = occ.addCylinder(L / 2, W / 2, 0, 0, 0, T, PLATE_R)
        cut, _ = occ.cut([(3, body)], [(3, hole)])
        if layer > 0:
            slab = occ.addBox(-layer, 0, 0, layer, W, T)
            out, _ = occ.fragment(cut, [(3, slab)])
        else:
            out = cut
        occ.synchronize()
        vols = [t for d, t in out if d == 3]
        left = [t for t in vols if occ.getCenterOfMass(3, t)[0] < 0]
        return {"body": [t for t in vols if t not in left], **({"layer": left} if left else {})}

    return _gmsh_tets("plate", build, h)


#: the composite specimen: tutorial 5's unit cube with a sphere of radius 0.25, ten times stiffer
SPHERE_R = 0.25


def composite_mesh(h, layer, radius=SPHERE_R):
    """The unit cube with a sphere of ``radius`` at its centre and the slab
    [0, 1]² × [−layer, 0) below it: subdomains ``"matrix"`` (the cube outside the sphere
    and the slab) and ``"inclusion"``; the mesh conforms to z = 0 and to the sphere."""
    vball = 4.0 / 3.0 * np.pi * radius ** 3

    def build(occ):
        cube = occ.addBox(0, 0, 0, 1, 1, 1)
        ball = occ.addSphere(0.5, 0.5, 0.5, radius)
        tools = [(3, ball)] + ([(3, occ.addBox(0, 0, -layer, 1, 1, layer))] if layer > 0 else [])
        out, _ = occ.fragment([(3, cube)], tools)
        occ.synchronize()
        vols = [t for d, t in out if d == 3]
        inc = min(vols, key=lambda t: abs(occ.getMass(3, t) - vball))
        return {"matrix": [t for t in vols if t != inc], "inclusion": [inc]}

    return _gmsh_tets("composite", build, h)


def vector_basis(mesh, degree=1):
    el = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh, skfem.ElementVector(el))


def facet_load(basis, facets, t):
    """``F_i = ∫ t · φ_i ds`` over ``facets`` (scikit-fem FacetBasis; t a constant vector)."""
    fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets)
    tv = np.asarray(t, dtype=float)

    @skfem.LinearForm
    def load(v, w):
        return tv[0] * v[0] + tv[1] * v[1] + tv[2] * v[2]

    return load.assemble(fb)


def traction_stress_load(basis, facets, sigma):
    """``F_i = ∫ σ n · φ_i ds`` for a constant stress ``σ`` (3, 3) over ``facets``."""
    fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets)
    S = np.asarray(sigma, dtype=float)

    @skfem.LinearForm
    def load(v, w):
        n = w.n
        t = [sum(S[i, j] * n[j] for j in range(3)) for i in range(3)]
        return t[0] * v[0] + t[1] * v[1] + t[2] * v[2]

    return load.assemble(fb)


def face_facets(mesh, predicate):
    """Boundary facets whose midpoints satisfy ``predicate(mid)``."""
    bf = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
    return bf[predicate(mid)]


def matrix(basis, model, surface, K=None):
    """The model's matrix (plain LPS when ``surface`` is None), reusing ``K`` when given."""
    if K is None:
        return nlfem.assemble(basis, model, surface=surface)
    if surface is None:
        return K
    from nlfem.core.registry import surface_form

    return surface_form(surface.variant)(basis, model, surface, K=K)


def rel_l2(basis, u, ref, elements=None):
    """Relative L² norm of ``u − ref`` (ref: dof vector on ``basis`` or values at its quadrature points)."""
    uq = np.asarray(basis.interpolate(u))
    rq = np.asarray(basis.interpolate(ref)) if np.ndim(ref) == 1 else ref
    dx = basis.dx
    sel = slice(None) if elements is None else elements
    num = (((uq - rq) ** 2).sum(axis=0) * dx)[sel].sum()
    den = ((rq ** 2).sum(axis=0) * dx)[sel].sum()
    return float(np.sqrt(num / den))


# --------------------------------------------------------------------------- bar
def bar_case(n, kind="structured", degree=1, section=0.5, length=1.0):
    """The bar scene at h = 1/n: (basis, model, load F, prescribed dofs D, exact dof vector).

    ``section``, ``length``: side of the square cross-section and length of the body
    (0.5 and 1: issue 17's bar; a larger block has rows whose stencil reaches no face,
    which stay plain rows of the corrected model).
    """
    h = 1.0 / n
    delta = 2 * h
    shear = 0.3 if kind == "oblique" else 0.0
    mesh = box_mesh((length, section, section), h, x0=-2 * delta,
                    jitter=0.2 if kind == "jittered" else 0.0, shear=shear)
    basis = vector_basis(mesh, degree)
    model = nlfem.LPS(delta, LAM, MU)
    s0 = 1.0
    far = face_facets(mesh, lambda m: np.abs(m[0] - length - shear * m[1]) < 1e-9)
    F = traction_stress_load(basis, far, np.diag([s0, 0.0, 0.0]))

    def exact(x):
        return np.stack([s0 / E * x[0], -NU * s0 / E * x[1], -NU * s0 / E * x[2]])

    D = np.flatnonzero(basis.doflocs[0] < -1e-9 * h)
    return basis, model, F, D, interpolate(basis, exact)


def end_ratio(basis, u, uI, shear=0.0, length=1.0):
    """Mean x-displacement of the loaded face's dofs over the exact one."""
    X = basis.doflocs
    on = np.flatnonzero((np.arange(basis.N) % 3 == 0)
                        & (np.abs(X[0] - length - shear * X[1]) < 1e-9))
    return float(u[on].mean() / uI[on].mean())


def bar_part(cases):
    """``cases``: (n, kind, P, section, length) tuples; every model of :data:`MODELS` on each."""
    rows = []
    for n, kind, degree, section, length in cases:
        basis, model, F, D, uI = bar_case(n, kind, degree, section, length)
        t0 = time.perf_counter()
        K = nlfem.assemble(basis, model)
        t_plain = time.perf_counter() - t0
        free = np.setdiff1d(np.arange(basis.N), D)
        for name, surf in selected():
            t0 = time.perf_counter()
            A = matrix(basis, model, surf, K)
            t_model = time.perf_counter() - t0
            u, _ = solve(A, F, D, uI, method="direct", symmetric=False)
            res = A @ uI - F
            rows.append(dict(kind=kind, P=degree, n=n, h=1.0 / n, section=section, length=length,
                             dofs=int(basis.N), model=name, err=rel_l2(basis, u, uI),
                             res=float(np.abs(res[free]).max() / np.abs(F).max()),
                             end=end_ratio(basis, u, uI, 0.3 if kind == "oblique" else 0.0,
                                           length),
                             t_plain=t_plain, t_model=t_model))
            print(rows[-1], flush=True)
    return rows


# --------------------------------------------------------------------------- cantilever
TAU = 1e-2


def cantilever_case(n, degree=1):
    h = 1.0 / n
    delta = 2 * h
    mesh = box_mesh((2.0, 0.5, 0.5), h, x0=-2 * delta)
    basis = vector_basis(mesh, degree)
    model = nlfem.LPS(delta, LAM, MU)
    F = facet_load(basis, face_facets(mesh, lambda m: np.abs(m[0] - 2.0) < 1e-9), (0, 0, -TAU))
    D = np.flatnonzero(basis.doflocs[0] < 1e-9 * h)
    return basis, model, F, D


def cantilever_reference(n_ref):
    """Local P2 on the body [0, 2] × [0, 0.5]² clamped at x = 0 (h = 1/n_ref): (basis, u)."""
    mesh = box_mesh((2.0, 0.5, 0.5), 1.0 / n_ref)
    basis = vector_basis(mesh, 2)
    K = local_stiffness(basis, LAM, MU)
    F = facet_load(basis, face_facets(mesh, lambda m: np.abs(m[0] - 2.0) < 1e-9), (0, 0, -TAU))
    D = np.flatnonzero(basis.doflocs[0] < 1e-9)
    u, _ = solve(K, F, D, np.zeros(basis.N), method="direct")
    return basis, u


def _at_points(ref_basis, u_ref, basis, elements):
    """The reference field at the quadrature points of ``elements`` of ``basis``: (3, ne, nq)."""
    X = basis.mapping.F(basis.X)                      # (3, ne, nq)
    shape = X.shape
    pts = X[:, elements].reshape(3, -1)
    vals = (ref_basis.probes(pts) @ u_ref).reshape(3, -1)
    out = np.zeros(shape)
    out[:, elements] = vals.reshape(3, len(elements), shape[2])
    return out


def probes(basis, x, k=12):
    """The matrix that evaluates a field of ``basis`` at the points ``x`` (3, n).

    As ``basis.probes(x)``, but each point goes to the one of its ``k`` nearest elements
    (by centroid) whose smallest barycentric coordinate is largest, so a point just
    outside the mesh (a chord of a curved face of a coarser mesh) gets the nearest
    element's polynomial extended, instead of scikit-fem's search over every element."""
    from scipy.spatial import cKDTree

    mesh = basis.mesh
    cand = cKDTree(mesh.p[:, mesh.t].mean(axis=1).T).query(x.T, k)[1]        # (n, k)
    best, cells = np.full(x.shape[1], -np.inf), np.zeros(x.shape[1], dtype=np.int64)
    for j in range(k):
        X = basis.mapping.invF(x[:, :, None], tind=cand[:, j])[:, :, 0]      # (3, n)
        lo = np.minimum(X.min(axis=0), 1.0 - X.sum(axis=0))
        better = lo > best
        best[better], cells[better] = lo[better], cand[better, j]
    pts = basis.mapping.invF(x[:, :, None], tind=cells)
    phis = np.array([basis.elem.gbasis(basis.mapping, pts, i, tind=cells)[0]
                     for i in range(basis.Nbfun)]).flatten()
    rows = np.tile(np.arange(3 * x.shape[1]), basis.Nbfun)
    cols = basis.element_dofs[:, np.tile(cells, 3)].flatten()
    return sp.coo_matrix((phis, (rows, cols)), shape=(3 * x.shape[1], basis.N)).tocsr()


def at_points(ref_basis, u_ref, basis, elements):
    """The reference field at the quadrature points of ``elements`` of ``basis``: (3, ne, nq)
    (zero on the other elements)."""
    X = basis.mapping.F(basis.X)                      # (3, ne, nq)
    pts = X[:, elements].reshape(3, -1)
    out = np.zeros(X.shape)
    out[:, elements] = (probes(ref_basis, pts) @ u_ref).reshape(3, len(elements), X.shape[2])
    return out


def solve_model(A, F, D, basis, model, x0=None, symmetric=False):
    """Direct solve up to DIRECT_DOFS free dofs, else CG (symmetric) or GMRES preconditioned
    by AMG on the local elasticity (``nlfem.solve.solve(..., preconditioner="local")``)."""
    x0 = np.zeros(basis.N) if x0 is None else x0
    if basis.N - len(D) <= DIRECT_DOFS:
        return solve(A, F, D, x0, method="direct", symmetric=symmetric)[0]
    u, info = solve(A, F, D, x0, method="cg" if symmetric else "gmres", tol=1e-10,
                    maxiter=3000, basis=basis, model=model, symmetric=symmetric)
    return u


#: the plate's meshes (h = 1/n; the reference is local P2 at the last) and the composite's sizes
PLATE_NS = (8, 12, 16, 20)
COMPOSITE_HS = (0.1, 0.08, 0.065)
#: the largest free system solved directly (SuperLU); larger ones by AMG-preconditioned CG or GMRES
DIRECT_DOFS = 9000


# --------------------------------------------------------------------------- plate with a hole
SIGMA_PLATE = 1.0
PLATE_MODELS = ("plain", "corrected", "symmetric", "exact")


def plate_case(n, layer_factor=2.0):
    """The plate at h = 1/n, δ = 2h: (basis, model, F, D, body elements)."""
    h = 1.0 / n
    delta = 2 * h
    mesh = plate_mesh(h, layer_factor * delta)
    basis = vector_basis(mesh)
    model = nlfem.LPS(delta, LAM, MU)
    F = nlfem.loads.traction_load(basis, lambda m: np.abs(m[0] - PLATE[0]) < 1e-9,
                                  [SIGMA_PLATE, 0.0, 0.0])
    D = np.flatnonzero(basis.doflocs[0] < 1e-9 * h)
    return basis, model, F, D, mesh.subdomains["body"]


def plate_reference(n_ref):
    """Local P2 on the plate without the slab (h = 1/n_ref), clamped at x = 0: (basis, u)."""
    mesh = plate_mesh(1.0 / n_ref, 0.0)
    basis = vector_basis(mesh, 2)
    K = local_stiffness(basis, LAM, MU)
    F = nlfem.loads.traction_load(basis, lambda m: np.abs(m[0] - PLATE[0]) < 1e-9,
                                  [SIGMA_PLATE, 0.0, 0.0])
    D = np.flatnonzero(basis.doflocs[0] < 1e-9)
    model = nlfem.LPS(2.0 / n_ref, LAM, MU)
    return basis, solve_model(K, F, D, basis, model, symmetric=True)


def plate_part(ns, n_ref=None):
    """Plain LPS and the surface models against local P1 (same mesh) and local P2 (finest h)."""
    t0 = time.perf_counter()
    ref_basis, u_ref = plate_reference(n_ref or ns[-1])
    print(f"plate reference: {ref_basis.N} P2 dofs, {time.perf_counter() - t0:.0f} s", flush=True)
    rows = []
    for n in ns:
        t0 = time.perf_counter()
        basis, model, F, D, body = plate_case(n)
        Kl = local_stiffness(basis, LAM, MU)
        u_loc = solve_model(Kl, F, D, basis, model, symmetric=True)
        ref_q = at_points(ref_basis, u_ref, basis, body)
        ends = np.flatnonzero((np.arange(basis.N) % 3 == 0)
                              & (np.abs(basis.doflocs[0] - PLATE[0]) < 1e-9))
        common = dict(n=n, h=1.0 / n, mesh_h=nlfem.app.meshes.mesh_size(basis.mesh),
                      tets=int(basis.mesh.t.shape[1]), dofs=int(basis.N))
        rows.append(dict(common, model="local P1", vs_local=0.0,
                         vs_ref=rel_l2(basis, u_loc, ref_q, body), end=float(u_loc[ends].mean())))
        K = nlfem.assemble(basis, model)
        for name in [m for m in PLATE_MODELS if m in SELECTED]:
            t1 = time.perf_counter()
            A = matrix(basis, model, MODELS[name], K)
            u = solve_model(A, F, D, basis, model, symmetric=not name.startswith("corrected"))
            rows.append(dict(common, model=name, vs_local=rel_l2(basis, u, u_loc, body),
                             vs_ref=rel_l2(basis, u, ref_q, body), end=float(u[ends].mean()),
                             seconds=time.perf_counter() - t1))
            print(rows[-1], flush=True)
        print(f"plate n={n}: {time.perf_counter() - t0:.0f} s", flush=True)
    ref_end = np.flatnonzero((np.arange(ref_basis.N) % 3 == 0)
                             & (np.abs(ref_basis.doflocs[0] - PLATE[0]) < 1e-9))
    return dict(rows=rows, n_ref=int(n_ref or ns[-1]), ref_dofs=int(ref_basis.N),
                ref_end=float(u_ref[ref_end].mean()))


# --------------------------------------------------------------------------- composite specimen
E_MATRIX, E_INCLUSION = 1.0, 10.0
TRACTION_COMPOSITE = (0.0, 0.0, -0.02)
#: the composite's models: name → (inclusion present, interface variant, surface model)
COMPOSITE_MODELS = {"plain": (True, "plain", None),
                    "corrected interface": (True, "corrected", None),
                    "corrected interface + surface": (True, "corrected", Surface("corrected")),
                    "plain, no inclusion": (False, "plain", None),
                    "surface, no inclusion": (False, "plain", Surface("corrected")),
                    "exact interface + surface": (True, "exact", Surface("exact")),
                    "exact surface, no inclusion": (False, "plain", Surface("exact"))}


def _composite_selected(variant, surf) -> bool:
    """A composite model is computed when its surface model (or interface variant) is one
    of the models :data:`SELECTED` (all by default)."""
    return (surf.variant if surf is not None else "plain") in SELECTED or variant in SELECTED


def composite_materials(mesh, inclusion=True):
    """Per-element (λ, μ): E = 1 (matrix, slab), 10 (inclusion; 1 when ``inclusion`` is
    False), ν = 0.3."""
    lam, mu = np.full(mesh.t.shape[1], LAM), np.full(mesh.t.shape[1], MU)
    if inclusion:
        li, mi = nlfem.lame_from_young(E_INCLUSION, NU)
        lam[mesh.subdomains["inclusion"]], mu[mesh.subdomains["inclusion"]] = li, mi
    return lam, mu


def composite_load(basis):
    return nlfem.loads.traction_load(basis, lambda m: np.abs(m[2] - 1.0) < 1e-9,
                                     list(TRACTION_COMPOSITE))


def composite_reference(h_ref):
    """Local P2 on the unit cube with the sphere (no slab), clamped at z = 0, with and
    without the inclusion: (basis, {True: u, False: u})."""
    mesh = composite_mesh(h_ref, 0.0)
    basis = vector_basis(mesh, 2)
    F = composite_load(basis)
    D = np.flatnonzero(basis.doflocs[2] < 1e-9)
    out = {}
    for inc in (True, False):
        lam, mu = composite_materials(mesh, inc)
        K = local_stiffness(basis, lam, mu)
        out[inc] = solve_model(K, F, D, basis, nlfem.LPS(1.5 * h_ref, lam, mu), symmetric=True)
    return basis, out


def composite_part(hs, h_ref=None, ratio=1.5):
    """Tutorial 5's inclusion, traction on z = 1, slab z < 0 held at zero, lateral faces
    free: the models of :data:`COMPOSITE_MODELS` against local P1 (same mesh, same
    materials) and local P2 (``h_ref``), in the cube and in the band |d| < 2δ."""
    from nlfem.interface.geometry import FacetInterface

    t0 = time.perf_counter()
    ref_basis, u_ref = composite_reference(h_ref or hs[-1])
    print(f"composite reference: {ref_basis.N} P2 dofs, {time.perf_counter() - t0:.0f} s",
          flush=True)
    rows = []
    for h in hs:
        t0 = time.perf_counter()
        delta = ratio * h
        mesh = composite_mesh(h, 2 * delta)
        basis = vector_basis(mesh)
        gamma = FacetInterface(mesh)
        cen = mesh.p[:, mesh.t].mean(axis=1)
        cube = np.flatnonzero(cen[2] > 0)
        band = np.intersect1d(cube, np.flatnonzero(np.abs(gamma.signed_distance(cen)) < 2 * delta))
        F = composite_load(basis)
        D = np.flatnonzero(basis.doflocs[2] < 1e-9 * h)
        common = dict(h=h, delta=delta, mesh_h=nlfem.app.meshes.mesh_size(mesh),
                      tets=int(mesh.t.shape[1]), dofs=int(basis.N))
        plain = {}
        local = {}
        for inc in (True, False):
            lam, mu = composite_materials(mesh, inc)
            model = nlfem.LPS(delta, lam, mu)
            local[inc] = solve_model(local_stiffness(basis, lam, mu), F, D, basis, model,
                                     symmetric=True)
            plain[inc] = (model, nlfem.assemble(basis, model))
            ref_q = at_points(ref_basis, u_ref[inc], basis, cube)
            rows.append(dict(common, model="local P1" + ("" if inc else ", no inclusion"),
                             vs_local=0.0, vs_local_band=0.0,
                             vs_ref=rel_l2(basis, local[inc], ref_q, cube),
                             vs_ref_band=rel_l2(basis, local[inc], ref_q, band)))
        for name, (inc, variant, surf) in COMPOSITE_MODELS.items():
            if not _composite_selected(variant, surf):
                continue
            t1 = time.perf_counter()
            model, K = plain[inc]
            iface = None if variant == "plain" else nlfem.Interface(gamma, variant)
            # the matrix nlfem.assemble returns (one ray pass with the surface model's
            # weights, then the interface rows rebuilt from them, then the surface model)
            A = K if iface is None and surf is None else \
                nlfem.assemble(basis, model, interface=iface, surface=surf)
            u = solve_model(A, F, D, basis, model,
                            symmetric=(iface is None and surf is None) or "exact" in name)
            ref_q = at_points(ref_basis, u_ref[inc], basis, cube)
            rows.append(dict(common, model=name,
                             vs_local=rel_l2(basis, u, local[inc], cube),
                             vs_local_band=rel_l2(basis, u, local[inc], band),
                             vs_ref=rel_l2(basis, u, ref_q, cube),
                             vs_ref_band=rel_l2(basis, u, ref_q, band),
                             seconds=time.perf_counter() - t1))
            print(rows[-1], flush=True)
        print(f"composite h={h}: {time.perf_counter() - t0:.0f} s", flush=True)
    return dict(rows=rows, h_ref=float(h_ref or hs[-1]), ref_dofs=int(ref_basis.N))


#: the models with a symmetric matrix (solved by AMG-CG too in the cantilever part)
SYMMETRIC_MODELS = ("plain", "symmetric", "exact")


def cantilever_part(ns, n_ref=16):
    ref_basis, u_ref = cantilever_reference(n_ref)
    rows = []
    for n in ns:
        basis, model, F, D = cantilever_case(n)
        mesh = basis.mesh
        body = np.flatnonzero(mesh.p[0, mesh.t].mean(axis=0) > 0)
        Kl = local_stiffness(basis, LAM, MU)
        u_loc, _ = solve(Kl, F, D, np.zeros(basis.N), method="direct")
        ref_q = _at_points(ref_basis, u_ref, basis, body)
        K = nlfem.assemble(basis, model)
        rows.append(dict(n=n, h=1.0 / n, dofs=int(basis.N), model="local P1",
                         vs_local=0.0, vs_ref=rel_l2(basis, u_loc, ref_q, body)))
        for name, surf in selected():
            A = matrix(basis, model, surf, K)
            u, _ = solve(A, F, D, np.zeros(basis.N), method="direct", symmetric=False)
            cg = None
            if name in SYMMETRIC_MODELS:                  # AMG-CG (AMG on the local elasticity)
                cg = solve(A, F, D, np.zeros(basis.N), method="cg", tol=1e-10, basis=basis,
                           model=model, symmetric=True)[1]["iterations"]
            rows.append(dict(n=n, h=1.0 / n, dofs=int(basis.N), model=name,
                             vs_local=rel_l2(basis, u, u_loc, body),
                             vs_ref=rel_l2(basis, u, ref_q, body), cg=cg))
            print(rows[-1], flush=True)
    return rows


# --------------------------------------------------------------------------- cube
def mass_matrix(basis):
    @skfem.BilinearForm
    def m(u, v, w):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    return m.assemble(basis).tocsr()


def elastic_eigenvalues(A, M, symmetric, k=12):
    """The eigenvalues 7..k of ``A v = ω² M v`` (shift-invert at a small negative shift)."""
    if symmetric:
        w = spla.eigsh(A, k=k, M=M, sigma=-1e-2, return_eigenvectors=False)
    else:
        w = spla.eigs(A, k=k, M=M, sigma=-1e-2, return_eigenvectors=False)
    w = w[np.argsort(w.real)]
    return w[6:]


def cube_part(ns):
    rows = []
    for n in ns:
        mesh = box_mesh((1.0, 1.0, 1.0), 1.0 / n)
        basis = vector_basis(mesh)
        model = nlfem.LPS(2.0 / n, LAM, MU)
        M = mass_matrix(basis)
        w_p1 = elastic_eigenvalues(local_stiffness(basis, LAM, MU), M, True).real
        b2 = vector_basis(mesh, 2)
        w_p2 = elastic_eigenvalues(local_stiffness(b2, LAM, MU), mass_matrix(b2), True).real
        K = nlfem.assemble(basis, model)
        rows.append(dict(n=n, model="local P1", eig=w_p1.tolist(), vs_p1=[0.0] * 6,
                         vs_p2=(w_p1 / w_p2 - 1).tolist(), imag=0.0, sym=0.0))
        for name, surf in selected():
            A = matrix(basis, model, surf, K)
            sym = float(abs(A - A.T).max() / abs(A).max())
            w = elastic_eigenvalues(A, M, sym < 1e-12)
            rows.append(dict(n=n, model=name, eig=w.real.tolist(),
                             vs_p1=(w.real / w_p1 - 1).tolist(), vs_p2=(w.real / w_p2 - 1).tolist(),
                             imag=float(np.abs(w.imag).max()), sym=sym))
            print(rows[-1], flush=True)
    return rows


# --------------------------------------------------------------------------- cost
#: the times of one cost row (the ratios to ``t_plain`` are taken per process)
COST_KEYS = ("t_plain", "t_mirrored", "t_mirrored_shear") + tuple(
    "t_" + k for k, v in MODELS.items() if v is not None)


def cost_part(ns, processes=None):
    """Time of the plain assembly and of each surface model's extra work: every size in
    ``processes`` fresh processes (``timing.PROCESSES`` by default), one after the other,
    combined as ``benchmarks/timing.py`` does (minimum and the spread over processes)."""
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    import timing

    rows = []
    for n in ns:
        runs = timing.fresh_runs(__file__, dict(n=n), processes or timing.PROCESSES,
                                 flag="--one-cost")
        ratios = tuple(("x_" + k[2:], k, "t_plain") for k in COST_KEYS[1:])
        row = timing.combine(runs, COST_KEYS, ratios)
        rows.append(row)
        print({k: row[k] for k in ("n", "dofs", "t_plain", "t_corrected", "t_symmetric")},
              flush=True)
    runs = timing.fresh_runs(__file__, dict(composite_h=COMPOSITE_COST_H),
                             processes or timing.PROCESSES, flag="--one-cost")
    keys = tuple(COMPOSITE_COST)
    row = timing.combine(runs, keys, tuple(("x_" + k[2:], k, "t_plain") for k in keys[1:]))
    row["composite"] = True
    rows.append(row)
    print({k: row[k] for k in ("h", "dofs") + keys}, flush=True)
    return rows


#: the times of the composite cost row: the plain assembly, and the corrected interface with
#: each surface model (the composite specimen of the composite part, one size)
COMPOSITE_COST = {"t_plain": (None, None), "t_iface": ("corrected", None),
                  "t_iface_symmetric": ("corrected", "symmetric"),
                  "t_iface_corrected": ("corrected", "corrected"),
                  "t_iface_exact": ("exact", "exact")}
COMPOSITE_COST_H = 0.08


def composite_cost_one(h, ratio=1.5):
    """The composite specimen (inclusion, free lateral faces) at ``h``: the whole assembly of
    plain LPS and of the corrected interface alone and with each surface model, in this
    process (``--one-cost``; after a JIT warm-up on the smallest composite)."""
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from timing import best_of, jit_warmup
    from nlfem.interface.geometry import FacetInterface

    jit_warmup()

    def case(hh):
        delta = ratio * hh
        mesh = composite_mesh(hh, 2 * delta)
        lam, mu = composite_materials(mesh, True)
        return vector_basis(mesh), nlfem.LPS(delta, lam, mu), FacetInterface(mesh)

    b0, m0, g0 = case(0.25)
    for variant, surf in COMPOSITE_COST.values():           # warm-up of every kernel used
        nlfem.assemble(b0, m0, interface=None if variant is None else
                       nlfem.Interface(g0, variant), surface=surf)
    basis, model, gamma = case(h)
    row = dict(h=h, delta=ratio * h, dofs=int(basis.N))
    for key, (variant, surf) in COMPOSITE_COST.items():
        iface = None if variant is None else nlfem.Interface(gamma, variant)
        row[key] = best_of(lambda: nlfem.assemble(basis, model, interface=iface,
                                                  surface=surf)).wall
    return row


def cost_one(ns):
    """The cost rows of sizes ``ns`` measured in this process (``--one-cost``)."""
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from timing import best_of, jit_warmup

    from nlfem.core.registry import surface_form
    from nlfem.surface.band import surface_band_elements, surface_dofs
    from nlfem.surface.weights import mirrored_matrix

    jit_warmup()
    small = box_mesh((1.0, 1.0, 1.0), 0.25)
    sb = vector_basis(small)
    sm = nlfem.LPS(0.5, LAM, MU)
    Ks = nlfem.assemble(sb, sm)
    for surf in MODELS.values():                        # JIT warm-up of the surface kernels
        if surf is not None:
            surface_form(surf.variant)(sb, sm, surf, K=Ks)
            nlfem.assemble(sb, sm, surface=surf)
    rows = []
    for n in ns:
        mesh = box_mesh((1.0, 1.0, 1.0), 1.0 / n)
        basis = vector_basis(mesh)
        model = nlfem.LPS(2.0 / n, LAM, MU)
        tk = best_of(lambda: nlfem.assemble(basis, model))
        K = tk.value
        row = dict(n=n, dofs=int(basis.N), nnz=int(K.nnz), t_plain=tk.wall,
                   band_elements=float(surface_band_elements(mesh, model.horizon).size
                                       / mesh.t.shape[1]),
                   rows=float(surface_dofs(basis, model.horizon).size / (basis.N // 3)))
        tm = best_of(lambda: mirrored_matrix(basis, model))
        row["t_mirrored"] = tm.wall
        row["t_mirrored_shear"] = best_of(lambda: mirrored_matrix(basis, model, weights="shear")).wall
        for name, surf in MODELS.items():
            if surf is None:
                continue
            # the whole assembly with the surface model: one ray pass (the mirrored weights
            # are set in it) and the model's own work (fits, row corrections)
            t = best_of(lambda: nlfem.assemble(basis, model, surface=surf))
            row["t_" + name] = t.wall
            row["nnz_" + name] = int(t.value.nnz)
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- tables
def _rate(prev, cur, key, by="n"):
    """Observed order in h between two rows (``by``: "n" for h = 1/n, "h" for h itself)."""
    if prev is None or prev[key] <= 0 or cur[key] <= 0:
        return ""
    ratio = cur["n"] / prev["n"] if by == "n" else prev["h"] / cur["h"]
    return f"{np.log(prev[key] / cur[key]) / np.log(ratio):.2f}"


def tables(res) -> str:
    out = []
    if res.get("bar"):
        out += ["### Free-surface patch test (uniaxial tension, δ = 2h)", "",
                "Bar [0, L] × [0, s]², layer x ∈ [−2δ, 0) carrying the exact affine solution, "
                "traction (1, 0, 0) on the far face, the other faces free, E = 1, ν = 0.3. "
                "`L²` = relative L² error of the solve against the exact solution, `res` = "
                "max |(K I u − F)_free| / max |F|, `end` = mean x-displacement of the loaded face / exact.",
                "`s (model)`: seconds of the surface form on top of the plain assembly.",
                "", "| mesh | P | L × s | h | dofs | model | L² | res | end | s (model) |",
                "|---|---|---|---|---|---|---|---|---|---|"]
        for r in res["bar"]:
            out.append(f"| {r['kind']} | {r['P']} | {r.get('length', 1.0):g} × {r['section']:g} | "
                       f"1/{r['n']} | {r['dofs']} | "
                       f"{r['model']} | {r['err']:.2e} | {r['res']:.1e} | {r['end']:.3f} | "
                       f"{r['t_model']:.1f} |")
        out.append("")
    if res.get("cantilever"):
        out += ["### Cantilever with an end traction (δ = 2h)", "",
                "2 × 0.5 × 0.5, clamped by the layer x ≤ 0 (u = 0, mesh from x = −2δ), traction "
                f"(0, 0, −{TAU:g}) on x = 2. Relative L² difference on the body to local P1 on "
                "the same mesh (`vs local P1`) and to local P2 at h = 1/16 (`vs reference`); "
                "`rate`: observed order in h; `CG`: iterations of AMG-preconditioned CG "
                "(`nlfem.solve.solve(..., method=\"cg\")`, AMG on the local elasticity, relative "
                "residual 1e-10) for the symmetric models.", "",
                "| h | dofs | model | vs local P1 | rate | vs reference | rate | CG |",
                "|---|---|---|---|---|---|---|---|"]
        by = {}
        for r in res["cantilever"]:
            by.setdefault(r["model"], []).append(r)
        for name, rs in by.items():
            prev = None
            for r in rs:
                out.append(f"| 1/{r['n']} | {r['dofs']} | {name} | {r['vs_local']:.3e} | "
                           f"{_rate(prev, r, 'vs_local') if name != 'local P1' else ''} | "
                           f"{r['vs_ref']:.3e} | {_rate(prev, r, 'vs_ref')} | "
                           f"{r['cg'] if r.get('cg') is not None else ''} |")
                prev = r
        out.append("")
    if res.get("plate"):
        pl = res["plate"]
        ref_end = pl["ref_end"]
        out += ["### Plate with a hole under tension (δ = 2h)", "",
                f"Plate [0, {PLATE[0]:g}] × [0, {PLATE[1]:g}] × [0, {PLATE[2]:g}] with a "
                f"cylindrical hole of radius {PLATE_R:g} through its thickness at "
                f"({PLATE[0] / 2:g}, {PLATE[1] / 2:g}) (Gmsh, element size h), clamped by the "
                "layer x ∈ [−2δ, 0] (u = 0, meshed as a slab), traction "
                f"({SIGMA_PLATE:g}, 0, 0) on x = {PLATE[0]:g}, every other face and the hole "
                "free, E = 1, ν = 0.3. Relative L² difference on the plate to local P1 on the "
                "same mesh (`vs local P1`) and to local P2 on the plate without the slab at "
                f"h = 1/{pl['n_ref']} ({pl['ref_dofs']} dofs; `vs reference`), evaluated at "
                "the quadrature points; `rate`: observed order in h; `end`: mean x-displacement "
                "of the loaded face over the reference's. `mesh h` = (6 · mean element "
                "volume)^(1/3). Free systems above "
                f"{DIRECT_DOFS} dofs are solved by CG (symmetric) or GMRES with AMG on the "
                "local elasticity (relative residual 1e-10).", "",
                "| h | mesh h | tets | dofs | model | vs local P1 | rate | vs reference | rate "
                "| end |", "|---|---|---|---|---|---|---|---|---|---|"]
        by = {}
        for r in pl["rows"]:
            by.setdefault(r["model"], []).append(r)
        for name, rs in by.items():
            prev = None
            for r in rs:
                out.append(f"| 1/{r['n']} | {r['mesh_h']:.4f} | {r['tets']} | {r['dofs']} | "
                           f"{name} | {r['vs_local']:.3e} | "
                           f"{_rate(prev, r, 'vs_local') if name != 'local P1' else ''} | "
                           f"{r['vs_ref']:.3e} | {_rate(prev, r, 'vs_ref')} | "
                           f"{r['end'] / ref_end:.4f} |")
                prev = r
        out.append("")
    if res.get("composite"):
        co = res["composite"]
        out += ["### The composite specimen (tutorial 5's inclusion, traction load, δ = 1.5 h)",
                "",
                f"Unit cube with a sphere of radius {SPHERE_R:g} at its centre, E = "
                f"{E_INCLUSION:g} inside and {E_MATRIX:g} outside, ν = 0.3 (Gmsh, element size "
                "h), clamped by the slab z ∈ [−2δ, 0] (u = 0), traction "
                f"({', '.join(f'{t:g}' for t in TRACTION_COMPOSITE)}) on z = 1, the lateral "
                "faces free. Relative L² difference in the cube (`body`) and in the band "
                "|d| < 2δ around Γ (elements by centroid) to local P1 on the same mesh "
                "(`vs P1`) and to local P2 on the cube without the slab at "
                f"h = {co['h_ref']:g} ({co['ref_dofs']} dofs; `vs ref`), each with the same "
                "materials; `rate`: observed order in h. `corrected interface` = "
                "`interface=nlfem.Interface(Γ, \"corrected\")`, `+ surface` adds "
                "`surface=\"corrected\"`. The `no inclusion` rows are the same scene with the "
                "inclusion's material equal to the matrix's (the free-surface effect alone), "
                "each against its own local solutions. CG or GMRES with AMG on the local "
                f"elasticity above {DIRECT_DOFS} free dofs.", "",
                "| h | tets | dofs | model | body vs P1 | rate | band vs P1 | rate | "
                "body vs ref | rate | band vs ref | rate |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        by = {}
        for r in co["rows"]:
            by.setdefault(r["model"], []).append(r)
        for name, rs in by.items():
            prev = None
            for r in rs:
                loc = name.startswith("local")
                cells = []
                for key in ("vs_local", "vs_local_band", "vs_ref", "vs_ref_band"):
                    rate = "" if (loc and key.startswith("vs_local")) else _rate(prev, r, key, "h")
                    cells.append(f"{r[key]:.3e} | {rate}")
                out.append(f"| {r['h']:g} | {r['tets']} | {r['dofs']} | {name} | "
                           + " | ".join(cells) + " |")
                prev = r
        out.append("")
    if res.get("cube"):
        out += ["### Free cube: eigenvalues 7–12 (δ = 2h)", "",
                "`K v = ω² M v` with the P1 mass matrix; deviation of each eigenvalue from local "
                "P1 on the same mesh and from local P2 on the same mesh (the P2 values are close "
                "to the continuum: local P1 itself is far above them at these sizes); `sym` = "
                "max |K − Kᵀ| / max |K|, `imag` = largest imaginary part.", "",
                "| cells | model | vs local P1 (%) | vs local P2 (%) | max vs P1 | max vs P2 | "
                "sym | imag |", "|---|---|---|---|---|---|---|---|"]
        for r in res["cube"]:
            p1 = ", ".join(f"{100 * v:+.1f}" for v in r["vs_p1"])
            p2 = ", ".join(f"{100 * v:+.1f}" for v in r["vs_p2"])
            out.append(f"| {r['n']}³ | {r['model']} | {p1} | {p2} | "
                       f"{100 * np.abs(r['vs_p1']).max():.1f} % | "
                       f"{100 * np.abs(r['vs_p2']).max():.1f} % | {r['sym']:.0e} | {r['imag']:.0e} |")
        out.append("")
    if res.get("cost"):
        names = [k for k, v in MODELS.items() if v is not None]
        from timing import fmt_spread, runs_of

        def pct(r, k):       # what the model adds to the plain assembly, per process
            vals = [100 * (x - 1) for x in runs_of(r, "x_" + k)] if "x_" + k in r else \
                [100 * (r["t_" + k] / r["t_plain"] - 1)]
            signed = "{:.0f}" if min(vals) >= 0 else "{:+.0f}"        # +8–9 %, −10…+5 %
            return (("+" if min(vals) >= 0 else "")
                    + fmt_spread(vals, signed, " %").replace("-", "−"))

        names = [k for k, v in MODELS.items() if v is not None]
        fresh = "processes" in res["cost"][0]
        how = (f"Wall-clock seconds, 2 threads; every size in {res['cost'][0]['processes']} "
               "fresh processes (min–max over them), in each the best of 2 calls after a JIT "
               "warm-up on a tiny mesh" if fresh else
               "Wall-clock seconds in one process on 2 shared cores (indicative only: other "
               "jobs shared the CPU), best of 2 after a JIT warm-up")
        out += ["### Cost (free cube, δ = 2h)", "",
                how + ": the plain assembly and the whole assembly with each surface model "
                "(`nlfem.assemble(basis, model, surface=...)`: one ray pass that sets the "
                "mirrored weights, then the model's own work; `+%`: what it adds to the plain "
                "assembly, per process); `mirrored`: the separate mirrored-weight pass "
                "(`nlfem.surface.weights.mirrored_matrix`, full / shear only), which 0.2 ran on "
                "top of the plain assembly; `band`: share of elements with a cut ball, `rows`: "
                "share of replaced rows.", "",
                "| cells | dofs | plain | band | rows | mirrored (full / shear) | "
                + " | ".join(names) + " |", "|---|---|---|---|---|---|" + "---|" * len(names)]
        cube_rows = [r for r in res["cost"] if not r.get("composite")]
        comp = [r for r in res["cost"] if r.get("composite")]
        for r in cube_rows:
            cells = " | ".join(f"{fmt_spread(runs_of(r, 't_' + k), '{:.1f}')} ({pct(r, k)})"
                               if "t_" + k in r else "—" for k in names)
            out.append(f"| {r['n']}³ | {r['dofs']} | {fmt_spread(runs_of(r, 't_plain'), '{:.1f}')} | "
                       f"{100 * r['band_elements']:.0f} % | {100 * r['rows']:.0f} % | "
                       f"{fmt_spread(runs_of(r, 't_mirrored'), '{:.1f}')} / "
                       f"{fmt_spread(runs_of(r, 't_mirrored_shear'), '{:.1f}')} | {cells} |")
        out.append("")
        for r in comp:
            ks = list(COMPOSITE_COST)[1:]
            out += [f"Composite specimen (the inclusion of the composite part, h = {r['h']:g}, "
                    f"δ = {r['delta']:g}, {r['dofs']} dofs, E 10/1, lateral faces free), same "
                    "timing: the whole assembly of plain LPS, of the corrected interface alone "
                    "and with each surface model (× the plain assembly, per process).", "",
                    "| plain [s] | corrected interface | + surface \"symmetric\" | "
                    "+ surface \"corrected\" | exact interface + surface |",
                    "|---|---|---|---|---|",
                    f"| {fmt_spread(runs_of(r, 't_plain'), '{:.1f}')} | " + " | ".join(
                        f"{fmt_spread(runs_of(r, k), '{:.1f}')} s "
                        f"({fmt_spread(runs_of(r, 'x_' + k[2:]), '{:.2f}', '×')})"
                        if k in r else "—" for k in ks)
                    + " |", ""]
    return "\n".join(out)


#: the fields that name a case of each part (rows of one case differ by model)
CASE_KEYS = {"bar": ("kind", "P", "n", "section", "length"), "cantilever": ("n",),
             "cube": ("n",), "plate": ("n",), "composite": ("h",)}


def _merged(old, new, part):
    """The stored rows of ``part`` with those of the models just computed (and the local
    rows of their cases) replaced by the new ones; ordered by case, then model."""
    if not old:
        return new
    plate = part in ("plate", "composite")
    old_rows, new_rows = (old["rows"], new["rows"]) if plate else (old, new)
    keys = CASE_KEYS[part]
    fresh = {(tuple(r[k] for k in keys), r["model"]) for r in new_rows}
    rows = [r for r in old_rows if (tuple(r[k] for k in keys), r["model"]) not in fresh]
    rows += new_rows
    order = ["local P1", "local P1, no inclusion"] + list(MODELS) + list(COMPOSITE_MODELS)
    cases = []
    for r in old_rows + new_rows:
        c = tuple(r[k] for k in keys)
        if c not in cases:
            cases.append(c)
    rows.sort(key=lambda r: (cases.index(tuple(r[k] for k in keys)),
                             order.index(r["model"]) if r["model"] in order else len(order)))
    if plate:
        return dict(new, rows=rows)
    return rows


def write_doc(text: str) -> None:
    doc = DOC.read_text()
    a, b = doc.index(START), doc.index(END)
    head = (f"{START}\n<!-- generated by benchmarks/surface_study.py; edit the script, not this "
            f"block -->\n")
    DOC.write_text(doc[:a] + head + text + "\n" + doc[b:])


PARTS = ("bar", "cantilever", "plate", "composite", "cube", "cost")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", nargs="+", choices=PARTS + ("none",), default=list(PARTS))
    ap.add_argument("--quick", action="store_true", help="the smallest cases only")
    ap.add_argument("--write", action="store_true", help="update docs/surfaces.md")
    ap.add_argument("--models", nargs="+", choices=list(MODELS), default=None,
                    help="compute only these models (bar, cantilever, plate, cube); the "
                         "stored rows of the others are kept")
    ap.add_argument("--processes", type=int, default=None,
                    help="cost: fresh processes per size (default: benchmarks/timing.py's)")
    ap.add_argument("--one-cost", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one_cost is not None:                       # one fresh process of the cost part
        spec = json.loads(args.one_cost)
        if "composite_h" in spec:
            print(json.dumps(composite_cost_one(spec["composite_h"])), flush=True)
        else:
            print(json.dumps(cost_one([spec["n"]])[0]), flush=True)
        return
    res = json.loads(JSON.read_text()) if JSON.exists() else {}
    if args.models:
        SELECTED[:] = args.models
    q = args.quick
    todo = [p for p in args.part if p != "none"]
    old_res = json.loads(json.dumps(res))
    for part in todo:
        t0 = time.perf_counter()
        if part == "bar":
            kinds = ("structured", "jittered", "oblique")
            cases = ([(4, k, 1, 0.5, 1.0) for k in kinds] if q else
                     [(n, k, 1, 0.5, 1.0) for n in (8, 16) for k in kinds]
                     + [(24, "structured", 1, 0.5, 1.0), (8, "jittered", 1, 1.75, 1.5),
                        (4, "structured", 2, 0.5, 1.0), (4, "jittered", 2, 0.5, 1.0)])
            res[part] = bar_part(cases)
        elif part == "cantilever":
            res[part] = cantilever_part([4, 6] if q else [4, 6, 8, 12], n_ref=8 if q else 16)
        elif part == "plate":
            res[part] = plate_part([6, 8] if q else list(PLATE_NS))
        elif part == "composite":
            res[part] = composite_part([0.2, 0.15] if q else list(COMPOSITE_HS))
        elif part == "cube":
            res[part] = cube_part([4] if q else [6, 10])
        elif part == "cost":
            res[part] = cost_part([6] if q else [12, 16], args.processes)
        if args.models and part in CASE_KEYS:
            res[part] = _merged(old_res.get(part), res[part], part)
        res.setdefault("seconds", {})[part] = time.perf_counter() - t0
        JSON.write_text(json.dumps(res, indent=1))
    text = tables(res)
    print(text)
    if args.write:
        write_doc(text)


if __name__ == "__main__":
    main()
