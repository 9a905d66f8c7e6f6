"""Gymnasium API conventions for every env id."""

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from rest_pose import REST_POSITION_ATOL
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from ipe_gym import ENV_IDS
from ipe_gym.envs import OBSERVATION_KEYS, TASK_IDS
from ipe_gym.envs.interface import ORACLE_OBSERVATION_KEYS, TASK_OBSERVATION_KEYS

INFO_KEYS = ("d_ground", "d_ceiling", "d_wall", "position", "velocity", "attitude", "collision", "thrust_ratio", "time")


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_gymnasium_and_sb3(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    obs, info = env.reset(seed=1)
    task = env_id in TASK_IDS.values()
    # no true distance in any observation unless oracle=True asks for it
    assert set(obs) == set(OBSERVATION_KEYS) | (set(TASK_OBSERVATION_KEYS) if task else set())
    assert all(v.dtype == np.float32 for v in obs.values())
    assert set(INFO_KEYS) <= set(info)
    env.close()
    oracle = gym.make(env_id, oracle=True)
    check_env(oracle.unwrapped, skip_render_check=True)
    obs, info = oracle.reset(seed=1)
    assert set(ORACLE_OBSERVATION_KEYS) <= set(obs)
    np.testing.assert_allclose(obs["true_distance"], [info["d_ground"], info["d_ceiling"], info["d_wall"]], rtol=1e-6)


def _rollout(env, seed, steps=30, action=None):
    obs, _ = env.reset(seed=seed)
    trace = [np.concatenate([obs[k] for k in OBSERVATION_KEYS])]
    action = np.array([0.3, -0.2, 0.1], np.float32) if action is None else action
    for _ in range(steps):
        obs, _, _, _, info = env.step(action)
        trace.append(np.concatenate([obs[k] for k in OBSERVATION_KEYS]))
    return np.array(trace), info["position"]


def test_same_seed_same_rollout_other_seed_different():
    env = gym.make("IPECeiling-v0")
    a, pa = _rollout(env, 7)
    b, pb = _rollout(env, 7)
    c, _ = _rollout(env, 8)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(pa, pb)
    assert not np.allclose(a, c)


def test_noiseless_mode_is_seed_independent():
    env = gym.make("IPEWall-v0", config={"noise_scale": 0.0})
    a, _ = _rollout(env, 1)
    b, _ = _rollout(env, 2)
    np.testing.assert_array_equal(a, b)
    # noiseless hover at reset: exactly 1 g, leaning into the wall's pull (body x toward the wall)
    assert np.linalg.norm(a[0, 8:11]) == pytest.approx(9.81, rel=1e-6)
    assert 0.0 < a[0, 8] < 0.01 and a[0, 9] == 0.0


def test_pickle_round_trip_reproduces_the_rollout():
    env = gym.make("IPEGround-v0", action_mode="position", config={"wake": {"ground": {"gain": 0.3}}})
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone.action_mode == "position" and clone.config["wake"]["ground"]["gain"] == 0.3
    target = np.array([0.05, 0.0, 0.3], np.float32)
    a, _ = _rollout(env.unwrapped, 3, action=target)
    b, _ = _rollout(clone, 3, action=target)
    np.testing.assert_array_equal(a, b)


def test_reset_options_and_their_errors():
    env = gym.make("IPECeiling-v0")
    _, info = env.reset(seed=0, options={"position": (0.3, -0.2, 1.1)})
    # the vehicle rests where its position estimate reads the request, the truth a little off it
    np.testing.assert_allclose(env.unwrapped.simulator.observer.position[0], [0.3, -0.2, 1.1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(info["position"], [0.3, -0.2, 1.1], rtol=0, atol=REST_POSITION_ATOL)
    np.testing.assert_allclose(info["velocity"], 0.0)
    with pytest.raises(ValueError, match="unknown reset option 'pose'"):
        env.reset(options={"pose": (0, 0, 1)})
    with pytest.raises(ValueError, match="outside the arena"):
        env.reset(options={"position": (0.0, 0.0, 9.0)})
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.reset(options={"position": (0.0, np.nan, 1.0)})
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.reset(options={"position": ("a", 0.0, 1.0)})
    with pytest.raises(ValueError, match="reset option 'yaw' must be a number"):
        env.reset(options={"yaw": "abc"})


def test_bad_actions_and_kwargs_are_clear_errors():
    env = gym.make("IPECeiling-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match=r"action must be \(3,\) numbers, got 'abc'"):
        env.step("abc")
    with pytest.raises(ValueError, match="render_mode must be one of human, rgb_array, depth_array"):
        gym.make("IPECeiling-v0", render_mode="nope")
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("IPECeiling-v0", action_mode="thoughts")
    with pytest.raises(ValueError, match=r"'env\.max_sped'"):
        gym.make("IPECeiling-v0", config={"env": {"max_sped": 1.0}})


def test_make_kwargs_reach_the_constructor_and_action_spaces():
    assert gym.make("IPEWall-v0", action_mode="motors").action_space.shape == (4,)
    space = gym.make("IPEWall-v0", action_mode="position").action_space
    np.testing.assert_allclose(space.high, [2.45, 1.85, 2.1])
    assert gym.make("IPEWall-v0").action_space == gym.spaces.Box(-1, 1, (3,), np.float32)
    env = gym.make("IPECeilingSim-v0", config={"vehicle": "cf134"})
    assert env.unwrapped.rotor_radius == pytest.approx(0.0381)


def test_unwrapped_properties():
    env = gym.make("IPECeilingSim-v0").unwrapped
    assert env.rotor_radius == pytest.approx(0.127)
    assert env.d_max == pytest.approx(1.0)
    assert env.control_frequency == pytest.approx(20.0)
    assert env.physics_frequency == pytest.approx(500.0)
    assert isinstance(env.model, mujoco.MjModel)
    assert env.metadata["render_fps"] == 20
    assert env.model.body_mass[env.simulator.body_id] == pytest.approx(1.25)


def test_motor_pairs_are_side_means():
    env = gym.make("IPEWall-v0")
    env.reset(seed=0, options={"position": (0.38, 0.0, 1.0)})
    for _ in range(10):
        obs, *_ = env.step(np.zeros(3, np.float32))
    u = obs["motor"]
    np.testing.assert_allclose(
        obs["motor_pairs"], [(u[0] + u[1]) / 2, (u[2] + u[3]) / 2, (u[0] + u[3]) / 2, (u[1] + u[2]) / 2], rtol=1e-6
    )
    assert obs["motor_pairs"][2] > obs["motor_pairs"][3]  # the front pair works harder near the wall at +x


@pytest.mark.parametrize("mode", ["rgb_array", "depth_array"])
def test_headless_render(mode):
    env = gym.make("IPECourse-v0", render_mode=mode, width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape[:2] == (64, 96)
    assert np.ptp(frame) > 0
    env.close()


def test_gymnasium_vector_env_runs():
    envs = gym.make_vec("IPECeiling-v0", num_envs=2, vectorization_mode="sync")
    obs, info = envs.reset(seed=[0, 1])
    assert obs["motor"].shape == (2, 4)
    obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 3), np.float32))
    assert reward.shape == (2,) and info["d_ceiling"].shape == (2,)
    envs.close()
