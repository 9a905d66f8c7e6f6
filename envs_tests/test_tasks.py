"""The goal tasks: goal switching, reward terms, seeded reset randomization, vector-env equality."""

import gymnasium as gym
import numpy as np
import pytest
from rest_pose import REST_POSITION_ATOL

from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS
from ipe_gym.envs.goal_task import REWARD_TERMS, GoalTask, GoalTaskSpec

WEIGHTS = {"progress": 10.0, "collision": -10.0, "success": 10.0, "time": -0.01}


def _task(goals, n=1):
    spec = GoalTaskSpec.from_config(
        {"goals": goals, "task": {"switch_radius": 0.03, "goal_radius": 0.05, "weights": WEIGHTS}}
    )
    return GoalTask(spec, n)


def test_goal_switches_at_the_planar_radius_and_success_only_at_the_last_goal():
    task = _task([[1.0, 0.0, 0.5], [2.0, 0.0, 0.5]])
    task.reset(0, np.array([0.0, 0.0, 0.5]))
    no = np.zeros(1, dtype=bool)
    # 0.031 m planar error: not yet; the height error does not count for switching
    _, success, _ = task.step(np.array([[0.969, 0.0, 0.9]]), no)
    assert task.goal_index[0] == 0 and not success[0]
    _, success, terms = task.step(np.array([[0.975, 0.0, 0.9]]), no)
    assert task.goal_index[0] == 1 and not success[0]
    # progress is measured to goal 1 before the switch; afterwards goal 2 is the reference
    np.testing.assert_allclose(terms["reward_progress"][0], 10.0 * (np.hypot(0.031, 0.4) - np.hypot(0.025, 0.4)))
    _, _, terms = task.step(np.array([[1.0, 0.0, 0.9]]), no)
    np.testing.assert_allclose(terms["reward_progress"][0], 10.0 * (np.hypot(1.025, 0.4) - np.hypot(1.0, 0.4)))
    # the last goal needs the 3-D radius: planar error 0 but 0.06 m too high is not success
    _, success, _ = task.step(np.array([[2.0, 0.0, 0.56]]), no)
    assert not success[0]
    reward, success, terms = task.step(np.array([[2.0, 0.0, 0.54]]), no)
    assert success[0] and terms["reward_success"][0] == 10.0
    _, success, terms = task.step(np.array([[2.0, 0.0, 0.54]]), no)
    assert not success[0] and terms["reward_success"][0] == 0.0  # paid once


def test_bad_task_keys_are_named():
    with pytest.raises(ValueError, match="scene.task.radius"):
        GoalTaskSpec.from_config({"goals": [[0, 0, 1]], "task": {"radius": 1.0}})
    with pytest.raises(ValueError, match="scene.task.weights.bonus"):
        GoalTaskSpec.from_config({"goals": [[0, 0, 1]], "task": {"weights": {"bonus": 1.0}}})
    with pytest.raises(ValueError, match="scene.goals"):
        GoalTaskSpec.from_config({"goals": [], "task": {}})
    with pytest.raises(ValueError, match="scene.obstacles\\[1\\].jitter"):
        gym.make(
            "IPEWallAvoid-v0",
            config={
                "scene": {
                    "obstacles": [
                        {"type": "ground"},
                        {
                            "type": "wall",
                            "center": [0, 0],
                            "size": [0.003, 0.5],
                            "height": 1.0,
                            "jitter": [0.1, -0.1, 0],
                        },
                    ]
                }
            },
        )


@pytest.mark.parametrize("task", sorted(TASK_IDS))
def test_reward_is_the_sum_of_its_terms_and_every_term_is_in_info(task):
    env = gym.make(TASK_IDS[task])
    obs, info = env.reset(seed=3)
    assert info["goal_index"] == 0 and not info["is_success"]
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert reward == pytest.approx(sum(info[f"reward_{name}"] for name in REWARD_TERMS), abs=1e-12)
        assert info["reward_time"] == pytest.approx(-0.01)
        np.testing.assert_allclose(
            obs["goal_delta"], info["goal"] - env.unwrapped.simulator.observer.position[0], atol=1e-6
        )
        if terminated or truncated:
            break


