"""examples/collisions_in_loop.py and examples/vertical_stiffness.py: the statistics behind
docs/temporal/report.md's "What the procedural collisions hit"; examples/outcomes_by_obstacle.py:
the README's per-obstacle outcomes of the residual agents."""

import numpy as np
import pytest

DT = 0.05  # s, a goal task's control step
REACH = np.array([5.0, 4.0, 5.0])  # rotor radii: r + s of ground, ceiling and wall (assets/avoidance.yaml)
CEILING = 1  # index of the surface hit
DOWN = np.array([0.0, 0.0, -1.0])  # away from a ceiling


def steps(true_ceiling, given_ceiling, push_z):
    """Arrays of classify() for steps with these ceiling distances (R) and vertical pushes (m/s)."""
    n = len(true_ceiling)
    true = np.column_stack([np.full(n, 13.1), true_ceiling, np.full(n, 13.1)])
    given = np.column_stack([np.full(n, np.inf), given_ceiling, np.full(n, np.inf)])
    push = np.column_stack([np.zeros(n), np.zeros(n), push_z])
    return true, given, push, np.tile(DOWN, (n, 1)), REACH, DT, 4.0


def test_a_collision_is_put_in_the_first_class_that_fits(run_example):
    classify = run_example("collisions_in_loop.py")["classify"]
    # 13 R, then within 4 R for 4 steps (0.2 s, under two refreshes): entered and hit
    kind, counted = classify(CEILING, *steps([13.1] * 6 + [3.0, 2.0, 1.0, 0.5], [np.inf] * 10, [0.0] * 10))
    assert kind == "entered and hit" and counted.tolist() == [False] * 6 + [True] * 4
    # 20 steps within 4 R; the push points up, toward the ceiling, on 12 of them (a phantom ground)
    true = [3.0] * 20
    kind, counted = classify(CEILING, *steps(true, [2.0] * 20, [0.1] * 12 + [-0.1] * 8))
    assert kind == "pushed into it" and counted.sum() == 20
    # only the last unbroken run within 4 R is counted: the early near steps are left out
    kind, counted = classify(CEILING, *steps([3.0] * 5 + [6.0] + true, [2.0] * 26, [0.1] * 6 + [-0.1] * 20))
    assert kind == "sensed, too late" and counted.tolist() == [False] * 6 + [True] * 20
    # given beyond the ceiling's reach (4 R) on 11 of 20 steps: not sensed
    kind, _ = classify(CEILING, *steps(true, [6.0] * 11 + [2.0] * 9, [-0.05] * 20))
    assert kind == "not sensed"
    kind, _ = classify(CEILING, *steps(true, [6.0] * 9 + [2.0] * 11, [-0.05] * 20))
    assert kind == "sensed, too late"


def test_the_obstacle_hit_is_named_by_the_contact_not_by_the_nearest_distance(run_example):
    """A vehicle that flies into the side edge of the course's ceiling feature, at the plate's own
    height, is under no surface, so no distance ray sees the plate; the nearest of the three true
    distances (the rule before) named the ground there. The contact, and after it the nearest geom,
    name the feature."""
    import gymnasium as gym
    import mujoco

    import ipe_gym  # noqa: F401 (registers the envs)

    obstacle_hit = run_example("collisions_in_loop.py")["obstacle_hit"]
    env = gym.make("IPECourse-v0", oracle=True)
    env.reset(seed=0)
    base = env.unwrapped
    model, data = base.simulator.model, base.simulator.datas[0]
    plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle3_ceiling_feature")
    centre, half = data.geom_xpos[plate].copy(), model.geom_size[plate].copy()
    position = np.array([centre[0] - half[0] - 0.3, centre[1], centre[2]])  # level with the plate, 0.3 m short
    while data.ncon == 0:  # slide in 1 mm at a time until the rotors touch the edge
        position[0] += 0.001
        data.qpos[:3] = position
        mujoco.mj_forward(model, data)
        assert position[0] < centre[0], "the vehicle passed the plate without touching it"
    assert obstacle_hit(base) == "ceiling_feature"
    data.qpos[0] -= 0.004  # off the edge again: no contact left, the nearest geom names it
    mujoco.mj_forward(model, data)
    assert data.ncon == 0 and obstacle_hit(base) == "ceiling_feature"
    env.close()


