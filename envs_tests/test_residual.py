"""Residual agents: a field policy's action plus a trained correction, the same in training and in the benchmark."""

import json
import pickle
import shutil

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from ipe_gym.avoidance.agents import AgentPolicy
from ipe_gym.avoidance.benchmark import benchmark
from ipe_gym.avoidance.episodes import task_env_info
from ipe_gym.avoidance.policies import make_policy
from ipe_gym.avoidance.residual import FEATURES, PROXIMITY_SCALE, ResidualBase
from ipe_gym.avoidance.rl import train_agent
from ipe_gym.avoidance.sb3_env import SB3VectorEnv
from ipe_gym.envs import TASK_IDS

TINY_PPO = {"n_steps": 128, "batch_size": 64, "n_epochs": 2}


def fly_single(task, spec, seed, correction, steps, models=None):
    """The base policy flown in a single env with a constant correction; positions, base actions and features."""
    info_of_task = task_env_info(task)
    policy = make_policy(spec, task, info_of_task, models=models)
    kwargs = {"oracle": policy.needs_oracle}
    if policy.sensing_channels:
        kwargs["config"] = ResidualBase(spec, task, models).env_config()
    env = gym.make(TASK_IDS[task], **kwargs)
    obs, info = env.reset(seed=seed)
    policy.reset(obs, info)
    positions, actions, features = [info["position"].copy()], [], []
    for _ in range(steps):
        base = policy.act(obs)
        d = np.array([policy.last.ground, policy.last.ceiling, policy.last.wall])
        features.append(np.concatenate([base, np.exp(-d / PROXIMITY_SCALE), policy.last.wall_direction[:2]]))
        actions.append(base)
        step = np.clip(base + 0.5 * correction.astype(np.float32), -1, 1)  # float32, as the vector env adds them
        obs, _, terminated, truncated, info = env.step(step.astype(np.float32))
        positions.append(info["position"].copy())
        assert not (terminated or truncated)
    return np.array(positions), np.array(actions), np.array(features)


@pytest.mark.parametrize("correction", [np.zeros(3), np.array([0.3, -0.2, 0.1])])
def test_the_vector_env_flies_the_base_plus_the_scaled_correction_as_a_single_env_does(correction):
    base = ResidualBase("pf-oracle", "ground", scale=0.5, n=2)
    env = SB3VectorEnv("IPEGroundAvoid-v0", 2, residual=base, seed=7)
    assert env.observation_space.shape == (env.encoder.size + FEATURES,)
    encoded = env.reset()
    steps = 40
    positions, observed = [], [encoded[:, -FEATURES:].copy()]
    for _ in range(steps):
        encoded, _, done, infos = env.step(np.tile(correction.astype(np.float32), (2, 1)))
        assert not done.any()
        positions.append([info["position"] for info in infos])
        observed.append(encoded[:, -FEATURES:].copy())
    env.close()
    for i in range(2):
        expected_positions, _, expected_features = fly_single("ground", "pf-oracle", 7 + i, correction, steps)
        np.testing.assert_array_equal(np.array(positions)[:, i], expected_positions[1:])
        # the features the agent saw before each action are those the base computed for it
        np.testing.assert_allclose(np.array(observed)[:steps, i], expected_features, atol=1e-6)
    assert np.array(observed)[:, :, 3].max() > 0.05  # it flew near enough the ramp for the ground to show


def test_a_pickled_residual_env_rebuilds_its_base():
    env = SB3VectorEnv("IPEGroundAvoid-v0", 2, residual=ResidualBase("pf-oracle", "ground", scale=0.3, n=2), seed=4)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.residual is not env.residual and copy.residual.describe() == env.residual.describe()
    assert copy.residual.n == 2 and copy.observation_space == env.observation_space
    np.testing.assert_array_equal(copy.reset(), env.reset())  # the pending seeds came along
    env.close()
    copy.close()


