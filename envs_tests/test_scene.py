"""Scene building, the distances MuJoCo's rays report for known placements, and the built-in
obstacle types read through the registry (built, drawn, flown against)."""

import gymnasium as gym
import matplotlib.path
import mujoco
import numpy as np
import pytest

from ipe_gym.asset_files import scene_names
from ipe_gym.calibration import hover_geometry
from ipe_gym.components import REGISTRY
from ipe_gym.config import build_config
from ipe_gym.data.trajectories import Surface
from ipe_gym.obstacles import outlines, parse_obstacle, rotate
from ipe_gym.scene import _obstacle_of_geom, build_scene
from ipe_gym.vehicles import vehicle

CEILING_EDGE_X = 0.6  # assets/scenes/ceiling.yaml: plate half-size 0.6


def _scene_with(obstacles):
    return build_config("ground", {"scene": {"obstacles": obstacles}})


@pytest.mark.parametrize(
    "obstacle, message",
    [
        ({"type": "volcano"}, r"obstacles\[0\]\.type"),
        (
            {"type": "wall", "center": [0, 0], "size": [0.01, 1], "height": 1, "colour": "red"},
            r"obstacles\[0\]\.colour",
        ),
        ({"type": "wall", "center": [0, 0], "size": [0.01, 1]}, r"obstacles\[0\]\.height"),
        ({"type": "ceiling", "center": [0, 0], "height": 1, "size": [0.0, 1]}, r"obstacles\[0\]\.size"),
        ({"type": "ceiling", "center": [0, 0, 0], "height": 1, "size": [1, 1]}, r"obstacles\[0\]\.center"),
    ],
)
def test_bad_obstacles_name_the_key(obstacle, message):
    with pytest.raises(ValueError, match=message):
        build_scene(_scene_with([obstacle]))


def test_every_rotor_has_its_rays_and_motor_params_come_from_yaml():
    cfg = build_config("wall", {"motor": {"time_constant": 0.05, "max_thrust": 0.9}, "proximity": {"disk_rays": 6}})
    built = build_scene(cfg)
    assert built.layout.samples_per_disk == 7
    n_range = sum(
        1 for i in range(built.model.nsensor) if built.model.sensor_type[i] == mujoco.mjtSensor.mjSENS_RANGEFINDER
    )
    assert n_range == 4 * 7 * 2 + 4 * 4
    np.testing.assert_allclose(built.model.actuator_dynprm[:, 0], 0.05)
    np.testing.assert_allclose(built.model.actuator_gainprm[:, 0], 0.9)
    np.testing.assert_allclose(np.abs(built.rotor_gear_yaw), cfg["motor"]["yaw_torque_ratio"])


def _reset(env_id, position, **kw):
    # nothing pushes sideways (no draft, no wall pull), so the trim keeps the vehicle level and the
    # rays' geometry is the level vehicle's
    env = gym.make(env_id, config={"noise_scale": 0.0, "proximity": {"wall": {"model": "none"}}}, **kw)
    _, info = env.reset(seed=0, options={"position": position})
    return env, info


def test_distances_match_the_geometry():
    _, info = _reset("IPEGround-v0", (0.0, 0.0, 0.3))
    assert info["d_ground"] == pytest.approx(0.32)  # rotor plane 2 cm above the centre of mass
    assert info["d_ceiling"] == pytest.approx(0.5)  # nothing above: capped at d_max
    _, info = _reset("IPECeiling-v0", (0.0, 0.0, 1.2))
    assert info["d_ceiling"] == pytest.approx(1.5 - 1.22)
    _, info = _reset("IPEWall-v0", (0.0, 0.0, 1.0))
    assert info["d_wall"] == pytest.approx(0.5 - 0.0575)
    assert info["d_ground"] == pytest.approx(0.5)


def test_rotors_over_an_edge_feel_a_partial_effect():
    env, info = _reset("IPECeiling-v0", (CEILING_EDGE_X - 0.0575 + 0.001, 0.0, 1.45))
    ratio = info["thrust_ratio"]
    # front rotors M1, M4: hub just past the edge, two of four ring rays under the plate
    sim = env.unwrapped.simulator
    d = 1.5 - 1.47
    full = sim.effects_model.ceiling(np.array([d / env.unwrapped.rotor_radius]))[0]
    ground = sim.effects_model.ground(np.array([1.47 / env.unwrapped.rotor_radius]))[0]
    np.testing.assert_allclose(ratio[[1, 2]], full * ground, rtol=1e-9)
    np.testing.assert_allclose(ratio[[0, 3]], (2 * full + 3) / 5 * ground, rtol=1e-9)
    assert 1.0 < ratio[0] < ratio[1]


def test_ground_distance_above_the_ramp():
    # course ramp: from x = -1.0, rises 0.3 m over 0.8 m; centre of mass at x = -0.6, z = 0.4;
    # the reset moved the ramp (the course's first movable obstacle) by its jitter offset
    env, info = _reset("IPECourse-v0", (-0.6, 0.0, 0.4))
    dx, _, dz = env.unwrapped.simulator.datas[0].mocap_pos[0]
    front_hub_x = -0.6 + 0.0575
    surface = 0.3 * (front_hub_x - dx + 1.0) / 0.8 + dz
    assert info["d_ground"] == pytest.approx(0.42 - surface, abs=1e-6)
    ratio = info["thrust_ratio"]
    assert ratio[0] > ratio[1] > 1.0  # front rotors are nearer the rising slope


