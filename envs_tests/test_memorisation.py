"""The benchmark's memorisation score and its drawing of every obstacle type."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ipe_gym.avoidance.benchmark import benchmark, memorisation_score, path_change, plot_trajectories, run_episode
from ipe_gym.avoidance.policies import Policy, PolicySetup
from ipe_gym.components import REGISTRY, register
from ipe_gym.obstacles import obstacle_types


def test_a_bad_difficulty_is_refused_before_the_benchmark_starts(tmp_path):
    with pytest.raises(ValueError, match=r"scene\.layout\.difficulty"):
        benchmark("procedural", ["none"], 1, tmp_path, difficulty=9, progress=False)
    with pytest.raises(ValueError, match="--split and --difficulty apply to the procedural tasks"):
        benchmark("ground", ["none"], 1, tmp_path, split="train", progress=False)
    assert not any(tmp_path.iterdir())  # no folder, no lock, no worker


def test_path_change_is_the_mean_distance_to_the_nearest_point_of_the_rerun():
    straight = np.stack([np.linspace(0, 1, 11), np.zeros(11), np.zeros(11)], axis=1)
    detour = straight + [0.0, 0.1, 0.0]
    assert path_change(straight, straight) == 0.0
    assert path_change(detour, straight) == pytest.approx(0.1)
    # a path that stops early (a collision) on its rerun's line changes nothing
    assert path_change(straight[:4], straight) == 0.0
    assert memorisation_score(0.0, 0.08) == 1.0
    assert memorisation_score(0.08, 0.08) == 0.0
    assert memorisation_score(0.02, 0.08) == pytest.approx(0.75)
    assert memorisation_score(0.2, 0.08) == 0.0  # clipped
    assert np.isnan(memorisation_score(0.02, 0.0))


class RoutePolicy(Policy):
    """A memorised route: climb to 0.45 m for the first 6 s whatever is there, then fly to the goal."""

    name = "test-route"
    summary = "a fixed detour over the ground task's ramp, flown blind"

    def __init__(self, setup: PolicySetup):
        self.field, self.max_speed, self.steps = setup.field(obstacles=()), setup.max_speed, 0

    @classmethod
    def build(cls, setup: PolicySetup) -> "RoutePolicy":
        return cls(setup)

    def reset(self, observation, info) -> None:
        self.steps = 0

    def act(self, observation):
        from ipe_gym.avoidance.potential_field import Distances

        self.steps += 1
        delta = np.array(observation["goal_delta"], dtype=float)
        if self.steps < 120:  # 6 s at 20 Hz
            delta[2] += 0.25
        return self.field.action(delta, Distances(), self.max_speed)


@pytest.fixture
def route_policy():
    register(RoutePolicy)
    yield
    REGISTRY.unregister("policy", "test-route")


def test_a_memorised_route_scores_as_memorising_and_the_oracle_does_not(tmp_path, route_policy):
    summary = benchmark("ground", ["test-route", "none"], 2, tmp_path, seed=1000, workers=1, progress=False)
    route, blind = summary["test-route"], summary["none"]
    saved = json.loads((tmp_path / "ground" / "summary.json").read_text())["policies"]
    assert list(saved) == ["test-route", "none"]  # the oracle reference is flown, not shown
    oracle = route["oracle_path_change"]
    assert oracle > 0.03  # the oracle climbs over the ramp only when it is there
    assert route["memorisation"] > 0.8 and blind["memorisation"] > 0.8
    assert route["path_change"][0] < 0.2 * oracle
    # and the oracle against itself
    with_ramp = run_episode("ground", "pf-oracle", 1000, 0)[0]
    without = run_episode("ground", "pf-oracle", 1000, 0, obstacles=False)[0]
    assert path_change(with_ramp.trajectory, without.trajectory) == pytest.approx(oracle, rel=0.5)


def test_trajectories_draw_every_registered_obstacle_type_turned_and_moved(tmp_path, monkeypatch):
    from ipe_gym.avoidance import report
    from ipe_gym.avoidance.benchmark import EpisodeResult, task_config

    shapes = {
        "ceiling": {"center": [0.3, 0.0], "height": 1.0, "size": [0.2, 0.2]},
        "ceiling_feature": {"center": [-0.3, 0.0], "height": 0.8, "size": [0.1, 0.1]},
        "wall": {"center": [0.0, 0.5], "size": [0.003, 0.3], "height": 1.0},
        "block": {"center": [0.0, -0.5], "size": [0.1, 0.1], "height": 0.2},
        "ramp": {"start": [-0.8, 0.0], "length": 0.4, "width": 0.3, "rise": 0.2, "platform_length": 0.2},
    }
    assert set(obstacle_types()) == {"ground", *shapes}  # a new built-in type needs a shape here
    obstacles = [{"type": "ground"}] + [{"type": kind, **shape} for kind, shape in shapes.items()]
    config = task_config("ground")
    config["scene"]["obstacles"] = obstacles
    monkeypatch.setattr(report, "task_config", lambda task, layouts=None: config)
    n = len(shapes)
    yaws = np.array([0.0, 0.0, 0.7, 0.0, -0.4])  # the plates cannot turn; wall and ramp do
    offsets = np.tile([0.1, 0.05, 0.0], (n, 1))
    path = np.stack([np.linspace(-1, 1, 5), np.zeros(5), np.full(5, 0.3)], axis=1)
    episode = EpisodeResult(
        "ground",
        "p",
        0,
        0,
        True,
        False,
        0.1,
        1.0,
        2.0,
        4,
        -1,
        trajectory=path,
        obstacle_offsets=offsets,
        obstacle_yaws=yaws,
        goals=path[-1:],
    )
    plot_trajectories(tmp_path / "t.png", "ground", [episode], [episode])
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a plate turned by a yaw it cannot take is an error naming the type, not a wrong drawing
    with pytest.raises(ValueError, match="'ceiling' cannot be turned"):
        plot_trajectories(
            tmp_path / "u.png",
            "ground",
            [
                EpisodeResult(
                    "ground",
                    "p",
                    0,
                    0,
                    True,
                    False,
                    0.1,
                    1.0,
                    2.0,
                    4,
                    -1,
                    trajectory=path,
                    obstacle_offsets=offsets,
                    obstacle_yaws=np.full(n, 0.3),
                    goals=path[-1:],
                )
            ],
            [],
        )
