"""The RL examples log to TensorBoard through SB3's own logger (``train_agent(tensorboard=DIR)``,
``examples/train_ppo.py --tensorboard DIR``): a very short learn() writes an event file whose
scalars agree with the run's learning curve."""

from __future__ import annotations

import csv
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("tensorboard")

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from ipe_gym.avoidance.rl import main, train_agent

EPISODE_STEPS = 16  # short episodes, so several end within the budget

SETTINGS = {
    "ppo": {"timesteps": 384, "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}},
    "sac": {"timesteps": 160, "hyperparameters": {"learning_starts": 32, "batch_size": 32}},
}
TRAIN_SCALAR = {"ppo": "train/value_loss", "sac": "train/critic_loss"}


def _scalars(folder) -> dict[str, list[tuple[int, float]]]:
    events = EventAccumulator(str(folder))
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


@pytest.mark.parametrize("algorithm", ["ppo", "sac"])
def test_a_short_learn_writes_the_scalars_to_tensorboard(tmp_path, algorithm):
    out = tmp_path / f"{algorithm}_ground"
    settings = SETTINGS[algorithm]
    train_agent(
        algorithm,
        "IPEGroundAvoid-v0",
        out,
        settings["timesteps"],
        num_envs=2,
        progress=False,
        hyperparameters=settings["hyperparameters"],
        env_kwargs={"max_episode_steps": EPISODE_STEPS},
        tensorboard=tmp_path / "tb",
    )
    runs = sorted(p.name for p in (tmp_path / "tb").iterdir())
    assert runs == [f"{algorithm}_ground_1"]  # SB3's <name>_<n> under the folder given
    assert len(list((tmp_path / "tb" / runs[0]).glob("events.out.tfevents.*"))) == 1
    scalars = _scalars(tmp_path / "tb" / runs[0])
    for tag in (
        "rollout/ep_rew_mean",
        "rollout/ep_len_mean",
        "rollout/success_rate",
        "rollout/collision_rate",
        "time/fps",
        TRAIN_SCALAR[algorithm],
    ):
        assert scalars.get(tag), f"{tag} missing; logged: {sorted(scalars)}"
    # the last logged episode statistics are those of the episodes the learning curve holds up to that step
    episodes = list(csv.DictReader((out / "learning_curve.csv").open()))
    step, mean_return = scalars["rollout/ep_rew_mean"][-1]
    upto = [e for e in episodes if int(e["timestep"]) <= step][-100:]
    assert len(upto) >= 4
    assert mean_return == pytest.approx(np.mean([float(e["return"]) for e in upto]), rel=1e-4, abs=1e-4)
    assert scalars["rollout/ep_len_mean"][-1][1] == pytest.approx(np.mean([int(e["length"]) for e in upto]))
    assert max(int(e["length"]) for e in upto) <= EPISODE_STEPS
    assert scalars["rollout/success_rate"][-1][1] == pytest.approx(np.mean([float(e["success"]) for e in upto]))
    collision_step, collision_rate = scalars["rollout/collision_rate"][-1]
    assert collision_step == step
    assert collision_rate == pytest.approx(np.mean([float(e["collision"]) for e in upto]))


def test_the_example_takes_a_tensorboard_folder(tmp_path, monkeypatch, capsys):
    # the examples' command line reaches train_agent with the folder
    seen = {}
    monkeypatch.setattr(
        "ipe_gym.avoidance.rl.train_agent", lambda *args, **kwargs: seen.update(kwargs) or tmp_path / "agent.zip"
    )
    main("ppo", ["--task", "ground", "--out", str(tmp_path / "ppo"), "--tensorboard", str(tmp_path / "tb")])
    assert seen["tensorboard"] == str(tmp_path / "tb")
    assert f"tensorboard --logdir {tmp_path / 'tb'}" in capsys.readouterr().out


def test_without_tensorboard_the_error_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # its import now fails
    with pytest.raises(ValueError, match=r'pip install "ipe-gym\[learning\]"'):
        train_agent(
            "ppo", "IPEGroundAvoid-v0", tmp_path / "ppo", 64, num_envs=2, progress=False, tensorboard=tmp_path / "tb"
        )
    assert not (tmp_path / "ppo").exists() and not (tmp_path / "tb").exists()
