"""Classical (local) linear finite elements with the same λ, μ as the nonlocal model.

* :func:`local_stiffness` – ``∫ σ(u) : ε(v) dx`` (scikit-fem, closed form for P1);
* :func:`rigid_modes` – the six rigid motions as dof vectors;
* :func:`interpolate` – the nodal interpolant of a vector field.

It sits below the models that use it (the corrected interface and surface models,
the coupling splice, the distributed assembly) and below :func:`nlfem.solve.solve`
(the ``"local"`` preconditioner, the free-body check).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .core.mesh import barycentric_maps, element_volumes
from .core.model import coefficient_at_points, coefficient_per_element

__all__ = ["local_stiffness", "rigid_modes", "interpolate"]


def interpolate(basis, f) -> np.ndarray:
    """Nodal interpolant of a vector callable ``f(x)`` (3, N) -> (3, N) as a dof vector."""
    X = basis.doflocs                                  # (3, N) location of each dof
    vals = np.asarray(f(X), dtype=float)
    comp = np.arange(basis.N) % 3
    return vals[comp, np.arange(basis.N)]


def _coef_at_qp(spec, basis, name):
    ne = basis.mesh.t.shape[1]
    arr = coefficient_per_element(spec, ne, name)
    tind = getattr(basis, "tind", None)
    if arr is not None:
        if tind is not None:
            arr = arr[tind]
        return np.repeat(arr[:, None], basis.X.shape[1], axis=1)
    X = basis.mapping.F(basis.X) if tind is None else basis.mapping.F(basis.X, tind=tind)
    return coefficient_at_points(spec, X, name)


#: elements per scikit-fem call in :func:`local_stiffness` (its COO arrays hold
#: 144 entries per P1 element, 900 per P2 one: chunks keep them small next to the result)
LOCAL_CHUNK = 250_000


def local_stiffness(basis, lam, mu) -> sp.csr_matrix:
    """Classical linear elasticity ``∫ σ(u) : ε(v) dx`` (scikit-fem) with the same λ, μ.

    ``lam``, ``mu`` accept the same kinds as :class:`nlfem.LPS` (float,
    per-element array, callable).  On large meshes the elements are assembled in
    chunks of :data:`LOCAL_CHUNK` (``basis.with_elements``) and summed, so the peak
    memory stays near the result's instead of scikit-fem's per-entry COO arrays
    (11 GiB for 2·10⁶ P1 elements in one call).  For ``ElementVector(ElementTetP1())`` on
    a whole ``MeshTet`` with λ, μ constant per element (numbers or per-element arrays) the
    element matrices are formed in closed form (constant strains: the one-point rule is
    exact) and summed the same way, without scikit-fem's per-form evaluations; the test
    suite checks the two against each other.
    """
    from skfem import BilinearForm
    from skfem.helpers import ddot, sym_grad, trace

    @BilinearForm
    def elasticity(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return w["lam"] * trace(eu) * trace(ev) + 2.0 * w["mu"] * ddot(eu, ev)

    def part(b):
        return elasticity.assemble(b, lam=_coef_at_qp(lam, b, "lam"),
                                   mu=_coef_at_qp(mu, b, "mu")).tocsr()

    fast = _p1_elasticity(basis, lam, mu)
    if fast is not None:
        return fast
    ne = basis.nelems
    if ne <= LOCAL_CHUNK or getattr(basis, "tind", None) is not None \
            or not hasattr(basis, "with_elements"):
        return part(basis)
    K = None
    for start in range(0, ne, LOCAL_CHUNK):
        Kc = part(basis.with_elements(np.arange(start, min(ne, start + LOCAL_CHUNK))))
        K = Kc if K is None else K + Kc
        del Kc
    K.sort_indices()
    return K


def _p1_elasticity(basis, lam, mu):
    """The P1 elasticity matrix in closed form, or None where the closed form does not apply."""
    import skfem

    mesh = basis.mesh
    el = basis.elem
    if not (isinstance(el, skfem.ElementVector) and type(el.elem) is skfem.ElementTetP1
            and el.dim == 3 and isinstance(mesh, skfem.MeshTet) and mesh.t.shape[0] == 4
            and getattr(basis, "tind", None) is None):
        return None
    t = mesh.t
    ne, nv = t.shape[1], mesh.p.shape[1]
    if basis.N != 3 * nv or not np.array_equal(basis.nodal_dofs,
                                               3 * np.arange(nv) + np.arange(3)[:, None]):
        return None
    def per_element(spec, name):
        if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
            return np.full(ne, float(spec))
        return coefficient_per_element(spec, ne, name)

    lam_e, mu_e = per_element(lam, "lam"), per_element(mu, "mu")
    if lam_e is None or mu_e is None:                   # callables: scikit-fem's quadrature
        return None
    N = 3 * nv
    K = None
    eye = np.eye(3)
    for s in range(0, ne, LOCAL_CHUNK):
        part = slice(s, s + LOCAL_CHUNK)
        tc = t[:, part]
        G = barycentric_maps(mesh, part)[:, :, 1:]              # (nc, 4, 3): ∇φ_a
        vol = element_volumes(mesh, part)
        lc, mc = lam_e[s:s + LOCAL_CHUNK] * vol, mu_e[s:s + LOCAL_CHUNK] * vol
        GG = np.einsum("eai,ebi->eab", G, G)                    # ∇φ_a · ∇φ_b
        Ke = (lc[:, None, None, None, None] * np.einsum("eai,ebj->eaibj", G, G)
              + mc[:, None, None, None, None] * (np.einsum("eab,ij->eaibj", GG, eye)
                                                 + np.einsum("eaj,ebi->eaibj", G, G)))
        dof = (3 * tc.T[:, :, None] + np.arange(3)).reshape(-1, 12)   # (nc, 12): 3 v_a + i
        r = np.broadcast_to(dof[:, :, None], (dof.shape[0], 12, 12)).ravel()
        c = np.broadcast_to(dof[:, None, :], (dof.shape[0], 12, 12)).ravel()
        Kc = sp.csr_matrix((Ke.reshape(-1), (r, c)), shape=(N, N))
        del Ke, r, c
        K = Kc if K is None else K + Kc
        del Kc
    K.sum_duplicates()
    # entries that vanish exactly (scikit-fem stores none) come out as 0 or as products of
    # round-off (~1e-34 of the largest): not stored
    K.data[np.abs(K.data) <= 1e-14 * np.abs(K.data).max()] = 0.0
    K.eliminate_zeros()
    K.sort_indices()
    return K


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
