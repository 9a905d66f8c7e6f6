"""The wheel carries assets/ and works outside the source tree."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_ships_assets_and_works_from_another_folder(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(ROOT)],
        check=True,
        capture_output=True,
        text=True,
    )
    wheel = next(dist.glob("ipe_gym-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for asset in (
        "vehicles/base.yaml",
        "vehicles/cf134.xml",
        "vehicles/cf134.yaml",
        "vehicles/quad1250.xml",
        "vehicles/cf134.md",
        "inputs.yaml",
        "scenes/ceiling.yaml",
        "scenes/course.yaml",
        "scenes/maze.yaml",
        "avoidance.yaml",
        "scenes/ground_avoid.yaml",
        "scenes/ceiling_avoid.yaml",
        "scenes/wall_avoid.yaml",
        "scenes/procedural.yaml",
    ):
        assert f"ipe_gym/assets/{asset}" in names, asset
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        text=True,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = (
        "import gymnasium as gym, ipe_gym; print(ipe_gym.__file__); "
        "env = gym.make('IPECourse-v0'); obs, info = env.reset(seed=0); print(info['d_ground']); "
        "from ipe_gym.avoidance import PotentialField; PotentialField()"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        cwd=elsewhere,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(site)},
    )
    assert run.returncode == 0, run.stderr
    first, second = run.stdout.split()
    assert Path(first).is_relative_to(site), "imported the source tree, not the wheel"
    assert 0 < float(second) < 0.5
