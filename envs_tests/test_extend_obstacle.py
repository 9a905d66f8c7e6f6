"""A user's obstacle type, added from outside the package with one class and one registration call
(examples/extend_obstacle.py), is built, sensed, validated, collision-checked and drawn like a
built-in."""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from ipe_gym.config import build_config
from ipe_gym.obstacles import outlines


@pytest.fixture(scope="module")
def example(run_example):
    return run_example("extend_obstacle.py")


def _wall_env(example, level=False, **pillar):
    """The example's wall env around its pillar; ``level``: nothing pushes sideways (no draft, no
    wall pull), so a reset leaves the vehicle level and the rays' geometry is the level vehicle's."""
    obstacles = [{"type": "ground", "height": 0.0}, {**example["PILLAR"], **pillar}]
    still = {"noise_scale": 0.0, "proximity": {"wall": {"model": "none"}}} if level else {}
    return gym.make("IPEWall-v0", config={**example["CONFIG"], **still, "scene": {"obstacles": obstacles}})


def _hub_offsets(env):
    """(reach along x, lateral offset along y) of the front rotor hubs, m."""
    hubs = env.unwrapped.simulator.scene.layout.rotor_positions
    return float(np.abs(hubs[:, 0]).max()), float(np.abs(hubs[:, 1]).max())


def test_the_pillar_is_a_mocap_cylinder_in_the_compiled_model(example):
    env = _wall_env(example, jitter=[0.05, 0.04, 0.0])
    scene = env.unwrapped.simulator.scene
    model = scene.model
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle1_pillar")
    assert geom >= 0 and model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(model.geom_size[geom, :2], [0.25, 1.0])  # radius, half-height (m)
    np.testing.assert_allclose(model.geom_pos[geom], [0.6, 0.0, 1.0])
    assert model.body_mocapid[model.geom_bodyid[geom]] == 0  # the scene's only movable obstacle
    np.testing.assert_allclose(scene.obstacle_jitter, [[0.05, 0.04, 0.0]])
    env.reset(seed=0)
    offset = env.unwrapped.simulator.datas[0].mocap_pos[0]
    assert np.all(np.abs(offset) <= [0.05, 0.04, 0.0]) and np.any(offset != 0)


def test_the_rays_measure_the_gap_to_the_pillar(example):
    env = _wall_env(example, level=True)
    reach, lateral = _hub_offsets(env)
    (cx, _), radius = example["PILLAR"]["center"], example["PILLAR"]["radius"]
    # The front hubs sit `lateral` off the pillar's centre line, so their +x rays meet the curved
    # side sagitta = r - sqrt(r^2 - lateral^2) behind its nearest point, at a normal tilted by
    # acos(chord / r); the simulator reports ray length * cos(tilt), the distance to the tangent
    # plane there. Both bound how far that may sit from the true gap g:
    # |d - g| <= sagitta + g * (1 - chord / r).
    chord = math.sqrt(radius**2 - lateral**2)
    sagitta = radius - chord
    measured = []
    for x in (0.0, 0.05, 0.1, 0.15, 0.2):
        _, info = env.reset(seed=0, options={"position": (x, 0.0, 1.0)})
        gap = cx - x - radius - reach  # centre distance - radius - rotor reach (m)
        tolerance = sagitta + gap * (1.0 - chord / radius)
        assert abs(info["d_wall"] - gap) <= tolerance, (x, info["d_wall"], gap, tolerance)
        # and exactly the tangent-plane distance the geometry predicts (double-precision rays)
        assert info["d_wall"] == pytest.approx((gap + sagitta) * chord / radius, abs=1e-9)
        measured.append(info["d_wall"])
    assert np.all(np.diff(measured) < 0)


def test_the_examples_flight_measures_a_falling_wall_distance(example):
    rows = example["approach"](seconds=1.2)
    x, d_wall = np.array(rows).T
    assert np.all(np.diff(x[1:]) > 0) and np.all(np.diff(d_wall) < 0)
    assert d_wall[-1] < d_wall[0] - 0.05  # m: the flight closed in by more than 5 cm


def test_bad_pillar_keys_name_the_key(example):
    with pytest.raises(ValueError, match=r"config key 'scene\.obstacles\[1\]\.radius'.*greater than 0"):
        _wall_env(example, radius=-1)
    with pytest.raises(ValueError, match=r"unknown config key 'scene\.obstacles\[1\]\.colour'"):
        _wall_env(example, colour="red")
    with pytest.raises(ValueError, match=r"config key 'scene\.obstacles\[1\]\.jitter\[2\]'"):
        _wall_env(example, jitter=[0.0, 0.0, -0.1])
    with pytest.raises(ValueError, match=r"scene\.obstacles\[1\]\.type' must be one of .*pillar.*got 'pilar'"):
        _wall_env(example, type="pilar")


def test_a_start_inside_the_pillar_is_refused(example):
    env = _wall_env(example)
    with pytest.raises(ValueError, match=r"inside 'scene\.obstacles\[1\]' \(a pillar\)"):
        env.reset(seed=0, options={"position": (0.45, 0.0, 1.0)})


def test_the_pillar_is_drawn_with_the_benchmarks_drawing_code(example, tmp_path):
    config = build_config("wall", example["CONFIG"])
    offset = np.array([[0.1, -0.2, 0.05]])
    ((kind, top, side),) = outlines(config["scene"]["obstacles"], offset)
    assert kind == "pillar"
    np.testing.assert_allclose(np.hypot(top[:, 0] - 0.7, top[:, 1] + 0.2), 0.25)
    np.testing.assert_allclose(side.min(axis=0), [0.7 - 0.25, 0.05])
    np.testing.assert_allclose(side.max(axis=0), [0.7 + 0.25, 2.05])
    path = example["draw"](tmp_path / "scene.png")
    assert path.stat().st_size > 0
