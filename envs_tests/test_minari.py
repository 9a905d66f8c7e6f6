"""The Minari export: a small collection written as a Minari dataset reads back equal to its Parquet,
its env is recovered and replays the episodes, and every user mistake is one error line."""

import json
import sys

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest

from ipe_gym.cli import main
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.trajectories import Surface, make_trajectory

minari = pytest.importorskip("minari")

from ipe_gym.data.minari_export import export_minari  # noqa: E402  (needs minari)

TINY = dict(trials=2, duration=2.0, seed=3, workers=1, progress=False)
DATASET_ID = "ipe/ceiling-sinusoid-v0"
OBSERVATIONS = {
    "motor": ("motor_1", "motor_2", "motor_3", "motor_4"),
    "motor_pairs": ("pair_12", "pair_34", "pair_14", "pair_23"),
    "acc": ("acc_x", "acc_y", "acc_z"),
    "gyro": ("gyro_x", "gyro_y", "gyro_z"),
    "att_err": ("att_err_roll", "att_err_pitch", "att_err_yaw"),
}
ACTIONS = ("action_1", "action_2", "action_3")
# the info key of every other column (the env's info names), written out here, not taken from the exporter
INFOS = {
    "position": ("x", "y", "z"),
    "velocity": ("vx", "vy", "vz"),
    "attitude": ("roll", "pitch", "yaw"),
    "thrust_ratio": ("thrust_ratio_1", "thrust_ratio_2", "thrust_ratio_3", "thrust_ratio_4"),
    "wall_direction": ("wall_dir_x", "wall_dir_y", "wall_dir_z"),
    **{name: (name,) for name in ("d_ground", "d_ceiling", "d_wall", "time", "collision", "zone", "step")},
}


@pytest.fixture(scope="module")
def parquet(tmp_path_factory):
    return collect("IPECeiling-v0", tmp_path_factory.mktemp("minari") / "ceiling.parquet", **TINY)


@pytest.fixture
def root(tmp_path, monkeypatch):
    """A Minari root of the test's own, which minari.load_dataset reads."""
    folder = tmp_path / "minari_root"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(folder))
    return folder


def _flown_paths(metadata):
    """The setpoint path of each trial, from the trajectory generator and the trial seeds."""
    env = gym.make(metadata["env_id"], scene=metadata["scene"], config=metadata["config"]).unwrapped
    sim = env.simulator
    surface = Surface.from_config(env.config, metadata["surface"], sim.rotor_radius, sim.scene.layout.rotor_positions)
    steps = int(round(metadata["duration"] / sim.control_dt))
    trajectory = make_trajectory(metadata["trajectory"], **metadata["trajectory_params"])
    paths = [
        trajectory(surface, np.random.default_rng(traj_seed), steps, sim.control_dt)[0]
        for _, traj_seed in metadata["trial_seeds"]
    ]
    env.close()
    return paths, sim.control_dt, env.max_speed


def assert_equals_parquet(dataset, path):
    """Every observation, action, reward, termination and info array of ``dataset`` equals the Parquet's."""
    data = read_dataset(path)
    columns = data.columns
    covered = {"trial", *ACTIONS, "reward", "terminated"} | {
        c for names in (*OBSERVATIONS.values(), *INFOS.values()) for c in names
    }
    assert covered == set(columns)  # every column of the Parquet is somewhere in the Minari dataset
    trials = np.unique(columns["trial"])
    assert dataset.total_episodes == len(trials) == data.metadata["trials"]
    assert dataset.total_steps == len(data) - len(trials)  # each trial's reset row is no step
    for episode in dataset.iterate_episodes():
        rows = np.flatnonzero(columns["trial"] == episode.id)
        assert sorted(episode.observations) == sorted(OBSERVATIONS)
        for key, names in OBSERVATIONS.items():
            expected = np.stack([columns[n][rows] for n in names], axis=1)
            assert episode.observations[key].dtype == np.float32
            np.testing.assert_array_equal(episode.observations[key], expected)
        np.testing.assert_array_equal(episode.actions, np.stack([columns[n][rows[1:]] for n in ACTIONS], axis=1))
        np.testing.assert_array_equal(episode.rewards, columns["reward"][rows[1:]])
        np.testing.assert_array_equal(episode.terminations, columns["terminated"][rows[1:]])
        ended_by_env = bool(columns["terminated"][rows[-1]])
        assert episode.truncations.tolist() == [False] * (len(rows) - 2) + [not ended_by_env]
        assert sorted(episode.infos) == sorted(INFOS)
        for key, names in INFOS.items():
            expected = np.stack([columns[n][rows] for n in names], axis=1)
            got = episode.infos[key]
            np.testing.assert_array_equal(got if got.ndim == 2 else got[:, None], expected)
            assert got.dtype == expected.dtype and got.shape[0] == len(rows)


