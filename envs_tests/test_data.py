"""Dataset collection, resume, the input-configuration loader and the dataset plot."""

import hashlib

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import ipe_gym.data.collection as collect_module
from ipe_gym.data import collect, load_inputs, read_dataset
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.plots import plot_dataset
from ipe_gym.features import pseudo_entropy
from ipe_gym.features.channels import ALL_CHANNELS, CHANNELS

SMALL = dict(trials=3, duration=8.0, seed=5, progress=False, trajectory_params={"period": 8.0, "near": 2.0, "far": 6.3})


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def ceiling_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    path = collect("IPECeiling-v0", folder / "ceiling.parquet", workers=1, **SMALL)
    baseline = make_baseline("IPECeiling-v0", folder / "cf134.json", trials=2, duration=5.0, workers=1, progress=False)
    return path, baseline


def test_file_is_identical_whatever_the_worker_count(ceiling_data, tmp_path):
    path, _ = ceiling_data
    again = collect("IPECeiling-v0", tmp_path / "two_workers.parquet", workers=2, **SMALL)
    assert _sha(again) == _sha(path)


def test_columns_and_metadata(ceiling_data):
    data = read_dataset(ceiling_data[0])
    assert len(data) == 3 * 161  # 8 s at 20 Hz, plus the reset row
    assert not data.columns["collision"].any()
    for name in (
        "trial",
        "step",
        "time",
        "d_ground",
        "d_ceiling",
        "d_wall",
        "x",
        "roll",
        "collision",
        "zone",
        *ALL_CHANNELS,
    ):
        assert name in data.columns, name
    meta = data.metadata
    assert (
        meta["env_id"] == "IPECeiling-v0"
        and meta["vehicle"] == "cf134"
        and meta["rotor_radius"] == pytest.approx(0.0381)
    )
    assert meta["config"]["motor"]["max_thrust"] == pytest.approx(0.85) and len(meta["trial_seeds"]) == 3
    assert meta["trajectory"] == "sinusoid" and meta["package_version"]
    assert meta["trajectory_far_ratio"] == 6.3 and meta["d_max"] == 0.5  # the accuracy scale's far bound, the ray cap
    # the sinusoid spans d_c/R in [2, 6.3]
    ratio = data.columns["d_ceiling"] / meta["rotor_radius"]
    assert ratio.min() < 2.3 and ratio.max() > 6.0


def test_a_trial_ends_at_its_collision(tmp_path):
    # a 4 s sinusoid to 1.3 R approaches at 0.15 m/s, and the ceiling's pull finishes the job
    # (the ideal preset: a crash this test can count on, whatever the physical preset's draws)
    path = collect(
        "IPECeiling-v0",
        tmp_path / "crash.parquet",
        workers=1,
        trials=2,
        duration=4.0,
        seed=5,
        progress=False,
        trajectory_params={"period": 4.0, "near": 1.3},
        config={"realism": "ideal"},
    )
    data = read_dataset(path)
    for trial in (0, 1):
        rows = data.columns["trial"] == trial
        collided = data.columns["collision"][rows]
        if collided.any():
            assert collided[-1] and collided.sum() == 1 and rows.sum() < 81
    assert data.columns["collision"].any()


def test_interrupted_collection_leaves_no_file_and_resumes_without_recomputing(tmp_path, monkeypatch):
    out = tmp_path / "resumed.parquet"
    monkeypatch.setattr(collect_module, "MAX_VEHICLES_PER_ENV", 1)  # one trial per job
    real_fly, calls = collect_module._fly, []

    def failing_fly(job):
        calls.append(job["trials"])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_fly(job)

    monkeypatch.setattr(collect_module, "_fly", failing_fly)
    with pytest.raises(KeyboardInterrupt):
        collect("IPECeiling-v0", out, workers=1, **SMALL)
    assert not out.exists() and (tmp_path / "resumed.parquet.parts" / "trial_00000.parquet").exists()
    calls.clear()
    monkeypatch.setattr(collect_module, "_fly", lambda job: (calls.append(job["trials"]), real_fly(job))[1])
    collect("IPECeiling-v0", out, workers=1, **SMALL)
    assert calls == [[1], [2]]  # trial 0 was not flown again
    assert not (tmp_path / "resumed.parquet.parts").exists()
    reference = collect("IPECeiling-v0", tmp_path / "reference.parquet", workers=1, **SMALL)
    assert _sha(out) == _sha(reference)
    with pytest.raises(ValueError, match="different collection"):
        (tmp_path / "other.parquet.parts").mkdir()
        (tmp_path / "other.parquet.parts" / "manifest.json").write_text('{"fingerprint": "x"}')
        collect("IPECeiling-v0", tmp_path / "other.parquet", workers=1, **SMALL)


