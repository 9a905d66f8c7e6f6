"""The temporal estimator: its data, training pieces, online = offline, pf-temporal and the `models` recipe
(its flights and inputs: test_temporal_inputs.py; the streaming kernels at the default size:
test_temporal_online.py)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from rest_pose import REST_YAW_ATOL

import ipe_gym  # noqa: F401
from ipe_gym.data.collection import FlightRecorder, collect, read_dataset
from ipe_gym.envs.channels import columns_of
from ipe_gym.learning.temporal import (
    TemporalEstimate,
    TemporalEstimator,
    TemporalNet,
    TemporalSettings,
    _loss,
    train_temporal,
)
from ipe_gym.learning.temporal_calibration import coverage, fit_temperature
from ipe_gym.learning.temporal_evaluation import CLASSES, confusion, nearest_class
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS, SIDE_SHIFT_COLUMNS, STIFFNESS_COLUMNS, windowed_data
from ipe_gym.learning.temporal_online import OnlineTemporal

CHANNELS = {"observations": {"channels": list(DEFAULT_CHANNELS)}}
TINY = TemporalSettings(epochs=1, members=2, hidden=4, kernel=2, window_s=0.5, batch_size=64, stride=3)


@pytest.fixture(scope="module")
def wall_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("temporal") / "wall.parquet"
    collect(
        "IPEWall-v0",
        out,
        trajectory="manoeuvre",
        trials=4,
        duration=4.0,
        seed=1,
        workers=1,
        trajectory_params={"near": 2.0, "far": 6.0},
        config=CHANNELS,
        yaws=[0.0, 90.0],
        progress=False,
    )
    return read_dataset(out)


def test_collect_records_the_flight_channels_yaws_and_wall_labels(wall_data):
    columns = wall_data.columns
    for names in columns_of(DEFAULT_CHANNELS).values():
        assert all(name in columns for name in names)
    first = columns["step"] == 0
    np.testing.assert_allclose(columns["yaw"][first], np.radians([0.0, 90.0, 0.0, 90.0]), rtol=0, atol=REST_YAW_ATOL)
    assert wall_data.metadata["yaws"] == [0.0, 90.0]
    direction = np.stack([columns[f"wall_dir_{a}"] for a in "xyz"], axis=1)
    near = columns["d_wall"] < wall_data.metadata["d_max"] - 1e-6
    assert near.all()  # the manoeuvre keeps within 6R of the wall
    np.testing.assert_allclose(np.linalg.norm(direction, axis=1), 1.0, atol=1e-6)
    data = windowed_data([wall_data], columns_of(DEFAULT_CHANNELS))
    # the wall side in the heading frame turns with the yaw: the same wall is ahead at yaw 0, to the left at 90
    rows0, rows90 = np.flatnonzero(columns["trial"] == 0), np.flatnonzero(columns["trial"] == 1)
    assert np.argmax(np.abs(data.wall_side[rows0].mean(axis=0))) != np.argmax(
        np.abs(data.wall_side[rows90].mean(axis=0))
    )


def test_a_dataset_without_the_channels_is_refused_with_the_fix(tmp_path):
    out = tmp_path / "plain.parquet"
    collect("IPEGround-v0", out, trials=2, duration=1.0, workers=1, progress=False)
    with pytest.raises(ValueError, match="--channels motor,motor_pairs"):
        windowed_data([read_dataset(out)], columns_of(DEFAULT_CHANNELS))


def test_windows_repeat_a_trials_first_row(wall_data):
    data = windowed_data([wall_data], columns_of(DEFAULT_CHANNELS))
    start = np.flatnonzero(wall_data.columns["trial"] == 2)[0]
    windows = data.windows(np.array([start, start + 2]), 4)
    np.testing.assert_array_equal(windows[0], np.repeat(data.inputs[start][None], 4, axis=0))
    np.testing.assert_array_equal(windows[1, :2], np.repeat(data.inputs[start][None], 2, axis=0))
    np.testing.assert_array_equal(windows[1, 2:], data.inputs[start + 1 : start + 3])


def test_an_estimator_from_before_the_side_shift_loads_without_it(tiny_estimator, wall_data, tmp_path):
    """A checkpoint whose settings predate side_shift reads the raw channels only, as it was trained."""
    channels = columns_of(DEFAULT_CHANNELS)
    data = windowed_data([wall_data], channels)
    rows = np.arange(0, len(data.group), 5)
    old = train_temporal(
        data,
        rows,
        channels,
        wall_data.metadata["d_max"],
        20.0,
        TINY.model_copy(update={"side_shift": False, "relative_motors": False}),
        progress=False,
    )
    path = old.save(tmp_path / "old.pt")
    saved = torch.load(path, weights_only=True)
    for newer in ("side_shift", "relative_motors", "reference_s", "stiffness_s"):  # settings added since
        del saved["settings"][newer]
    torch.save(saved, path)
    loaded = TemporalEstimator.load(path)
    assert loaded.shift is None and loaded.relative == () and loaded.stiffness is None
    assert loaded.features == loaded.columns
    assert loaded.reference_count == 1  # an older side shift subtracted the first row alone
    windows = data.windows(rows, old.window)
    np.testing.assert_array_equal(loaded.predict(windows).log_mean, old.predict(windows).log_mean)
    new, _ = tiny_estimator
    assert new.features[-2:] == SIDE_SHIFT_COLUMNS and len(new.input_mean) == len(new.columns) + 2
    with pytest.raises(ValueError, match="reads each window's reference"):
        new.predict(windows)
    with pytest.raises(ValueError, match="reads no stiffness input"):  # given to one that does not read it
        new.predict(
            windows, data.reference_windows(rows, old.window, 1), stiffness=np.zeros((len(rows), old.window, 2))
        )


def test_the_censored_likelihood_pushes_beyond_the_cap():
    """A target at the cap ('nothing within d_max') rewards a mean beyond it and never a distance below."""
    sigma = torch.zeros(1, 1, 3)
    censored, has_wall, side = torch.ones(1, 3, dtype=torch.bool), torch.zeros(1), torch.zeros(1, 1, 2)
    losses = [
        _loss(torch.full((1, 1, 3), mu), sigma, side, torch.zeros(1, 3), censored, torch.zeros(1, 2), has_wall)
        for mu in (-1.0, 0.0, 1.0, 3.0)
    ]
    assert losses[0] > losses[1] > losses[2] > losses[3]
    exact = ~censored
    at = [
        _loss(torch.full((1, 1, 3), mu), sigma, side, torch.full((1, 3), -1.0), exact, torch.zeros(1, 2), has_wall)
        for mu in (-2.0, -1.0, 0.0)
    ]
    assert at[1] < at[0] and at[1] < at[2]


def test_the_temperature_recovers_a_misscaled_sigma():
    rng = np.random.default_rng(0)
    n, cap = 20000, 0.5
    truth_log = rng.uniform(-2.5, -0.5, (n, 3))
    noise = 0.3 * rng.standard_normal((n, 3))
    estimate = TemporalEstimate(
        truth_log + noise, np.full((n, 3), 0.15), np.zeros((n, 2)), np.zeros((1, n, 3)), cap, 1.6448536
    )
    distance = cap * np.exp(truth_log)
    np.testing.assert_allclose(coverage(estimate, distance), 0.59, atol=0.02)  # P(|Z| < 1.645 / 2)
    temperature = fit_temperature(estimate, distance, 0.9)
    np.testing.assert_allclose(temperature, 2.0, rtol=0.05)
    np.testing.assert_allclose(coverage(estimate.scaled(temperature), distance), 0.9, atol=0.01)


def test_confusion_counts_nearest_surfaces():
    distance = np.array([[0.05, 0.5, 0.5], [0.5, 0.05, 0.5], [0.5, 0.5, 0.1], [0.5, 0.5, 0.5], [0.08, 0.06, 0.5]])
    true = nearest_class(distance, 0.19)
    np.testing.assert_array_equal(true, [0, 1, 2, 3, 1])
    matrix = confusion(true, np.array([0, 0, 2, 3, 1]))
    assert matrix.shape == (len(CLASSES), len(CLASSES))
    np.testing.assert_allclose(matrix[1], [0.5, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(matrix[0], [1.0, 0.0, 0.0, 0.0])


def test_wall_side_errors_are_angles_per_dataset_near_a_wall_only():
    """The side table's angles are the unsigned turn from the true side to the estimate, whatever
    their lengths; rows farther than ``near`` or without a labelled side are left out."""
    from ipe_gym.learning.temporal_evaluation import side_error_deg, side_turn_deg, wall_side_table

    turn = np.radians([10.0, -30.0, 170.0, -170.0])
    true = np.tile([1.0, 0.0], (4, 1))
    estimated = 0.3 * np.stack([np.cos(turn), np.sin(turn)], axis=1)
    np.testing.assert_allclose(side_error_deg(estimated, true), [10.0, 30.0, 170.0, 170.0], atol=1e-9)
    np.testing.assert_allclose(side_turn_deg(estimated, true), [10.0, -30.0, 170.0, -170.0], atol=1e-9)
    true = np.array([[0.0, 1.0]] * 5 + [[1.0, 0.0]] * 3 + [[0.0, 0.0]])
    estimated = np.array([[np.sin(a), np.cos(a)] for a in np.radians([0, 10, 20, 30, 40])] + [[0.0, 1.0]] * 4)
    d_wall = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.1])  # row 7: too far; row 8: no side
    source = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1])
    table = wall_side_table(estimated, true, d_wall, source, ["near", "beside", "empty"], near=0.19)
    assert set(table) == {"near", "beside"}  # "empty" has no rows
    assert table["near"] == {"rows": 5, "median_deg": 20.0, "p90_deg": 36.0}
    assert table["beside"] == {"rows": 2, "median_deg": 90.0, "p90_deg": 90.0}


@pytest.fixture(scope="module")
def tiny_estimator(wall_data, tmp_path_factory):
    torch.set_num_threads(1)
    channels = columns_of(DEFAULT_CHANNELS)
    data = windowed_data([wall_data], channels)
    estimator = train_temporal(
        data, np.arange(len(data.group)), channels, wall_data.metadata["d_max"], 20.0, TINY, progress=False
    )
    path = estimator.save(tmp_path_factory.mktemp("models") / "temporal" / "estimator.pt")
    return estimator, path


def test_a_saved_estimator_predicts_the_same_and_a_damaged_one_is_named(tiny_estimator, wall_data, tmp_path):
    estimator, path = tiny_estimator
    loaded = TemporalEstimator.load(path)
    data = windowed_data([wall_data], columns_of(DEFAULT_CHANNELS))
    rows = np.arange(0, len(data.group), 7)
    a, b = estimator.predict_rows(data, rows), loaded.predict_rows(data, rows)
    np.testing.assert_array_equal(a.log_mean, b.log_mean)
    np.testing.assert_array_equal(a.log_sigma, b.log_sigma)
    np.testing.assert_array_equal(loaded.temperature, estimator.temperature)
    assert estimator.lag is not None and loaded.lag.tolist() == estimator.lag.tolist()
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="not a readable temporal estimator"):
        TemporalEstimator.load(bad)
    with pytest.raises(FileNotFoundError, match="ipe-gym models"):
        TemporalEstimator.load(tmp_path / "none.pt")


def test_grouped_members_are_independent_networks():
    """Member m's outputs depend on member m's weights only: the grouped convolutions keep them apart."""
    torch.manual_seed(0)
    net = TemporalNet(5, TemporalSettings(members=3, hidden=4, kernel=2))
    x = torch.randn(2, 5, 20)
    before = net(x)[0].detach().clone()
    with torch.no_grad():
        net.body[0].weight[4:8] += 1.0  # the first layer's filters of member 1 (hidden 4 per member)
    after = net(x)[0]
    assert torch.equal(before[0], after[0]) and torch.equal(before[2], after[2])
    assert not torch.equal(before[1], after[1])


@pytest.mark.parametrize("variant", ["raw", "relative_motors", "stiffness"])
def test_online_equals_offline_across_a_vector_env(tiny_estimator, wall_data, variant):
    """Estimates in the loop, batched over 3 vehicles, equal the offline path on the recorded data (to
    float rounding: the online path convolves one column at a time), with the motors read raw, less
    each vehicle's reference, or with the stiffness inputs; the references and the stiffness inputs
    themselves are bitwise the offline tables'."""
    estimator, _ = tiny_estimator
    if variant != "raw":
        channels = columns_of(DEFAULT_CHANNELS)
        data = windowed_data([wall_data], channels)
        update = {"relative_motors": True} if variant == "relative_motors" else {"stiffness_s": 0.5}
        estimator = train_temporal(
            data,
            np.arange(len(data.group)),
            channels,
            wall_data.metadata["d_max"],
            20.0,
            TINY.model_copy(update=update),
            progress=False,
        )
        assert len(estimator.relative) == (8 if variant == "relative_motors" else 0)
        assert estimator.features[-2:] == (STIFFNESS_COLUMNS if variant == "stiffness" else SIDE_SHIFT_COLUMNS)
    vec = gym.make_vec(
        "IPEWall-v0", num_envs=3, vectorization_mode="vector_entry_point", config=CHANNELS, max_episode_steps=None
    )
    obs, info = vec.reset(seed=[4, 5, 6])
    online = OnlineTemporal(estimator, n=3)
    steps = 30
    recorder = FlightRecorder(vec.unwrapped, steps + 1)
    recorder.record(0, obs, info)
    online.push(obs)
    live = [online.estimate()]
    rng = np.random.default_rng(0)
    for k in range(steps):
        obs, _, _, _, info = vec.step(rng.uniform(-0.5, 0.5, (3, 3)).astype(np.float32))
        recorder.record(k + 1, obs, info)
        online.push(obs)
        live.append(online.estimate())
    vec.close()

    import pyarrow as pa

    from ipe_gym.data.collection import Dataset

    tables = pa.concat_tables([recorder.table(i, steps + 1, i) for i in range(3)])
    dataset = Dataset({name: tables.column(name).to_numpy() for name in tables.column_names}, {})
    data = windowed_data([dataset], estimator.channels)
    for i in range(3):
        rows = np.flatnonzero(dataset.columns["trial"] == i)
        offline = estimator.predict_rows(data, rows)
        table = data.reference_table(estimator.reference_count)  # the mean of the first 20 of 31 rows
        np.testing.assert_array_equal(online.reference.value[i], table[rows[-1]])
        if variant == "stiffness":  # over the last 10 rows, so the first row reads only itself repeated
            stiffness = data.stiffness_table(estimator.stiffness, estimator.stiffness_span, 0.05)
            # a constant velocity integrates to a line, which the fit's trend removes up to rounding
            assert stiffness[rows[-1], 1] > 0 and stiffness[rows[0], 1] < 1e-12
            np.testing.assert_array_equal(online.stiffness.value[i], stiffness[rows[-1]])
        np.testing.assert_allclose(np.array([e.log_mean[i] for e in live]), offline.log_mean, rtol=0, atol=1e-5)
        np.testing.assert_allclose(np.array([e.wall_side[i] for e in live]), offline.wall_side, rtol=0, atol=1e-5)


