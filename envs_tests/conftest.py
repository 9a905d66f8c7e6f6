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


@pytest.fixture(scope="module")
def run_example():
    """Run an ``examples/extend_*.py`` file as user code (outside the package) and, after the tests
    of the module, remove the components it registered, checking the registry is as it was."""
    import runpy
    from pathlib import Path

    from ipe_gym.components import KINDS, REGISTRY

    before = {kind: REGISTRY.names(kind) for kind in KINDS}
    examples = Path(__file__).resolve().parents[1] / "examples"

    def run(name: str) -> dict:
        return runpy.run_path(str(examples / name), run_name=Path(name).stem)

    yield run
    for kind in KINDS:
        for key in set(REGISTRY.names(kind)) - set(before[kind]):
            REGISTRY.unregister(kind, key)
        assert REGISTRY.names(kind) == before[kind]


@pytest.fixture
def cli_error(capsys):
    """Run ``ipe-gym`` in-process on argv, expect a user error (exit 2, no traceback); return its
    one ``ipe-gym: error:`` line."""
    from ipe_gym.cli import main

    def run(argv) -> str:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        lines = [line for line in err.splitlines() if line.startswith("ipe-gym: error:")]
        assert len(lines) == 1, err
        return lines[0]

    return run