def test_the_seed_option_takes_a_range_or_a_list(capsys):
    import argparse

    from ipe_gym.cli.arguments import seed_list as seed_range  # the examples' --seeds

    assert seed_range("3-6") == [3, 4, 5, 6]
    assert seed_range("1000,1002") == [1000, 1002]
    with pytest.raises(ValueError):
        seed_range("a-b")
    parser = argparse.ArgumentParser(prog="example")
    parser.add_argument("--seeds", type=seed_range)
    with pytest.raises(SystemExit):
        parser.parse_args(["--seeds", "3-a"])
    assert "argument --seeds: seeds must be a range a-b or comma-separated" in capsys.readouterr().err


def test_the_window_slope_recovers_a_known_stiffness_under_a_trend(run_example):
    window_slopes = run_example("vertical_stiffness.py")["window_slopes"]
    rng = np.random.default_rng(0)
    t = np.arange(400) * DT
    velocity = 0.01 * np.pi * np.cos(np.pi * t)  # a 1 cm, 0.5 Hz dither: the height is 0.01 sin(pi t)
    height = np.cumsum(velocity) * DT
    trial = np.repeat([0, 1], 200)
    slope = np.where(trial == 0, -0.32, -0.45)  # 1/m, free air and a ceiling (the brief's hover figures)
    command = 0.6 + 0.002 * t + slope * height + 1e-5 * rng.standard_normal(400)
    slopes, ends = window_slopes(command, velocity, trial, DT, window=60, step=10)
    # each trial's windows are its own: 15 starts in 200 rows (0, 10, ..., 140), ending inside it
    assert len(slopes) == 30 and np.all(ends[:15] < 200) and np.all(ends[15:] >= 200)
    np.testing.assert_allclose(slopes[:15], -0.32, atol=2e-3)
    np.testing.assert_allclose(slopes[15:], -0.45, atol=2e-3)


