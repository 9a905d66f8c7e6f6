"""The SB3 adapter of the native vector env against SB3's VecEnv contract (ipe_gym.avoidance.sb3_env)."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from rest_pose import REST_POSITION_ATOL  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv, VecMonitor  # noqa: E402

from ipe_gym.avoidance.encoding import ObservationEncoder, hover_command  # noqa: E402
from ipe_gym.avoidance.sb3_env import SB3VectorEnv, make_sb3_vec_env  # noqa: E402

ENV_ID = "IPEGroundAvoid-v0"
DOWN = np.array([0.0, 0.0, -1.0], dtype=np.float32)  # into the floor: a collision ends the episode in ~15 steps


def single_env_observation(seed: int, encoder: ObservationEncoder) -> np.ndarray:
    obs, _ = gym.make(ENV_ID).reset(seed=seed)
    return encoder(obs)


def test_adapter_is_a_module_level_vecenv_that_pickles():
    venv = SB3VectorEnv(ENV_ID, 2, seed=3)
    assert isinstance(venv, VecEnv) and SB3VectorEnv.__module__ == "ipe_gym.avoidance.sb3_env"
    clone = pickle.loads(pickle.dumps(venv))
    assert type(clone) is SB3VectorEnv and clone.num_envs == 2
    assert clone.observation_space == venv.observation_space and clone.action_space == venv.action_space
    # the pending seeds travel with it: both first resets are the same
    np.testing.assert_array_equal(clone.reset(), venv.reset())
    actions = np.tile(DOWN, (2, 1))
    np.testing.assert_array_equal(clone.step(actions)[0], venv.step(actions)[0])


def test_reset_and_step_outputs_have_sb3s_shapes_and_types():
    venv = SB3VectorEnv(ENV_ID, 3, seed=0)
    size = venv.observation_space.shape[0]
    obs = venv.reset()
    assert obs.shape == (3, size) and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)
    assert len(venv.reset_infos) == 3
    assert all(info["time"] == 0.0 and np.shape(info["position"]) == (3,) for info in venv.reset_infos)
    obs, rewards, dones, infos = venv.step(np.zeros((3, 3), dtype=np.float32))
    assert obs.shape == (3, size) and obs.dtype == np.float32
    assert rewards.shape == (3,) and rewards.dtype == np.float32
    assert dones.shape == (3,) and dones.dtype == bool
    assert isinstance(infos, list) and len(infos) == 3
    assert all(info["TimeLimit.truncated"] is False and "terminal_observation" not in info for info in infos)
    assert all(not k.startswith("_") for info in infos for k in info)  # Gymnasium's presence masks are not infos
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()  # no action pending


def test_a_finished_vehicle_is_reset_at_once_with_its_terminal_observation():
    encoder = ObservationEncoder()
    venv = SB3VectorEnv(ENV_ID, 2, encoder, seed=5, max_episode_steps=6)
    native = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=6)
    native_obs, _ = native.reset(seed=5)
    np.testing.assert_array_equal(venv.reset(), encoder(native_obs))
    actions = np.zeros((2, 3), dtype=np.float32)
    for _ in range(6):
        obs, _, dones, infos = venv.step(actions)
        native_obs, *_ = native.step(actions)
    assert dones.tolist() == [True, True]
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    for i in range(2):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], encoder(native_obs)[i])
        assert venv.reset_infos[i]["time"] == 0.0
    # the native env resets on the step after (next-step autoreset), from the same generator:
    # so its next observation is the one the adapter already returned
    native_obs, *_ = native.step(actions)
    np.testing.assert_array_equal(obs, encoder(native_obs))
    assert not np.array_equal(obs, np.stack([infos[i]["terminal_observation"] for i in range(2)]))


def test_a_collision_terminates_without_truncation():
    venv = SB3VectorEnv(ENV_ID, 2, seed=0)
    venv.reset()
    for _ in range(200):
        _, _, dones, infos = venv.step(np.tile(DOWN, (2, 1)))
        if dones.any():
            break
    i = int(np.flatnonzero(dones)[0])
    assert infos[i]["collision"] is True and infos[i]["TimeLimit.truncated"] is False
    assert "terminal_observation" in infos[i]


def test_seeds_give_reproducible_resets_that_match_single_envs():
    encoder = ObservationEncoder()
    venv = SB3VectorEnv(ENV_ID, 2, encoder)
    assert venv.seed(7) == [7, 8]
    first = venv.reset()
    for i in range(2):
        np.testing.assert_array_equal(first[i], single_env_observation(7 + i, encoder))
    again = venv.reset()  # seeds are used once: the generators go on
    assert not np.array_equal(again, first)
    venv.seed(7)
    np.testing.assert_array_equal(venv.reset(), first)
    np.testing.assert_array_equal(SB3VectorEnv(ENV_ID, 2, encoder, seed=7).reset(), first)


def test_reset_options_apply_per_vehicle_and_once():
    venv = SB3VectorEnv(ENV_ID, 2, seed=0)
    start = [-1.0, 0.3, 0.3]
    venv.set_options([{"position": start}, {}])
    obs = venv.reset()
    np.testing.assert_allclose(venv.reset_infos[0]["position"], start, rtol=0, atol=REST_POSITION_ATOL)
    assert np.linalg.norm(venv.reset_infos[1]["position"] - np.array(start)) > 0.1
    # a dict gives every vehicle the same options
    venv.set_options({"position": start})
    venv.reset()
    for i in range(2):
        np.testing.assert_allclose(venv.reset_infos[i]["position"], start, rtol=0, atol=REST_POSITION_ATOL)
    venv.reset()  # options, like seeds, are used once
    assert np.linalg.norm(venv.reset_infos[0]["position"] - np.array(start)) > 0.1
    assert obs.shape == (2, venv.observation_space.shape[0])
    venv.set_options([{"position": start}])
    with pytest.raises(ValueError, match="list of 2"):
        venv.reset()


def test_get_attr_set_attr_and_env_method_are_per_vehicle():
    encoder = ObservationEncoder()
    venv = SB3VectorEnv(ENV_ID, 2, encoder, seed=1)
    venv.reset()
    for _ in range(3):
        venv.step(np.zeros((2, 3), dtype=np.float32))
    assert venv.get_attr("elapsed_steps") == [3, 3]
    obs, info = venv.env_method("reset", seed=11, indices=[1])[0]
    np.testing.assert_array_equal(obs, single_env_observation(11, encoder))
    assert venv.reset_infos[1] is info and info["time"] == 0.0
    assert venv.get_attr("elapsed_steps") == [3, 0] and venv.get_attr("elapsed_steps", indices=1) == [0]
    rngs = venv.get_attr("np_random")
    assert rngs[0] is not rngs[1]
    states = venv.env_method("true_state")
    assert not np.allclose(states[0]["position"], states[1]["position"])
    venv.set_attr("note", "left", indices=[1])
    assert venv.get_attr("note", indices=[1]) == ["left"]
    with pytest.raises(AttributeError):
        venv.get_attr("note", indices=[0])
    assert venv.has_attr("render_mode") and not venv.has_attr("note")
    # a setting of the vector env cannot differ between vehicles
    with pytest.raises(ValueError, match="shared by all vehicles"):
        venv.set_attr("max_episode_steps", 4, indices=[0])
    venv.set_attr("max_episode_steps", 4)
    assert venv.get_attr("max_episode_steps") == [4, 4]
    with pytest.raises(AttributeError, match="render"):
        venv.env_method("render")
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


def test_vec_monitor_keeps_the_episode_statistics():
    venv = make_sb3_vec_env(ENV_ID, 2, ObservationEncoder(), seed=0, max_episode_steps=5)
    assert isinstance(venv, VecMonitor) and isinstance(venv.venv, SB3VectorEnv)
    venv.reset()
    total = np.zeros(2)
    for step in range(5):
        _, rewards, dones, infos = venv.step(np.zeros((2, 3), dtype=np.float32))
        total += rewards
        assert dones.all() == (step == 4)
    for i in range(2):
        assert infos[i]["episode"]["l"] == 5
        assert infos[i]["episode"]["r"] == pytest.approx(total[i], rel=1e-6)


def test_ppo_learns_briefly_on_the_adapter():
    venv = make_sb3_vec_env(ENV_ID, 2, ObservationEncoder(), seed=0, max_episode_steps=40)
    model = PPO(
        "MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}
    )
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    # episodes end every 40 steps at the latest: VecMonitor's statistics reach SB3's buffer
    assert len(model.ep_info_buffer) >= 4 and all(e["l"] <= 40 for e in model.ep_info_buffer)
    assert any(not np.allclose(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters()))


# the encoding every saved agent so far was trained with (cf134): (key, offset, scale)
CF134_ENCODING = [
    ("motor", 0.62, 0.1),
    ("motor_pairs", 0.62, 0.1),
    ("acc", (0.0, 0.0, 9.81), 2.0),
    ("gyro", 0.0, 1.0),
    ("att_err", 0.0, 0.02),
    ("goal_delta", 0.0, 1.0),
    ("velocity", 0.0, 0.25),
    ("attitude", 0.0, 0.5),
]


def _hovering(vehicle):
    """A task env of ``vehicle`` after 1 s of hover in free air, and its last observation."""
    env = gym.make(ENV_ID, config={"vehicle": vehicle, "noise_scale": 0.0})
    obs, _ = env.reset(seed=0, options={"position": (0.0, 0.0, 1.2)})
    for _ in range(20):
        obs, *_ = env.step(np.zeros(3, np.float32))
    return env, obs


def test_the_encoder_centres_the_motor_commands_on_the_vehicles_own_hover():
    env, obs = _hovering("cf134")
    assert hover_command(env) == 0.62
    expected = np.clip(
        np.concatenate([(obs[k] - np.asarray(offset)) / scale for k, offset, scale in CF134_ENCODING]), -10, 10
    ).astype(np.float32)
    np.testing.assert_array_equal(ObservationEncoder().bind(env)(obs), expected)  # cf134: as before
    venv = SB3VectorEnv(ENV_ID, 2)
    assert venv.encoder.hover == 0.62 and venv.encoder.describe()["hover"] == 0.62
    env, obs = _hovering("quad1250")
    assert hover_command(env) == 0.69
    encoded = ObservationEncoder().bind(env)(obs)
    assert np.all(np.abs(encoded[:8]) < 0.1)  # the motor commands and side pairs sit at its own hover
    assert np.all(np.abs(ObservationEncoder(hover=0.62)(obs)[:8]) > 0.5)  # cf134's offset would not
    assert ObservationEncoder(hover=0.62).bind(env).hover == 0.62  # a trained agent keeps its encoding
    with pytest.raises(ValueError, match="hover command"):
        ObservationEncoder()(obs)