def test_a_base_must_be_a_registered_field_policy_with_a_sane_scale():
    with pytest.raises(ValueError, match="not a registered policy"):
        ResidualBase("pf-nothing", "ground")
    with pytest.raises(ValueError, match="saved agent"):
        ResidualBase("ppo", "ground")
    for scale in (0, -1, 3, True):
        with pytest.raises(ValueError, match="residual scale"):
            ResidualBase("none", "ground", scale=scale)
    with pytest.raises(ValueError, match="needs trained estimators"):
        ResidualBase("pf-temporal", "ground")
    with pytest.raises(ValueError, match="flies 1 vehicles, the env 2"):
        SB3VectorEnv("IPEGroundAvoid-v0", 2, residual=ResidualBase("none", "ground"))
    for max_speed in (0, -0.1, True, "fast", float("inf"), float("nan")):
        with pytest.raises(ValueError, match="residual max_speed must be a positive number"):
            ResidualBase("none", "ground", max_speed=max_speed)


def capped(base, correction, scale, limit):
    """The flown action, written out per vehicle: the sum, shortened to max(|base|, limit), clipped."""
    out = []
    for b, c in zip(base, correction):
        total = b + scale * c
        allowed = max(np.linalg.norm(b), limit)
        if np.linalg.norm(total) > allowed:
            total = total * allowed / np.linalg.norm(total)
        out.append(np.clip(total, -1, 1))
    return np.array(out)


def test_a_speed_cap_lets_the_correction_steer_but_not_outrun_the_base():
    base = ResidualBase("none", "ground", scale=0.5, n=4, max_speed=0.05)
    limit = 0.05 / task_env_info("ground")["max_speed"]  # the cap in action units
    assert limit == pytest.approx(0.2)
    base.actions[:] = [[0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.0, 0.0]]
    correction = np.array([[0.1, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]], np.float32)
    flown = base.combine(correction)
    np.testing.assert_allclose(flown, capped(base.actions, correction, 0.5, limit), atol=1e-6)
    np.testing.assert_allclose(flown[0], [0.15, 0.0, 0.0], atol=1e-6)  # under the cap: as without it
    assert np.linalg.norm(flown[1]) == pytest.approx(limit)  # turned toward y, no faster than the cap
    assert flown[1][1] / flown[1][0] == pytest.approx(5.0)  # the direction of the sum is kept
    assert np.linalg.norm(flown[2]) == pytest.approx(0.6)  # a base faster than the cap sets the limit
    np.testing.assert_allclose(flown[3], [0.0, 0.0, -limit], atol=1e-6)  # a hovering base: the cap
    free = ResidualBase("none", "ground", scale=0.5, n=4)
    free.actions[:] = base.actions
    np.testing.assert_array_equal(free.combine(correction), np.clip(base.actions + 0.5 * correction, -1, 1))


@pytest.fixture(scope="module")
def residual_agent(tmp_path_factory):
    return train_tiny_residual(tmp_path_factory.mktemp("agents") / "ppo_ground_residual", 512, residual_scale=0.4)


def train_tiny_residual(folder, timesteps, **residual):
    """A few hundred PPO steps of a residual agent on ``pf-oracle`` (ground task); returns its folder."""
    train_agent(
        "ppo",
        "IPEGroundAvoid-v0",
        folder,
        timesteps=timesteps,
        num_envs=2,
        hyperparameters=TINY_PPO,
        progress=False,
        residual="pf-oracle",
        **residual,
    )
    return folder


def fly_beside_its_base(agent, seed, steps):
    """Per step of a ground episode flown by a saved residual agent (base ``pf-oracle``): its action,
    its base's action from an independent instance, and its policy's mean on the features built here."""
    base = make_policy("pf-oracle", "ground", task_env_info("ground"))
    env = gym.make("IPEGroundAvoid-v0", oracle=True)
    obs, info = env.reset(seed=seed)
    agent.reset(obs, info)
    base.reset(obs, info)
    for _ in range(steps):
        action = agent.act(obs)
        base_action = base.act(obs)
        d = np.array([base.last.ground, base.last.ceiling, base.last.wall])
        features = np.concatenate([base_action, np.exp(-d / PROXIMITY_SCALE), base.last.wall_direction[:2]])
        encoded = np.concatenate([agent.encoder(obs), features.astype(np.float32)])
        mean, _ = agent.policy.predict(encoded, deterministic=True)
        yield action, base_action, mean
        obs, *_ = env.step(action)
    env.close()