def test_the_separation_is_the_roc_area(run_example):
    separation = run_example("vertical_stiffness.py")["separation"]
    assert separation(np.array([1.0, 2.0]), np.array([3.0, 4.0])) == 1.0
    assert separation(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == 0.0
    # pairs (1, 2) and (3, 2): one of two lower, so 0.5; a tie counts half
    assert separation(np.array([1.0, 3.0]), np.array([2.0])) == 0.5
    assert separation(np.array([2.0]), np.array([2.0])) == 0.5


def write_run(folder, split, rows):
    """A benchmark task folder: summary.json with the layouts' choice, episodes.csv with ``rows``
    of (policy, seed, success, layout id)."""
    import json

    folder.mkdir(parents=True)
    summary = {"task": "procedural", "layouts": {"split": split, "difficulty": None}}
    (folder / "summary.json").write_text(json.dumps(summary))
    lines = ["task,policy,episode,seed,success,layout"]
    lines += [f"procedural,{p},{i},{s},{ok},{layout}" for i, (p, s, ok, layout) in enumerate(rows)]
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_outcomes_by_obstacle_redraws_each_flown_layout_and_counts_per_primary_obstacle(run_example, tmp_path):
    import gymnasium as gym

    from ipe_gym.envs import TASK_IDS

    script = run_example("outcomes_by_obstacle.py")
    env = gym.make(TASK_IDS["procedural"], layout_split="test")
    layouts = {}
    for seed in (1000, 1001, 1002, 2000):
        env.reset(seed=seed)
        layouts[seed] = env.unwrapped.layout
    env.close()
    for layout in layouts.values():  # the primary is the motif of the group the line was drawn to cross
        assert layout.primary == layout.kinds[int(np.flatnonzero(layout.groups == 0)[0])] != ""
    ids = {seed: layout.layout_id for seed, layout in layouts.items()}
    first = write_run(tmp_path / "a", "test", [("pf-a", s, s != 1001, ids[s]) for s in (1000, 1001, 1002)])
    second = write_run(tmp_path / "b", "test", [("pf-a", 2000, False, ids[2000]), ("pf-b", 2000, True, ids[2000])])

    choice, outcomes = script["read_runs"]([first, second])
    assert outcomes == {"pf-a": {1000: True, 1001: False, 1002: True, 2000: False}, "pf-b": {2000: True}}
    primary = script["primary_obstacles"]("procedural", choice["split"], choice["difficulty"], choice["layout_ids"])
    assert primary == {seed: layout.primary for seed, layout in layouts.items()}
    rows = script["table"](outcomes, primary)
    kinds = sorted(set(primary.values()))
    for kind, cell in zip(kinds, rows[2].split(" | ")[1:-1], strict=True):
        seeds = [s for s in (1000, 1001, 1002, 2000) if primary[s] == kind]
        assert cell == f"{sum(s in (1000, 1002) for s in seeds)} / {len(seeds)}"
    assert rows[2].endswith("| 2 / 4 |") and rows[3].endswith("| 1 / 1 |")

    # a seed that no longer gives the layout id flown (the env's seeding changed) is an error, not a wrong table
    with pytest.raises(ValueError, match="not the one flown"):
        script["primary_obstacles"]("procedural", "test", None, {1000: ids[1001]})
    # so are a seed flown twice by one policy, folders of different splits and a folder that is not a run
    with pytest.raises(ValueError, match="flew seed 1000 in two folders"):
        script["read_runs"]([first, write_run(tmp_path / "c", "test", [("pf-a", 1000, True, ids[1000])])])
    with pytest.raises(ValueError, match="differ from the first folder"):
        script["read_runs"]([first, write_run(tmp_path / "d", "train", [("pf-a", 5, True, 1)])])
    with pytest.raises(ValueError, match="no summary.json"):
        script["read_runs"]([tmp_path])
    old = write_run(tmp_path / "e", "test", [("pf-a", 1000, True, ids[1000])])
    (old / "episodes.csv").write_text("task,policy,episode,seed,success\nprocedural,pf-a,0,1000,True\n")
    with pytest.raises(ValueError, match="no column layout"):
        script["read_runs"]([old])
    # damaged files are named, not a traceback: a summary that is not JSON or not a mapping, a seed
    # that is not a number, a run with no episodes
    for text, says in (("{", "is not the JSON"), ("[1]", "is not a benchmark summary")):
        (old / "summary.json").write_text(text)
        with pytest.raises(ValueError, match=says):
            script["read_runs"]([old])
    bad = write_run(tmp_path / "f", "test", [("pf-a", "x", True, ids[1000])])
    with pytest.raises(ValueError, match="line 2: seed and layout must be whole numbers"):
        script["read_runs"]([bad])
    with pytest.raises(ValueError, match="no episodes"):
        script["read_runs"]([write_run(tmp_path / "g", "test", [])])
    fixed = write_run(tmp_path / "h", "test", [("pf-a", 1000, True, -1)])  # a fixed task's summary: no layouts
    (fixed / "summary.json").write_text('{"task": "ground", "layouts": null}')
    with pytest.raises(ValueError, match="task 'ground' has a fixed layout, not procedural ones"):
        script["read_runs"]([fixed])


def test_the_oracle_passes_under_the_course_feature(run_example):
    """The report's crossing table: pf-oracle meets the feature's edge below the plate (a positive
    height under its lower face) and reaches the goal, holding beyond the ground's 5 R push range
    over the platform."""
    fly = run_example("course_feature_height.py")["fly"]
    run = fly(None, "pf-oracle", [0, 1], None)
    assert run["end"].tolist() == ["success", "success"]
    assert np.all((run["height"] > 0.03) & (run["height"] < 0.10))  # m under the plate's lower face
    radius = float(run["radius"])
    assert 5.0 < np.median(run["true"]) / radius < 7.0
    assert np.all(np.isnan(run["median"]))  # no estimator behind the oracle
