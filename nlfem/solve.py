"""Volume constraints, loads, solvers and the local (classical) comparison.

* :func:`layer_dofs` – the volume-constraint layer: every dof whose basis
  function reaches within ``width`` of the mesh boundary;
* :func:`body_force` – the load vector ``∫ b·v dx``;
* :func:`local_stiffness` – scikit-fem linear elasticity with the same λ, μ;
* :func:`solve` – direct factorisation for small systems, CG with pyamg
  smoothed aggregation (rigid-body near-null space) for large ones;
* :func:`l2_error` / :func:`linf_error` – errors against a callable exact field.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .interface.geometry import point_triangle_distance
from .core.model import coefficient_at_points, coefficient_per_element

__all__ = ["layer_dofs", "boundary_distance", "body_force", "local_stiffness", "solve",
           "l2_error", "linf_error", "interpolate", "rigid_modes"]


def boundary_distance(mesh, x: np.ndarray) -> np.ndarray:
    """Distance from points ``x`` (3, N) to the boundary facets of ``mesh`` (exact).

    Uses a KD-tree on facet vertices to shortlist facets, then exact
    point–triangle distances.  For a convex mesh this is the distance to ∂Ω̂.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(x, dtype=float)
    bf = mesh.boundary_facets()
    tri = mesh.p[:, mesh.facets[:, bf]]                # (3, 3 verts, nf)
    cent = tri.mean(axis=1).T
    rad = float(np.sqrt(((tri - tri.mean(axis=1, keepdims=True)) ** 2).sum(axis=0)).max())
    tree = cKDTree(cent)
    nf = len(cent)
    best = np.full(x.shape[1], np.inf)
    todo = np.arange(x.shape[1])
    k = min(nf, 24)
    while todo.size:
        dc, idx = tree.query(x[:, todo].T, k=k)
        dc, idx = dc.reshape(todo.size, -1), idx.reshape(todo.size, -1)
        for j in range(idx.shape[1]):
            f = idx[:, j]
            d = point_triangle_distance(x[:, todo].T, tri[:, 0, f].T, tri[:, 1, f].T,
                                        tri[:, 2, f].T)
            best[todo] = np.minimum(best[todo], d)
        if k == nf:
            break
        # a facet not yet looked at is at least (centroid distance − radius) away
        todo = todo[dc[:, -1] - rad < best[todo]]
        k = min(nf, 4 * k)
    return best


def layer_dofs(basis, width: float) -> np.ndarray:
    """Dofs of the volume-constraint layer of width ``width`` at the mesh boundary.

    Every dof whose basis function reaches into ``{x : dist(x, ∂Ω̂) < width}`` is
    returned, i.e. all dofs of elements that have a vertex in that layer (for a
    convex Ω̂ the distance to the boundary is concave, so an element meets the
    layer iff one of its vertices does).  ``width = 0`` gives the boundary dofs.
    """
    mesh = basis.mesh
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"layer width must be >= 0, got {width!r}")
    if width == 0:
        return basis.get_dofs().all()
    d = boundary_distance(mesh, mesh.p)
    if np.all(d < width):
        raise ValueError(f"the constraint layer (width {width:g}) covers the whole mesh: "
                         "no free dofs are left; enlarge the mesh or reduce delta")
    elems = np.flatnonzero((d[mesh.t] < width).any(axis=0))
    return np.unique(basis.element_dofs[:, elems].ravel())


def interpolate(basis, f) -> np.ndarray:
    """Nodal interpolant of a vector callable ``f(x)`` (3, N) -> (3, N) as a dof vector."""
    X = basis.doflocs                                  # (3, N) location of each dof
    vals = np.asarray(f(X), dtype=float)
    comp = np.arange(basis.N) % 3
    return vals[comp, np.arange(basis.N)]


def body_force(basis, f) -> np.ndarray:
    """Load vector ``F_i = ∫ b · φ_i dx`` for a vector callable ``b(x)`` (3, ...) -> (3, ...)."""
    from skfem import LinearForm
    from skfem.helpers import dot

    @LinearForm
    def load(v, w):
        return dot(np.asarray(f(w.x)), v)

    return load.assemble(basis)


def _coef_at_qp(spec, basis, name):
    ne = basis.mesh.t.shape[1]
    arr = coefficient_per_element(spec, ne, name)
    if arr is not None:
        return np.repeat(arr[:, None], basis.X.shape[1], axis=1)
    return coefficient_at_points(spec, basis.mapping.F(basis.X), name)


