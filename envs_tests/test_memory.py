"""The field's surface memory (ipe_gym/avoidance/memory.py): planes moved with the estimated
velocity, kept through "nothing" answers for their hold, and what it changes in closed loop
(examples/sensing_requirements.py's oracle with a short sensing range)."""

from __future__ import annotations

import numpy as np
import pytest

from ipe_gym.avoidance.memory import SurfaceMemory
from ipe_gym.avoidance.potential_field import Distances

DT = 0.05  # s, the goal tasks' 20 Hz control step
EAST = np.array([1.0, 0.0, 0.0])


def test_no_hold_passes_the_estimate_through():
    memory = SurfaceMemory(0.0, DT)
    estimate = Distances(wall=0.1, wall_direction=EAST)
    assert memory.update(estimate, np.array([0.1, 0.0, 0.0]), fresh=True) is estimate
    assert memory.update(Distances(), np.zeros(3), fresh=True).wall == np.inf


def test_a_plane_moves_with_the_velocity_and_keeps_its_direction_through_nothing():
    memory = SurfaceMemory(5.0, DT)
    out = memory.update(Distances(wall=0.10, ground=0.20, wall_direction=2 * EAST), np.zeros(3), fresh=True)
    assert out.wall == pytest.approx(0.10) and np.allclose(out.wall_direction, EAST)  # normalised
    velocity = np.array([0.05, 0.3, -0.02])  # toward the wall at 0.05 m/s, along it at 0.3, down at 0.02
    for _ in range(20):  # 1 s of "nothing" answers, fresh and held
        out = memory.update(Distances(), velocity, fresh=True)
    assert out.wall == pytest.approx(0.10 - 0.05, abs=1e-12)  # along the wall changes nothing
    assert out.ground == pytest.approx(0.20 - 0.02, abs=1e-12)
    assert out.ceiling == np.inf and np.allclose(out.wall_direction, EAST)
    for _ in range(40):  # it cannot pass through the plane: 0, not a negative distance
        out = memory.update(Distances(), velocity, fresh=False)
    assert out.wall == 0.0


def test_a_fresh_estimate_replaces_the_plane_and_a_held_one_does_not():
    memory = SurfaceMemory(5.0, DT)
    memory.update(Distances(wall=0.10, wall_direction=EAST), np.zeros(3), fresh=True)
    north = np.array([0.0, 1.0, 0.0])
    out = memory.update(Distances(wall=0.30, wall_direction=north), np.zeros(3), fresh=False)
    assert out.wall == pytest.approx(0.10) and np.allclose(out.wall_direction, EAST)
    out = memory.update(Distances(wall=0.30, wall_direction=north), np.zeros(3), fresh=True)
    assert out.wall == pytest.approx(0.30) and np.allclose(out.wall_direction, north)
    out = memory.update(Distances(wall=0.25), np.zeros(3), fresh=True)  # a distance with no side
    assert out.wall == pytest.approx(0.25) and np.allclose(out.wall_direction, north)


def test_a_plane_is_dropped_after_its_hold_and_the_ceiling_is_above():
    up = np.array([0.0, 0.0, 0.01])
    for hold, steps in ((0.975, 19), (1.0, 20)):  # 1 s is kept 20 steps of 0.05 s, however dt sums round
        memory = SurfaceMemory(hold, DT)
        memory.update(Distances(ceiling=0.1), np.zeros(3), fresh=True)
        outs = [memory.update(Distances(), up, fresh=True) for _ in range(25)]
        assert outs[10].ceiling == pytest.approx(0.1 - 0.01 * 11 * DT)  # climbing nears the ceiling
        assert [np.isfinite(o.ceiling) for o in outs] == [True] * steps + [False] * (25 - steps)
    assert np.allclose(outs[-1].wall_direction, 0.0)  # no wall ever sensed


