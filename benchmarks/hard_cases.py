"""Hard cases: does nlfem assemble, solve and stay accurate where it is hardest (issue 11 §1)?

For every case the table gives what can be measured: whether the matrix assembled
(or the one-line error the user gets), its symmetry ``‖K − Kᵀ‖/‖K‖`` and rigid-motion
residual ``max_r ‖K r‖/(‖K‖ ‖r‖)``, the 2-norm condition number of the free block
(from its extreme eigenvalues, small cases), the residual of the direct solve and the
iterations of AMG-preconditioned CG (GMRES for the non-symmetric interface model;
pyamg with a coarse grid of at most 50 dofs),
and the L² error against an exact solution (relative to ``‖u‖``) next to local P1
(and P2) finite elements on the same mesh and constraints.

Unless a case says otherwise: the cubic manufactured solution ``u`` of
:func:`nlfem.manufactured.cubic_field`, body force ``b = −N u`` (Navier operator),
``u`` prescribed on every dof whose basis function reaches within ``2δ`` of the mesh
boundary (:func:`nlfem.loads.layer_dofs`), and errors on the elements all of whose
dofs are free.

    python benchmarks/hard_cases.py            # print the tables
    python benchmarks/hard_cases.py --write    # and write docs/reliability.md

The functions take their sizes as arguments; ``tests/test_reliability.py`` runs small
versions of them and asserts the numbers.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import nlfem  # noqa: E402
from nlfem.fe import interpolate, local_stiffness, rigid_modes
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field  # noqa: E402
from nlfem.norms import l2_error
from nlfem.solve import solve

from core_helpers import box_mesh, vector_basis  # noqa: E402


# --------------------------------------------------------------------------- measurements
def lame(E, nu):
    """(λ, μ) of Young's modulus E and Poisson ratio ν."""
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def matrix_checks(K, basis):
    """Symmetry defect, rigid-motion residual and finiteness of an assembled matrix."""
    nK = abs(K).max()
    R = rigid_modes(basis)
    rig = max(np.abs(K @ R[:, k]).max() / (nK * np.abs(R[:, k]).max()) for k in range(6))
    return {"asym": float(abs(K - K.T).max() / nK), "rigid": float(rig),
            "finite": bool(np.all(np.isfinite(K.data)))}


def free_elements(basis, D):
    """Elements all of whose dofs are free."""
    c = np.zeros(basis.N, bool)
    c[D] = True
    return np.flatnonzero(~c[basis.element_dofs].any(axis=0))


def condition(A, symmetric=True):
    """2-norm condition number of a symmetric positive definite free block (None otherwise).

    From its extreme eigenvalues (Lanczos; the smallest by shift-invert about 0); returns
    ``(cond, λ_min)``.  A non-positive ``λ_min`` means the block is not positive definite.
    """
    if not symmetric:
        lu = spla.splu(A.tocsc())
        inv = spla.LinearOperator(A.shape, matvec=lu.solve, rmatvec=lambda x: lu.solve(x, "T"))
        return float(spla.norm(A, 1) * spla.onenormest(inv)), None
    A = A.tocsc()
    lmax = spla.eigsh(A, k=1, which="LA", return_eigenvectors=False, tol=1e-6)[0]
    lmin = spla.eigsh(A, k=1, sigma=0, which="LM", return_eigenvectors=False, tol=1e-8)[0]
    return (float(lmax / lmin) if lmin > 0 else None), float(lmin)


def iterative(K, F, D, x, basis, symmetric=True, maxiter=1000, max_coarse=50):
    """Iterations of AMG-preconditioned CG (GMRES when not symmetric) to a relative residual
    of 1e-10, or ``"no conv. (maxiter)"``.

    pyamg smoothed aggregation with the rigid motions as near-null space, as in
    :func:`nlfem.solve.solve`, but with a coarse grid of at most ``max_coarse`` dofs so
    that the small free sets of these cases still get a multilevel hierarchy.
    """
    import pyamg

    free = np.setdiff1d(np.arange(K.shape[0]), D)
    A = K[free][:, free].tocsr()
    rhs = F[free] - K[free][:, D] @ x[D]
    ml = pyamg.smoothed_aggregation_solver(A, B=rigid_modes(basis)[free],
                                           symmetry="symmetric" if symmetric else "nonsymmetric",
                                           max_coarse=max_coarse)
    M = ml.aspreconditioner(cycle="V")
    count = [0]

    def cb(_):
        count[0] += 1

    if symmetric:
        _, flag = spla.cg(A, rhs, rtol=1e-10, maxiter=maxiter, M=M, callback=cb)
    else:
        _, flag = spla.gmres(A, rhs, rtol=1e-10, maxiter=maxiter, M=M, callback=cb,
                             restart=100, callback_type="pr_norm")
    return count[0] if flag == 0 else f"no conv. ({maxiter})"