def test_a_saved_residual_agent_acts_as_its_base_plus_its_policys_scaled_action(residual_agent):
    meta = json.loads((residual_agent / "agent.json").read_text())
    assert meta["residual"] == {"policy": "pf-oracle", "models": None, "scale": 0.4, "config": None, "max_speed": None}
    assert meta["hyperparameters"]["seed"] == 0 and meta["policy"]["log_std_init"] == -1.0
    agent = AgentPolicy(residual_agent, task="ground")
    assert agent.needs_oracle  # its base reads the true distances
    for action, base_action, mean in fly_beside_its_base(agent, seed=3, steps=20):
        np.testing.assert_allclose(action, np.clip(base_action + 0.4 * mean, -1, 1), atol=1e-6)


def test_a_saved_capped_residual_agent_flies_no_faster_than_its_cap(tmp_path):
    folder = train_tiny_residual(tmp_path / "capped", 256, residual_scale=1.0, residual_max_speed=0.03)
    assert json.loads((folder / "agent.json").read_text())["residual"]["max_speed"] == 0.03
    agent = AgentPolicy(folder, task="ground")
    limit = 0.03 / task_env_info("ground")["max_speed"]
    shortened = 0
    for action, base_action, mean in fly_beside_its_base(agent, seed=5, steps=20):
        np.testing.assert_allclose(action, capped(base_action[None], mean[None], 1.0, limit)[0], atol=1e-6)
        shortened += np.linalg.norm(base_action + mean) > max(np.linalg.norm(base_action), limit)
    assert shortened > 0  # the cap acted on some of these steps


def test_the_benchmark_flies_a_residual_agent(residual_agent, tmp_path):
    summary = benchmark("ground", [f"ppo={residual_agent}"], 1, tmp_path, workers=1, progress=False)
    assert summary["ppo:ppo_ground_residual"]["episodes"] == 1


def test_a_tampered_residual_section_is_a_clear_error(residual_agent, tmp_path):
    def tampered(change):
        folder = tmp_path / f"agent{len(list(tmp_path.iterdir()))}"
        shutil.copytree(residual_agent, folder)
        meta = json.loads((folder / "agent.json").read_text())
        change(meta)
        (folder / "agent.json").write_text(json.dumps(meta))
        return folder

    cases = (
        (lambda m: m["residual"].update(policy="ppo"), ValueError, "saved agent"),
        (lambda m: m["residual"].update(extra=1), ValueError, r"unknown key 'agent.json: residual.extra'"),
        (lambda m: m["residual"].update(models=str(tmp_path / "gone")), FileNotFoundError, "gone of residual agent"),
        (lambda m: m["residual"].update(scale=5), ValueError, "residual scale must be"),
        (lambda m: m["residual"].update(max_speed=-1), ValueError, "residual max_speed must be"),
        (lambda m: m.update(residual="pf-oracle"), ValueError, "residual must be a mapping"),
        (lambda m: m.update(residual=None), ValueError, "does not match the encoder's"),
    )
    for change, error, message in cases:
        with pytest.raises(error, match=message):
            AgentPolicy(tampered(change), task="ground")


def test_training_a_residual_without_the_bases_models_is_one_error_line(tmp_path, capsys):
    from ipe_gym.avoidance.rl import main as train_main

    with pytest.raises(SystemExit) as exit_info:
        train_main("ppo", ["--task", "ground", "--residual", "pf-temporal", "--out", str(tmp_path / "agent")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.startswith("train_ppo.py: error: ") and "needs trained estimators" in err
    with pytest.raises(SystemExit) as exit_info:
        train_main("ppo", ["--task", "ground", "--models", str(tmp_path), "--out", str(tmp_path / "agent")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "pass --residual too" in err
    with pytest.raises(SystemExit) as exit_info:
        train_main("ppo", ["--task", "ground", "--residual-max-speed", "0.1", "--out", str(tmp_path / "agent")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "--residual-max-speed caps a residual agent: pass --residual too" in err
    with pytest.raises(ValueError, match="pass residual= too"):
        train_agent("ppo", "IPEGroundAvoid-v0", tmp_path / "agent", 64, models=tmp_path)
    assert not (tmp_path / "agent").exists()
