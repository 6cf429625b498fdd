"""The grouped signature of ``nlfem.assemble`` (issue 16, item 1).

``assemble(basis, model, quadrature=, *, interface=, surface=, region=, elements=, options=)``:
what to model (Interface, Surface, region), how to integrate (Quadrature), how to run
(Options).  Truths: release 0.1's keyword spelling (still accepted, with a
DeprecationWarning naming the new one) must give the very same matrix; the variant
registry is the one route for the serial, spliced and distributed assemblies.
"""
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import nlfem
import nlfem.coupling as C
from nlfem.core.registry import register_surface, surfaces, variants
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import layer_dofs
from nlfem.pointwise.elasticity import bimaterial_gradient

from core_helpers import box_mesh, vector_basis
from test_corrected import DELTA, GRADS, _residual, bar, pl_field


def rel(A, B):
    return abs(A - B).max() / abs(B).max()


@pytest.fixture(scope="module")
def small():
    basis = vector_basis(box_mesh(4, jitter=0.2))
    return basis, nlfem.LPS(0.5, 1.5, 1.0)


@pytest.mark.parametrize("old, new", [
    (dict(strategy="indicator"), dict(quadrature=nlfem.Quadrature(strategy="indicator"))),
    (dict(outer_order=3, directions=(3, 6), radial_points=3),
     dict(quadrature=nlfem.Quadrature(outer_order=3, directions=(3, 6), radial_points=3))),
    (dict(threads=1, chunk=7), dict(options=nlfem.Options(threads=1, chunk=7))),
    (dict(group_size=2), dict(options=nlfem.Options(group_size=2))),
])
def test_old_keywords_warn_and_give_the_same_matrix(small, old, new):
    basis, model = small
    with pytest.warns(DeprecationWarning) as rec:
        K_old = nlfem.assemble(basis, model, **old)
    msg = str(rec[0].message)
    assert all(f"{k}=" in msg for k in old)                      # names what was written ...
    assert ("nlfem.Quadrature(" in msg) == ("quadrature" in new)   # ... and the new spelling
    assert ("nlfem.Options(" in msg) == ("options" in new)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                           # the new spelling is silent
        K_new = nlfem.assemble(basis, model, **new)
    assert abs(K_old - K_new).max() <= 1e-13 * abs(K_new).max()


def test_strategy_name_is_a_shorthand(small):
    basis, model = small
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        K1 = nlfem.assemble(basis, model, "indicator")
        K2 = nlfem.assemble(basis, model, quadrature="indicator")
    K3 = nlfem.assemble(basis, model, nlfem.Quadrature(strategy="indicator"))
    assert abs(K1 - K3).max() == 0.0 and abs(K2 - K3).max() == 0.0
    assert abs(K3 - nlfem.assemble(basis, model)).max() > 1e-3 * abs(K3).max()   # a different rule


def test_old_interface_keywords_warn_and_match():
    basis, plane, model, _ = bar(10)
    with pytest.warns(DeprecationWarning, match=r"nlfem\.Interface\(geometry, variant="):
        K_old = nlfem.assemble(basis, model, interface=plane, variant="corrected")
    K_new = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "corrected"))
    assert abs(K_old - K_new).max() == 0.0
    # a bare geometry is the plain model (Γ described, not modelled), and says so
    K_plain = nlfem.assemble(basis, model)
    with pytest.warns(UserWarning, match=r"plain LPS model.*nlfem\.Interface\(geometry\) for "
                                         r"the corrected"):
        K_bare = nlfem.assemble(basis, model, interface=plane)
    assert abs(K_bare - K_plain).max() == 0.0
    assert abs(K_new - K_plain).max() > 1e-3 * abs(K_plain).max()


def test_mixing_old_and_new_spellings_is_an_error(small):
    basis, model = small
    with pytest.warns(DeprecationWarning):
        with pytest.raises(ValueError, match="inside quadrature=Quadrature"):
            nlfem.assemble(basis, model, nlfem.Quadrature(), outer_order=3)
    with pytest.warns(DeprecationWarning):
        with pytest.raises(ValueError, match="inside options=Options"):
            nlfem.assemble(basis, model, options=nlfem.Options(), threads=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        nlfem.assemble(basis, model, bogus=1)


@pytest.mark.parametrize("make, match", [
    (lambda: nlfem.Interface(None, "corrected"), "needs the geometry"),
    (lambda: nlfem.Interface(nlfem.Plane((1, 0, 0), (0, 0, 0)), 3), "must be a name"),
    (lambda: nlfem.Interface(nlfem.Plane((1, 0, 0), (0, 0, 0)), band_halfwidth=-1.0), "positive"),
    (lambda: nlfem.Surface(width=0.0), "positive"),
    (lambda: nlfem.Surface(degree=4), "Surface degree must be"),
    (lambda: nlfem.Options(threads=0), "positive integer"),
    (lambda: nlfem.Options(chunk=True), "positive integer"),
])
def test_option_objects_validate(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_unknown_names_fail_before_any_work(small):
    basis, model = small
    plane = nlfem.Plane((1, 0, 0), (0.5, 0, 0))
    with pytest.raises(ValueError, match="unknown variant 'natural'; allowed: plain"):
        nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "natural"))
    with pytest.raises(ValueError, match="unknown surface model 'magic'; allowed: none"):
        nlfem.assemble(basis, model, surface="magic")
    with pytest.raises(ValueError, match="unknown quadrature strategy"):
        nlfem.assemble(basis, model, "magic")