def test_a_late_estimate_is_moved_by_the_displacement_over_its_lag():
    memory = SurfaceMemory(5.0, DT, {"ground": 0.0, "ceiling": 0.0, "wall": 0.2})  # the wall 4 steps late
    toward = np.array([0.05, 0.0, -0.01])  # m/s, nearing the wall and the ground
    for _ in range(10):
        memory.update(Distances(), toward, fresh=True)
    out = memory.update(Distances(ground=0.2, wall=0.1, wall_direction=EAST), toward, fresh=True)
    assert out.wall == pytest.approx(0.1 - 0.05 * 0.2)  # where the wall is now, not 0.2 s ago
    assert out.ground == pytest.approx(0.2)  # no lag
    slowing = memory.update(Distances(wall=0.1, wall_direction=EAST), np.zeros(3), fresh=True)
    assert slowing.wall == pytest.approx(0.1 - 0.05 * 0.15)  # three of the four steps moved
    # right after a reset there are fewer steps than the lag: all of them count
    for steps in range(1, 6):
        memory.reset()
        for _ in range(steps - 1):
            memory.update(Distances(), toward, fresh=False)
        out = memory.update(Distances(wall=0.1, wall_direction=EAST), toward, fresh=True)
        assert out.wall == pytest.approx(0.1 - 0.05 * DT * min(steps, 4))


def test_fit_lag_finds_each_surfaces_delay_and_ignores_rows_with_nothing_near():
    from ipe_gym.learning.temporal_estimate import TemporalEstimate
    from ipe_gym.learning.temporal_calibration import fit_lag

    hz, cap, n = 20.0, 0.5, 600
    t = np.arange(n) / hz
    truth = np.stack([0.1 + 0.05 * np.sin(0.7 * t), 0.12 + 0.05 * np.sin(0.5 * t + 1), 0.3 + 0.3 * np.sin(0.3 * t)], 1)
    truth = np.minimum(truth, cap)  # the wall leaves the cap half of the time
    group = np.repeat([0, 1], n // 2)  # two trials: a delay never reaches across their boundary
    late = np.empty_like(truth)
    for g in (0, 1):
        rows = np.flatnonzero(group == g)
        for k, steps in enumerate((0, 6, 15)):  # 0, 0.3 and 0.75 s (multiples of 3 rows, for the thinned case)
            late[rows, k] = truth[rows[np.maximum(np.arange(len(rows)) - steps, 0)], k]
    log_mean = np.log(late / cap)
    estimate = TemporalEstimate(log_mean, np.full((n, 3), 0.1), np.zeros((n, 2)), log_mean[None], cap, 1.645)
    np.testing.assert_allclose(fit_lag(estimate, truth, group, hz), [0.0, 0.3, 0.75])
    # every third row only (numbered as in the whole), as training keeps every stride-th window
    kept = np.arange(0, n, 3)
    thinned = TemporalEstimate(
        log_mean[kept], np.full((len(kept), 3), 0.1), np.zeros((len(kept), 2)), log_mean[None, kept], cap, 1.645
    )
    np.testing.assert_allclose(fit_lag(thinned, truth[kept], group[kept], hz, kept), [0.0, 0.3, 0.75])
    with pytest.raises(ValueError, match="increasing"):
        fit_lag(thinned, truth[kept], group[kept], hz, kept[::-1])
    # a surface never within the cap has no lag to fit
    assert fit_lag(estimate, np.full((n, 3), cap), group, hz).tolist() == [0.0, 0.0, 0.0]


def test_the_memory_refuses_bad_holds():
    for bad in (-1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="hold"):
            SurfaceMemory(bad, DT)
    with pytest.raises(ValueError, match="dt"):
        SurfaceMemory(1.0, 0.0)
    for bad in (-0.1, {"wall": 0.2}, {"ground": 0, "ceiling": 0, "wall": np.nan}):
        with pytest.raises(ValueError, match="lag"):
            SurfaceMemory(1.0, DT, bad)


def test_an_oracle_that_feels_the_wall_only_at_3r_bounces_into_it_and_the_memory_gets_it_past(run_example):
    """The measured case of docs/temporal/report.md: true distances, cut at 3 R."""
    import gymnasium as gym

    from ipe_gym.avoidance.episodes import run_episode

    module = run_example("sensing_requirements.py")
    radius = gym.make("IPEWallAvoid-v0").unwrapped.rotor_radius
    outcomes = {}
    for memory in (0.0, 5.0):
        config = {"policies": {module["LimitedOraclePolicy"].name: {"sensing_range": 3 * radius, "memory": memory}}}
        result = run_episode("wall", "pf-oracle-limited", 1000, 0, config=config)[0]
        outcomes[memory] = (result.success, result.collision)
    assert outcomes == {0.0: (False, True), 5.0: (True, False)}