def test_online_refuses_a_network_whose_activations_its_compiled_push_does_not_compute(tiny_estimator):
    estimator, _ = tiny_estimator
    changed = copy.deepcopy(estimator)
    changed.net.body[1] = torch.nn.GELU(approximate="tanh")
    with pytest.raises(ValueError, match="exact GELU"):
        OnlineTemporal(changed)


def test_online_names_a_missing_channel(tiny_estimator):
    estimator, _ = tiny_estimator
    env = gym.make("IPEWall-v0")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="setpoint_error"):
        OnlineTemporal(estimator).push(obs)


def test_a_residual_agents_pf_temporal_base_flies_as_the_benchmark_flies_pf_temporal(tiny_estimator):
    """With no correction, the training env's vehicles fly pf-temporal's benchmark episodes, which
    observe the estimator's channels: each vehicle has its own estimator window and memory."""
    pytest.importorskip("stable_baselines3")
    from ipe_gym.avoidance.episodes import run_episode
    from ipe_gym.avoidance.residual import ResidualBase
    from ipe_gym.avoidance.sb3_env import SB3VectorEnv

    models = tiny_estimator[1].parent.parent
    base = ResidualBase("pf-temporal", "wall", models, n=2)
    env = SB3VectorEnv("IPEWallAvoid-v0", 2, residual=base, seed=20)
    env.reset()
    positions = []
    for _ in range(60):
        _, _, done, infos = env.step(np.zeros((2, 3), np.float32))
        assert not done.any()
        positions.append([info["position"] for info in infos])
    env.close()
    for i in range(2):
        result, _ = run_episode("wall", "pf-temporal", 20, i, models=models)
        np.testing.assert_array_equal(np.array(positions)[:, i], result.trajectory[1:61])