def test_free_joint_velocity_is_the_gyro_and_qacc_gives_the_accelerometer():
    """The simulator reads the gyro from qvel and the accelerometer from qacc; check both against
    MuJoCo's own sensors on the same vehicle."""
    spec = mujoco.MjSpec.from_file(str(vehicle("cf134").mjcf))
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    quat = rng.standard_normal(4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qvel[:] = rng.standard_normal(6)
    data.ctrl[:] = 0.5
    data.act[:] = 0.5
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.sensordata[:3], data.qvel[3:6], atol=1e-12)
    rot = data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(data.sensordata[3:6], rot.T @ (data.qacc[:3] - model.opt.gravity), atol=1e-9)


# -- obstacle types through the registry ------------------------------------------------------

ONE_OF_EACH = [
    {"type": "ground", "height": 0.0},
    {"type": "ceiling", "center": [0.0, 0.0], "height": 1.8, "size": [1.0, 1.0]},
    {"type": "ceiling_feature", "center": [0.8, 0.8], "height": 1.5, "size": [0.1, 0.1], "thickness": 0.01},
    {"type": "wall", "center": [1.5, 0.0], "size": [0.003, 0.5], "height": 1.0, "yaw": 0.3},
    {"type": "block", "center": [-1.2, 1.0], "size": [0.2, 0.2], "height": 0.2},
    {
        "type": "ramp",
        "start": [-1.0, -1.0],
        "length": 0.6,
        "width": 0.5,
        "rise": 0.2,
        "platform_length": 0.4,
        "yaw": 0.7,
    },
]


def test_every_builtin_type_is_registered_and_builds_its_named_geoms():
    assert set(REGISTRY.names("obstacle")) >= {o["type"] for o in ONE_OF_EACH}
    model = build_scene(_scene_with(ONE_OF_EACH)).model
    names = [model.geom(g).name for g in range(model.ngeom) if model.geom(g).name.startswith("obstacle")]
    expected = [f"obstacle{i}_{o['type']}" for i, o in enumerate(ONE_OF_EACH)] + ["obstacle5_ramp_platform"]
    assert names == expected
    assert [_obstacle_of_geom(n) for n in names] == [(i, o["type"]) for i, o in enumerate(ONE_OF_EACH)] + [(5, "ramp")]
    # every type but the ground is a mocap body, numbered in scene order
    mocap = [
        model.body_mocapid[model.geom_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)]] for n in expected
    ]
    assert mocap == [-1, 0, 1, 2, 3, 4, 4]


def test_an_unknown_type_names_the_registered_choices():
    with pytest.raises(
        ValueError,
        match=r"'scene\.obstacles\[0\]\.type' must be one of block, ceiling, "
        r"ceiling_feature, ground, ramp, wall.*got 'volcano'",
    ):
        build_scene(_scene_with([{"type": "volcano"}]))
    with pytest.raises(ValueError, match=r"config key 'scene\.obstacles\[1\]\.size\[1\]'.*greater than 0"):
        build_scene(
            _scene_with([{"type": "ground"}, {"type": "block", "center": [0, 0], "size": [0.1, -0.1], "height": 1}])
        )


def test_a_rotated_ramp_is_drawn_rotated():
    ramp = ONE_OF_EACH[5]
    cls, config = parse_obstacle(ramp, 5)
    _, level = parse_obstacle({**ramp, "yaw": 0.0}, 5)
    offset = np.array([0.03, -0.02, 0.01])
    top, side = cls.outline(config, offset)
    level_top, _ = cls.outline(level, offset)
    start = np.array(ramp["start"]) + offset[:2]
    np.testing.assert_allclose(top, rotate(level_top - start, ramp["yaw"]) + start, atol=1e-12)
    # the compiled slope and platform lie inside the drawn footprint, moved like the mocap body
    scene = build_scene(_scene_with(ONE_OF_EACH))
    data = mujoco.MjData(scene.model)
    data.mocap_pos[4] = offset
    mujoco.mj_kinematics(scene.model, data)
    footprint = matplotlib.path.Path(top)
    for name in ("obstacle5_ramp", "obstacle5_ramp_platform"):
        g = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert footprint.contains_point(data.geom_xpos[g, :2]), name
    # the side view is the x-z projection of the same solid: its x extent is the footprint's
    np.testing.assert_allclose([side[:, 0].min(), side[:, 0].max()], [top[:, 0].min(), top[:, 0].max()], atol=1e-12)
    np.testing.assert_allclose([side[:, 1].min(), side[:, 1].max()], [offset[2], ramp["rise"] + offset[2]])


