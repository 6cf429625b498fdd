"""Every registry refuses to overwrite a name without ``replace=True`` (issue 29 §4).

The solver registry (:func:`nlfem.solvers.register`) always did; ``register_surface``,
``register_variant`` and ``register_region`` (:mod:`nlfem.core.registry`) silently
replaced a registered model until commit 888960d (written here as xfail(strict) while that
change was pending; the marks went when it landed).

Each test restores every registry table it may have touched (fixture ``registries``).
"""
import copy

import pytest

import nlfem  # noqa: F401  (registers the interface variants and the region handler)
import nlfem.coupling  # noqa: F401
import nlfem.surface  # noqa: F401
from nlfem.core import registry

#: the module-level tables of the registries (private: snapshotted and restored as they are)
TABLES = ("_SURFACE_FORMS", "_SURFACE_WEIGHTS", "_VARIANT_FORMS", "_REUSES_MATRIX",
          "_VARIANT_SYSTEMS", "_REGION_HANDLER")


@pytest.fixture
def registries():
    """Restore every registry table afterwards, whatever the test did to it."""
    saved = {name: copy.copy(getattr(registry, name)) for name in TABLES
             if hasattr(registry, name)}
    yield
    for name, value in saved.items():
        table = getattr(registry, name)
        if isinstance(table, list):
            table[:] = value
        else:
            table.clear()
            table.update(value)


def _dummy(*args, **kwargs):
    raise AssertionError("the dummy form must never be called")


TAKEN = r"(is already registered|is registered already).*replace=True"


def test_register_surface_refuses_to_overwrite(registries):
    original = registry.surface_form("corrected")
    with pytest.raises(ValueError, match=r"'corrected' " + TAKEN):
        registry.register_surface("corrected", _dummy)
    assert registry.surface_form("corrected") is original
    registry.register_surface("corrected", _dummy, replace=True)
    assert registry.surface_form("corrected") is _dummy


def test_register_variant_refuses_to_overwrite(registries):
    original = registry.variant_form("alali-gunzburger")
    with pytest.raises(ValueError, match=r"'alali-gunzburger' " + TAKEN):
        registry.register_variant("alali-gunzburger", _dummy)
    assert registry.variant_form("alali-gunzburger") is original
    registry.register_variant("alali-gunzburger", _dummy, replace=True)
    assert registry.variant_form("alali-gunzburger") is _dummy


def test_register_region_refuses_to_overwrite(registries):
    from nlfem.coupling.splice import splice_matrix

    registry.register_region(splice_matrix)                   # the same handler again: fine
    with pytest.raises(ValueError, match=r"region handler " + TAKEN):
        registry.register_region(_dummy)
    registry.register_region(_dummy, replace=True)


def test_the_solver_registry_already_refuses():
    """The behaviour the three above ask for, as the solver registry has it."""
    from nlfem import solvers

    with pytest.raises(ValueError, match=r"solver method 'direct' " + TAKEN):
        solvers.register("direct", _dummy)