def test_pf_temporal_flies_with_the_channels_it_needs(tiny_estimator, tmp_path):
    from ipe_gym.avoidance.episodes import run_episode, task_env_info
    from ipe_gym.avoidance.policies import make_policy

    _, path = tiny_estimator
    models = path.parent.parent
    result, _ = run_episode("wall", "pf-temporal", 0, 0, models=models)
    assert result.steps > 10
    policy = make_policy(
        "pf-temporal-mean",
        "wall",
        task_env_info("wall"),
        models=models,
        config={"policies": {"pf-temporal-mean": {"dither": 0.0}}},
    )
    assert policy.source.k == 0.0 and policy.sensing_channels == DEFAULT_CHANNELS
    # the surface memory by default, its lag the estimator's fitted one, in 20 Hz steps
    lagged = TemporalEstimator.load(path)
    lagged.lag = np.array([0.25, 0.15, 0.7])
    lagged.save(tmp_path / "models" / "temporal" / "estimator.pt")
    plain = make_policy("pf-temporal", "wall", task_env_info("wall"), models=tmp_path / "models")
    assert plain.dither == 0.01  # its recipe records no dither: it flew the 1 cm of before the option
    assert plain.source.memory.hold == 1.0 and set(plain.source.memory.lag_steps.values()) == {0}  # default off
    memory = make_policy(
        "pf-temporal",
        "wall",
        task_env_info("wall"),
        models=tmp_path / "models",
        config={"policies": {"pf-temporal": {"compensate_lag": True}}},
    ).source.memory
    assert memory.hold == 1.0 and memory.lag_steps == {"ground": 5, "ceiling": 3, "wall": 14}
    with pytest.raises(FileNotFoundError, match="no temporal estimator"):
        make_policy("pf-temporal", "wall", task_env_info("wall"), models=models.parent)
    with pytest.raises(ValueError, match="policies.pf-temporal.k"):
        make_policy(
            "pf-temporal", "wall", task_env_info("wall"), models=models, config={"policies": {"pf-temporal": {"k": -1}}}
        )


