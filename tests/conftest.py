import pathlib
import sys

# the independent reference helpers live next to the tests
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))


import pytest  # noqa: E402


@pytest.fixture
def small_mesh():
    from core_helpers import box_mesh
    return box_mesh(4)
