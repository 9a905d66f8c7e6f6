"""The potential field, its distance sources, the policies and the benchmark."""

import csv
import json
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from ipe_gym.avoidance import Distances, PotentialField, WallSide, make_policy, repulsion_speed
from ipe_gym.avoidance.benchmark import benchmark, run_episode, wilson
from ipe_gym.avoidance.models import train_models
from ipe_gym.avoidance.sources import PowerModelSource
from ipe_gym.envs import TASK_IDS
from ipe_gym.learning.power_model import PowerModel

ENV_INFO = {"max_speed": 0.25, "control_hz": 20.0, "d_max": 0.5}


def test_eq15_piecewise_values():
    r, s, beta = 0.1, 0.2, 2.0
    d = np.array([0.0, 0.05, 0.1, 0.15, 0.3, 0.31, 1.0])
    # beta (r + s) below r; beta (r + s - d) on [r, r + s]; zero beyond
    np.testing.assert_allclose(repulsion_speed(d, r, s, beta), [0.6, 0.6, 0.4, 0.3, 0.0, 0.0, 0.0], atol=1e-12)
    assert repulsion_speed(np.inf, r, s, beta) == 0.0


def test_field_directions_and_attraction_cap():
    field = PotentialField()
    far = Distances()
    np.testing.assert_allclose(field.velocity([0.1, 0.0, 0.0], far), [0.08, 0.0, 0.0])  # gain 0.8 1/s
    capped = field.velocity([3.0, 4.0, 0.0], far)
    np.testing.assert_allclose(capped, [0.09, 0.12, 0.0])  # 0.15 m/s, direction kept
    assert field.repulsion_velocity(Distances(ground=0.05))[2] > 0
    assert field.repulsion_velocity(Distances(ceiling=0.05))[2] < 0
    wall = field.repulsion_velocity(Distances(wall=0.05, wall_direction=np.array([0.0, 1.0, 0.0])))
    assert wall[1] < 0 and wall[0] == 0 and wall[2] == 0
    only_ground = PotentialField(obstacles=("ground",))
    np.testing.assert_array_equal(only_ground.repulsion_velocity(Distances(ceiling=0.01)), 0.0)


def test_avoidance_config_errors_name_the_key():
    with pytest.raises(ValueError, match="repulsion.ground.radius"):
        PotentialField({"repulsion": {"ground": {"radius": 1.0}}})
    with pytest.raises(ValueError, match="repulsion.wall.beta"):
        PotentialField({"repulsion": {"wall": {"beta": -1.0}}})


@pytest.mark.parametrize("task", ["ground", "ceiling", "wall"])
def test_oracle_field_avoids_the_obstacle_in_every_seed_where_the_blind_attraction_hits_it(task):
    cache = {}
    for episode in range(3):
        blind, _ = run_episode(task, "none", 100, episode, _cache=cache)
        assert blind.collision  # the straight line to the goal runs into the obstacle
        avoided, _ = run_episode(task, "pf-oracle", 100, episode, _cache=cache)
        assert avoided.success and not avoided.collision
        assert avoided.min_clearance > 0.05


@pytest.mark.parametrize("task", list(TASK_IDS))
def test_every_task_needs_avoidance_on_held_out_seeds(task):
    """The issue's bar at a small episode count: blind attraction <= 10 % success, oracle field >= 95 %
    (benchmarks/README.md and docs/avoidance give the measurements at 100 to 200 episodes)."""
    cache, episodes = {}, 3
    blind = [run_episode(task, "none", 1000, k, _cache=cache)[0] for k in range(episodes)]
    oracle = [run_episode(task, "pf-oracle", 1000, k, _cache=cache)[0] for k in range(episodes)]
    assert sum(r.success for r in blind) == 0 and all(r.collision for r in blind)
    assert all(r.success and not r.collision for r in oracle)


def _hover_pairs(yaw):
    env = gym.make("IPEWall-v0", config={"noise_scale": 0.0}, oracle=True)
    obs, _ = env.reset(seed=0, options={"position": (0.40, 0.0, 1.0), "yaw": yaw})
    side = WallSide(2.0, 20.0)
    for _ in range(40):
        obs, *_ = env.step(np.zeros(3, np.float32))
        obs = dict(obs, attitude=np.array([0.0, 0.0, yaw]))  # the sensing env has no attitude observation
        direction = side.update(obs)
    return direction, obs["wall_direction"]