def _patches_before_the_registry(config, offsets):
    """the obstacle drawing as it was before obstacle types became components."""
    shapes, m = [], 0
    for obstacle in config["scene"]["obstacles"]:
        kind = obstacle["type"]
        if kind == "ground":
            continue
        dx, dy, dz = offsets[m] if m < len(offsets) else (0.0, 0.0, 0.0)
        m += 1
        if kind in ("wall", "block"):
            c, (hx, hy), yaw, h = (
                np.array(obstacle["center"]),
                obstacle["size"],
                obstacle.get("yaw", 0.0),
                obstacle["height"],
            )
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
            rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            top = corners @ rot.T + c + (dx, dy)
            xs = top[:, 0]
            side = np.array([[xs.min(), dz], [xs.max(), dz], [xs.max(), h + dz], [xs.min(), h + dz]])
        elif kind in ("ceiling", "ceiling_feature"):
            c, (hx, hy), z, t = (
                np.array(obstacle["center"]),
                obstacle["size"],
                obstacle["height"],
                obstacle.get("thickness", 0.006),
            )
            top = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) + c + (dx, dy)
            side = np.array(
                [
                    [c[0] - hx + dx, z + dz],
                    [c[0] + hx + dx, z + dz],
                    [c[0] + hx + dx, z + t + dz],
                    [c[0] - hx + dx, z + t + dz],
                ]
            )
        else:  # ramp (drawn unrotated: every shipped ramp has yaw 0)
            (sx, sy), length, width = obstacle["start"], obstacle["length"], obstacle["width"]
            rise, platform = obstacle["rise"], obstacle.get("platform_length", 0.0)
            x0, x1, x2 = sx + dx, sx + length + dx, sx + length + platform + dx
            top = np.array(
                [
                    [x0, sy - width / 2 + dy],
                    [x2, sy - width / 2 + dy],
                    [x2, sy + width / 2 + dy],
                    [x0, sy + width / 2 + dy],
                ]
            )
            side = np.array([[x0, 0.0], [x1, rise + dz], [x2, rise + dz], [x2, 0.0]])
        shapes.append((kind, top, side))
    return shapes


def _same_polygon(a, b):
    # convex polygons: the same vertex set is the same polygon, whatever vertex it starts from
    np.testing.assert_allclose(np.array(sorted(map(tuple, a))), np.array(sorted(map(tuple, b))), atol=1e-12)


@pytest.mark.parametrize("scene", scene_names())
def test_obstacle_patches_match_the_drawing_before_the_registry(scene):
    config = build_config(scene)
    n_movable = len(build_scene(config).obstacle_jitter)
    rng = np.random.default_rng(0)
    level = rng.uniform(-0.1, 0.1, (n_movable, 3)) * [1.0, 1.0, 0.0]
    now, before = outlines(config["scene"]["obstacles"], level), _patches_before_the_registry(config, level)
    assert [kind for kind, _, _ in now] == [kind for kind, _, _ in before]
    for (kind, top, side), (_, top_before, side_before) in zip(now, before):
        np.testing.assert_allclose(top, top_before, atol=1e-12)
        _same_polygon(side, side_before)
    # a height offset moves every drawing rigidly, as it moves the mocap body (the old drawing
    # kept a ramp's foot at z = 0)
    dz = rng.uniform(0.01, 0.03, n_movable)
    lifted = outlines(config["scene"]["obstacles"], level + np.stack([0 * dz, 0 * dz, dz], axis=1))
    for (_, top, side), (_, top_level, side_level), z in zip(lifted, now, dz):
        np.testing.assert_allclose(top, top_level, atol=1e-12)
        _same_polygon(side, side_level + [0.0, z])


def test_trajectories_and_calibration_fly_against_the_types_face():
    hubs = np.array(
        [[0.0575, -0.0575, 0.02], [-0.0575, -0.0575, 0.02], [-0.0575, 0.0575, 0.02], [0.0575, 0.0575, 0.02]]
    )
    # a ceiling feature presents a ceiling, a block's top a ground
    config = _scene_with([ONE_OF_EACH[2]])
    ceiling = Surface.from_config(config, "ceiling", 0.0235, hubs)
    assert (ceiling.axis, ceiling.surface, ceiling.direction, ceiling.rotor_offset) == (2, 1.5, -1.0, 0.02)
    ground = Surface.from_config(_scene_with([ONE_OF_EACH[4]]), "ground", 0.0235, hubs)
    assert (ground.axis, ground.surface, ground.direction, ground.rotor_offset) == (2, 0.2, 1.0, -0.02)
    geometry = hover_geometry(config, "ceiling", hubs, 0.0235)
    np.testing.assert_allclose(geometry.origin, [0.8, 0.8, 1.48])
    np.testing.assert_allclose(geometry.direction, [0.0, 0.0, -1.0])
    # a turned wall has no face across an axis
    turned = _scene_with([ONE_OF_EACH[0], ONE_OF_EACH[3]])
    with pytest.raises(ValueError, match=r"'scene\.obstacles\[1\]' \(a wall\) has none"):
        Surface.from_config(turned, "wall", 0.0235, hubs)
    with pytest.raises(ValueError, match=r"scene\.obstacles\[1\]\.yaw' = 0"):
        hover_geometry(turned, "wall", hubs, 0.0235)
