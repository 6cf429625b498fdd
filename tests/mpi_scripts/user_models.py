"""User models of every extension kind, registered through the protocol
(:func:`nlfem.register`), shared by tests/test_extensions.py and the MPI script
tests/mpi_scripts/extension_cases.py.  Each is trivial, so that its matrix is known
independently of nlfem's own models:

* interface variant ``"test-half-lps"``: adds half the LPS matrix of the outer elements it
  is given (a sum over elements: it works on MPI ranks, ``on_ranks="elements"``);
* surface model ``"test-local-rows"``: ``K + P K_loc`` with ``P`` the rows within δ/2 of
  the free boundary (of the rows it is given: ``takes_rows``, so in a region and on ranks);
* region kind ``"test-all-local"``: regions of type :class:`AllLocal` give the local
  stiffness (no interface, no surface, not on ranks);
* solver strategy ``"test-dense-lu"``: a dense LU of the assembled matrix
  (``operators=False``).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import nlfem
from nlfem.core.assembly import lps_matrix
from nlfem.fe import local_stiffness
from nlfem.surface.band import surface_dofs


def half_lps(basis, model, geometry, *, variant, halfwidth, quadrature, elements=None):
    return 0.5 * lps_matrix(basis, model, quadrature, elements)


def chosen_rows(basis, model, rows=None) -> np.ndarray:
    """The scalar dofs within δ/2 of the boundary (of ``rows``, when given)."""
    chosen = surface_dofs(basis, model.horizon, 0.5 * model.horizon)
    return chosen if rows is None else np.intersect1d(chosen, rows)


def vector_mask(basis, nodes) -> sp.spmatrix:
    m = np.zeros(basis.N)
    m[(3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()] = 1.0
    return sp.diags(m)


def local_rows_form(basis, model, surface, *, K, quadrature, options, interface=None,
                    weighted=False, rows=None, K_local=None):
    if K_local is None:
        K_local = local_stiffness(basis, model.lam, model.mu)
    return sp.csr_matrix(K + vector_mask(basis, chosen_rows(basis, model, rows)) @ K_local)


class AllLocal:
    """A region that asks for local FE everywhere."""


def all_local(basis, model, region, *, quadrature, interface, surface, options):
    return local_stiffness(basis, model.lam, model.mu)


def dense_lu(problem, options):
    return np.linalg.solve(problem.A.toarray(), problem.b), {"note": "dense LU"}


VARIANT = nlfem.InterfaceVariant("test-half-lps", half_lps, on_ranks="elements")
SURFACE = nlfem.SurfaceModel("test-local-rows", local_rows_form, takes_rows=True,
                             takes_local_stiffness=True)
REGION = nlfem.RegionKind("test-all-local", all_local, accepts=lambda r: isinstance(r, AllLocal),
                          takes_interface=False, takes_surface=False)
SOLVER = nlfem.SolverStrategy("test-dense-lu", dense_lu, operators=False)
MODELS = (VARIANT, SURFACE, REGION, SOLVER)


def register_all():
    for obj in MODELS:
        nlfem.register(obj)


def unregister_all():
    from nlfem.core.registry import unregister
    for obj in MODELS:
        try:
            unregister(obj.name, type(obj))
        except ValueError:
            pass


def case_keywords() -> dict:
    """The ``assemble`` keywords of the cases run on MPI ranks (on the bar of
    ``dist_cases.build_region``): the user variant, the user surface model, and the user
    surface model in the coupling region."""
    from dist_cases import N_X, REGION_R
    from nlfem.coupling import near

    plane = nlfem.Plane(N_X, (0.0, 0.0, 0.0))
    return {"variant": {"interface": nlfem.Interface(plane, "test-half-lps")},
            "surface": {"surface": "test-local-rows"},
            "surface_region": {"surface": "test-local-rows", "region": near(plane, REGION_R)}}
