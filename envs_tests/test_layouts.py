"""Procedural layouts (ipe_gym.layouts, IPEProcedural-v0): validity, determinism, splits, the
mocap path for vector envs, and their drawing."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath
from rest_pose import REST_POSITION_ATOL

import ipe_gym  # noqa: F401
from ipe_gym.config import build_config
from ipe_gym.layout_config import SPLITS, build_env_config
from ipe_gym.layouts import LayoutGenerator
from ipe_gym.obstacles import PARKED_BELOW, outlines
from ipe_gym.scene import build_scene, place_obstacles

IDS = range(40)


@pytest.fixture(scope="module", params=[0, 1, 2, 3], ids=lambda d: f"difficulty{d}")
def generator(request):
    config = build_env_config("procedural", None, "test", request.param)
    return LayoutGenerator(config, build_scene(config))


def _same(a, b) -> bool:
    return (
        np.array_equal(a.offsets, b.offsets)
        and np.array_equal(a.yaws, b.yaws)
        and np.array_equal(a.start, b.start)
        and np.array_equal(a.goals, b.goals)
        and a.yaw == b.yaw
    )


def test_every_layout_is_valid_and_a_function_of_its_id(generator):
    level = generator.level
    for layout_id in IDS:
        layout = generator.draw(layout_id)
        assert generator.problem(layout) is None
        assert _same(layout, generator.draw(layout_id))
        used = len(set(layout.groups[layout.active].tolist()))
        assert level.obstacles[0] <= used <= level.obstacles[1]
        assert np.all(layout.offsets[~layout.active, 2] < PARKED_BELOW)  # the rest of the pool is parked
        assert np.all(layout.offsets[layout.active, 2] > PARKED_BELOW)


def test_the_validity_test_refuses_what_it_should(generator):
    layout = generator.draw(0)
    primary = np.flatnonzero(layout.groups == 0)
    # no obstacle placed at all
    parked = layout.offsets.copy()
    parked[:, 2] = -50.0
    empty = type(layout)(**{**layout.__dict__, "offsets": parked, "groups": np.full_like(layout.groups, -1)})
    assert "fewer than the level's least" in generator.problem(empty)
    # nothing in the way: every placed obstacle moved far off the line, each on its own
    away = layout.offsets.copy()
    away[layout.active, 1] += 20.0 * (1 + np.arange(int(layout.active.sum())))
    aside = type(layout)(**{**layout.__dict__, "offsets": away})
    assert "meets no obstacle" in generator.problem(aside)
    # the goal on top of the primary obstacle's first geom
    model, data = generator.scene.model, mujoco.MjData(generator.scene.model)
    place_obstacles(data, layout.offsets, layout.yaws)
    mujoco.mj_kinematics(model, data)
    geom = generator._geoms_of[int(primary[0])][0]
    buried = type(layout)(**{**layout.__dict__, "goals": data.geom_xpos[geom][None].copy()})
    problem = generator.problem(buried)
    assert problem is not None and ("goal 1" in problem)


def test_train_and_test_splits_draw_disjoint_layouts():
    layouts = {}
    for split in SPLITS:
        config = build_env_config("procedural", None, split, None)
        generator = LayoutGenerator(config, build_scene(config))
        layouts[split] = [generator.draw(k) for k in range(100)]
    for test in layouts["test"]:
        assert not any(
            np.allclose(test.start, train.start) and np.allclose(test.goals, train.goals) for train in layouts["train"]
        )
    # the same id gives different layouts in the two splits
    assert not any(_same(a, b) for a, b in zip(layouts["train"], layouts["test"]))


def test_same_seed_same_layout_and_every_vehicle_of_a_vector_env_has_its_own():
    env = gym.make("IPEProcedural-v0")
    env.reset(seed=7)
    first = env.unwrapped.layout
    mocap = env.unwrapped.simulator.datas[0].mocap_pos.copy()
    env.reset(seed=8)
    assert not _same(first, env.unwrapped.layout)
    env.reset(seed=7)
    assert _same(first, env.unwrapped.layout)
    np.testing.assert_array_equal(env.unwrapped.simulator.datas[0].mocap_pos, mocap)

    vec = gym.make_vec("IPEProcedural-v0", num_envs=3, vectorization_mode="vector_entry_point")
    _, infos = vec.reset(seed=7)
    assert _same(vec.unwrapped.layouts[0], first)  # vehicle i is a single env reset with seed 7 + i
    datas = vec.unwrapped.simulator.datas
    for i in range(1, 3):
        assert not np.array_equal(datas[i].mocap_pos, datas[0].mocap_pos)
        single = gym.make("IPEProcedural-v0")
        _, info = single.reset(seed=7 + i)
        np.testing.assert_array_equal(datas[i].mocap_pos, single.unwrapped.simulator.datas[0].mocap_pos)
        np.testing.assert_array_equal(datas[i].mocap_quat, single.unwrapped.simulator.datas[0].mocap_quat)
        np.testing.assert_array_equal(infos["goal"][i], info["goal"])
    np.testing.assert_array_equal(infos["goal"][0], first.goals[0])


def test_a_layout_can_be_flown_again_by_id_and_without_its_obstacles():
    env = gym.make("IPEProcedural-v0", layout_split="train", difficulty=2)
    _, info = env.reset(seed=3)
    layout = env.unwrapped.layout
    assert layout.split == "train"
    _, again = env.reset(seed=99, options={"layout": layout.layout_id})
    assert _same(layout, env.unwrapped.layout)
    # the same start; the true positions differ by the two seeds' rest offsets
    np.testing.assert_allclose(again["position"], info["position"], rtol=0, atol=2 * REST_POSITION_ATOL)
    _, free = env.reset(seed=3, options={"without_obstacles": True})
    assert _same(layout, env.unwrapped.layout)  # the same layout's start and goal...
    np.testing.assert_array_equal(free["goal"], info["goal"])
    assert np.all(env.unwrapped.simulator.datas[0].mocap_pos[:, 2] < PARKED_BELOW)  # ...with nothing in the way


def test_layout_arguments_and_reset_options_are_checked():
    with pytest.raises(ValueError, match="layout_split and difficulty apply to a scene with a procedural layout"):
        gym.make("IPECourse-v0", layout_split="train")
    with pytest.raises(ValueError, match="layout_split must be one of train, test"):
        gym.make("IPEProcedural-v0", layout_split="validation")
    with pytest.raises(ValueError, match=r"scene\.layout\.difficulty"):
        gym.make("IPEProcedural-v0", difficulty=9)
    env = gym.make("IPEProcedural-v0")
    with pytest.raises(ValueError, match="reset option 'layout'"):
        env.reset(seed=0, options={"layout": -1})
    with pytest.raises(ValueError, match="reset option 'layout' applies to a scene with a procedural layout"):
        gym.make("IPECourse-v0").reset(seed=0, options={"layout": 3})
    with pytest.raises(ValueError, match="reset option 'layout' must be a whole number"):
        env.reset(seed=0, options={"layout": True})
    with pytest.raises(ValueError, match="reset option 'without_obstacles' must be True or False"):
        env.reset(seed=0, options={"without_obstacles": "no"})
    with pytest.raises(ValueError, match=r"scene\.layout\.motifs"):
        gym.make("IPEProcedural-v0", config={"scene": {"layout": {"motifs": []}}})
    with pytest.raises(ValueError, match=r"scene\.layout\.levels\[0\]\.max_slope"):
        gym.make(
            "IPEProcedural-v0",
            difficulty=0,
            config={
                "scene": {
                    "layout": {
                        "motifs": ["ramp"],
                        "levels": [{"obstacles": [1, 1], "clearance": 0.3, "max_slope": 0.1, "wall_angle": [20, 30]}],
                    }
                }
            },
        )
    corners_only = gym.make("IPEProcedural-v0", config={"scene": {"layout": {"motifs": ["corner"]}}})
    corners_only.reset(seed=1)  # the extra obstacles fall back to walls
    assert "corner" in corners_only.unwrapped.layout.kinds
    moved = build_env_config(
        "procedural",
        {
            "scene": {
                "layout": {"motifs": ["wall"]},
                "obstacles": [
                    {"type": "ground"},
                    {"type": "wall", "center": [0.5, 0.0], "size": [0.003, 0.6], "height": 1.8},
                ],
            }
        },
        "test",
        None,
    )
    with pytest.raises(ValueError, match=r"scene\.obstacles\[1\]'.*at the origin"):
        LayoutGenerator(moved, build_scene(moved))


def test_the_drawing_puts_every_obstacle_where_mujoco_has_it(generator):
    """Each placed geom's centre lies inside its obstacle's top-view outline, turned as the mocap body is."""
    config, model = build_config("procedural"), generator.scene.model
    data = mujoco.MjData(model)
    for layout_id in range(10):
        layout = generator.draw(layout_id)
        place_obstacles(data, layout.offsets, layout.yaws)
        mujoco.mj_kinematics(model, data)
        drawn = outlines(config["scene"]["obstacles"], layout.offsets, layout.yaws)
        active = np.flatnonzero(layout.active)
        assert len(drawn) == len(active)
        for (kind, top, side), mocap in zip(drawn, active):
            for geom in generator._geoms_of[int(mocap)]:
                x, y, z = data.geom_xpos[geom]
                assert PolygonPath(top).contains_point((x, y)), (layout_id, kind)
                assert PolygonPath(side).contains_point((x, z)), (layout_id, kind)
