"""Saved RL agents: the benchmark loads them without running code from their files (issue 11, section 1)."""

import base64
import json
import shutil
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.save_util import load_from_zip_file  # noqa: E402

from ipe_gym.avoidance.agents import AgentPolicy, convert_trusted_agent  # noqa: E402
from ipe_gym.avoidance.benchmark import benchmark, task_env_info  # noqa: E402
from ipe_gym.avoidance.policies import make_policy  # noqa: E402
from ipe_gym.avoidance.rl import train_agent  # noqa: E402
from ipe_gym.cli import main  # noqa: E402
from ipe_gym.features.baseline import GaussianBaseline  # noqa: E402
from ipe_gym.features.channels import CHANNELS  # noqa: E402

TINY_PPO = {"n_steps": 128, "batch_size": 64, "n_epochs": 2}


class CreatesFile:
    """Unpickling this creates ``path``: the stand-in for an attacker's payload."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def ppo_agent(tmp_path_factory):
    folder = tmp_path_factory.mktemp("agents") / "ppo_ground"
    train_agent("ppo", "IPEGroundAvoid-v0", folder, timesteps=512, num_envs=2, hyperparameters=TINY_PPO, progress=False)
    return folder


def observations(count=5):
    env = gym.make("IPEGroundAvoid-v0")
    obs, _ = env.reset(seed=0)
    out = [obs]
    for _ in range(count - 1):
        obs, *_ = env.step(env.action_space.sample() * 0 + np.array([0.5, 0.2, 0.0], dtype=np.float32))
        out.append(obs)
    return out


def old_format_folder(source, destination):
    """An agent folder as ipe-gym saved them before the safe format: agent.zip and agent.json only."""
    destination.mkdir(parents=True)
    shutil.copy(source / "agent.zip", destination / "agent.zip")
    meta = json.loads((source / "agent.json").read_text())
    old = {k: meta[k] for k in ("algorithm", "env_id", "timesteps", "num_envs", "seed", "encoder", "hyperparameters")}
    (destination / "agent.json").write_text(json.dumps(old))
    return destination


def crafted_zip(path, marker):
    """An SB3 archive whose ``policy_class`` is a pickled payload, as SB3's save format allows."""
    payload = base64.b64encode(__import__("pickle").dumps(CreatesFile(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": payload}}
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("_stable_baselines3_version", "2.9.2")
    return path


def test_training_writes_the_safe_pair_beside_sb3s_archive(ppo_agent):
    meta = json.loads((ppo_agent / "agent.json").read_text())
    assert meta["format"] == "ipe-gym agent 2" and meta["weights"] == "agent.pt" and meta["task"] == "ground"
    assert meta["policy"] == {"use_sde": False, "net_arch": [64, 64]}
    assert meta["action_space"]["shape"] == [3] and meta["observation_space"]["shape"] == [26]
    state = torch.load(ppo_agent / "agent.pt", weights_only=True)
    assert state["action_net.weight"].shape == (3, 64)
    PPO.load(ppo_agent / "agent.zip", device="cpu")  # what users load in their own code still works


def test_loaded_agent_acts_exactly_like_sb3s_own_loader(ppo_agent):
    policy = AgentPolicy(ppo_agent)
    model = PPO.load(ppo_agent / "agent.zip", device="cpu")  # our own file: trusted here, as the reference
    for obs in observations():
        expected, _ = model.predict(policy.encoder(obs), deterministic=True)
        np.testing.assert_array_equal(policy.act(obs), expected)
    assert policy.name == "ppo" and policy.needs_oracle is False


def test_an_agent_with_a_history_stacks_frames_as_sb3s_vec_frame_stack_does(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    folder = tmp_path / "ppo_procedural"
    train_agent(
        "ppo",
        "IPEProcedural-v0",
        folder,
        timesteps=512,
        num_envs=2,
        hyperparameters=TINY_PPO,
        progress=False,
        env_kwargs={"layout_split": "train"},
        frames=3,
    )
    meta = json.loads((folder / "agent.json").read_text())
    assert meta["frames"] == 3 and meta["env_kwargs"] == {"layout_split": "train"}
    policy = AgentPolicy(folder)
    model = PPO.load(folder / "agent.zip", device="cpu")
    # the reference: SB3's own stacking of the same encoded observations
    env = gym.make("IPEProcedural-v0")
    encoded_space = policy.encoder.space
    first, _ = env.reset(seed=4)
    frames = [first]
    stack = VecFrameStack(DummyVecEnv([lambda: _Replay(encoded_space, [policy.encoder(o) for o in frames])]), 3)
    stacked = stack.reset()
    policy.reset(first, {})
    obs = first
    for step in range(6):
        expected, _ = model.predict(stacked[0], deterministic=True)
        action = policy.act(obs)
        np.testing.assert_array_equal(action, expected)
        obs, *_ = env.step(action)
        stack.envs[0].frames.append(policy.encoder(obs))
        stacked, *_ = stack.step(action[None])


class _Replay(gym.Env):
    """An env that returns the encoded observations it is given, one per step (the frame stack's input)."""

    def __init__(self, space, frames):
        self.observation_space, self.action_space = space, gym.spaces.Box(-1, 1, (3,), np.float32)
        self.frames, self.index = frames, 0

    def reset(self, *, seed=None, options=None):
        self.index = 0
        return self.frames[0], {}

    def step(self, action):
        self.index += 1
        return self.frames[self.index], 0.0, False, False, {}


def test_sac_agent_with_a_named_activation_round_trips(tmp_path):
    folder = tmp_path / "sac_ground"
    train_agent(
        "sac",
        "IPEGroundAvoid-v0",
        folder,
        timesteps=200,
        num_envs=2,
        progress=False,
        hyperparameters={
            "learning_starts": 100,
            "batch_size": 32,
            "policy_kwargs": {"net_arch": [16, 16], "activation_fn": "tanh"},
        },
    )
    meta = json.loads((folder / "agent.json").read_text())
    assert meta["policy"]["activation_fn"] == "tanh"
    policy = AgentPolicy(folder)
    model = SAC.load(folder / "agent.zip", device="cpu")
    assert isinstance(model.policy.actor.latent_pi[1], torch.nn.Tanh)
    for obs in observations(3):
        expected, _ = model.predict(policy.encoder(obs), deterministic=True)
        np.testing.assert_allclose(policy.act(obs), expected, rtol=0, atol=1e-7)


def test_benchmark_flies_a_saved_agent_without_a_warning_on_its_own_task(ppo_agent, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning here (e.g. the other-task one) fails the test
        summary = benchmark("ground", [f"ppo={ppo_agent}"], 1, tmp_path, workers=1, progress=False)
    assert summary["ppo:ppo_ground"]["episodes"] == 1
    assert (tmp_path / "ground" / "episodes.csv").read_text().count("ppo:ppo_ground") == 1


def test_collect_flies_an_agent_pilot_from_its_agents_folder(ppo_agent, tmp_path, capsys):
    """The error for a missing agent advises --agents, which collect did not have."""
    from ipe_gym.cli import main
    from ipe_gym.data.collection import read_dataset

    argv = ["collect", "--env", "IPEGroundAvoid-v0", "--trials", "1", "--pilot", "ppo"]
    assert main([*argv, "--out", str(tmp_path / "a.parquet")]) == 2
    assert "pass --agents DIR" in capsys.readouterr().err
    assert main([*argv, "--agents", str(ppo_agent.parent), "--out", str(tmp_path / "a.parquet")]) == 0
    data = read_dataset(tmp_path / "a.parquet")
    assert data.metadata["pilot"] == "ppo" and data.metadata["agents"] == str(ppo_agent.parent)
    assert len(data) > 1


def test_crafted_agent_zip_is_never_unpickled(ppo_agent, tmp_path):
    # the payload is live: SB3's own loader runs it
    control = tmp_path / "control_marker"
    load_from_zip_file(crafted_zip(tmp_path / "control.zip", control), device="cpu")
    assert control.exists()

    marker = tmp_path / "marker"
    old = old_format_folder(ppo_agent, tmp_path / "old")
    crafted_zip(old / "agent.zip", marker)
    with pytest.raises(ValueError, match="older format.*convert_trusted_agent"):
        AgentPolicy(old)
    assert not marker.exists()
    # the same through the command line: one error line, no traceback, nothing run
    code = main(
        [
            "benchmark",
            "--task",
            "ground",
            "--policies",
            f"ppo={old}",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--out",
            str(tmp_path / "bench"),
        ]
    )
    assert code == 2 and not marker.exists()

    # a crafted agent.zip beside genuine safe files: it is not opened, and the agent loads and acts
    mixed = tmp_path / "mixed"
    shutil.copytree(ppo_agent, mixed)
    crafted_zip(mixed / "agent.zip", marker)
    policy = AgentPolicy(mixed)
    assert policy.act(observations(1)[0]).shape == (3,)
    assert not marker.exists()


def test_pickled_payload_in_agent_pt_is_refused(ppo_agent, tmp_path, capsys):
    folder = tmp_path / "evil"
    shutil.copytree(ppo_agent, folder)
    marker = tmp_path / "marker"
    state = torch.load(ppo_agent / "agent.pt", weights_only=True)
    torch.save({**state, "action_net.bias": CreatesFile(marker)}, folder / "agent.pt")
    # the payload is live: a plain torch.load runs it
    torch.load(folder / "agent.pt", weights_only=False)
    assert marker.exists()
    marker.unlink()

    with pytest.raises(ValueError, match="more than plain weights.*refused"):
        AgentPolicy(folder)
    assert not marker.exists()
    code = main(
        [
            "benchmark",
            "--task",
            "ground",
            "--policies",
            f"ppo={folder}",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--out",
            str(tmp_path / "bench"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "ipe-gym: error:" in err and "agent.pt holds more than plain weights" in err
    assert "Traceback" not in err and not marker.exists()


def test_damaged_or_tampered_files_are_clear_errors(ppo_agent, tmp_path):
    def variant(name, edit=None, weights=None):
        folder = tmp_path / name
        shutil.copytree(ppo_agent, folder)
        if edit is not None:
            meta = json.loads((folder / "agent.json").read_text())
            edit(meta)
            (folder / "agent.json").write_text(json.dumps(meta))
        if weights is not None:
            (folder / "agent.pt").write_bytes(weights)
        return folder

    truncated = (ppo_agent / "agent.pt").read_bytes()[:200]
    with pytest.raises(ValueError, match="agent.pt is not a readable weights file"):
        AgentPolicy(variant("truncated", weights=truncated))
    with pytest.raises(ValueError, match="policy.activation_fn must be one of"):
        AgentPolicy(variant("activation", lambda m: m["policy"].update(activation_fn="os.system")))
    with pytest.raises(ValueError, match="unknown key 'agent.json: policy.features_extractor_class'"):
        AgentPolicy(variant("extractor", lambda m: m["policy"].update(features_extractor_class="x")))
    with pytest.raises(ValueError, match="'algorithm' must be one of ppo, sac, got 'a2c'"):
        AgentPolicy(variant("algorithm", lambda m: m.update(algorithm="a2c")))
    with pytest.raises(ValueError, match="weights must name a file beside it"):
        AgentPolicy(variant("escape", lambda m: m.update(weights="../agent.pt")))
    with pytest.raises(ValueError, match="does not fit the policy"):
        AgentPolicy(variant("arch", lambda m: m["policy"].update(net_arch=[32])))
    with pytest.raises(ValueError, match="observation_space.shape"):
        AgentPolicy(variant("obs", lambda m: m["observation_space"].update(shape=[27])))
    broken = variant("json")
    (broken / "agent.json").write_text("{not json")
    with pytest.raises(ValueError, match="agent.json is not valid JSON"):
        AgentPolicy(broken)


def test_a_missing_agent_names_its_path(tmp_path, capsys):
    code = main(
        ["benchmark", "--task", "ground", "--policies", "ppo=/nonexistent", "--episodes", "1", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("ipe-gym: error: agent /nonexistent does not exist")
    assert "/ holds" not in err
    with pytest.raises(FileNotFoundError, match="holds no trained agent"):
        AgentPolicy(tmp_path)  # a folder without agent.json


def test_an_agent_benchmarked_on_another_task_warns(ppo_agent, tmp_path, capsys):
    with pytest.warns(
        UserWarning,
        match="trained on IPEGroundAvoid-v0 \\(task ground\\) and is benchmarked on task wall \\(IPEWallAvoid-v0\\)",
    ):
        make_policy(f"ppo={ppo_agent}", "wall", task_env_info("wall"))
    agents = ppo_agent.parent
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_policy("ppo", "ground", task_env_info("ground"), agents=agents)  # its own task: silent
    code = main(
        [
            "benchmark",
            "--task",
            "wall",
            "--policies",
            f"ppo={ppo_agent}",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err
    assert code == 0 and "ipe-gym: warning: agent" in err and "benchmarked on task wall" in err


def test_an_old_agent_you_trust_converts_to_the_safe_format(ppo_agent, tmp_path):
    old = old_format_folder(ppo_agent, tmp_path / "old")
    convert_trusted_agent(old)
    policy, reference = AgentPolicy(old), AgentPolicy(ppo_agent)
    for obs in observations(3):
        np.testing.assert_array_equal(policy.act(obs), reference.act(obs))


def test_unsaveable_policy_settings_fail_before_training(tmp_path):
    from stable_baselines3.common.torch_layers import FlattenExtractor

    with pytest.raises(ValueError, match="hyperparameters.policy_kwargs.features_extractor_class"):
        train_agent(
            "ppo",
            "IPEGroundAvoid-v0",
            tmp_path,
            timesteps=10_000_000,
            num_envs=1,
            progress=False,
            hyperparameters={"policy_kwargs": {"features_extractor_class": FlattenExtractor}},
        )
    with pytest.raises(ValueError, match="activation_fn must be one of"):
        train_agent(
            "ppo",
            "IPEGroundAvoid-v0",
            tmp_path,
            timesteps=10_000_000,
            num_envs=1,
            progress=False,
            hyperparameters={"policy_kwargs": {"activation_fn": "swish2"}},
        )
    assert not (tmp_path / "agent.zip").exists()


def test_training_script_mistakes_are_one_error_line(tmp_path, capsys):
    from ipe_gym.avoidance.rl import main as train_main

    for argv, message in (
        (["--timesteps", "0"], "timesteps must be a whole number >= 1, got 0"),
        (["--envs", "0"], "num_envs must be a whole number >= 1, got 0"),
        (["--information", str(tmp_path / "none.json")], "none.json does not exist"),
        (["--gamma", "0"], "--gamma must lie in (0, 1], got 0.0"),
        (["--gamma", "1.01"], "--gamma must lie in (0, 1], got 1.01"),
        (["--gamma", "nan"], "--gamma must lie in (0, 1], got nan"),
        (["--residual-scale", "0.3"], "--residual-scale scales a residual agent's action: pass --residual too"),
        (["--information", "OTHER"], "this baseline was fitted on vehicle 'quad1250', not 'cf134'"),
    ):
        other = tmp_path / "quad1250.json"  # the motor commands' baseline of another vehicle
        GaussianBaseline("quad1250", tuple(CHANNELS["motor"]), np.full(4, 0.6), np.full(4, 0.01)).save(other)
        argv = [str(other) if value == "OTHER" else value for value in argv]
        with pytest.raises(SystemExit) as exit_info:
            train_main("ppo", argv + ["--out", str(tmp_path / "agent")])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and err.startswith("train_ppo.py: error: ") and message in err
    assert not (tmp_path / "agent").exists()
    # a file where the folder goes, and a folder that holds a trained agent: one line, nothing replaced
    taken = tmp_path / "taken"
    taken.write_text("mine")
    for out, message in (
        (taken, f"{taken} exists and is not a folder"),
        (tmp_path, f"{tmp_path} holds a trained agent"),
    ):
        (tmp_path / "agent.json").write_text("{}")
        with pytest.raises(SystemExit) as exit_info:
            train_main("ppo", ["--timesteps", "64", "--out", str(out)])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and err.startswith(f"train_ppo.py: error: {message}")
    assert taken.read_text() == "mine" and (tmp_path / "agent.json").read_text() == "{}"


def test_the_training_script_passes_its_discount_to_ppo_and_records_it(tmp_path, monkeypatch):
    from ipe_gym.avoidance import rl

    seen = []
    real = rl.train_agent

    def short(*args, **kwargs):  # the script's own arguments, on a budget a test can afford
        seen.append(kwargs["hyperparameters"])
        hyperparameters = {**TINY_PPO, **kwargs.pop("hyperparameters")}
        return real(
            args[0],
            args[1],
            args[2],
            512,
            **{**kwargs, "num_envs": 2, "progress": False},
            hyperparameters=hyperparameters,
        )

    monkeypatch.setattr(rl, "train_agent", short)
    rl.main("ppo", ["--task", "ground", "--gamma", "0.999", "--out", str(tmp_path / "long")])
    rl.main("ppo", ["--task", "ground", "--out", str(tmp_path / "default")])
    assert seen[0]["gamma"] == 0.999 and "gamma" not in seen[1]
    recorded = [
        json.loads((tmp_path / name / "agent.json").read_text())["hyperparameters"]["gamma"]
        for name in ("long", "default")
    ]
    assert recorded == [0.999, 0.99]
    # the loaded SB3 model trained with it
    assert PPO.load(tmp_path / "long" / "agent.zip", device="cpu").gamma == 0.999