def test_a_collection_records_the_actions_it_flew(parquet):
    data = read_dataset(parquet)
    columns = data.columns
    paths, dt, max_speed = _flown_paths(data.metadata)
    for trial, path in enumerate(paths):
        rows = np.flatnonzero(columns["trial"] == trial)
        actions = np.stack([columns[n][rows] for n in ACTIONS], axis=1)
        assert np.isnan(actions[0]).all()  # the reset row: no action led to it
        np.testing.assert_array_equal(actions[1:], ((path[1:] - path[:-1]) / dt / max_speed).astype(np.float32))
        assert not columns["terminated"][rows].any() and not columns["reward"][rows].any()  # a sensing env: reward 0


def test_export_round_trips_to_the_parquet_and_recovers_the_env(parquet, root):
    folder = export_minari(parquet, DATASET_ID, root=root)
    assert folder == root.resolve() / "ipe" / "ceiling-sinusoid-v0"
    assert DATASET_ID in minari.list_local_datasets()
    dataset = minari.load_dataset(DATASET_ID)
    assert_equals_parquet(dataset, parquet)
    metadata = read_dataset(parquet).metadata
    assert dataset.storage.metadata["ipe_gym"] == json.loads(json.dumps(metadata))  # provenance travels along

    env = dataset.recover_environment()
    assert env.spec.id == "IPECeiling-v0" and env.spec.max_episode_steps == 40  # the collection's 2 s at 20 Hz
    assert env.spec.kwargs == {"scene": "ceiling", "config": metadata["config"]}
    assert env.observation_space == dataset.observation_space and env.action_space == dataset.action_space
    # the recovered env is the one that flew: reset as the collection did, it replays an episode exactly
    paths, _, _ = _flown_paths(metadata)
    for episode, path in zip(dataset.iterate_episodes(), paths, strict=True):
        (seed_info,) = dataset.storage.get_episode_metadata([episode.id])
        assert seed_info["seed"] == metadata["trial_seeds"][episode.id][0]
        obs, info = env.reset(seed=seed_info["seed"], options={"position": tuple(path[0])})
        for key in obs:
            np.testing.assert_array_equal(obs[key], episode.observations[key][0])
        for k, action in enumerate(episode.actions):
            obs, reward, terminated, truncated, info = env.step(action)
            assert info["d_ceiling"] == episode.infos["d_ceiling"][k + 1] and reward == episode.rewards[k]
        for key in obs:
            np.testing.assert_array_equal(obs[key], episode.observations[key][-1])
        assert truncated and not terminated  # the time limit is the collection's duration
    env.close()


def test_collect_writes_minari_directly(parquet, root, capsys):
    args = [
        "collect",
        "--env",
        "IPECeiling-v0",
        "--trials",
        "2",
        "--duration",
        "2",
        "--seed",
        "3",
        "--workers",
        "1",
        "--format",
        "minari",
        "--minari-root",
        str(root),
    ]
    assert main(args) == 0
    assert f"wrote Minari dataset {DATASET_ID}" in capsys.readouterr().out
    # the same flights as the Parquet of the same arguments; the staging Parquet is gone
    assert_equals_parquet(minari.load_dataset(DATASET_ID), parquet)
    assert [p.name for p in root.iterdir()] == ["ipe"]
    # a second run is refused before it flies anything
    assert main(args) == 2
    assert "exists" in capsys.readouterr().err