def test_a_registered_surface_model_gets_the_assembled_matrix(small):
    """``register_surface``: the form receives the LPS matrix (assembled once) and returns K."""
    basis, model = small
    seen = {}

    def halve(basis_, model_, surface, *, K, quadrature, options):
        seen.update(surface=surface, quadrature=quadrature, options=options)
        return sp.csr_matrix(0.5 * K)

    register_surface("test-halve", halve)
    try:
        assert "test-halve" in surfaces()
        K = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
        Kh = nlfem.assemble(basis, model, surface="test-halve", options=nlfem.Options(threads=1))
        assert abs(Kh - 0.5 * K).max() <= 1e-15 * abs(K).max()
        assert seen["surface"] == nlfem.Surface("test-halve")
        assert seen["options"].threads == 1 and seen["quadrature"] == nlfem.Quadrature()
        # "none" is the plain model
        assert abs(nlfem.assemble(basis, model, surface="none", options=nlfem.Options(threads=1))
                   - K).max() == 0.0
        # a form without rows= would rebuild the local rows of a splice too: refused
        with pytest.raises(ValueError, match=r"surface model 'test-halve' takes no rows= .* "
                                             r"cannot be combined with region=$"):
            nlfem.assemble(basis, model, surface="test-halve", region=lambda x: x[0] < 0.3)
    finally:
        from nlfem.core import registry
        registry._SURFACE_FORMS.pop("test-halve", None)


def test_registries_refuse_to_overwrite(small):
    """A name registered already (built in or not) is refused unless ``replace=True``."""
    from nlfem.core import registry
    from nlfem.core.registry import register_region, register_variant
    basis, model = small
    with pytest.raises(ValueError, match="surface model 'symmetric' is registered already; pass "
                                         "replace=True"):
        register_surface("symmetric", lambda *a, **k: None)
    with pytest.raises(ValueError, match="interface variant 'corrected' is registered already"):
        register_variant("corrected", lambda *a, **k: None)
    with pytest.raises(ValueError, match="a region handler is registered already"):
        register_region(lambda *a, **k: None)
    register_region(registry._REGION_HANDLER[0])            # the same handler again: fine

    def double(basis_, model_, surface, *, K, quadrature, options):
        return sp.csr_matrix(2.0 * K)

    def triple(basis_, model_, surface, *, K, quadrature, options):
        return sp.csr_matrix(3.0 * K)

    register_surface("test-twice", double)
    try:
        with pytest.raises(ValueError, match="'test-twice' is registered already"):
            register_surface("test-twice", triple)
        register_surface("test-twice", triple, replace=True)
        K = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
        K3 = nlfem.assemble(basis, model, surface="test-twice", options=nlfem.Options(threads=1))
        assert abs(K3 - 3.0 * K).max() <= 1e-15 * abs(K).max()
    finally:
        registry._SURFACE_FORMS.pop("test-twice", None)


def _in_region(variant) -> bool:
    from nlfem.core.registry import interface_variant

    return bool(interface_variant(variant).in_region)


def test_variants_that_declare_no_region_are_refused_there():
    """A variant declaring ``in_region=False`` (``"exact"``: it builds the whole matrix) is
    refused with ``region=`` in one line naming it, before any work."""
    basis, plane, model, _ = bar(10)
    region = C.near(plane, 2 * DELTA + 0.15)
    outside = [v for v in variants() if not _in_region(v)]
    assert "exact" in outside
    for v in outside:
        with pytest.raises(ValueError, match=f"interface variant '{v}' cannot be used inside"):
            nlfem.assemble(basis, model, interface=nlfem.Interface(plane, v), region=region)


@pytest.mark.slow
@pytest.mark.parametrize("variant", [v for v in variants() if v != "plain" and _in_region(v)])
def test_region_with_every_registered_variant(variant):
    """Issue 19 item 0: the splice goes through the variant registry (``"corrected"`` included;
    every variant that declares it works in a region).

    Rows of the region == rows of the unspliced matrix with the same variant; the other
    rows are local FE; for ``"corrected"`` the interface patch test (exact piecewise-linear
    bimaterial solution) still holds on every free row of the spliced matrix.
    """
    basis, plane, model, mats = bar(10)
    iface = nlfem.Interface(plane, variant)
    K = nlfem.assemble(basis, model, interface=iface)
    region = C.near(plane, 2 * DELTA + 0.15)
    Kc = nlfem.assemble(basis, model, interface=iface, region=region)
    rows = C.row_mask(basis, C.plan(basis, model, region).nonlocal_rows)
    assert (~rows).any() and rows.any()
    assert rel(Kc[rows], K[rows]) <= 1e-12
    KL = local_stiffness(basis, model.lam, model.mu)
    assert rel(Kc[~rows], KL[~rows]) <= 1e-14
    if variant == "corrected":
        Ap = bimaterial_gradient(GRADS["generic"], plane.n, *mats)
        uI = interpolate(basis, pl_field(plane, GRADS["generic"], Ap))
        D = layer_dofs(basis, 2 * DELTA)
        assert _residual(Kc, uI, D) <= 1e-10
        assert _residual(nlfem.assemble(basis, model, region=region), uI, D) >= 1e-3
