import pytest

from ptl_mj.physics.arm import load_physics


@pytest.fixture
def physics():
    p = load_physics()
    yield p
    p.free()
