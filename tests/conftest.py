import pytest

from ptl_mj.physics.arm import load_physics


@pytest.fixture
def physics():
    p = load_physics()
    yield p
    p.free()


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a long variant, skipped unless selected with -m slow")
