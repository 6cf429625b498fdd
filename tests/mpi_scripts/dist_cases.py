"""The problems of tests/test_distributed.py, built the same way in the MPI ranks and in pytest."""
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from core_helpers import box_mesh, vector_basis  # noqa: E402

import nlfem  # noqa: E402
from nlfem.loads import body_force, layer_dofs  # noqa: E402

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


# ---------------------------------------------------------------- coupling (region=) cases
#: name -> (variant, region?): a bimaterial bar x ∈ [-0.6, 1.8] (h = 0.1), Γ the plane x = 0
#: off-centre, so that recursive bisection leaves ranks with little or none of the region
REGION_CASES = {
    "region_corrected": ("corrected", True),
    "region_alali": ("alali-gunzburger", True),
    "region_plain": ("plain", True),
    "corrected": ("corrected", False),
}
REGION_DELTA = 0.15
#: the shell of the region: every row with |x| <= 0.3 is nonlocal (it holds the band Γ_δ)
REGION_R = 0.25


def region_mesh():
    import skfem

    return skfem.MeshTet.init_tensor(np.linspace(-0.6, 1.8, 25), *[np.linspace(0.0, 0.5, 6)] * 2)


def build_region(name):
    """``(basis, model, assemble keywords, prescribed dofs, load vector)`` of a coupling case.

    Materials: (λ, μ) = (2, 1) for x < 0 and (10, 8) for x > 0 (contrast 8), δ = 1.5 h;
    prescribed: the dofs with x ≤ -0.4 (a layer wider than δ) and those on x = 1.8.
    """
    from nlfem.coupling import near
    from nlfem.interface.forms import side_materials

    variant, with_region = REGION_CASES[name]
    mesh = region_mesh()
    basis = vector_basis(mesh, 1)
    plane = nlfem.Plane(N_X, (0.0, 0.0, 0.0))
    lam, mu = side_materials(mesh, plane, plus=(10.0, 8.0), minus=(2.0, 1.0))
    kw = {"interface": nlfem.Interface(plane, variant)}
    if with_region:
        kw["region"] = near(plane, REGION_R)
    x = basis.doflocs[0]
    D = np.flatnonzero((x <= -0.4 + 1e-9) | (x >= 1.8 - 1e-9))
    f = np.asarray(body_force(basis, load))
    return basis, nlfem.LPS(REGION_DELTA, lam, mu), kw, D, f


# ---------------------------------------------------------------- free-surface (surface=) cases
#: name -> (interface variant or None, region?, surface model): the coupling cases' bar, whose
#: lateral faces are free (every row lies within the surface width 2δ + h of them); the region
#: is that of the coupling cases
SURFACE_CASES = {
    "surface_corrected": (None, False, "corrected"),
    "surface_symmetric": (None, False, "symmetric"),
    "surface_iface": ("corrected", False, "corrected"),
    "surface_region": ("plain", True, "corrected"),
}
# (with the corrected variant every row of the region lies in its band, whose rows keep the
# interface model's row: the surface model would change nothing there)


def build_surface(name):
    """``(basis, model, assemble keywords, prescribed dofs, load vector)`` of a surface case
    (the bar, materials, constraints and load of :func:`build_region`)."""
    from nlfem.coupling import near

    variant, with_region, surface = SURFACE_CASES[name]
    basis, model, _, D, f = build_region("corrected")
    plane = nlfem.Plane(N_X, (0.0, 0.0, 0.0))
    kw = {"surface": nlfem.Surface(surface)}
    if variant is not None:
        kw["interface"] = nlfem.Interface(plane, variant)
    if with_region:
        kw["region"] = near(plane, REGION_R)
    return basis, model, kw, D, f
