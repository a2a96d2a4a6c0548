import sim_envs  # noqa: F401  (fixes the GL backend before anything imports mujoco)

import pytest


def pytest_collection_modifyitems(config, items):
    """``physics_only`` tests check simulation and arithmetic, not frames: the second, OSMesa pass of the suite
    (which exists for what renders) skips them."""
    if sim_envs.GL_BACKEND.name != "osmesa":
        return
    skip = pytest.mark.skip(reason="physics only: run in the EGL pass")
    for item in items:
        if "physics_only" in item.keywords:
            item.add_marker(skip)