def test_loader_shapes_and_trial_grouping(ceiling_data):
    path, baseline = ceiling_data
    data = read_dataset(path)
    one = load_inputs(path, "I1", "ceiling")
    assert one.X.shape == (len(data), 4) and one.feature_names == CHANNELS["motor"]
    np.testing.assert_array_equal(one.groups, data.columns["trial"])
    np.testing.assert_array_equal(one.y, data.columns["d_ceiling"])
    six = load_inputs(path, "I6", "ceiling", baseline=baseline)
    assert six.X.shape == (len(data), 4 + 3 + 3 + 4 + 3)
    wall = load_inputs(path, "I1", "wall")
    assert wall.feature_names == CHANNELS["motor_pairs"]
    sim = load_inputs(path, "sim_a_I_H", "ceiling", baseline=baseline, window=10)
    assert sim.feature_names == ("mean(motor)", "mean(information(motor))", "mean(entropy(motor))")
    # the pseudo-entropy window restarts at each trial: trial 1 alone gives the same numbers
    rows = data.columns["trial"] == 1
    motors = np.stack([data.columns[c][rows] for c in CHANNELS["motor"]], axis=1).astype(float)
    expected = pseudo_entropy(motors, baseline.select(CHANNELS["motor"]), 10).mean(axis=1)
    np.testing.assert_allclose(sim.X[sim.groups == 1, 2], expected, rtol=1e-12)


def test_loader_errors(ceiling_data, tmp_path):
    path, baseline = ceiling_data
    with pytest.raises(ValueError, match="unknown input configuration 'I9'"):
        load_inputs(path, "I9", "ceiling")
    with pytest.raises(ValueError, match="needs a baseline"):
        load_inputs(path, "I4", "ceiling")
    with pytest.raises(ValueError, match="obstacle"):
        load_inputs(path, "I1", "floor")
    table = pq.read_table(path)
    pq.write_table(table.drop(["gyro_y"]), tmp_path / "missing.parquet")
    with pytest.raises(ValueError, match="gyro_y"):
        load_inputs(tmp_path / "missing.parquet", "I2", "ceiling")
    pq.write_table(table.slice(0, 0), tmp_path / "empty.parquet")
    with pytest.raises(ValueError, match="empty"):
        load_inputs(tmp_path / "empty.parquet", "I1", "ceiling")
    pq.write_table(pa.table({"trial": [0]}), tmp_path / "foreign.parquet")
    with pytest.raises(ValueError, match="not an ipe-gym dataset"):
        read_dataset(tmp_path / "foreign.parquet")
    with pytest.raises(FileNotFoundError):
        read_dataset(tmp_path / "nothing.parquet")
    user = tmp_path / "mine.yaml"
    user.write_text("configurations:\n  gyro_only: [gyro, mean(acc)]\n")
    mine = load_inputs(path, "gyro_only", "ceiling", registry=user)
    assert mine.feature_names == ("gyro_x", "gyro_y", "gyro_z", "mean(acc)")


def test_bad_collection_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown trajectory"):
        collect(
            "IPECeiling-v0",
            tmp_path / "x.parquet",
            trajectory="loop",
            **{k: v for k, v in SMALL.items() if k != "trajectory_params"},
        )
    with pytest.raises(ValueError, match="unknown env id"):
        collect("IPEMoon-v0", tmp_path / "x.parquet", **SMALL)
    with pytest.raises(ValueError, match="trials"):
        collect("IPECeiling-v0", tmp_path / "x.parquet", trials=0)


