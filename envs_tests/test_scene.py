"""Scene building and the distances MuJoCo's rays report for known placements."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from ipe_gym.asset_files import vehicle_file
from ipe_gym.config import build_config
from ipe_gym.scene import build_scene

CEILING_EDGE_X = 0.6  # assets/scenes/ceiling.yaml: plate half-size 0.6


def _scene_with(obstacles):
    return build_config("ground", {"scene": {"obstacles": obstacles}})


@pytest.mark.parametrize(
    "obstacle, message",
    [
        ({"type": "volcano"}, r"obstacles\[0\]\.type"),
        ({"type": "wall", "center": [0, 0], "size": [0.01, 1], "height": 1, "colour": "red"}, r"obstacles\[0\]\.colour"),
        ({"type": "wall", "center": [0, 0], "size": [0.01, 1]}, r"obstacles\[0\]\.height"),
        ({"type": "ceiling", "center": [0, 0], "height": 1, "size": [0.0, 1]}, r"obstacles\[0\]\.size"),
        ({"type": "ceiling", "center": [0, 0, 0], "height": 1, "size": [1, 1]}, r"obstacles\[0\]\.center"),
    ],
)
def test_bad_obstacles_name_the_key(obstacle, message):
    with pytest.raises(ValueError, match=message):
        build_scene(_scene_with([obstacle]))


def test_every_rotor_has_its_rays_and_motor_params_come_from_yaml():
    cfg = build_config("wall", {"motor": {"time_constant": 0.05, "max_thrust": 0.9}, "proximity": {"disk_rays": 6}})
    built = build_scene(cfg)
    assert built.layout.samples_per_disk == 7
    n_range = sum(1 for i in range(built.model.nsensor) if built.model.sensor_type[i] == mujoco.mjtSensor.mjSENS_RANGEFINDER)
    assert n_range == 4 * 7 * 2 + 4 * 4
    np.testing.assert_allclose(built.model.actuator_dynprm[:, 0], 0.05)
    np.testing.assert_allclose(built.model.actuator_gainprm[:, 0], 0.9)
    np.testing.assert_allclose(np.abs(built.rotor_gear_yaw), cfg["motor"]["yaw_torque_ratio"])


def _reset(env_id, position, **kw):
    env = gym.make(env_id, config={"noise_scale": 0.0}, **kw)
    _, info = env.reset(seed=0, options={"position": position})
    return env, info


def test_distances_match_the_geometry():
    _, info = _reset("IPEGround-v0", (0.0, 0.0, 0.3))
    assert info["d_ground"] == pytest.approx(0.32)  # rotor plane 2 cm above the centre of mass
    assert info["d_ceiling"] == pytest.approx(0.5)  # nothing above: capped at d_max
    _, info = _reset("IPECeiling-v0", (0.0, 0.0, 1.2))
    assert info["d_ceiling"] == pytest.approx(1.5 - 1.22)
    _, info = _reset("IPEWall-v0", (0.0, 0.0, 1.0))
    assert info["d_wall"] == pytest.approx(0.5 - 0.0575)
    assert info["d_ground"] == pytest.approx(0.5)


def test_rotors_over_an_edge_feel_a_partial_effect():
    env, info = _reset("IPECeiling-v0", (CEILING_EDGE_X - 0.0575 + 0.001, 0.0, 1.45))
    ratio = info["thrust_ratio"]
    # front rotors M1, M4: hub just past the edge, two of four ring rays under the plate
    sim = env.unwrapped.simulator
    d = 1.5 - 1.47
    full = sim.effects_model.ceiling(np.array([d / env.unwrapped.rotor_radius]))[0]
    ground = sim.effects_model.ground(np.array([1.47 / env.unwrapped.rotor_radius]))[0]
    np.testing.assert_allclose(ratio[[1, 2]], full * ground, rtol=1e-9)
    np.testing.assert_allclose(ratio[[0, 3]], (2 * full + 3) / 5 * ground, rtol=1e-9)
    assert 1.0 < ratio[0] < ratio[1]


def test_ground_distance_above_the_ramp():
    # course ramp: from x = -1.0, rises 0.3 m over 0.8 m; centre of mass at x = -0.6, z = 0.4;
    # the reset moved the ramp (the course's first movable obstacle) by its jitter offset
    env, info = _reset("IPECourse-v0", (-0.6, 0.0, 0.4))
    dx, _, dz = env.unwrapped.simulator.datas[0].mocap_pos[0]
    front_hub_x = -0.6 + 0.0575
    surface = 0.3 * (front_hub_x - dx + 1.0) / 0.8 + dz
    assert info["d_ground"] == pytest.approx(0.42 - surface, abs=1e-6)
    ratio = info["thrust_ratio"]
    assert ratio[0] > ratio[1] > 1.0  # front rotors are nearer the rising slope


def test_free_joint_velocity_is_the_gyro_and_qacc_gives_the_accelerometer():
    """The simulator reads the gyro from qvel and the accelerometer from qacc; check both against
    MuJoCo's own sensors on the same vehicle."""
    spec = mujoco.MjSpec.from_file(str(vehicle_file("cf134", ".xml")))
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    quat = rng.standard_normal(4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qvel[:] = rng.standard_normal(6)
    data.ctrl[:] = 0.5
    data.act[:] = 0.5
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.sensordata[:3], data.qvel[3:6], atol=1e-12)
    rot = data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(data.sensordata[3:6], rot.T @ (data.qacc[:3] - model.opt.gravity), atol=1e-9)
