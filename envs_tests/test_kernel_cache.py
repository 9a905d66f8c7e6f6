"""The compiled-code cache cannot go stale: a changed kernel of one file reaches the kernels of
other files that call it, in a fresh process (issue: numba's cache checks only a function's own file)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the ground effect evaluated by effects.rotor_effects (effects.py), which calls
# proximity.exponential_ratio (proximity.py): a cross-file call that numba's own cache misses
PROBE = """
import mujoco, numpy as np
from ipe_gym.config import build_config
from ipe_gym.kernels import cache_directory
from ipe_gym.physics.effects import ProximityEffects
from ipe_gym.scene import build_scene
config = build_config("ground")
scene = build_scene(config)
model, data = scene.model, mujoco.MjData(scene.model)
data.qpos[:3], data.qpos[3] = (0.0, 0.0, 0.06), 1.0
model.sensor_interval[:] = 0.0
mujoco.mj_forward(model, data)
effects = ProximityEffects(config["proximity"], scene.layout)
readings = data.sensordata[scene.ray_sensor_offset:][None, : scene.layout.n_values]
out = effects.evaluate(readings, data.xmat[scene.body_id].reshape(1, 3, 3), np.full((1, 4), 0.1))
print(repr(float(out.thrust_ratio[0, 0])), cache_directory())
"""


def _probe(package: Path, cache: Path) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(package), "NUMBA_CACHE_DIR": str(cache), "MUJOCO_GL": "egl"}
    run = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, cwd=package)
    assert run.returncode == 0, run.stderr
    ratio, folder = run.stdout.split()
    return float(ratio), folder


def test_a_changed_kernel_reaches_its_callers_in_a_fresh_process(tmp_path):
    package, cache = tmp_path / "site", tmp_path / "cache"
    shutil.copytree(ROOT / "ipe_gym", package / "ipe_gym", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "assets", package / "ipe_gym" / "assets", ignore=shutil.ignore_patterns("__pycache__"))
    before, first_folder = _probe(package, cache)
    assert before > 1.01  # 6 cm above the floor: a clear ground effect
    again, same_folder = _probe(package, cache)  # loaded from the cache this time
    assert (again, same_folder) == (before, first_folder)
    assert Path(first_folder).is_relative_to(cache) and any(Path(first_folder).rglob("*.nbi"))

    proximity = package / "ipe_gym" / "physics" / "proximity.py"
    text = proximity.read_text()
    old = "return p[0] * math.exp(-p[1] * x) + 1.0"
    assert old in text
    proximity.write_text(text.replace(old, "return 2.0 * p[0] * math.exp(-p[1] * x) + 1.0"))
    after, new_folder = _probe(package, cache)
    assert new_folder != first_folder
    assert after - 1.0 == __import__("pytest").approx(2.0 * (before - 1.0), rel=1e-9)