@pytest.mark.parametrize(
    "env_id, scene",
    [("IPEGround-v0", "ground_multi"), ("IPECeiling-v0", "ceiling_multi"), ("IPEWall-v0", "wall_multi")],
)
def test_generalization_routes_label_every_zone_without_collision(env_id, scene, tmp_path):
    path = collect(
        env_id,
        tmp_path / f"{scene}.parquet",
        trajectory="route",
        scene=scene,
        trials=1,
        duration=110.0,
        workers=1,
        progress=False,
    )
    data = read_dataset(path)
    assert set(np.unique(data.columns["zone"])) == set(range(10))
    assert not data.columns["collision"].any()
    assert len(data) == 110 * 20 + 1


def test_plot_dataset(ceiling_data, tmp_path):
    out = plot_dataset(ceiling_data[0], tmp_path / "fig.png")
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(
    "name, params, says",
    [
        ("sinusoid", {"near": -1.0}, r"near must be > 0 \(d/R\)"),
        ("sinusoid", {"near": 7.0}, "near must not exceed far"),
        ("hover", {"ratios": (1.2, 0.0)}, r"ratios must be > 0 \(d/R\)"),
        ("waypoints", {"speed": 0.0}, r"speed must be > 0 \(m/s\)"),
        ("manoeuvre", {"dither_hz": 0.0}, r"dither_hz must be > 0 \(Hz\)"),
        ("free", {"radius": float("inf")}, "radius must be finite"),
        ("sinusoid", {"dither": "0.01"}, r"dither must be a number \(m\), got '0.01'"),
        ("sinusoid", {"dither": True}, r"dither must be a number \(m\), got True"),
        ("manoeuvre", {"dither": -0.01}, r"dither must be >= 0 \(m\)"),
        ("waypoints", {"speed": "fast"}, r"speed must be a number \(m/s\)"),
    ],
)
def test_trajectory_parameters_are_checked_where_every_trajectory_shares_them(name, params, says):
    from ipe_gym.data.trajectories import TRAJECTORIES, make_trajectory

    for each in TRAJECTORIES:  # every trajectory's defaults pass
        make_trajectory(each)
    make_trajectory("sinusoid", near=3.0, far=3.0)  # a constant distance is a flight too
    with pytest.raises(ValueError, match=says):
        make_trajectory(name, **params)
    with pytest.raises(ValueError, match="bad parameters for trajectory 'approach'"):
        make_trajectory("approach", near=2.0)  # a number where a pair is expected


def test_a_sinusoid_flies_a_vertical_dither_only_when_given_one():
    """The paper's sinusoid has none (and draws nothing from the trial's generator, so its flights
    are as before); with ``dither`` the setpoints gain a vertical sine of that amplitude and rate,
    on the wall's sinusoid (along x) as on the ground's (along z)."""
    from ipe_gym.data.trajectories import Surface, make_trajectory

    dt, steps = 0.05, 400  # 20 s: ten dither periods at 0.5 Hz
    for axis in (2, 0):
        surface = Surface("ground" if axis == 2 else "wall", axis, 0.0, 1.0, 0.0, 0.038, np.array([0.0, 0.0, 0.5]))
        rng = np.random.default_rng(3)
        plain, _ = make_trajectory("sinusoid")(surface, rng, steps, dt)
        assert rng.random() == np.random.default_rng(3).random()  # no draw without a dither
        dithered, _ = make_trajectory("sinusoid", dither=0.01)(surface, np.random.default_rng(3), steps, dt)
        extra = dithered - plain
        np.testing.assert_allclose(extra[:, :2], 0.0, atol=1e-15)
        # 40 samples a period: the sampled peak is within 1 - cos(pi / 40) of the amplitude
        assert 0.01 * (1 - 3.1e-3) <= np.max(np.abs(extra[:, 2])) <= 0.01
        spectrum = np.abs(np.fft.rfft(extra[:-1, 2]))
        assert np.fft.rfftfreq(steps, dt)[np.argmax(spectrum)] == pytest.approx(0.5)