def patch_case(mesh, lam, mu, delta, degree=1, seed=1, layer=2.0, local_p2=False, cond=True,
               cg=True, **assemble_options):
    """The standard case: cubic u, b = −N u, u prescribed on the layer; numbers as a dict."""
    u = cubic_field(seed)
    Nu = u.navier(lam, mu)
    basis = vector_basis(mesh, degree)
    out = {"ne": mesh.t.shape[1], "N": basis.N}
    t0 = time.perf_counter()
    try:
        K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu), **assemble_options)
    except ValueError as err:
        out["error"] = str(err)
        return out
    out["t_assemble"] = time.perf_counter() - t0
    out.update(matrix_checks(K, basis))
    F = body_force(basis, lambda x: -Nu(x))
    xD = interpolate(basis, u)
    D = layer_dofs(basis, layer * delta)
    free = np.setdiff1d(np.arange(basis.N), D)
    out["free"] = free.size
    # affine consistency: L u = 0 for affine u, so K I u vanishes on the free dofs
    G = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 10.0]])
    Iu = interpolate(basis, lambda x: np.einsum("ij,j...->i...", G, x))
    scale = abs(K) @ np.abs(Iu)                  # row by row: the size of the terms summed
    out["affine"] = float((np.abs(K @ Iu)[free] / scale[free]).max()) if free.size else None
    els = free_elements(basis, D)
    if els.size == 0:
        out["error"] = "no element has all its dofs free (mesh too small for the layer)"
        return out
    uh, info = solve(K, F, D, xD, method="direct")
    out["residual"] = info["residual"]
    norm = l2_error(basis, np.zeros(basis.N), u, els)
    out["err"] = l2_error(basis, uh, u, els) / norm
    out["finite_u"] = bool(np.all(np.isfinite(uh)))
    if cond:
        out["cond"], out["lmin"] = condition(K[free][:, free])
    if cg:
        out["cg"] = iterative(K, F, D, xD, basis)
    KL = local_stiffness(basis, lam, mu)
    ul, _ = solve(KL, F, D, xD, method="direct")
    out["err_local"] = l2_error(basis, ul, u, els) / norm
    if cond:
        out["cond_local"], _ = condition(KL[free][:, free])
    if local_p2:
        b2 = vector_basis(mesh, 2)
        D2 = layer_dofs(b2, layer * delta)
        u2, _ = solve(local_stiffness(b2, lam, mu), body_force(b2, lambda x: -Nu(x)), D2,
                      interpolate(b2, u), method="direct")
        els2 = free_elements(b2, D2)
        out["err_local_p2"] = (l2_error(b2, u2, u, els2)
                               / l2_error(b2, np.zeros(b2.N), u, els2))
    return out


def padded_cube(n_body, delta, jitter=0.2, layer=2.0, seed=0):
    """The unit-cube body with ``n_body`` cells per side padded by the ``layer·δ`` layer."""
    h = 1.0 / n_body
    k = int(np.ceil(layer * delta / h - 1e-9)) + 1
    return box_mesh(n_body, k, jitter=jitter, seed=seed)


# --------------------------------------------------------------------------- cases
def poisson_ratio(nus=(-0.3, 0.0, 0.1, 0.2, 0.3, 0.45, 0.49, 0.499), n_body=6, ratio=1.0):
    """Near-incompressible (ν → 1/2, λ/μ up to ~500) and ν ≤ 1/4 (λ − μ ≤ 0) materials."""
    h = 1.0 / n_body
    mesh = padded_cube(n_body, ratio * h)
    rows = []
    for nu in nus:
        lam, mu = lame(1.0, nu)
        r = patch_case(mesh, lam, mu, ratio * h, local_p2=True)
        r.update(nu=nu, lam_over_mu=lam / mu)
        rows.append(r)
    return rows


