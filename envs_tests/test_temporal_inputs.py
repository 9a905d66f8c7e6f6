"""What the temporal estimator reads: its flights (manoeuvres, approaches, pilots), its channels, and
its inputs relative to the flight's start (the side shift, the relative motors)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ipe_gym  # noqa: F401
from ipe_gym.data.collection import read_dataset
from ipe_gym.data.trajectories import Surface, make_trajectory
from ipe_gym.envs.channels import columns_of
from ipe_gym.learning.temporal_inputs import (
    DEFAULT_CHANNELS,
    RELATIVE_CHANNELS,
    SIDE_SHIFT_COLUMNS,
    STIFFNESS_RIDGE,
    WindowedData,
    input_features,
    relative_columns,
    side_shift_columns,
    stiffness_columns,
    stiffness_features,
)

CHANNELS = {"observations": {"channels": list(DEFAULT_CHANNELS)}}
RADIUS = 0.0381  # m, cf134
DT = 0.05  # s, 20 Hz


def _wall() -> Surface:
    """The wall of IPEWall-v0 as the collection builds it: face x = 0.5 m facing -x, hubs 0.0575 m ahead."""
    return Surface("wall", 0, 0.5, -1.0, 0.0575, RADIUS, np.array([0.0, 0.0, 1.0]))


def _distance(surface: Surface, path: np.ndarray) -> np.ndarray:
    """d/R of each point, the inverse of Surface.position."""
    return (surface.direction * (path[:, surface.axis] - surface.surface) - surface.rotor_offset) / RADIUS


def test_approaches_fly_level_legs_in_and_out_at_their_speeds_and_angles():
    surface = _wall()
    trajectory = make_trajectory("approach", near=[2.0, 3.0], far=12.0, speed=[0.1, 0.15], angle=[30.0, 60.0], hold=0.0)
    path, zones = trajectory(surface, np.random.default_rng(3), 4000, DT)
    assert path.shape == (4001, 3) and not zones.any()
    d = _distance(surface, path)
    assert d[0] == pytest.approx(12.0) and d.min() >= 2.0 - 1e-9 and d.max() <= 12.0 + 1e-9
    # legs alternate: every inner end lies in [near], every outer end at far
    turns = np.flatnonzero(np.diff(np.sign(np.diff(d))) != 0) + 1
    inner = d[turns][d[turns] < 6.0]
    assert len(inner) >= 4 and inner.min() >= 2.0 - 1e-9 and inner.max() <= 3.0 + 1e-9
    np.testing.assert_allclose(d[turns][d[turns] >= 6.0], 12.0, atol=1e-6)
    # level flight with the 1 cm dither on top, inside the box around the start
    assert np.ptp(path[:, 2]) == pytest.approx(0.02, abs=1e-3)
    assert np.abs(path[:, 1]).max() <= 0.7 + 1e-9
    # each leg's speed in its range, and its angle to the wall: the moving steps' horizontal speed
    # and the share of it toward the wall (sin of the angle); the slides keep their inner distance
    velocity = np.diff(path[:, :2], axis=0) / DT
    speed = np.linalg.norm(velocity, axis=1)
    moving = speed > 1e-6
    # (a move lasts whole steps, so a short slide, one cut at the box, flies a little slower)
    assert np.mean(speed[moving] >= 0.1 - 1e-9) > 0.99 and speed[moving].max() <= 0.15 + 1e-9
    legs, slides = moving & (np.abs(velocity[:, 0]) > 1e-9), moving & (np.abs(velocity[:, 0]) <= 1e-9)
    sine = np.abs(velocity[legs, 0]) / speed[legs]
    assert sine.min() >= np.sin(np.radians(30.0)) - 1e-6 and sine.max() <= np.sin(np.radians(60.0)) + 1e-6
    assert slides.sum() > 100 and d[1:][slides].min() >= 2.0 - 1e-9 and d[1:][slides].max() <= 3.0 + 1e-9
    again, _ = trajectory(surface, np.random.default_rng(3), 4000, DT)
    np.testing.assert_array_equal(path, again)
    with pytest.raises(ValueError, match="the approach needs 0 < near"):
        make_trajectory("approach", near=[3.0, 2.0])
    with pytest.raises(ValueError, match="lateral > 0"):
        make_trajectory("approach", lateral=0.0)


def test_ground_approaches_cross_the_normal_in_both_horizontal_axes():
    surface = Surface("ground", 2, 0.0, 1.0, 0.0, RADIUS, np.array([0.0, 0.0, 0.3]))
    path, _ = make_trajectory("approach", near=[1.5, 3.0])(surface, np.random.default_rng(0), 6000, DT)
    d = path[:, 2] / RADIUS
    assert d.min() >= 1.5 - 0.01 / RADIUS and d.max() <= 12.0 + 0.01 / RADIUS  # within the dither
    assert np.ptp(path[:, 0]) > 0.1 and np.ptp(path[:, 1]) > 0.1


def test_relative_motors_remove_a_flights_own_command_level_and_keep_its_changes():
    """Two flights whose motor commands differ by a constant (payload, battery) read the same
    relative inputs; a change within a flight shows in full, and the other channels stay raw."""
    channels = columns_of(DEFAULT_CHANNELS)
    flat = [c for columns in channels.values() for c in columns]
    relative = relative_columns(channels)
    assert [flat[k] for k in relative] == [c for name in RELATIVE_CHANNELS for c in channels[name]]
    assert relative_columns(channels, enabled=False) == ()
    rng = np.random.default_rng(0)
    flight = rng.normal(0.62, 0.003, (1, 8, len(flat))).astype(np.float32)
    flight[0, 4:, list(relative)] -= 0.05  # the ground's effect from the 5th row on
    heavier = flight.copy()
    heavier[..., list(relative)] += 0.03  # another flight's hover command
    shift = side_shift_columns(channels)
    a, b = (input_features(x, x[:, 0], shift, relative) for x in (flight, heavier))
    np.testing.assert_allclose(a, b, atol=1e-6)
    np.testing.assert_allclose(a[0, 0, list(relative)], 0.0, atol=1e-7)
    np.testing.assert_allclose(a[0, 4:, list(relative)].mean(), -0.05, atol=0.003)
    others = [k for k in range(len(flat)) if k not in relative]
    np.testing.assert_array_equal(a[..., others], flight[..., others])
    # the side shift is unchanged by reading the pairs relative
    np.testing.assert_allclose(a[..., -2:], input_features(flight, flight[:, 0], shift)[..., -2:], atol=1e-6)
    with pytest.raises(ValueError, match="reads each window's reference"):
        input_features(flight, None, None, relative)


def _rotate(vector, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * vector[0] + s * vector[1], -s * vector[0] + c * vector[1], vector[2]])


def test_flight_channels_read_the_flight_stack_in_its_heading_frame():
    env = gym.make("IPEGroundAvoid-v0", config=CHANNELS)
    obs, _ = env.reset(seed=3, options={"yaw": math.radians(90)})
    sim = env.unwrapped.simulator
    np.testing.assert_allclose(obs["setpoint_error"], 0.0, atol=1e-6)  # at rest on the setpoint
    for _ in range(15):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0], np.float32))  # +x in the world: to the vehicle's right
    yaw = float(obs["attitude"][2])
    np.testing.assert_allclose(obs["heading_velocity"], _rotate(obs["velocity"], yaw), atol=1e-5)
    np.testing.assert_allclose(obs["acc_command"], _rotate(sim.position_ctrl.acceleration[0], yaw), atol=1e-4)
    np.testing.assert_allclose(
        obs["setpoint_error"], _rotate(sim.position_sp[0] - sim.observer.position[0], yaw), atol=1e-5
    )
    assert obs["heading_velocity"][1] < -0.05  # moving world +x at yaw 90 deg is moving to the right (-left)
    env.close()


def test_manoeuvre_stays_in_its_range_and_speed():
    radius = 0.0381
    surface = Surface("ground", 2, 0.0, 1.0, 0.0, radius, np.array([0.0, 0.0, 0.3]))
    path, zones = make_trajectory("manoeuvre", near=2.0, far=6.0, speed=0.2, dither=0.01)(
        surface, np.random.default_rng(0), 2000, 0.05
    )
    assert path.shape == (2001, 3) and not zones.any()
    assert path[:, 2].min() >= 2.0 * radius - 0.0101 and path[:, 2].max() <= 6.0 * radius + 0.0101
    speed = np.abs(np.diff(path, axis=0)).max() / 0.05
    assert 0.1 < speed <= 0.2 + 2 * np.pi * 0.5 * 0.01 + 1e-9
    again, _ = make_trajectory("manoeuvre", near=2.0, far=6.0)(surface, np.random.default_rng(0), 2000, 0.05)
    other, _ = make_trajectory("manoeuvre", near=2.0, far=6.0)(surface, np.random.default_rng(1), 2000, 0.05)
    np.testing.assert_array_equal(path, again)
    assert not np.allclose(path, other)
    # start: the first point at that distance (free air for the side shift's reference), the rest as before
    far, _ = make_trajectory("manoeuvre", near=2.0, far=6.0, start=12.0)(surface, np.random.default_rng(0), 2000, 0.05)
    assert far[0, 2] == pytest.approx(12.0 * radius, abs=0.0101)  # within the dither
    assert far[:, 2].min() >= 2.0 * radius - 0.0101 and far[-1000:, 2].max() <= 6.0 * radius + 0.0101
    with pytest.raises(ValueError, match=r"start must be > 0 \(d/R\)"):
        make_trajectory("manoeuvre", start=0.0)


def test_the_side_shift_removes_each_flights_own_trim_and_keeps_a_walls_change():
    """Two flights whose side pairs differ by a constant trim get the same side shift; a change within
    a flight shows in full. The shift is read from the motor_pairs columns wherever they sit."""
    channels = columns_of(DEFAULT_CHANNELS)
    shift = side_shift_columns(channels)
    flat = [c for columns in channels.values() for c in columns]
    assert [flat[k] for k in shift] == ["pair_12", "pair_34", "pair_14", "pair_23"]
    assert side_shift_columns(channels, enabled=False) is None
    with pytest.raises(ValueError, match="needs the motor_pairs channel"):
        side_shift_columns({"motor": channels["motor"]})
    rng = np.random.default_rng(0)
    flight = rng.normal(0.62, 0.003, (1, 6, len(flat))).astype(np.float32)
    flight[0, 3:, shift[2]] += 0.017  # from the 4th row on, a wall pulls the 14 side, as at 3R
    trimmed = flight.copy()
    trimmed[..., list(shift)] += np.array([0.02, -0.01, 0.015, -0.02], np.float32)  # another flight's motors
    a, b = (input_features(x, x[:, 0], shift) for x in (flight, trimmed))
    assert a.shape == (1, 6, len(flat) + len(SIDE_SHIFT_COLUMNS))
    np.testing.assert_allclose(a[..., -2:], b[..., -2:], atol=1e-6)
    np.testing.assert_allclose(a[0, 0, -2:], 0.0, atol=1e-7)
    assert a[0, 3:, -1].mean() - a[0, :3, -1].mean() == pytest.approx(0.017, abs=0.006)
    np.testing.assert_array_equal(a[..., : len(flat)], flight)
    with pytest.raises(ValueError, match="reads each window's reference"):
        input_features(flight, None, shift)


def test_guided_flights_record_the_pilots_episodes(tmp_path):
    from ipe_gym.avoidance.flights import collect_guided

    out = tmp_path / "guided.parquet"
    collect_guided("IPEProcedural-v0", out, episodes=2, seed=3, channels=DEFAULT_CHANNELS, progress=False)
    data = read_dataset(out)
    assert sorted(np.unique(data.columns["trial"])) == [0, 1]
    assert data.metadata["trajectory"] == "guided:pf-oracle" and data.metadata["layouts"]["split"] == "train"
    assert "acc_cmd_up" in data.columns and "wall_dir_x" in data.columns
    stamp = out.stat().st_mtime_ns
    collect_guided("IPEProcedural-v0", out, episodes=2, seed=3, channels=DEFAULT_CHANNELS, progress=False)
    assert out.stat().st_mtime_ns == stamp  # the same collection: kept, not flown again
    with pytest.raises(ValueError, match="different collection"):
        collect_guided("IPEProcedural-v0", out, episodes=3, seed=3, channels=DEFAULT_CHANNELS, progress=False)
    with pytest.raises(ValueError, match="a pilot flies a goal task"):
        collect_guided("IPEGround-v0", tmp_path / "x.parquet", episodes=1)


def test_collect_with_a_pilot_refuses_the_trajectory_options(cli_error, tmp_path):
    message = cli_error(
        [
            "collect",
            "--env",
            "IPEProcedural-v0",
            "--pilot",
            "pf-oracle",
            "--yaws",
            "0,90",
            "--out",
            str(tmp_path / "x.parquet"),
        ]
    )
    assert "--yaws does not apply with --pilot" in message
    # each episode runs to the task's time limit, one after another: a length or workers would be ignored
    command = ["collect", "--env", "IPEProcedural-v0", "--pilot", "pf-oracle", "--out", str(tmp_path / "x.parquet")]
    message = cli_error([*command, "--duration", "2", "--workers", "1"])
    assert "--duration, --workers do not apply with --pilot" in message
    assert not (tmp_path / "x.parquet").exists()
    # a fixed task has no layouts to split: --split is refused there, not ignored
    fixed = [
        "collect",
        "--env",
        "IPEWallAvoid-v0",
        "--pilot",
        "pf-oracle",
        "--split",
        "test",
        "--out",
        str(tmp_path / "x.parquet"),
    ]
    assert "the wall task has none" in cli_error(fixed)


def test_collect_with_a_pilot_flies_the_dither_it_is_given(cli_error, tmp_path):
    """``collect --pilot ... --dither M``: the same episode with M = 0.015 and with none differs by
    the dither's vertical speed, 2 pi 0.5 Hz M sin(...), whose rms is 0.033 m/s; a trajectory
    collection takes its dither in --params and refuses the option."""
    from ipe_gym.cli import main

    velocity = {}
    for dither in ("0.015", "0"):
        out = tmp_path / f"d{dither}.parquet"
        command = ["collect", "--env", "IPEProcedural-v0", "--pilot", "pf-oracle", "--trials", "1", "--seed", "3"]
        assert main([*command, "--dither", dither, "--channels", ",".join(DEFAULT_CHANNELS), "--out", str(out)]) == 0
        data = read_dataset(out)
        assert data.metadata["dither"] == float(dither)
        velocity[dither] = data.columns["vel_up"][:200]  # the first 10 s, before the paths part
    difference = velocity["0.015"] - velocity["0"]
    rms = float(np.sqrt(np.mean(difference**2)))
    # the dither's 0.033 m/s, through the flight stack's response, plus the paths' own small
    # difference (measured: 0.037)
    assert 0.025 < rms < 0.045, rms
    message = cli_error(["collect", "--dither", "0.01", "--out", str(tmp_path / "x.parquet")])
    assert "--dither applies with --pilot" in message


def _side_difference(seed, distance, steps=50):
    """Mean pair_14 - pair_23 over the last 40 steps of a hover ``distance`` (m) from the wall of
    IPEWall-v0 (the physical preset), the wall facing the 14 side."""
    env = gym.make("IPEWall-v0", action_mode="position")
    sim = env.unwrapped.simulator
    env.reset(seed=seed, options={"position": (0.35, 0.0, 1.0)})
    x = 0.35 + sim.effects.distance[0, 2] - distance
    env.reset(seed=seed, options={"position": (x, 0.0, 1.0)})
    values = []
    for _ in range(steps):
        obs, *_ = env.step(np.array([x, 0.0, 1.0], np.float32))
        values.append(obs["motor_pairs"][2] - obs["motor_pairs"][3])
    env.close()
    return float(np.mean(values[10:]))


def test_each_rows_reference_is_the_mean_of_its_flights_first_rows_so_far():
    """Causal: a row's reference never reads a later row, a short flight averages all of its rows,
    and a flight's reference stops changing after ``count`` rows."""
    rng = np.random.default_rng(4)
    inputs = rng.normal(0.6, 0.01, (35, 3)).astype(np.float32)
    first = np.r_[np.zeros(5, int), np.full(30, 5)]  # a 5-row flight, then a 30-row one
    zeros = np.zeros((35, 3))
    data = WindowedData(inputs, first, first, zeros, zeros[:, :2], np.zeros(35, int))
    table = data.reference_table(20)
    for row in range(35):
        start = first[row]
        expected = inputs[start : min(row, start + 19) + 1].astype(np.float64).mean(axis=0)
        np.testing.assert_allclose(table[row], expected, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(data.reference_table(1), inputs[first])
    windows = data.reference_windows(np.array([6, 34]), 4, 20)
    np.testing.assert_array_equal(windows[0], table[[5, 5, 5, 6]])  # before its start: the first row's
    np.testing.assert_array_equal(windows[1], table[31:35])


def _free_air_pair_differences(seed, steps=100):
    """pair_12 - pair_34 and pair_14 - pair_23 at every step of a 5 s hover 14 R from IPEWall-v0's wall."""
    env = gym.make("IPEWall-v0", action_mode="position")
    sim = env.unwrapped.simulator
    env.reset(seed=seed, options={"position": (0.35, 0.0, 1.0)})
    x = 0.35 + sim.effects.distance[0, 2] - 14 * 0.0381
    obs, _ = env.reset(seed=seed, options={"position": (x, 0.0, 1.0)})
    values = []
    for _ in range(steps):
        values.append([obs["motor_pairs"][0] - obs["motor_pairs"][1], obs["motor_pairs"][2] - obs["motor_pairs"][3]])
        obs, *_ = env.step(np.array([x, 0.0, 1.0], np.float32))
    env.close()
    return np.array(values)


def test_the_reset_leaves_the_first_row_as_good_a_free_air_reference_as_the_first_seconds_mean():
    """Hovering in free air, how far the first row's pair differences and the mean of the first
    second (TemporalSettings.reference_s, 20 rows) are off the flight's later mean. The averaged
    reference was adopted when the reset trimmed the rotors against the wake's draw, so the first
    row carried it (a median 0.0035, a third of a wall's change at 4 R, against 0.0011 for the mean).
    The trim now holds the wake at its mean: the first row is no outlier."""
    one, averaged = [], []
    for seed in range(40, 48):
        d = _free_air_pair_differences(seed)
        later = d[20:].mean(axis=0)
        one.append(np.linalg.norm(later - d[0]))
        averaged.append(np.linalg.norm(later - d[:20].mean(axis=0)))
    assert np.median(one) < 0.002  # 0.0008 (0.0035 before the trim held the wake at its mean)
    assert np.median(one) < 1.25 * np.median(averaged)  # 0.0008 against 0.0011


def test_a_flights_own_trim_hides_a_wall_and_its_start_reveals_it():
    """What the side shift is for: across flights the side pairs' trim differs by as much as a wall
    at 3R makes, and within one flight (same seed: same motors, payload, pack) the wall's change
    stands out against the flight's own free-air value."""
    radius = 0.0381
    near = {seed: _side_difference(seed, 3 * radius) for seed in (30, 31, 32)}
    free = {seed: _side_difference(seed, 14 * radius) for seed in (30, 31, 32)}
    shifts = np.array([near[s] - free[s] for s in near])
    assert np.ptp(list(free.values())) > 0.02  # flights' own trims: spread over 0.02
    assert np.all((shifts > 0.014) & (shifts < 0.021))  # the wall at 3R: 0.017 in each flight
    assert np.ptp(shifts) < 0.005


def test_the_stiffness_input_is_the_commands_slope_against_height_less_a_trend():
    """stiffness_features recovers the slope of a command that follows the height the vertical
    velocity integrates to, whatever its level and a linear drift (a sagging battery), shrunk only
    by its ridge; with no vertical motion there is no slope to read, and it reads 0."""
    length, w = 60, 2 * math.pi * 0.5
    t = np.arange(length) * DT
    rng = np.random.default_rng(7)
    phase = rng.uniform(0, 2 * math.pi, 5)
    velocity = 0.01 * w * np.cos(w * t[None] + phase[:, None])  # the 1 cm, 0.5 Hz dither
    height = np.cumsum(velocity, axis=1) * DT
    slopes = np.array([-0.35, -0.5, -0.17, 0.0, 0.3])  # 1/m
    command = 0.63 + 0.002 * t[None] + slopes[:, None] * height + rng.normal(0, 1e-5, (5, length))
    features = stiffness_features(command, velocity, DT)
    spread = np.sqrt(np.mean((height - height.mean(axis=1, keepdims=True)) ** 2, axis=1))
    shrink = spread**2 / (spread**2 + STIFFNESS_RIDGE)  # the ridge's, about 2 % for 1 cm
    np.testing.assert_allclose(features[:, 0], slopes * shrink, atol=2e-3)
    np.testing.assert_allclose(features[:, 1], spread, rtol=0.1)  # less the trend: near the dither's rms
    assert features.dtype == np.float32 and 0.006 < features[:, 1].min()
    still = stiffness_features(np.full((2, length), 0.63), np.zeros((2, length)), DT)
    np.testing.assert_array_equal(still, 0.0)
    climb = stiffness_features(0.63 + 0.01 * t[None], np.full((1, length), 0.05), DT)  # steady: all trend
    np.testing.assert_allclose(climb, 0.0, atol=1e-6)


def test_the_stiffness_input_needs_the_motor_and_velocity_channels():
    channels = columns_of(DEFAULT_CHANNELS)
    where = stiffness_columns(channels)
    names = [c for columns in channels.values() for c in columns]
    assert [names[k] for k in where] == ["motor_1", "motor_2", "motor_3", "motor_4", "vel_up"]
    assert stiffness_columns(channels, enabled=False) is None
    with pytest.raises(ValueError, match="heading_velocity"):
        stiffness_columns({k: v for k, v in channels.items() if k != "heading_velocity"})


def test_the_stiffness_input_tells_a_ceiling_and_a_ground_from_free_air(run_example):
    """The physics the input is for, read as the estimator reads it (the observer's vertical
    velocity; examples/vertical_stiffness.py --hover): hovering with the 1 cm dither, the command
    falls with height more steeply 3 R below a ceiling than in free air (about -0.50 against
    -0.37 1/m), and less steeply 3 R above a ground (about -0.18)."""
    hover_slopes = run_example("vertical_stiffness.py")["hover_slopes"]
    for seed in (3, 4):
        free, ceiling, ground = (
            float(np.median(hover_slopes(env_id, surface, 3.0, 0.01, 0.0, seed)))
            for env_id, surface in (("IPECeiling-v0", None), ("IPECeiling-v0", "ceiling"), ("IPEGround-v0", "ground"))
        )
        assert -0.42 < free < -0.28
        assert ceiling < free - 0.07
        assert ground > free + 0.07