@pytest.mark.parametrize("yaw", [0.0, np.pi / 2, np.pi, -np.pi / 2])
def test_wall_side_from_the_motor_pairs_points_at_the_wall(yaw):
    direction, truth = _hover_pairs(yaw)  # wall face at x = 0.5, the vehicle at x = 0.4
    np.testing.assert_allclose(truth, [1.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(direction, [1.0, 0.0, 0.0], atol=1e-9)


def test_estimates_refresh_at_12_5_hz():
    model = PowerModel(-0.1, -1.0, 0.62, 0.0381, 0.04, 0.3)
    source = PowerModelSource({"ground": model}, rate_hz=12.5, control_hz=20.0)
    source.reset()
    values = []
    for k in range(40):
        u = 0.55 + 0.001 * k  # a changing command: every refresh gives a new estimate
        values.append(source.update({"motor": np.full(4, u)}).ground)
    changes = 1 + np.count_nonzero(np.diff(values))
    assert changes == 25  # 2 s at 12.5 Hz


def test_wilson_interval():
    low, high = wilson(0, 10)
    assert low == 0.0 and 0.27 < high < 0.29
    low, high = wilson(10, 10)
    assert 0.71 < low < 0.73 and high == 1.0


def test_benchmark_takes_avoidance_overrides_and_names_a_bad_key(tmp_path):
    with pytest.raises(ValueError, match="repulsion.wall.radius"):
        benchmark(
            "wall",
            ["pf-oracle"],
            1,
            tmp_path,
            workers=1,
            config={"repulsion": {"wall": {"radius": 1.0}}},
            progress=False,
        )
    # senses: [] switches the wall push off, so the oracle field flies into the wall like the blind attraction
    blind = benchmark("wall", ["pf-oracle"], 1, tmp_path, workers=1, config={"senses": {"wall": []}}, progress=False)
    assert blind["pf-oracle"]["collision_rate"] == 1.0


def test_unknown_policy_and_missing_models_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown policy 'pf-magic'"):
        make_policy("pf-magic", "course", ENV_INFO)
    with pytest.raises(ValueError, match=r"pass --models DIR \(models= from Python"):
        make_policy("pf-dnn", "course", ENV_INFO)
    with pytest.raises(FileNotFoundError, match="ground"):
        make_policy("pf-dnn", "ground", ENV_INFO, models=tmp_path)
    (tmp_path / "data.parquet").write_bytes(b"PAR1")  # a file given for the folder is called one
    with pytest.raises(NotADirectoryError, match="data.parquet is a file: give the folder 'ipe-gym models --out'"):
        make_policy("pf-dnn", "ground", ENV_INFO, models=tmp_path / "data.parquet")
    with pytest.raises(ValueError, match=r"pass --agents DIR \(agents= from Python\)"):
        make_policy("ppo", "ground", ENV_INFO)
    with pytest.raises(FileNotFoundError, match="no trained agent"):
        make_policy("ppo", "ground", ENV_INFO, agents=tmp_path)


@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    train_models(out, trials=3, duration=20.0, networks=4, epochs=2, workers=1, progress=False)
    return out


def _same(a, b):
    """Equal summaries, where nan equals nan (a time to goal with no success)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def _mean_interval(values):
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return [math.nan] * 3
    if values.size == 1:
        return [values[0], math.nan, math.nan]
    half = stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size)
    return [values.mean(), values.mean() - half, values.mean() + half]


def _assert_summary_is_the_episodes(summary, episodes_csv, episodes):
    """Every number of the summary, recomputed from the per-episode rows the benchmark wrote."""
    rows = list(csv.DictReader(episodes_csv.open()))
    for name, entry in summary.items():
        mine = [r for r in rows if r["policy"] == name]
        assert len(mine) == entry["episodes"] == episodes
        success = [r["success"] == "True" for r in mine]
        collision = [r["collision"] == "True" for r in mine]
        assert entry["success_rate"] == sum(success) / episodes
        assert entry["collision_rate"] == sum(collision) / episodes
        np.testing.assert_allclose(entry["success_ci"], wilson(sum(success), episodes))
        np.testing.assert_allclose(entry["collision_ci"], wilson(sum(collision), episodes))
        np.testing.assert_allclose(entry["min_clearance"], _mean_interval([float(r["min_clearance"]) for r in mine]))
        reached = [r for r, ok in zip(mine, success) if ok]
        for key in ("time_to_goal", "path_length"):
            np.testing.assert_allclose(entry[key], _mean_interval([float(r[key]) for r in reached]))


def test_benchmark_oracle_beats_the_blind_attraction_on_the_ground_task(tmp_path):
    """On the ground task the straight line runs into the ramp, so over these seeds the blind
    attraction must always collide and the oracle field must always arrive."""
    summary = benchmark("ground", ["none", "pf-oracle"], 3, tmp_path, seed=0, workers=1, progress=False)
    _assert_summary_is_the_episodes(summary, tmp_path / "ground" / "episodes.csv", episodes=3)
    assert summary["none"]["collision_rate"] == 1.0 and summary["none"]["success_rate"] == 0.0
    assert summary["pf-oracle"]["success_rate"] == 1.0 and summary["pf-oracle"]["collision_rate"] == 0.0
    assert summary["pf-oracle"]["min_clearance"][0] > 3 * summary["none"]["min_clearance"][0]
    # the table prints the same rate and Wilson interval
    low, high = wilson(3, 3)
    oracle_row = next(
        line for line in (tmp_path / "ground" / "summary.md").read_text().splitlines() if "pf-oracle" in line
    )
    assert f"100 % [{100 * low:.0f}, {100 * high:.0f}]" in oracle_row


def test_benchmark_table_files_and_reproducibility(tmp_path, tiny_models):
    policies = ["none", "pf-oracle", "pf-dnn", "pf-power"]
    first = benchmark("course", policies, 2, tmp_path / "a", seed=3, workers=2, models=tiny_models, progress=False)
    second = benchmark("course", policies, 2, tmp_path / "b", seed=3, workers=1, models=tiny_models, progress=False)
    assert list(first) == policies and _same(second, first)
    folder = tmp_path / "a" / "course"
    _assert_summary_is_the_episodes(first, folder / "episodes.csv", episodes=2)
    for name in ("episodes.csv", "summary.csv", "summary.md", "summary.json", "trajectories.png"):
        assert (folder / name).stat().st_size > 0
    # same seed: same episodes whatever the number of workers
    assert (folder / "episodes.csv").read_bytes() == (tmp_path / "b" / "course" / "episodes.csv").read_bytes()
    rows = list(csv.DictReader((folder / "episodes.csv").open()))
    assert [int(r["seed"]) for r in rows if r["policy"] == "none"] == [3, 4]
    assert {(r["layout"], r["split"]) for r in rows} == {("-1", "")}  # a fixed scene has no layout
    assert not list(folder.glob("*.tmp*"))


def test_a_finished_benchmark_of_other_settings_is_refused_before_it_flies(tmp_path, cli_error):
    """Its files were replaced by any run into the same --out; the same command again still runs."""
    from ipe_gym.cli import main

    argv = ["benchmark", "--task", "ground", "--policies", "none", "--episodes", "1", "--workers", "1"]
    argv += ["--out", str(tmp_path)]
    assert main(argv) == 0
    folder = tmp_path / "ground"
    files = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    assert json.loads(files["run.json"])["episodes"] == 1
    for change, says in (
        (["--episodes", "2"], "episodes: 1 -> 2"),
        (["--seed", "5"], "seed: 0 -> 5"),
        (["--policies", "pf-oracle"], "policies:"),
    ):
        message = cli_error([*argv, *change])
        assert f"{folder} holds a finished benchmark of other settings ({says}" in message
        assert message.endswith("use another --out, or pass --overwrite to replace it")
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == files
    assert main(argv) == 0  # the same settings: flown again, the same files
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == files
    # several tasks: every folder is checked before any flies (ceiling would have flown first)
    message = cli_error([*argv[:2], "ceiling,ground", *argv[3:], "--seed", "5"])
    assert "ground holds a finished benchmark of other settings (seed: 0 -> 5" in message
    assert not (tmp_path / "ceiling").exists()
    # --overwrite replaces it
    assert main([*argv, "--seed", "5", "--overwrite"]) == 0
    assert json.loads((folder / "run.json").read_text())["seed"] == 5


def test_procedural_episodes_name_their_split_and_layout(tmp_path):
    """An id names one layout per split, so a row of episodes.csv names both: rows pooled from a
    train and a test run stay apart."""
    rows, starts = {}, {}
    for split in ("train", "test"):
        benchmark("procedural", ["none"], 2, tmp_path / split, seed=7, split=split, workers=1, progress=False)
        rows[split] = list(csv.DictReader((tmp_path / split / "procedural" / "episodes.csv").open()))
        env = gym.make("IPEProcedural-v0", layout_split=split)
        for row in rows[split]:
            env.reset(seed=int(row["seed"]))
            assert row["split"] == split and int(row["layout"]) == env.unwrapped.layout.layout_id
            starts[split, row["layout"]] = env.unwrapped.layout.start
        env.close()
    # the same seeds give the same ids in both splits, but different layouts: only the split tells them apart
    assert [r["layout"] for r in rows["train"]] == [r["layout"] for r in rows["test"]]
    for row in rows["test"]:
        assert not np.allclose(starts["train", row["layout"]], starts["test", row["layout"]])


def test_dnn_policy_senses_all_three_obstacles_on_the_course(tiny_models):
    policy = make_policy("pf-dnn", "course", ENV_INFO, models=tiny_models)
    env = gym.make("IPECourse-v0")
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    for _ in range(5):
        action = policy.act(obs)
        obs, *_ = env.step(action)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)
    assert all(np.isfinite(getattr(policy.last, o)) for o in ("ground", "ceiling", "wall"))


def test_video_of_an_episode(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # the video extra, in the test extra

    benchmark("ground", ["pf-oracle"], 1, tmp_path, workers=1, video=True, progress=False)
    folder = tmp_path / "ground"
    assert not (folder / "episode.gif").exists()  # MP4 is the default once imageio-ffmpeg is there
    steps = int(next(csv.DictReader((folder / "episodes.csv").open()))["steps"])
    reader = imageio_ffmpeg.read_frames(str(folder / "episode.mp4"))
    meta = next(reader)
    frames = [np.frombuffer(frame, np.uint8) for frame in reader]
    # the reset frame, then one every 4 control steps (the episode's rendering), at 10 fps
    assert len(frames) == 1 + steps // 4 and steps > 40
    assert meta["size"] == (360, 270) and meta["fps"] == 10
    assert np.std(frames[0]) > 10  # a rendered scene, not a blank picture


def test_saved_ppo_agent_loads_and_acts_in_the_benchmark(tmp_path):
    from ipe_gym.avoidance.agents import AgentPolicy
    from ipe_gym.avoidance.rl import train_agent

    agent = train_agent(
        "ppo",
        "IPEGroundAvoid-v0",
        tmp_path / "ppo_ground",
        timesteps=512,
        num_envs=2,
        hyperparameters={"n_steps": 128, "batch_size": 64, "n_epochs": 2},
        progress=False,
    )
    assert agent.is_file() and (tmp_path / "ppo_ground" / "learning_curve.csv").is_file()
    policy = AgentPolicy(tmp_path / "ppo_ground")
    env = gym.make("IPEGroundAvoid-v0")
    obs, info = env.reset(seed=0)
    for _ in range(20):
        action = policy.act(obs)
        # the policy's own action, unclipped, must already be a valid action of the env
        assert action.shape == (3,) and env.action_space.contains(action), action
        obs, *_ = env.step(action)
    summary = benchmark("ground", ["ppo"], 1, tmp_path / "bench", workers=1, agents=tmp_path, progress=False)
    assert summary["ppo"]["episodes"] == 1