def interface_bar(contrast, variant="plain", n=8, ratio=1.0):
    """A bar ``[0, 1]³`` of two materials (Γ: x = 1/2) pulled along x; ν = 0.

    With λ = 0 the exact solution is ``u = (f(x), 0, 0)``, ``f`` piecewise linear with
    ``μ₋ f'₋ = μ₊ f'₊`` (lateral faces traction-free), and local P1 reproduces it.
    The ends carry layers of width 2δ on which u is prescribed; the stiff side is "+".
    """
    h = 1.0 / n
    delta = ratio * h
    k = int(np.ceil(2 * delta / h - 1e-9))
    gx = np.linspace(-k * h, 1 + k * h, n + 2 * k + 1)
    g = np.linspace(0, 1, n + 1)
    mesh = skfem.MeshTet.init_tensor(gx, g, g)
    basis = vector_basis(mesh)
    mu_m, mu_p = 1.0, float(contrast)
    c = mesh.p[:, mesh.t].mean(axis=1)
    mu_e = np.where(c[0] >= 0.5, mu_p, mu_m)
    lam_e = np.zeros_like(mu_e)
    # f(0) = 0, f(1) = 0.01; strains with μ₋ e₋ = μ₊ e₊
    em = 0.01 / (0.5 + 0.5 * mu_m / mu_p)
    ep = em * mu_m / mu_p

    def u(x):
        f = np.where(x[0] < 0.5, em * x[0], em * 0.5 + ep * (x[0] - 0.5))
        return np.stack([f, 0 * x[1], 0 * x[2]])

    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.5, 0.0, 0.0))
    out = {"contrast": contrast, "variant": variant, "N": basis.N}
    model = nlfem.LPS(delta, lam_e, mu_e)
    try:
        K = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, variant)
                           if variant != "plain" else None)
    except ValueError as err:
        out["error"] = str(err)
        return out
    out.update(matrix_checks(K, basis))
    ends = np.flatnonzero((mesh.p[0, mesh.t].min(axis=0) < 2 * delta - 1e-12)
                          | (mesh.p[0, mesh.t].max(axis=0) > 1 - 2 * delta + 1e-12))
    D = np.unique(basis.element_dofs[:, ends])
    xD = interpolate(basis, u)
    F = np.zeros(basis.N)
    sym = variant == "plain"
    uh, info = solve(K, F, D, xD, method="direct", symmetric=sym)
    out["residual"] = info["residual"]
    out["finite_u"] = bool(np.all(np.isfinite(uh)))
    free = np.setdiff1d(np.arange(basis.N), D)
    out["cond"], out["lmin"] = condition(K[free][:, free], symmetric=sym)
    out["iters"] = iterative(K, F, D, xD, basis, symmetric=sym)
    body = np.flatnonzero((c[0] > 0) & (c[0] < 1))
    norm = l2_error(basis, np.zeros(basis.N), u, body)
    out["err"] = l2_error(basis, uh, u, body) / norm
    ul, _ = solve(local_stiffness(basis, lam_e, mu_e), F, D, xD, method="direct")
    out["err_local"] = l2_error(basis, ul, u, body) / norm
    return out


def sphere_inclusion(contrasts=(1e2, 1e4, 1e6), variants=("plain", "alali-gunzburger"),
                     h=0.1, delta=0.1):
    """A stiff sphere (radius 0.25, Gmsh) in a unit cube stretched by 1 % along x (ν = 0.3).

    No closed form: the reference is local P1 on the same mesh; the table gives
    ``‖u − u_local‖/‖u_local‖`` on the elements with all dofs free.
    """
    from nlfem.app.meshes import sphere_inclusion as gen
    from nlfem.interface.geometry import FacetInterface

    mesh = gen(h=h, radius=0.25)
    basis = vector_basis(mesh)
    gamma = FacetInterface(mesh, "matrix", "inclusion")
    side = gamma.element_side()
    D = layer_dofs(basis, 2 * delta)
    A = np.diag([0.01, -0.003, -0.003])
    xD = interpolate(basis, lambda x: np.einsum("ij,j...->i...", A, x))
    F = np.zeros(basis.N)
    els = free_elements(basis, D)
    rows = []
    for contrast in contrasts:
        lam0, mu0 = lame(1.0, 0.3)
        s = np.where(side > 0, contrast, 1.0)
        lam_e, mu_e = lam0 * s, mu0 * s
        ul, _ = solve(local_stiffness(basis, lam_e, mu_e), F, D, xD, method="direct")
        nl = l2_error(basis, ul, lambda x: 0 * x, els)
        for variant in variants:
            out = {"contrast": contrast, "variant": variant, "N": basis.N, "ne": mesh.t.shape[1]}
            try:
                K = nlfem.assemble(basis, nlfem.LPS(delta, lam_e, mu_e),
                                   interface=nlfem.Interface(gamma, variant)
                                   if variant != "plain" else None)
            except ValueError as err:
                out["error"] = str(err)
                rows.append(out)
                continue
            out.update(matrix_checks(K, basis))
            sym = variant == "plain"
            uh, info = solve(K, F, D, xD, method="direct", symmetric=sym)
            out["residual"] = info["residual"]
            out["finite_u"] = bool(np.all(np.isfinite(uh)))
            out["iters"] = iterative(K, F, D, xD, basis, symmetric=sym)
            out["diff_local"] = l2_error(basis, uh - ul, lambda x: 0 * x, els) / nl
            rows.append(out)
    return rows


def horizon_sweep(fractions=(0.25, 0.5, 1.0, 2.0, 4.0), n_body=4):
    """δ ∈ {h/4, …, 4h} on one jittered mesh family (λ = μ = 1: no dilatation form, so the
    layer needs only width δ and the 4h case stays small)."""
    h = 1.0 / n_body
    rows = []
    for f in fractions:
        delta = f * h
        mesh = padded_cube(n_body, delta, layer=1.0)
        r = patch_case(mesh, 1.0, 1.0, delta, layer=1.0)
        r.update(delta_over_h=f)
        rows.append(r)
    return rows


def graded_grid(n=8, ratio=8.0, length=2.0):
    """1D nodes on ``[0, length]``: the spacing grows by ``ratio`` from the middle to each end
    (``n`` intervals per half)."""
    r = ratio ** (1.0 / (n - 1))
    s = r ** np.arange(n)
    half = np.cumsum(s) * (length / 2) / s.sum()
    return np.concatenate([length / 2 - half[::-1], [length / 2], length / 2 + half])