def test_export_mistakes_are_one_error_line(parquet, root, tmp_path, cli_error):
    export = ["export", "minari", "--root", str(root)]
    not_parquet = tmp_path / "notes.parquet"
    not_parquet.write_text("hello")
    assert "is not an ipe-gym dataset" in cli_error([*export, str(not_parquet)])
    foreign = tmp_path / "foreign.parquet"
    pq.write_table(pq.read_table(parquet).replace_schema_metadata({}), foreign)
    assert "is not an ipe-gym dataset" in cli_error([*export, str(foreign)])
    assert "does not exist" in cli_error([*export, str(tmp_path / "missing.parquet")])
    for bad in ("ipe/ceiling", "ipe/../x-v0", "my dataset-v0"):
        assert "bad Minari dataset id" in cli_error([*export, str(parquet), "--dataset-id", bad])
    older = tmp_path / "older.parquet"  # a dataset of before the steps were recorded
    pq.write_table(pq.read_table(parquet).drop_columns([*ACTIONS, "reward", "terminated"]), older)
    message = cli_error([*export, str(older)])
    assert "action_1" in message and "collect it again" in message
    real = tmp_path / "real.parquet"  # as 'ipe-gym import crazyflie' writes a real flight: no env stepped
    metadata = {**read_dataset(parquet).metadata, "env_id": None, "source": "crazyflie"}
    pq.write_table(pq.read_table(parquet).replace_schema_metadata({"ipe_gym": json.dumps(metadata)}), real)
    assert "flown by no env (source: crazyflie)" in cli_error([*export, str(real), "--dataset-id", "ipe/real-v0"])
    assert not root.exists()  # every mistake is refused before anything is written

    assert main([*export, str(parquet), "--author", "first"]) == 0
    assert "exists" in cli_error([*export, str(parquet)])
    assert main([*export, str(parquet), "--overwrite", "--author", "second"]) == 0
    assert minari.load_dataset(DATASET_ID).storage.metadata["author"] == {"second"}
    assert sorted(p.name for p in root.iterdir()) == ["ipe"]  # no staging folder left behind


def test_a_guided_collection_exports_the_tasks_rewards_and_env(tmp_path, root):
    from ipe_gym.avoidance.flights import collect_guided

    path = collect_guided("IPEProcedural-v0", tmp_path / "guided.parquet", episodes=1, seed=3, progress=False)
    folder = export_minari(path, root=root)  # the default id
    assert folder.relative_to(root.resolve()).as_posix() == "ipe/procedural-guided-pf-oracle-v0"
    dataset = minari.load_dataset("ipe/procedural-guided-pf-oracle-v0")
    assert_equals_parquet(dataset, path)
    episode = next(dataset.iterate_episodes())
    assert episode.rewards.sum() != 0 and episode.terminations[-1]  # the task's reward; the goal ends it
    env = dataset.recover_environment()
    assert env.spec.kwargs["layout_split"] == "train" and env.spec.max_episode_steps == 1600
    # a goal task observes more than a dataset records: the export's space is the recorded channels
    assert set(env.observation_space) - set(dataset.observation_space) == {"goal_delta", "velocity", "attitude"}
    obs, _ = env.reset(seed=3)  # episode k of a guided collection is reset with seed + k
    for action in episode.actions:
        obs, reward, terminated, _, _ = env.step(action)
    for key in dataset.observation_space:
        np.testing.assert_array_equal(obs[key], episode.observations[key][-1])
    assert terminated and reward == episode.rewards[-1]
    env.close()


def test_without_minari_the_export_names_the_extra(parquet, tmp_path, monkeypatch, cli_error):
    monkeypatch.setitem(sys.modules, "minari", None)  # import minari now fails, as without the extra
    for argv in (
        ["export", "minari", str(parquet), "--root", str(tmp_path / "root")],
        ["collect", "--trials", "1", "--duration", "1", "--format", "minari", "--minari-root", str(tmp_path / "root")],
    ):
        assert 'pip install "ipe-gym[minari]"' in cli_error(argv)
    assert not (tmp_path / "root").exists()  # refused before flying or writing anything
