"""A hexarotor added from user code (examples/extend_vehicle.py): the rotor count comes from its
MJCF, and the env passes Gymnasium's and stable-baselines3's env checkers."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env


@pytest.fixture(scope="module")
def example(run_example):
    return run_example("extend_vehicle.py")


@pytest.mark.parametrize("action_mode", ["velocity", "motors"])
def test_both_env_checkers_pass(example, action_mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("IPEGround-v0", config={"vehicle": "hex200"}, action_mode=action_mode)
    assert env.observation_space["motor"].shape == (6,)
    assert env.action_space.shape == ((6,) if action_mode == "motors" else (3,))
    gymnasium_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_it_hovers_and_feels_the_ground_on_all_six_rotors(example):
    env, infos = example["fly"]("IPEGround-v0", steps=40)
    assert env.unwrapped.simulator.n_rotors == 6
    drift = np.linalg.norm(infos[-1]["position"] - infos[0]["position"])
    assert drift < 0.01  # m: the least-norm mixer holds the hover
    assert infos[-1]["thrust_ratio"].shape == (6,)
    env.close()
    low = gym.make("IPEGround-v0", config={"vehicle": "hex200"})
    _, info = low.reset(seed=0, options={"position": (0.0, 0.0, 0.06)})
    assert np.all(info["thrust_ratio"] > infos[-1]["thrust_ratio"].max())  # nearer the floor, every rotor gains
    low.close()


def test_the_mixer_allocates_exactly_and_the_side_means_use_hub_positions(example):
    env = gym.make("IPEGround-v0", config={"vehicle": "hex200"})
    sim = env.unwrapped.simulator
    hubs, gear = sim.scene.layout.rotor_positions, sim.scene.rotor_gear_yaw
    allocation = np.vstack([np.ones(6), hubs[:, 1], -hubs[:, 0], gear])
    np.testing.assert_allclose(allocation @ sim.mixer.inverse_t.T, np.eye(4), atol=1e-9)
    pairs = next(c for c in env.unwrapped.channels if c.name == "motor_pairs")
    right = sorted(r for r in pairs.members[0] if r >= 0)
    front = sorted(r for r in pairs.members[2] if r >= 0)
    assert right == [0, 1, 2] and front == [0, 5]  # M1-M3 at -30..-150 deg; M1, M6 at -+30 deg
    env.close()


def test_the_vector_env_flies_hexarotors(example):
    vec = gym.make_vec(
        "IPEGround-v0", num_envs=2, vectorization_mode="vector_entry_point", config={"vehicle": "hex200"}
    )
    obs, _ = vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros((2, 3), dtype=np.float32))
    assert obs["motor"].shape == (2, 6)
    vec.close()