def graded_mesh(n=8, ratio=8.0):
    """Tensor mesh on ``[0, 2]³`` whose cell size grows 8× from the centre outwards."""
    g = graded_grid(n, ratio)
    return skfem.MeshTet.init_tensor(g, g, g)


def sliver_mesh(n=12, jitter=0.3, seed=0):
    """Delaunay tetrahedra of a jittered lattice (scipy): many slivers, dihedral angles < 1°."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    g = np.linspace(0, 1.5, n + 1)
    P = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1)
    P = P + jitter * (1.5 / n) * rng.uniform(-1, 1, P.shape)
    t = np.ascontiguousarray(Delaunay(P.T).simplices.T)
    return skfem.MeshTet(np.ascontiguousarray(P), t)


def tiny_next_to_large(delta=0.2, coarse=0.25, tiny_factor=100.0, ntiny=4, length=1.5):
    """Tensor mesh: cells of size δ/100 in a band around the middle, cells larger than δ elsewhere."""
    tiny = delta / tiny_factor
    mid = length / 2
    nc = int(round((mid - ntiny * tiny / 2) / coarse))
    left = np.linspace(0, mid - ntiny * tiny / 2, nc + 1)
    band = mid - ntiny * tiny / 2 + tiny * np.arange(1, ntiny + 1)
    right = length - left[::-1][1:]
    g = np.concatenate([left, band, right])
    return skfem.MeshTet.init_tensor(g, g, g)


def min_dihedral(mesh):
    """Smallest dihedral angle (degrees) of every element."""
    p = mesh.p[:, mesh.t]
    faces = [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)]
    nrm = []
    for k, f in enumerate(faces):
        a, b, c = (p[:, i] for i in f)
        nn = np.cross(b - a, c - a, axis=0)
        nn /= np.linalg.norm(nn, axis=0)
        nn *= -np.sign(((p[:, k] - a) * nn).sum(0))            # outward
        nrm.append(nn)
    out = np.full(mesh.t.shape[1], 180.0)
    for i in range(4):
        for j in range(i + 1, 4):
            ang = 180.0 - np.degrees(np.arccos(np.clip((nrm[i] * nrm[j]).sum(0), -1, 1)))
            out = np.minimum(out, ang)
    return out


def edge_range(mesh):
    e = np.linalg.norm(mesh.p[:, mesh.edges[1]] - mesh.p[:, mesh.edges[0]], axis=0)
    return float(e.min()), float(e.max())


def poor_meshes(delta=0.15, lam=1.5, mu=1.0, sizes=None, only=None):
    """Graded (h varies 8×), slivers, jitter 0.45 h (folds: rejected) and 0.25 h, tiny next to large."""
    sizes = sizes or {}
    cases = [
        ("graded, h varies 8x", lambda: graded_mesh(sizes.get("graded", 8))),
        ("Delaunay slivers", lambda: sliver_mesh(sizes.get("sliver", 12))),
        ("jitter 0.25 h", lambda: box_mesh(sizes.get("jitter", 6), 3, jitter=0.25, seed=3)),
        ("jitter 0.45 h", lambda: box_mesh(sizes.get("jitter", 6), 3, jitter=0.45, seed=3)),
        ("cells delta/100 next to cells > delta", lambda: tiny_next_to_large(delta)),
    ]
    rows = []
    for name, make in cases:
        if only is not None and name not in only:
            continue
        mesh = make()
        dmin = float(min_dihedral(mesh).min())
        emin, emax = edge_range(mesh)
        r = patch_case(mesh, lam, mu, delta)
        r.update(case=name, dihedral=dmin, edge_min=emin, edge_max=emax)
        rows.append(r)
    return rows


def _drop_cells(mesh, keep):
    """Sub-mesh of the elements ``keep`` (unused vertices removed)."""
    t = mesh.t[:, keep]
    used = np.unique(t)
    remap = -np.ones(mesh.p.shape[1], np.int64)
    remap[used] = np.arange(used.size)
    return skfem.MeshTet(np.ascontiguousarray(mesh.p[:, used]), np.ascontiguousarray(remap[t]))


def l_shape(n=8):
    """``[0, 1]³`` without the quarter ``x > 1/2, y > 1/2``: a re-entrant edge at x = y = 1/2."""
    g = np.linspace(0, 1, n + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    c = m.p[:, m.t].mean(axis=1)
    return _drop_cells(m, np.flatnonzero(~((c[0] > 0.5) & (c[1] > 0.5))))


def holed_cube(n=8, hole=2):
    """``[0, 1]³`` without the central cube of ``hole`` cells per side (a closed void)."""
    g = np.linspace(0, 1, n + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    c = m.p[:, m.t].mean(axis=1)
    half = hole / (2 * n)
    return _drop_cells(m, np.flatnonzero(~(np.abs(c - 0.5) < half).all(axis=0)))


def vertex_near(mesh, x):
    return int(np.argmin(((mesh.p - np.reshape(x, (3, 1))) ** 2).sum(axis=0)))


def block(K, a, b):
    """The 3×3 block of K coupling scalar vertex dofs a and b (P1: dofs 3a + k)."""
    ia, ib = 3 * a + np.arange(3), 3 * b + np.arange(3)
    return K[ia][:, ib].toarray()


def line_of_sight(n=8, ratio=3.0, patch=True):
    """Bonds across the re-entrant edge and across the hole: rays see none, the indicator does.

    λ = μ (shear form only, whose pattern is the direct bonds).  ``a``, ``b`` are vertices
    whose hat-function supports are closer than δ but every segment between them leaves the
    body (through the removed quarter, or through the void).
    """
    h = 1.0 / n
    delta = ratio * h
    rows = []
    for name, mesh, xa, xb in (
            ("L-shape, across the re-entrant edge", l_shape(n),
             (0.5 + 2 * h, 0.5, 0.5), (0.5, 0.5 + 2 * h, 0.5)),
            ("cube with a void, across the void", holed_cube(n),
             (0.5 - h, 0.5, 0.5), (0.5 + h, 0.5, 0.5))):
        basis = vector_basis(mesh)
        model = nlfem.LPS(delta, 1.0, 1.0)
        K = nlfem.assemble(basis, model)
        Ki = nlfem.assemble(basis, model, "indicator")
        a, b = vertex_near(mesh, xa), vertex_near(mesh, xb)
        r = {"case": name, "dist": float(np.linalg.norm(mesh.p[:, a] - mesh.p[:, b])),
             "delta": delta, "rays_block": float(np.abs(block(K, a, b)).max()),
             "indicator_block": float(np.abs(block(Ki, a, b)).max()),
             "diag": float(np.abs(block(K, a, a)).max())}
        r.update(matrix_checks(K, basis))
        if patch:   # the cubic patch test on the same body, twice finer (2δ layer at every face)
            fine = l_shape(2 * n) if name.startswith("L") else holed_cube(2 * n, 4)
            p = patch_case(fine, 1.5, 1.0, h / 2, cond=False, cg=False)
            r.update(err=p["err"], err_local=p["err_local"], residual=p["residual"])
        rows.append(r)
    return rows


def thin_plate(delta=0.2, thickness=0.2, n=10, nz=2):
    """A plate ``[0, 1]² × [0, t]`` with ``t = δ < 2δ``, stretched 1 % along x (ν = 0.3).

    The x-ends carry 2δ layers with the affine plane-stress field prescribed; top, bottom
    and the y-faces are free.  Reference: local P1 on the same mesh (a constant-stress
    state, reproduced exactly).  Also the message for a 2δ layer on every face.
    """
    g = np.linspace(0, 1, n + 1)
    mesh = skfem.MeshTet.init_tensor(g, g, np.linspace(0, thickness, nz + 1))
    basis = vector_basis(mesh)
    lam, mu = lame(1.0, 0.3)
    nu = 0.3
    A = np.diag([0.01, -nu * 0.01, -nu * 0.01])
    xD = interpolate(basis, lambda x: np.einsum("ij,j...->i...", A, x))
    K = nlfem.assemble(basis, nlfem.LPS(delta, lam, mu))
    out = {"thickness": thickness, "delta": delta, "N": basis.N}
    out.update(matrix_checks(K, basis))
    ends = np.flatnonzero((mesh.p[0, mesh.t].min(axis=0) < 2 * delta - 1e-12)
                          | (mesh.p[0, mesh.t].max(axis=0) > 1 - 2 * delta + 1e-12))
    D = np.unique(basis.element_dofs[:, ends])
    F = np.zeros(basis.N)
    uh, info = solve(K, F, D, xD, method="direct")
    ul, _ = solve(local_stiffness(basis, lam, mu), F, D, xD, method="direct")
    free = np.setdiff1d(np.arange(basis.N), D)
    out["residual"] = info["residual"]
    out["cond"], out["lmin"] = condition(K[free][:, free])
    out["diff_local"] = (l2_error(basis, uh - ul, lambda x: 0 * x)
                         / l2_error(basis, ul, lambda x: 0 * x))
    out["local_exact"] = l2_error(basis, ul, lambda x: np.einsum("ij,j...->i...", A, x))
    try:
        layer_dofs(basis, 2 * delta)
        out["layer_message"] = "(accepted)"
    except ValueError as err:
        out["layer_message"] = str(err)
    return out


def free_body(n=3, degree=1):
    """The unconstrained matrix: exactly six zero eigenvalues (the rigid motions)."""
    mesh = box_mesh(n, jitter=0.2)
    basis = vector_basis(mesh, degree)
    K = nlfem.assemble(basis, nlfem.LPS(0.5, 1.5, 1.0)).toarray()
    ev = np.linalg.eigvalsh(0.5 * (K + K.T))
    scale = np.abs(ev).max()
    out = {"N": basis.N, "zero": int(np.sum(np.abs(ev) < 1e-10 * scale)),
           "ev6": float(np.abs(ev[5]) / scale), "ev7": float(ev[6] / scale),
           "negative": int(np.sum(ev < -1e-10 * scale))}
    f = body_force(basis, lambda x: np.stack([0 * x[0], 0 * x[1], -np.ones_like(x[2])]))
    try:
        u, info = solve(sp.csr_matrix(K), f)
        out["message"] = (f"(no error: a solution with residual {info['residual']:.1e} and "
                          f"max |u| = {np.abs(u).max():.3g} was returned)")
    except (ValueError, RuntimeError) as err:
        out["message"] = f"{type(err).__name__}: {err}"
    return out


def units(scales=(1.0, 1e3, 1e-6, 1e3 * 1e3), n_body=4):
    """The same problem in metres (scale 1), millimetres (1e3), micrometres (1e-6 m), ...

    Coordinates, δ and prescribed displacements scaled by ``s``, moduli unchanged; the
    dimensionless answer ``u_h(s x)/s`` must not depend on ``s``.
    """
    h = 1.0 / n_body
    base = padded_cube(n_body, h)
    u = cubic_field(1)
    lam, mu = 1.5, 1.0
    ref = None
    rows = []
    for s in scales:
        mesh = skfem.MeshTet(base.p * s, base.t)
        basis = vector_basis(mesh)
        Nu = u.navier(lam, mu)

        def us(x, s=s):
            return s * u(x / s)

        K = nlfem.assemble(basis, nlfem.LPS(h * s, lam, mu))
        F = body_force(basis, lambda x, s=s: -Nu(x / s) / s)
        D = layer_dofs(basis, 2 * h * s)
        uh, _ = solve(K, F, D, interpolate(basis, us), method="direct")
        if ref is None:
            ref = (uh / s, K)
        rows.append({"scale": s, "u_diff": float(np.abs(uh / s - ref[0]).max()
                                                 / np.abs(ref[0]).max()),
                     "K_diff": float(abs(K / s - ref[1]).max() / abs(ref[1]).max())})
    return rows


# --------------------------------------------------------------------------- tables
def _f(v, fmt=".2e"):
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "NO"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return format(v, fmt)


def _table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _ok(r):
    return "error: " + r["error"] if "error" in r else ("yes" if r.get("finite", True)
                                                         and r.get("finite_u", True) else "NaN!")


def sections():
    """(title, text, table) of every case, computed now."""
    t = time.perf_counter()
    rows = poisson_ratio()
    yield ("Poisson ratio: near-incompressible and λ − μ < 0",
           "Unit-cube body, 6 cells per side, jitter 0.2 h, δ = h, E = 1.  For ν ≤ 1/4 the "
           "dilatation coefficient λ − μ is ≤ 0 (negative for ν < 1/4): the form stays "
           "positive definite because $a(u, u) \\ge \\sum W \\kappa \\theta^2$ with $\\kappa = \\lambda + 2\\mu/3 > 0$ "
           "($\\lambda_{\\min} > 0$ below); for ν ≤ 0.3 the error equals local P1's.  As ν → 1/2 the "
           "condition number grows with λ/μ (faster for LPS than for local P1 at ν = 0.499) "
           "and P1 locks: at ν = 0.499 the LPS P1 error is about 3× its ν ≤ 0.3 value and "
           "2× local P1's, while local P2 stays an order of magnitude below both.  The direct "
           "solver is unaffected (residual at round-off); AMG-CG still converges but needs "
           "several times more iterations.",
           _table(["ν", "λ/μ", "assembled", "‖K−Kᵀ‖/‖K‖", "rigid", "cond (free)", "$\\lambda_{\\min}$",
                   "direct residual", "AMG-CG its", "error LPS P1", "local P1", "local P2",
                   "cond local P1"],
                  [[f"{r['nu']:g}", f"{r['lam_over_mu']:.3g}", _ok(r), _f(r["asym"]),
                    _f(r["rigid"]), _f(r["cond"]), _f(r["lmin"]), _f(r["residual"]),
                    _f(r["cg"]), _f(r["err"]), _f(r["err_local"]), _f(r["err_local_p2"]),
                    _f(r["cond_local"])] for r in rows]))
    rows = [interface_bar(c, v) for c in (1.0, 1e2, 1e4, 1e6)
            for v in ("plain", "alali-gunzburger")]
    yield ("Contrast across a plane",
           "Bar [0, 1]³, Γ: x = 1/2, μ₊/μ₋ = contrast (λ = 0, so the exact solution is "
           "piecewise linear in x and local P1 is exact), 8 cells, δ = h, ends prescribed on "
           "2δ layers, lateral faces free.  The plain LPS error at contrast 1 comes from the "
           "free lateral surfaces (balls cut by them); the interface adds to it up to contrast "
           "1e2 and then saturates: 1e4 and 1e6 give the same error, no NaN, solves at "
           "round-off, conditioning bounded by the soft side.  The interface model "
           "(alali-gunzburger) is not symmetric by construction (1-norm condition estimate "
           "shown) and its published form does not annihilate rigid rotations where balls are "
           "cut by the free surfaces (column *rigid*); on this bar it is no closer to the "
           "exact solution than plain LPS, and at contrast 1 much further (its band terms "
           "act on the surface effect).",
           _table(["contrast", "variant", "assembled", "‖K−Kᵀ‖/‖K‖", "rigid", "cond (free)",
                   "direct residual", "AMG its", "error LPS", "local P1"],
                  [[f"{r['contrast']:g}", r["variant"], _ok(r), _f(r.get("asym")),
                    _f(r.get("rigid")), _f(r.get("cond")), _f(r.get("residual")),
                    _f(r.get("iters")), _f(r.get("err")), _f(r.get("err_local"))]
                   for r in rows]))
    try:
        rows = sphere_inclusion()
        yield ("Contrast across a sphere",
               f"Gmsh sphere inclusion (radius 0.25, h = 0.1, {rows[0]['ne']} tetrahedra), "
               "ν = 0.3 in both phases, the inclusion μ₊/μ₋ = contrast times stiffer, δ = 0.1, "
               "affine stretch prescribed on the 2δ layer.  No closed form: the difference "
               "to local P1 on the same mesh (elements with free dofs).  Neither variant "
               "degrades with the contrast; the interface model stays further from local "
               "elasticity than plain LPS (as in docs/interfaces.md).",
               _table(["contrast", "variant", "assembled", "‖K−Kᵀ‖/‖K‖", "rigid",
                       "direct residual", "AMG its", "$\\lVert u - u_{\\mathrm{local}}\\rVert / \\lVert u_{\\mathrm{local}}\\rVert$"],
                      [[f"{r['contrast']:g}", r["variant"], _ok(r), _f(r.get("asym")),
                        _f(r.get("rigid")), _f(r.get("residual")), _f(r.get("iters")),
                        _f(r.get("diff_local"))] for r in rows]))
    except ImportError as err:  # pragma: no cover - gmsh missing
        yield ("Contrast across a sphere", f"skipped: {err}", "")
    rows = horizon_sweep()
    yield ("Horizon against mesh size",
           "Body 4 cells per side (h = 1/4), jitter 0.2 h, λ = μ = 1 (no dilatation form, so "
           "a layer of width δ suffices and δ = 4h stays small).  Every δ/h gives an error "
           "within 15 % of local P1 on the same mesh (the meshes of δ ≥ 2h are larger: "
           "wider padding), with small δ/h approaching it (asymptotic compatibility); the "
           "cost grows like (δ/h)³.  The condition number of the free block decreases with "
           "δ/h (the ball averages over more elements).",
           _table(["δ/h", "elements", "dofs", "assembly s", "‖K−Kᵀ‖/‖K‖", "rigid",
                   "cond (free)", "direct residual", "AMG-CG its", "error LPS", "local P1"],
                  [[f"{r['delta_over_h']:g}", str(r["ne"]), str(r["N"]),
                    _f(r["t_assemble"], ".2f"), _f(r["asym"]), _f(r["rigid"]), _f(r["cond"]),
                    _f(r["residual"]), _f(r["cg"]), _f(r["err"]), _f(r["err_local"])]
                   for r in rows]))
    rows = poor_meshes()
    yield ("Poor meshes",
           "δ = 0.15, λ = 1.5, μ = 1, cubic u, 2δ layer.  Graded: [0, 2]³, cells growing "
           "8× from the centre outwards; slivers: scipy's Delaunay tetrahedra of a jittered "
           "lattice on [0, 1.5]³; tiny next to large: a tensor grid on [0, 1.5]³ with four "
           "cells of δ/100 in the middle of each axis between cells of 0.25 > δ (flat, "
           "needle and tiny cubic elements).  Column *affine*: the largest row-relative residual "
           "(K I u)_i / (abs(K) abs(I u))_i on the free dofs for an affine u (zero for exact "
           "integration, since L u = 0): the quadrature's consistency.  **Limitation found:** "
           "next to cells 100× smaller than δ the ray rule is under-resolved -- from an outer "
           "point in a large cell only a few rays of the direction rule cross the tiny "
           "supports, and a large cell has few outer points -- so the rows of the tiny "
           "cells' dofs lose consistency (10 to 100 times the residual of the other meshes) and the "
           "error is far above local P1 (here the free dofs are those of the tiny cells, "
           "where local P1 is nearly exact); more rays (8 × 16) or outer order 4 reduced the "
           "error only from 4.7e-2 to 3.4e-2 and 4.1e-2.  Nothing warns about it yet: keep "
           "neighbouring elements within a moderate size ratio where δ exceeds the small ones "
           "(the 8× graded mesh costs a factor of about 2 against local P1).  The 0.45 h jitter folds elements over "
           "(a tetrahedron and its face neighbour on the same side of their face): "
           "`check_mesh` rejects it with the message shown; up to 0.25 h the grid stays "
           "valid (`nlfem.app.meshes.box` allows at most that).",
           _table(["mesh", "elements", "min dihedral °", "edges min..max", "assembled",
                   "‖K−Kᵀ‖/‖K‖", "rigid", "affine", "cond (free)", "direct residual",
                   "AMG-CG its", "error LPS", "local P1"],
                  [[r["case"], str(r["ne"]), f"{r['dihedral']:.3g}",
                    f"{r['edge_min']:.2g}..{r['edge_max']:.2g}", _ok(r), _f(r.get("asym")),
                    _f(r.get("rigid")), _f(r.get("affine")), _f(r.get("cond")),
                    _f(r.get("residual")), _f(r.get("cg")), _f(r.get("err")),
                    _f(r.get("err_local"))] for r in rows]))
    rows = line_of_sight()
    yield ("Geometry: line of sight (L-shape, void)",
           "Rays are line-of-sight: a bond x → y exists only when the segment stays in the "
           "mesh, so across the re-entrant edge of an L-shape and across a void two points "
           "closer than δ do not interact unless they see each other.  Measured with λ = μ "
           "(the shear form's pattern is the direct bonds), δ = 3h, h = 1/8, for vertices a, "
           "b whose hat-function supports are closer than δ but never mutually visible: the "
           "ray rule gives an exactly zero block $K_{ab}$, the indicator rule (which ignores "
           "visibility) does not.  The dilatation form still couples a and b through points "
           "that see both.  Last columns: the cubic patch test on the same bodies meshed twice "
           "finer (δ = h/2 = the fine cell, 2δ layer at every face, re-entrant ones "
           "included).",
           _table(["body", "distance a–b", "δ", "rays: largest $K_{ab}$ entry",
                   "indicator: largest $K_{ab}$ entry", "largest $K_{aa}$ entry", "‖K−Kᵀ‖/‖K‖", "rigid", "patch error LPS", "local P1"],
                  [[r["case"], f"{r['dist']:.3g}", f"{r['delta']:.3g}", _f(r["rays_block"]),
                    _f(r["indicator_block"]), _f(r["diag"]), _f(r["asym"]), _f(r["rigid"]),
                    _f(r["err"]), _f(r["err_local"])] for r in rows]))
    r = thin_plate()
    yield ("Geometry: a plate thinner than 2δ",
           "Plate [0, 1]² × [0, 0.2] with δ = 0.2 (thickness δ < 2δ, 2 elements across), "
           "stretched 1 % along x with free faces.  It assembles and solves; the nonlocal "
           "plate differs from local elasticity by the surface effect (every ball is cut by "
           "both faces), which is the model, not an error.  A 2δ constraint layer on every "
           "face would leave nothing free; the user is told so.",
           _table(["dofs", "‖K−Kᵀ‖/‖K‖", "rigid", "cond (free)", "direct residual",
                   "$\\lVert u - u_{\\mathrm{local}}\\rVert / \\lVert u_{\\mathrm{local}}\\rVert$", "local vs exact", "2δ layer on every face"],
                  [[str(r["N"]), _f(r["asym"]), _f(r["rigid"]), _f(r["cond"]),
                    _f(r["residual"]), _f(r["diff_local"]), _f(r["local_exact"]),
                    r["layer_message"]]]))
    rows = [free_body(3, 1), free_body(2, 2)]
    yield ("Geometry: a free body",
           "No constraints (box_mesh(3) P1 and box_mesh(2) P2, jitter 0.2 h, δ = 0.5, "
           "λ = 1.5, μ = 1): eigenvalues of K relative to the largest.  Exactly six vanish "
           "(the rigid motions), none is negative; `nlfem.solve.solve` without prescribed "
           "dofs answers with the message shown.",
           _table(["dofs", "zero eigenvalues (< 1e-10)", "6th", "7th", "negative",
                   "solve without constraints"],
                  [[str(r["N"]), str(r["zero"]), _f(r["ev6"]), _f(r["ev7"]),
                    str(r["negative"]), r["message"]] for r in rows]))
    rows = units()
    yield ("Units",
           "The δ = h patch problem (body 4 cells, jitter 0.2 h) with coordinates, δ and "
           "displacements scaled by s (s = 1e3: metres → millimetres), moduli unchanged.",
           _table(["scale s", "largest change of $u_h/s$ (relative)",
                   "largest change of K/s (relative)"],
                  [[f"{r['scale']:g}", _f(r["u_diff"]), _f(r["K_diff"])] for r in rows]))
    yield ("Run time", f"All cases: {time.perf_counter() - t:.0f} s "
           f"(NLFEM_NUM_THREADS={os.environ.get('NLFEM_NUM_THREADS', 'all CPUs')}).", "")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write docs/reliability.md")
    a = ap.parse_args(argv)
    parts = ["# Reliability on hard cases", "",
             "Produced by `python benchmarks/hard_cases.py --write`; small versions of every "
             "case are asserted in `tests/test_reliability.py` and `tests/test_faults.py`.",
             "", re.sub(r":\w+:`~?([^`]+)`", r"`\1`",
                        " ".join(__doc__.split("\n\n")[1:3]).replace("\n", " ")), ""]
    for title, text, table in sections():
        block = f"## {title}\n\n{text}\n\n{table}\n" if table else f"## {title}\n\n{text}\n"
        print(block, flush=True)
        parts.append(block)
    if a.write:
        with open(os.path.join(HERE, "..", "docs", "reliability.md"), "w") as fh:
            fh.write("\n".join(parts))


if __name__ == "__main__":
    main()
