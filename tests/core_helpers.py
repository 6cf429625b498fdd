"""Mesh and basis helpers shared by the core tests."""
import numpy as np
import pytest
import skfem


def box_mesh(n_body: int, layer_cells: int = 0, jitter: float = 0.0, seed: int = 0):
    """Unit-cube body with ``n_body`` cells per side plus ``layer_cells`` cells of layer.

    ``jitter`` moves interior vertices randomly by up to ``jitter * h`` (the
    outer boundary stays planar), which breaks the translation invariance of
    structured meshes (on those, P1 solutions of polynomial problems are often
    nodally exact and tests become too easy).
    """
    h = 1.0 / n_body
    k = layer_cells
    g = np.linspace(-k * h, 1 + k * h, n_body + 2 * k + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    if jitter:
        rng = np.random.default_rng(seed)
        p = m.p.copy()
        lo, hi = p.min(), p.max()
        inner = ~((np.abs(p - lo) < 1e-12) | (np.abs(p - hi) < 1e-12)).any(axis=0)
        p[:, inner] += jitter * h * rng.uniform(-1, 1, size=(3, inner.sum()))
        m = skfem.MeshTet(p, m.t)
    return m


def vector_basis(mesh, degree=1):
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh, skfem.ElementVector(E))


def body_elements(mesh):
    c = mesh.p[:, mesh.t].mean(axis=1)
    return np.flatnonzero(((c > 0) & (c < 1)).all(axis=0))

