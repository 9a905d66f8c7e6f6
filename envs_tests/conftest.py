"""Test setup: headless rendering, and the ``slow`` marker (full-size runs) skipped unless IPE_GYM_SLOW=1."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported anywhere

import pytest  # noqa: E402

import ipe_gym  # noqa: E402,F401  (registers the env ids)


def pytest_collection_modifyitems(config, items):
    if os.environ.get("IPE_GYM_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow full-size run; set IPE_GYM_SLOW=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def noiseless():
    """Config override that switches every noise source off."""
    return {"noise_scale": 0.0}
