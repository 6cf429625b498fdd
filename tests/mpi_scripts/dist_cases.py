"""The problems of tests/test_distributed.py, built the same way in the MPI ranks and in pytest."""
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from core_helpers import box_mesh, vector_basis  # noqa: E402

import nlfem  # noqa: E402
from nlfem.solve import body_force, layer_dofs  # noqa: E402

N_X = (1.0, 0.0, 0.0)

#: name -> (cells, jitter, degree, delta, materials, interface?, layer width)
CASES = {
    "p1_homogeneous": (4, 0.2, 1, 0.3, "homogeneous", False, 0.0),
    "p1_elements": (4, 0.2, 1, 0.3, "elements", False, 0.0),
    "p2_homogeneous": (3, 0.2, 2, 0.3, "homogeneous", False, 0.0),
    "p2_elements": (3, 0.2, 2, 0.3, "elements", False, 0.0),
    "p1_interface": (4, 0.0, 1, 0.3, "sides", True, 0.0),
    "p1_halo": (8, 0.2, 1, 0.13, "homogeneous", False, 0.13),
}
NUS = (0.0, 0.25, 0.45)


def load(x):
    return np.array([1.0 + x[1], x[2] ** 2, np.sin(x[0])])


def build(name, nu=0.25):
    """``(basis, model, assemble keywords, prescribed dofs, load vector)`` of a case."""
    n, jitter, deg, delta, mats, iface, width = CASES[name]
    mesh = box_mesh(n, jitter=jitter, seed=3)
    basis = vector_basis(mesh, deg)
    lam, mu = nlfem.lame_from_young(1.0, nu)
    ne = mesh.t.shape[1]
    if mats == "elements":
        rng = np.random.default_rng(7)
        lam, mu = rng.uniform(0.5, 2.0, ne), rng.uniform(0.5, 2.0, ne)
    elif mats == "sides":
        left = mesh.p[0, mesh.t].mean(axis=0) < 0.5
        lam, mu = np.where(left, 1.0, 3.0), np.where(left, 1.0, 2.0)
    kw = {"interface": nlfem.Interface(nlfem.Plane(N_X, (0.5, 0, 0)), "alali-gunzburger")} if iface \
        else {}
    D = layer_dofs(basis, width)
    f = np.asarray(body_force(basis, load))
    return basis, nlfem.LPS(delta, lam, mu), kw, D, f