def test_a_pilot_that_dithers_on_its_own_gets_no_second_dither(tiny_estimator, tmp_path):
    """``collect --pilot pf-temporal``: the policy flies its estimator's dither (here 1 cm, recorded as
    ``pilot_dither``) and collect adds none. Without the wander the vertical action sent is the
    field's plus the policy's own dither, 2 pi 0.5 Hz 0.01 m cos(pi t) in units of the 0.25 m/s
    cap, in phase with the episode's start; collect's own dither would add one at a random phase.
    A nonzero --dither is refused."""
    from ipe_gym.avoidance.episodes import task_env_info
    from ipe_gym.avoidance.flights import collect_guided

    _, path = tiny_estimator
    models, out = path.parent.parent, tmp_path / "guided.parquet"
    collect_guided("IPEWallAvoid-v0", out, pilot="pf-temporal", episodes=1, models=models, wander=0.0, progress=False)
    data = read_dataset(out)
    assert data.metadata["dither"] == 0.0 and data.metadata["pilot_dither"] == 0.01
    assert "setpoint_error" in data.metadata["channels"] and "sp_err_up" in data.columns  # what the pilot reads
    sent = data.columns["action_3"][1:]  # the reset row has no action
    rows = 40 * (len(sent) // 40)  # whole 2 s periods at 20 Hz (the tiny estimator's field meets the
    assert rows >= 40  # wall within seconds)
    t, up = np.arange(rows) / 20.0, sent[:rows] - sent[:rows].mean()
    dither = 2 * np.pi * 0.5 * 0.01 / task_env_info("wall")["max_speed"]
    in_phase, quadrature = 2 * np.mean(up * np.cos(np.pi * t)), 2 * np.mean(up * np.sin(np.pi * t))
    assert in_phase == pytest.approx(dither, rel=0.1) and abs(quadrature) < 0.1 * dither
    with pytest.raises(ValueError, match="flies its own 0.01 m dither, and --dither 0.015 would add a second"):
        collect_guided("IPEWallAvoid-v0", tmp_path / "x.parquet", pilot="pf-temporal", models=models, dither=0.015)
    assert not (tmp_path / "x.parquet").exists()


def test_pf_temporal_caps_its_own_attraction_and_no_other_policy(tiny_estimator):
    """``policies.pf-temporal.max_speed`` (0.10 m/s unless set; null: ``attraction.max_speed``)
    caps that policy's approach; the other field policies keep ``attraction.max_speed``, and a cap
    that is no speed is named by its dotted key."""
    from ipe_gym.avoidance.episodes import task_env_info
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.avoidance.potential_field import Distances

    _, path = tiny_estimator
    models, info = path.parent.parent, task_env_info("wall")
    config = {"policies": {"pf-temporal": {"max_speed": 0.05, "dither": 0.0}}}
    cautious = make_policy("pf-temporal", "wall", info, models=models, config=config)
    oracle = make_policy("pf-oracle", "wall", info, config=config)
    assert cautious.field.max_speed == 0.05 and oracle.field.max_speed == 0.15  # assets/avoidance.yaml
    assert make_policy("pf-temporal-mean", "wall", info, models=models).field.max_speed == 0.10
    shared = {"policies": {"pf-temporal": {"max_speed": None}}}
    assert make_policy("pf-temporal", "wall", info, models=models, config=shared).field.max_speed == 0.15
    # nothing sensed, a goal 2 m away: the attraction alone, capped, in units of the env's speed
    far_goal = np.array([2.0, 0.0, 0.0])
    speed = np.linalg.norm(cautious.field.action(far_goal, Distances(), info["max_speed"]))
    assert speed * info["max_speed"] == pytest.approx(0.05, rel=1e-6)
    with pytest.raises(ValueError, match="policies.pf-temporal.max_speed"):
        make_policy("pf-temporal", "wall", info, models=models, config={"policies": {"pf-temporal": {"max_speed": 0}}})


def test_models_trains_the_adopted_recipe_by_default():
    """`ipe-gym models` and train_estimators default to the 1.5 cm dither and the 3 s stiffness
    (docs/temporal/report.md, "A larger dither and the stiffness"); TemporalSettings keeps 0, what
    checkpoints from before the setting load with."""
    import inspect

    from ipe_gym.avoidance.models import train_estimators, train_temporal_model
    from ipe_gym.cli import build_parser

    args = build_parser().parse_args(["models", "--out", "m"])
    assert (args.temporal_dither, args.temporal_stiffness) == (0.015, 3.0)
    defaults = inspect.signature(train_estimators).parameters
    assert (defaults["temporal_dither"].default, defaults["temporal_stiffness_s"].default) == (0.015, 3.0)
    assert inspect.signature(train_temporal_model).parameters["dither"].default == 0.015
    assert TemporalSettings().stiffness_s == 0.0
    assert not args.temporal_validation_by_dataset and not TemporalSettings().validation_by_dataset


def test_a_recipe_names_its_datasets_relative_to_the_models_folder_and_reads_old_absolute_ones():
    """A recipe stored with absolute paths (before) is read relative to its own folder, so a folder
    trained elsewhere compares equal to the same recipe here."""
    from ipe_gym.avoidance.temporal_recipe import dataset_names

    here = [Path("/data/runs/m2/temporal/data/ground.parquet"), Path("/data/runs/m2/ceiling/data.parquet")]
    assert dataset_names(here, "/data/runs/m2") == ["temporal/data/ground.parquet", "ceiling/data.parquet"]
    stored = ["/elsewhere/models49/temporal/data/ground.parquet", "/elsewhere/models49/ceiling/data.parquet"]
    assert dataset_names(stored) == dataset_names(here, "/data/runs/m2")
    assert dataset_names(["temporal/data/ground.parquet"]) == ["temporal/data/ground.parquet"]  # stored relative


def test_validation_trials_are_drawn_per_dataset_when_asked():
    """``validation_by_dataset``: a fifth of each dataset's trials (20 of 100, 1 of 7), where the draw
    from all 107 at once (the default, as before) may take most of the small one's."""
    from ipe_gym.learning.temporal import _validation_trials

    group = np.repeat(np.arange(107), 5)
    source, rows = (group >= 100).astype(int), np.arange(len(group))
    fit, val = _validation_trials(group, rows, 0.2, np.random.default_rng(1), source)
    held = np.unique(group[val])
    assert np.sum(held < 100) == 20 and np.sum(held >= 100) == 1
    assert np.intersect1d(fit, val).size == 0 and len(fit) + len(val) == len(rows)
    _, val = _validation_trials(group, rows, 0.2, np.random.default_rng(1))
    expected = np.random.default_rng(1).permutation(np.arange(107))[:21]  # the draw before the option
    np.testing.assert_array_equal(np.unique(group[val]), np.sort(expected))


def test_a_dither_beyond_the_velocity_cap_is_refused_before_any_flight(tmp_path):
    """0.02 m at 0.5 Hz is 0.063 m/s on top of the manoeuvres' 0.2, over the env's 0.25 m/s cap: the
    Python API refuses it before the DNNs' flights, not after them."""
    from ipe_gym.avoidance.models import train_estimators

    for bad in (0.02, -0.001, float("nan"), True):
        with pytest.raises(ValueError, match="dither must be a number of metres in \\[0, 0.015\\]"):
            train_estimators(tmp_path / "m", temporal_dither=bad, progress=False)
    assert not (tmp_path / "m").exists()


def test_models_trains_both_estimators_and_reports_them_side_by_side(tmp_path, capsys, monkeypatch, cli_error):
    """`ipe-gym models` at a tiny size: the DNN runs, then the temporal estimator, evaluated on the
    DNNs' own test trials; the report's accuracy is the estimator's on those rows."""
    from ipe_gym.cli import main
    from ipe_gym.data.collection import read_dataset
    from ipe_gym.learning.accuracy import accuracy
    from ipe_gym.learning.split import split_by_trial

    out = tmp_path / "models"
    command = [
        "models",
        "--out",
        str(out),
        "--trials",
        "3",
        "--duration",
        "6",
        "--networks",
        "2",
        "--epochs",
        "1",
        "--workers",
        "1",
        "--temporal-trials",
        "6",
        "--temporal-duration",
        "4",
        "--temporal-approaches",
        "2",
        "--temporal-features",
        "2",
        "--temporal-relative-motors",
        "--temporal-reference",
        "0.5",
        "--temporal-stiffness",
        "2",
        "--temporal-dither",
        "0.005",
        "--temporal-episodes",
        "2",
        "--temporal-epochs",
        "1",
        "--temporal-members",
        "2",
    ]
    import ipe_gym.learning.temporal as temporal_module
    import ipe_gym.learning.temporal_evaluation  # noqa: F401  (binds the real fit_lag: its test-trial lag is not recorded)

    fitted_on = []  # the rows each lag fit saw: training's, then the resumed run's

    def recording_fit_lag(*args, **kwargs):
        fitted_on.append(np.asarray(args[4]).copy())
        return real_fit_lag(*args, **kwargs)

    import ipe_gym.learning.temporal_calibration as calibration_module

    real_fit_lag = calibration_module.fit_lag
    monkeypatch.setattr(temporal_module, "fit_lag", recording_fit_lag)  # training's call
    monkeypatch.setattr(calibration_module, "fit_lag", recording_fit_lag)  # the resumed run's import
    assert main(command) == 0
    assert "Surface confusion" in capsys.readouterr().out
    report = json.loads((out / "temporal" / "report.json").read_text())
    estimator = TemporalEstimator.load(out / "temporal" / "estimator.pt")
    assert estimator.settings.relative_motors and len(estimator.relative) == 8
    assert estimator.settings.reference_s == 0.5 and estimator.reference_count == 10  # rows at 20 Hz
    assert estimator.settings.stiffness_s == 2.0 and estimator.stiffness_span == 40
    assert estimator.features[-2:] == STIFFNESS_COLUMNS
    recipe = estimator.meta["recipe"]
    assert recipe["approaches"] == 2 and recipe["settings"]["relative_motors"]
    # the feature manoeuvres: under the small plate of assets/scenes/ceiling_feature.yaml, on their own seed
    features = read_dataset(out / "temporal" / "data" / "ceiling_feature.parquet")
    assert recipe["features"] == 2 and len(np.unique(features.columns["trial"])) == 2
    assert features.metadata["trajectory"] == "manoeuvre" and features.metadata["seed"] == 7
    assert [o["type"] for o in features.metadata["config"]["scene"]["obstacles"]] == ["ground", "ceiling_feature"]
    assert "temporal/data/ceiling_feature.parquet" in recipe["datasets"]
    for surface in ("ground", "ceiling", "wall"):  # the approach flights, one dataset per surface
        approaches = read_dataset(out / "temporal" / "data" / f"{surface}_approaches.parquet")
        assert approaches.metadata["trajectory"] == "approach" and len(np.unique(approaches.columns["trial"])) == 2
        assert f"temporal/data/{surface}_approaches.parquet" in recipe["datasets"]
    # --temporal-dither: every temporal flight flies it, the recipe records it, pf-temporal asks for it
    assert recipe["dither"] == 0.005
    for name in ("ground", "ceiling_approaches", "ceiling_feature"):
        assert (
            read_dataset(out / "temporal" / "data" / f"{name}.parquet").metadata["trajectory_params"]["dither"] == 0.005
        )
    assert read_dataset(out / "temporal" / "data" / "procedural.parquet").metadata["dither"] == 0.005
    from ipe_gym.avoidance.episodes import task_env_info
    from ipe_gym.avoidance.policies import make_policy

    info = task_env_info("wall")
    asked = make_policy("pf-temporal", "wall", info, models=out)
    still = make_policy("pf-temporal", "wall", info, models=out, config={"policies": {"pf-temporal": {"dither": 0.0}}})
    assert asked.dither == 0.005 and still.dither == 0.0
    env = gym.make("IPEWallAvoid-v0", config={"observations": {"channels": list(asked.sensing_channels)}})
    obs, reset_info = env.reset(seed=0)
    for policy in (asked, still):
        policy.reset(obs, reset_info)
    w = 2 * np.pi * asked.settings.dither_hz  # the first step's vertical dither speed, m/s
    vertical = (asked.act(obs)[2] - still.act(obs)[2]) * info["max_speed"]
    env.close()
    assert vertical == pytest.approx(0.005 * w, rel=1e-5)
    assert estimator.lag.shape == (3,) and ((estimator.lag >= 0) & (estimator.lag <= 2.0)).all()
    assert list(report["lag_fitted_s"].values()) == estimator.lag.tolist()
    # a checkpoint from before the lag fit gets it on a resumed run, from the same validation trials
    fitted, estimator.lag = estimator.lag, None
    estimator.save(out / "temporal" / "estimator.pt")
    assert TemporalEstimator.load(out / "temporal" / "estimator.pt").lag is None
    assert main(command) == 0
    np.testing.assert_array_equal(TemporalEstimator.load(out / "temporal" / "estimator.pt").lag, fitted)
    assert len(fitted_on) == 2 and len(fitted_on[0]) > 0  # the same validation rows both times
    np.testing.assert_array_equal(fitted_on[0], fitted_on[1])
    data = read_dataset(out / "ground" / "data.parquet")
    _, test = split_by_trial(data.columns["trial"], 0.7, 0)
    windows = windowed_data([data], estimator.channels)
    rows = np.flatnonzero(test)
    estimate = estimator.predict_rows(windows, rows)
    entry = report["accuracy"]["ground"]
    assert entry["rows"] == len(rows) and entry["dnn_members"] == 2
    np.testing.assert_allclose(
        entry["temporal"], accuracy(data.columns["d_ground"][rows], estimate.distance[:, 0], entry["d_max"]), rtol=1e-9
    )
    assert sum(report["class_counts"]) == report["test_rows"]
    # the DNNs' test trials flown again with the dither: same trial seeds, the estimator's and the
    # DNN's members scored on their held-out rows
    flown = read_dataset(out / "temporal" / "data" / "ground_sinusoid_dithered.parquet")
    assert flown.metadata["trial_seeds"] == data.metadata["trial_seeds"]
    params, plain = flown.metadata["trajectory_params"], data.metadata["trajectory_params"]
    inset = 0.005 / data.metadata["rotor_radius"]  # the ends move in by the dither: the same setpoint range
    assert (params["dither"], params["dither_hz"], params["period"]) == (0.005, 0.5, plain["period"])
    assert params["near"] == pytest.approx(plain["near"] + inset) and params["far"] == pytest.approx(
        plain["far"] - inset
    )
    # as flown: the height gains a 0.5 Hz sine of 5-9 mm (fitted beside a slow quadratic drift; the
    # vertical position loop, kp 20 and kd 7, answers a 5 mm setpoint sine at 0.5 Hz with about 6 mm)
    t = np.arange(20, 120) / 20.0
    w = 2 * np.pi * 0.5
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t, t**2], axis=1)
    fit = np.linalg.lstsq(basis, flown.columns["z"][20:120] - data.columns["z"][20:120], rcond=None)[0]
    assert 0.0035 < np.hypot(fit[0], fit[1]) < 0.009
    flown_rows = np.flatnonzero(split_by_trial(flown.columns["trial"], 0.7, 0)[1])
    dithered = report["dithered"]
    assert dithered["dither_m"] == 0.005 and dithered["test_rows"] == 3 * len(flown_rows)
    entry = dithered["accuracy"]["ground"]
    estimate = estimator.predict_rows(windowed_data([flown], estimator.channels), flown_rows)
    np.testing.assert_allclose(
        entry["temporal"], accuracy(flown.columns["d_ground"][flown_rows], estimate.distance[:, 0], entry["d_max"])
    )
    # the coverage beside it is on the same rows: the ground's interval against the true ground distance
    d = np.minimum(flown.columns["d_ground"][flown_rows], estimator.d_cap)
    at_cap = d >= estimator.d_cap - 1e-6
    covered = np.where(
        at_cap, estimate.upper[:, 0] >= estimator.d_cap, (estimate.lower[:, 0] <= d) & (d <= estimate.upper[:, 0])
    )
    assert entry["coverage"] == pytest.approx(covered.mean()) and entry["coverage"] != dithered["coverage"]["ground"]
    from ipe_gym.avoidance.policies import best_configuration
    from ipe_gym.learning.temporal_evaluation import DNNRun

    run = DNNRun("ground", out / "ground" / "run", best_configuration(out / "ground" / "run"), entry["d_max"])
    members = run.member_predictions(flown)[:, flown_rows]
    scores = accuracy(flown.columns["d_ground"][flown_rows], members, entry["d_max"])
    assert entry["dnn_members"] == 2 and entry["dnn_median"] == pytest.approx(float(np.median(scores)))
    assert entry["dnn_median"] != report["accuracy"]["ground"]["dnn_median"]  # scored on these rows, not the run's
    assert "with the dither that `pf-temporal` asks for (0.5 cm" in (out / "temporal" / "report.md").read_text()
    assert "wall sinusoid (the DNN's)" in report["wall_side"]  # the wall's flights are within 5 R
    # the report's by-distance table from the same run: a row per surface and kind of flight
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "temporal_by_distance.py"
    table = subprocess.run([sys.executable, str(script), str(out)], capture_output=True, text=True, check=True)
    lines = table.stdout.strip().splitlines()
    assert (
        len(lines) == 8 and lines[2].startswith("| ground sinusoid |") and lines[-1].startswith("| wall manoeuvres |")
    )
    # ... and along the oracle field's episodes of a task, the estimator beside it in the loop
    table = subprocess.run(
        [sys.executable, str(script), str(out), "--task", "ground", "--episodes", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = table.stdout.strip().splitlines()
    assert [line.split(" |")[0] for line in lines[2:]] == [
        f"| {surface}, ground pf-oracle episodes" for surface in ("ground", "ceiling", "wall")
    ]
    assert "R / " in lines[2]  # the ground task flies near the ground: some of its rows are binned
    # ... and along a steady, unavoided approach (--pilot none), the flight the tasks begin with
    table = subprocess.run(
        [sys.executable, str(script), str(out), "--task", "ground", "--episodes", "1", "--pilot", "none"],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = table.stdout.strip().splitlines()
    assert lines[2].startswith("| ground, ground none episodes |") and "R / " in lines[2]
    for key in ("confusion_temporal", "confusion_dnn"):
        matrix = np.array(report[key], dtype=float)
        filled = np.array(report["class_counts"]) > 0
        np.testing.assert_allclose(matrix[filled].sum(axis=1), 1.0, atol=1e-3)
    # the folder's flights dithered by 5 mm: another dither names the option that resumes it
    other = [*command[: command.index("--temporal-dither")], *command[command.index("--temporal-dither") + 2 :]]
    message = cli_error(other)  # the default dither, 0.015
    assert "holds temporal flights with a 0.005 m dither, not 0.015: resume it with --temporal-dither 0.005" in message
    # --temporal-dithered-sinusoids: the same flights, and the dithered sinusoids' training trials train it too
    assert main([*command, "--temporal-dithered-sinusoids"]) == 0
    assert "trained on another recipe: training it again" in capsys.readouterr().out
    recipe = TemporalEstimator.load(out / "temporal" / "estimator.pt").meta["recipe"]
    assert recipe["dithered_sinusoids"] is True
    dithered_paths = [f"temporal/data/{s}_sinusoid_dithered.parquet" for s in ("ground", "ceiling", "wall")]
    assert recipe["datasets"][-3:] == dithered_paths  # relative to the models folder
    # the folder moved elsewhere is the same run: it resumes without training again (the recipe
    # named its datasets by absolute path before, and a moved folder trained its estimator again)
    import shutil

    trained = (out / "temporal" / "estimator.pt").read_bytes()
    moved = shutil.move(out, tmp_path / "moved")
    place = command.index("--out") + 1
    assert main([*command[:place], str(moved), *command[place + 1 :], "--temporal-dithered-sinusoids"]) == 0
    assert "another recipe" not in capsys.readouterr().out
    assert (Path(moved) / "temporal" / "estimator.pt").read_bytes() == trained