def test_collision_is_penalised_and_ends_the_episode():
    env = gym.make("IPEGroundAvoid-v0")
    env.reset(seed=0)
    for _ in range(400):  # straight into the ramp at full speed
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        if terminated:
            break
    assert info["collision"] and terminated
    assert info["reward_collision"] == -10.0


def test_leaving_the_arena_is_penalised_and_ends_the_episode():
    env = gym.make("IPEGroundAvoid-v0")
    env.reset(seed=0, options={"position": (-1.2, 0.0, 1.2)})
    for _ in range(400):  # straight up at full speed: the arena ends at z = 1.5 m
        _, reward, terminated, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        if terminated:
            break
    assert terminated and info["out_of_arena"] and not info["collision"]
    assert info["reward_out_of_arena"] == -10.0
    assert reward == pytest.approx(sum(info[f"reward_{name}"] for name in REWARD_TERMS), abs=1e-12)


@pytest.mark.parametrize("task", sorted(set(TASK_IDS) - set(LAYOUT_TASKS)))  # layouts: test_layouts.py
def test_reset_randomization_is_seeded_and_within_its_bounds(task):
    env = gym.make(TASK_IDS[task])
    sim = env.unwrapped.simulator
    start = np.asarray(env.unwrapped.config["scene"]["start"]["position"])
    jitter = np.asarray(env.unwrapped.config["scene"]["start"]["jitter"])

    def draw(seed):
        _, info = env.reset(seed=seed)
        return info["position"].copy(), sim.datas[0].mocap_pos.copy()

    a, b, c = draw(11), draw(11), draw(12)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0]) and not np.allclose(a[1], c[1])
    assert np.all(np.abs(a[0] - start) <= jitter + REST_POSITION_ATOL)
    assert np.all(np.abs(a[1]) <= sim.scene.obstacle_jitter + 1e-12)
    # a fixed position in the reset options switches the start jitter off
    _, info = env.reset(seed=11, options={"position": tuple(start)})
    np.testing.assert_allclose(info["position"], start, rtol=0, atol=REST_POSITION_ATOL)


def test_moved_obstacle_moves_what_the_rays_see():
    env = gym.make("IPECeilingAvoid-v0", oracle=True, config={"noise_scale": 0.0})  # no draft to lean into
    offsets = []
    for seed in range(4):
        obs, info = env.reset(seed=seed, options={"position": (0.0, 0.0, 0.85)})
        offsets.append(env.unwrapped.simulator.datas[0].mocap_pos[0, 2])
        # plate's lower face at 1.0 m + dz; rotor hubs 0.02 m above the centre of mass
        assert info["d_ceiling"] == pytest.approx(1.0 + offsets[-1] - 0.87, abs=1e-6)
    assert np.ptp(offsets) > 0.005


def test_vector_task_env_equals_single_envs():
    n, steps = 3, 80
    vec = gym.make_vec(
        "IPEWallAvoid-v0", num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=50, oracle=True
    )
    singles = [gym.make("IPEWallAvoid-v0", max_episode_steps=50, oracle=True) for _ in range(n)]
    obs, infos = vec.reset(seed=5)
    single_obs = [env.reset(seed=5 + i)[0] for i, env in enumerate(singles)]
    rng = np.random.default_rng(1)
    pending = np.zeros(n, dtype=bool)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # next-step autoreset: the vector env reset this vehicle now
                single_obs[i], _ = env.reset()
                assert rewards[i] == 0.0
                pending[i] = False
            else:
                single_obs[i], r, term, trunc, info = env.step(actions[i])
                assert rewards[i] == r
                assert terminated[i] == term and truncated[i] == trunc
                for name in REWARD_TERMS:
                    assert infos[f"reward_{name}"][i] == info[f"reward_{name}"]
                pending[i] = term or trunc
                ended += int(pending[i])
            for key, value in single_obs[i].items():
                np.testing.assert_array_equal(obs[key][i], value)
    assert ended >= n  # every vehicle ended an episode (the 50-step limit) and was compared after its reset
