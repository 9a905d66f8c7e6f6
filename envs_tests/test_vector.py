"""The native vector env: the same numbers as single envs, Gymnasium's next-step autoreset."""

import gymnasium as gym
import numpy as np
import pytest
from rest_pose import REST_POSITION_ATOL

from ipe_gym.envs import OBSERVATION_KEYS

COMPARED_INFO = (
    "d_ground",
    "d_ceiling",
    "d_wall",
    "position",
    "velocity",
    "attitude",
    "collision",
    "thrust_ratio",
    "time",
)


def _singles_step(singles, needs_reset, actions):
    """Step single envs the way next-step autoreset does: an ended env is reset instead."""
    out = []
    for k, env in enumerate(singles):
        if needs_reset[k]:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
            needs_reset[k] = False
        else:
            obs, reward, terminated, truncated, info = env.step(actions[k])
            out.append((obs, reward, terminated, truncated, info))
            needs_reset[k] = terminated or truncated
    return out


@pytest.mark.parametrize("env_id, n", [("IPEWall-v0", 4), ("IPECeilingSim-v0", 2)])
def test_vector_env_matches_single_envs_through_autoresets(env_id, n):
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=40)
    singles = [gym.make(env_id, max_episode_steps=40) for _ in range(n)]
    obs, info = vec.reset(seed=11, options={"position": (0.35, 0.0, 1.0)} if env_id == "IPEWall-v0" else None)
    for k, env in enumerate(singles):
        o, i = env.reset(seed=11 + k, options={"position": (0.35, 0.0, 1.0)} if env_id == "IPEWall-v0" else None)
        for key in OBSERVATION_KEYS:
            np.testing.assert_array_equal(obs[key][k], o[key])
    rng = np.random.default_rng(0)
    needs_reset, ended = [False] * n, 0
    for _ in range(90):
        actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        actions[0] = (1.0, 0.0, 0.0)  # vehicle 0 flies into the wall (or out of the sim-study arena)
        obs, reward, terminated, truncated, info = vec.step(actions)
        expected = _singles_step(singles, needs_reset, actions)
        for k, (o, r, te, tr, i) in enumerate(expected):
            for key in OBSERVATION_KEYS:
                np.testing.assert_array_equal(obs[key][k], o[key])
            assert reward[k] == r and terminated[k] == te and truncated[k] == tr
            for key in COMPARED_INFO:
                np.testing.assert_array_equal(info[key][k], i[key])
        ended += int(np.sum(terminated | truncated))
    assert ended >= n  # every vehicle's episode ended at least once (truncation at 40 steps)


def test_truncation_partial_reset_and_spaces():
    vec = gym.make_vec("IPECeiling-v0", num_envs=3, vectorization_mode="vector_entry_point", max_episode_steps=3)
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs)
    for _ in range(3):
        obs, _, terminated, truncated, _ = vec.step(np.zeros((3, 3), np.float32))
    assert truncated.all() and not terminated.any()
    obs, _, _, truncated, info = vec.step(np.zeros((3, 3), np.float32))  # the autoreset step
    assert not truncated.any() and np.all(info["time"] == 0.0)
    vec.step(np.zeros((3, 3), np.float32))
    _, info = vec.reset(options={"reset_mask": np.array([True, False, False]), "position": (0.1, 0.2, 1.0)})
    np.testing.assert_allclose(info["position"][0], [0.1, 0.2, 1.0], rtol=0, atol=REST_POSITION_ATOL)
    assert info["time"][0] == 0.0 and info["time"][1] > 0.0
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_vector_env_errors():
    vec = gym.make_vec("IPEGround-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 3), np.float32))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.full((2, 3), np.nan, np.float32))
    with pytest.raises(ValueError, match="render"):
        gym.make_vec("IPEGround-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array")


def test_native_loop_equals_the_python_loop(monkeypatch):
    """MuJoCo called from compiled code (ctypes) and from Python give the same trajectory."""

    def rollout():
        env = gym.make("IPECourse-v0")
        env.reset(seed=3)
        trace = []
        for k in range(20):
            obs, *_, info = env.step(np.array([0.5, 0.2 * (-1) ** k, 0.1], np.float32))
            trace.append(np.concatenate([obs["motor"], obs["acc"], info["position"], info["thrust_ratio"]]))
        return env.unwrapped.simulator.native, np.array(trace)

    native, a = rollout()
    monkeypatch.setenv("IPE_GYM_NATIVE", "0")
    python_loop, b = rollout()
    assert native and not python_loop
    np.testing.assert_array_equal(a, b)


def test_single_env_reports_the_vector_envs_numbers_as_scalars_and_rows():
    """The single env's own info and observation path (interface.vehicle_info, GoalTask.step_vehicle,
    Channel.row) gives the vector env's entries for that vehicle: the same keys, numbers as Python
    scalars, arrays as new rows that no later step overwrites."""
    env_id, seed = "IPECourse-v0", 5
    single = gym.make(env_id, max_episode_steps=None, oracle=True)
    vec = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", oracle=True)
    obs, info = single.reset(seed=seed)
    vobs, vinfo = vec.reset(seed=seed)
    rng = np.random.default_rng(3)
    kept = None
    for step in range(12):
        assert set(obs) == set(vobs)
        for key in obs:
            assert obs[key].shape == vobs[key][0].shape and obs[key].dtype == np.float32
            np.testing.assert_array_equal(obs[key], vobs[key][0])
        assert set(info) == {key for key in vinfo if not key.startswith("_")}
        for key, value in info.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(value, vinfo[key][0])
            else:
                assert type(value) in (float, bool, int), key
                assert value == vinfo[key][0], key
        if step == 2:
            kept = {key: value.copy() for key, value in obs.items()}, info["position"].copy(), obs, info
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        obs, reward, terminated, truncated, info = single.step(action)
        vobs, vreward, vterminated, _, vinfo = vec.step(action[None])
        assert type(reward) is float and reward == vreward[0] and terminated == vterminated[0]
    old_obs, old_position, obs_then, info_then = kept
    for key, value in old_obs.items():  # the arrays a step returned are its own
        np.testing.assert_array_equal(obs_then[key], value)
    np.testing.assert_array_equal(info_then["position"], old_position)
