"""What the temporal estimator reads: its approach flights and its inputs relative to the flight's start."""

from __future__ import annotations

import numpy as np
import pytest

from ipe_gym.data.trajectories import Surface, make_trajectory
from ipe_gym.envs.channels import columns_of
from ipe_gym.learning.temporal_inputs import (
    DEFAULT_CHANNELS,
    RELATIVE_CHANNELS,
    input_features,
    relative_columns,
    side_shift_columns,
)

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
    with pytest.raises(ValueError, match="reference row"):
        input_features(flight, None, None, relative)
