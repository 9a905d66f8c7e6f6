"""examples/wall_side_in_loop.py: the statistics of docs/temporal/report.md's wall-side traces."""

import numpy as np
import pytest


def test_the_side_is_counted_as_turned_toward_the_goal_by_the_goals_way_along_the_wall(run_example):
    along_wall = run_example("wall_side_in_loop.py")["along_wall"]
    turn = np.radians([20.0, -10.0, -20.0, -30.0])
    true = np.tile([1.0, 0.0], (4, 1))  # the wall at +x
    estimated = np.stack([np.cos(turn), np.sin(turn)], axis=1)
    # steps 0-1: the goal's way along the wall is +y, so a counter-clockwise turn points toward it;
    # steps 2-3: it is -y, so a clockwise one does
    goal = np.array([[0.5, 1.0], [0.5, 1.0], [0.5, -1.0], [0.5, -1.0]])
    velocity = np.array([[0.02, 0.03], [0.0, 0.01], [0.01, -0.02], [0.0, 0.0]])
    attraction = np.array([[0.05, 0.08], [0.05, 0.08], [0.05, -0.08], [0.05, -0.08]])
    push = np.array([[-0.1, -0.02], [-0.1, 0.0], [-0.1, 0.04], [-0.1, 0.0]])
    a = along_wall(true, estimated, goal, velocity, attraction, push)
    assert a.steps == 4
    assert a.error_deg == pytest.approx(20.0)  # the median of 20, 10, 20 and 30
    assert a.toward_goal == pytest.approx(0.75)  # steps 0, 2 and 3 (0.25 if the way were taken as +y)
    assert a.moved == pytest.approx((0.03 + 0.01 + 0.02 + 0.0) / 4)
    assert a.attraction == pytest.approx(0.08)
    assert a.push == pytest.approx((-0.02 + 0.0 - 0.04 + 0.0) / 4)  # step 2 pushes against its goal's way
