import pytest

from ptl_mj.physics.arm import load_physics


@pytest.fixture
def physics():
    p = load_physics()
    yield p
    p.free()


def pytest_configure(config):
    """Two markers, one meaning each. ``make test`` runs every test but the soak ones; ``slow``
    marks what the quick loop ``pytest -m "not slow"`` (under a minute) leaves out: Ray clusters,
    the wheel build, the viewer's Xvfb window, OpenSim, training and run-directory faults, renders
    and figures, the site build, fresh interpreters.
    ``soak`` marks long variants that run only when asked for: ``pytest -m soak``."""
    config.addinivalue_line("markers", "slow: left out of the quick loop (pytest -m 'not slow'); make test runs it")
    config.addinivalue_line("markers", "soak: a long variant, run only with -m soak")


def pytest_collection_modifyitems(config, items):
    if "soak" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="a long variant: run with -m soak")
    for item in items:
        if "soak" in item.keywords:
            item.add_marker(skip)