def local_stiffness(basis, lam, mu) -> sp.csr_matrix:
    """Classical linear elasticity ``∫ σ(u) : ε(v) dx`` (scikit-fem) with the same λ, μ.

    ``lam``, ``mu`` accept the same kinds as :class:`nlfem.LPS` (float,
    per-element array, callable).
    """
    from skfem import BilinearForm
    from skfem.helpers import ddot, sym_grad, trace

    L = _coef_at_qp(lam, basis, "lam")
    M = _coef_at_qp(mu, basis, "mu")

    @BilinearForm
    def elasticity(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return w["lam"] * trace(eu) * trace(ev) + 2.0 * w["mu"] * ddot(eu, ev)

    return elasticity.assemble(basis, lam=L, mu=M).tocsr()


def rigid_modes(basis) -> np.ndarray:
    """The six rigid motions as dof vectors, shape ``(N, 6)``."""
    X = basis.doflocs
    comp = np.arange(basis.N) % 3
    idx = np.arange(basis.N)
    B = np.zeros((basis.N, 6))
    for k in range(3):
        B[comp == k, k] = 1.0
    x, y, z = X[0, idx], X[1, idx], X[2, idx]
    # rotations about z, x, y: (-y, x, 0), (0, -z, y), (z, 0, -x)
    B[:, 3] = np.where(comp == 0, -y, np.where(comp == 1, x, 0.0))
    B[:, 4] = np.where(comp == 1, -z, np.where(comp == 2, y, 0.0))
    B[:, 5] = np.where(comp == 0, z, np.where(comp == 2, -x, 0.0))
    return B


def solve(K, f, D=None, x=None, method: str = "auto", tol: float = 1e-10, maxiter: int = 2000,
          basis=None, symmetric: bool = True):
    """Solve ``K u = f`` with dofs ``D`` prescribed to ``x[D]``.

    Parameters
    ----------
    K, f
        Matrix and load vector (scikit-fem numbering).
    D, x
        Prescribed dofs and a full-length vector holding their values (default 0).
    method
        ``"direct"`` (sparse LU / Cholesky-like via SuperLU), ``"cg"`` (pyamg smoothed
        aggregation preconditioned CG, rigid-body modes as near-null space when
        ``basis`` is given), ``"gmres"`` (for non-symmetric systems, AMG-preconditioned)
        or ``"auto"`` (direct below 60,000 free dofs or when the factor fits, else CG).

    Returns
    -------
    u : the full solution vector
    info : dict with ``method``, ``iterations``, ``residual`` (relative, on the free dofs)
        and ``time`` (seconds).
    """
    t0 = time.perf_counter()
    K = sp.csr_matrix(K)
    n = K.shape[0]
    f = np.asarray(f, dtype=float)
    if f.shape != (n,):
        raise ValueError(f"load vector has shape {f.shape}, expected ({n},)")
    u = np.zeros(n) if x is None else np.array(x, dtype=float)
    if D is None:
        D = np.array([], dtype=np.int64)
    D = np.unique(np.asarray(D, dtype=np.int64))
    free = np.setdiff1d(np.arange(n), D)
    if free.size == 0:
        raise ValueError("all dofs are prescribed: nothing to solve")
    A = K[free][:, free].tocsr()
    rhs = f[free] - K[free][:, D] @ u[D]
    if method == "auto":
        method = "direct" if free.size <= 60000 else ("cg" if symmetric else "gmres")
    its = 0
    if method == "direct":
        lu = spla.splu(A.tocsc())
        uf = lu.solve(rhs)
    elif method in ("cg", "gmres"):
        import pyamg

        Bns = None
        if basis is not None:
            Bns = rigid_modes(basis)[free]
        ml = pyamg.smoothed_aggregation_solver(A, B=Bns, symmetry="symmetric" if symmetric
                                               else "nonsymmetric", max_coarse=500)
        M = ml.aspreconditioner(cycle="V")
        count = [0]

        def cb(_):
            count[0] += 1

        if method == "cg":
            uf, flag = spla.cg(A, rhs, rtol=tol, maxiter=maxiter, M=M, callback=cb)
        else:
            uf, flag = spla.gmres(A, rhs, rtol=tol, maxiter=maxiter, M=M, callback=cb,
                                  restart=100, callback_type="pr_norm")
        its = count[0]
        if flag != 0:
            raise RuntimeError(f"{method} did not converge in {maxiter} iterations")
    else:
        raise ValueError(f"unknown solver method {method!r}; allowed: auto, direct, cg, gmres")
    u[free] = uf
    res = np.linalg.norm(A @ uf - rhs) / max(np.linalg.norm(rhs), 1e-300)
    return u, {"method": method, "iterations": its, "residual": float(res),
               "time": time.perf_counter() - t0, "free_dofs": int(free.size)}


def l2_error(basis, uh, exact, elements=None) -> float:
    """``‖u_h − u‖_{L²}`` with ``u`` a vector callable, on all (or selected) elements."""
    diff = _diff_at_qp(basis, uh, exact)
    dx = basis.dx
    e2 = (diff ** 2).sum(axis=0) * dx
    if elements is not None:
        e2 = e2[elements]
    return float(np.sqrt(e2.sum()))


def linf_error(basis, uh, exact, elements=None) -> float:
    """Largest pointwise error at the quadrature points (a discrete L∞ norm)."""
    diff = _diff_at_qp(basis, uh, exact)
    a = np.sqrt((diff ** 2).sum(axis=0))
    if elements is not None:
        a = a[elements]
    return float(a.max())


def _diff_at_qp(basis, uh, exact):
    uq = np.asarray(basis.interpolate(uh))                   # (3, ne, nq)
    xq = basis.mapping.F(basis.X)                       # (3, ne, nq)
    return uq - np.asarray(exact(xq))
