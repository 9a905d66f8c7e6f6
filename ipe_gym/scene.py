"""Build one MuJoCo model from a vehicle MJCF, the vehicle's motor parameters and a scene's obstacles.

Obstacles (``scene.obstacles`` in YAML, each a mapping with ``type``) are components: each type is
a class registered under kind ``"obstacle"`` (:mod:`ipe_gym.obstacles`, whose docstrings list the
built-in types and their keys) that validates its keys and adds its geoms. Obstacle ``i`` of type
``t`` is the geom ``obstacle{i}_{t}`` (and ``obstacle{i}_{t}_{part}`` for further geoms).

Every movable obstacle (all built-ins but the ground) may carry ``jitter`` [dx, dy, dz] (m,
default 0): the half-widths of a uniform offset drawn at each reset from the env's seed. Each such
obstacle is a MuJoCo mocap body whose geoms keep their scene coordinates, so the offset is a
per-vehicle ``data.mocap_pos`` and the vehicles of one vector env can each see their own placement.
Mocap bodies do not collide with the world or with one another, only with the vehicle.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ipe_gym.components import REGISTRY, validate_config
from ipe_gym.flight.control import PositionConfig
from ipe_gym.mujoco_native import USERDATA_SIZE
from ipe_gym.obstacles import parse_obstacles, quat_yaw
from ipe_gym.physics.effects import proximity_config
from ipe_gym.physics.motors import motor_config
from ipe_gym.physics.rays import RayLayout
from ipe_gym.vehicles import vehicle

VEHICLE_BODY = "vehicle"
# m: a vehicle geom closer than this to an obstacle counts as touching it (float noise, not a gap)
TOUCH_TOLERANCE = 1e-6
_OBSTACLE_GEOM = re.compile(r"obstacle(\d+)_(.+)$")


@dataclass(frozen=True)
class BuiltScene:
    """A compiled model and what the simulator needs to know about it."""

    model: mujoco.MjModel
    layout: RayLayout
    ray_sensor_offset: int  # index of the first ray value in ``data.sensordata``
    body_id: int
    rotor_gear_yaw: np.ndarray  # (rotors,) yaw torque per newton of thrust, signed
    obstacle_jitter: np.ndarray  # (n_mocap, 3) m, half-widths of each movable obstacle's reset offset
    contact_sensor_offset: int  # index in ``data.sensordata`` of the number of contacts this substep


def _add_visuals(spec: mujoco.MjSpec) -> None:
    # a brighter headlight, so surfaces lit only from above (a ceiling's underside) stay visible
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.65, 0.8],
        rgb2=[0.1, 0.12, 0.16],
        width=256,
        height=256,
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.34, 0.36],
        rgb2=[0.24, 0.26, 0.28],
        width=300,
        height=300,
    )
    floor = spec.add_material(name="floor", texrepeat=[8, 8], reflectance=0.1)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8], castshadow=True)
    spec.worldbody.add_light(pos=[2, -2, 3], dir=[-0.5, 0.5, -0.7], diffuse=[0.35, 0.35, 0.35], castshadow=False)
    spec.worldbody.add_camera(
        name="overview", pos=[1.7, -1.9, 1.25], xyaxes=[0.726, 0.688, -0.000, -0.245, 0.259, 0.934]
    )


def ray_period_substeps(config: Mapping[str, Any], timestep: float) -> int:
    """Physics substeps between two ray casts (``proximity.ray_rate_hz``). The casts must fall on
    the same substeps of every control step, so the rate must split a control step evenly."""
    control_hz = validate_config(PositionConfig, config["control"]["position"], "control.position").rate_hz
    ray_hz = proximity_config(config["proximity"]).ray_rate_hz
    substeps = 1.0 / (control_hz * timestep)
    period = 1.0 / (ray_hz * timestep)
    if abs(substeps - round(substeps)) > 1e-6:
        raise ValueError(f"config key 'control.position.rate_hz' must divide the physics rate {1 / timestep:g} Hz")
    if abs(period - round(period)) > 1e-6 or round(period) < 1 or round(substeps) % round(period):
        rates = [f"{1 / (p * timestep):g}" for p in range(1, int(round(substeps)) + 1) if int(round(substeps)) % p == 0]
        raise ValueError(
            f"config key 'proximity.ray_rate_hz' must split a control step into equal parts; with "
            f"{int(round(substeps))} substeps per control step that is one of {', '.join(rates)} Hz, "
            f"got {ray_hz:g}"
        )
    return int(round(period))


def rotor_count(spec: mujoco.MjSpec) -> int:
    """The number of rotors of a vehicle MJCF: its actuators ``motor1..N``, each with a site
    ``rotor<i>`` at its hub and a disk geom ``rotor_disk<i>`` (the first one's radius is R)."""
    names = {a.name for a in spec.actuators}
    n = 0
    while f"motor{n + 1}" in names:
        n += 1
    if n < 4 or len(names) != n:
        raise ValueError(
            f"the vehicle MJCF must have actuators motor1..motorN (N >= 4) and no others, found "
            f"{', '.join(sorted(names)) or 'none'}"
        )
    sites = {s.name for s in spec.sites}
    missing = [f"rotor{i + 1}" for i in range(n) if f"rotor{i + 1}" not in sites]
    if missing:
        raise ValueError(f"the vehicle MJCF lacks the hub sites {', '.join(missing)}")
    return n


def arena_bounds(scene_cfg: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The low and high corner (3,) m of ``scene.arena``, whose leaving ends an episode; ValueError
    naming the keys unless both are 3 numbers with low < high."""
    arena = scene_cfg["arena"]
    low, high = np.asarray(arena["low"], dtype=float), np.asarray(arena["high"], dtype=float)
    if low.shape != (3,) or high.shape != (3,) or np.any(low >= high):
        raise ValueError("config keys 'scene.arena.low' and 'scene.arena.high' must be 3 numbers each, low < high")
    return low, high


def build_scene(config: Mapping[str, Any]) -> BuiltScene:
    """Compile the model of a full configuration (see :func:`ipe_gym.config.build_config`)."""
    spec = vehicle(config["vehicle"]).spec()
    motor = config["motor"]
    motor = motor_config(motor)
    tau, max_thrust, yaw_ratio = motor.time_constant, motor.max_thrust, motor.yaw_torque_ratio
    n_rotors = rotor_count(spec)
    gear_yaw = np.empty(n_rotors)
    for i in range(n_rotors):
        act = spec.actuator(f"motor{i + 1}")
        act.dynprm[0] = tau
        act.gainprm[0] = max_thrust
        act.gear[5] = float(np.sign(act.gear[5])) * yaw_ratio
        gear_yaw[i] = act.gear[5]

    _add_visuals(spec)
    jitter = []
    for i, (obstacle, params) in enumerate(parse_obstacles(config["scene"]["obstacles"])):
        parent = spec.worldbody
        if obstacle.movable:
            # at the origin, so its geoms' scene coordinates stay exact; mocap_pos is the reset offset
            parent = spec.worldbody.add_body(name=f"obstacle{i}", mocap=True)
            jitter.append(params.model_dump()["jitter"])  # every movable type's Config has it
        obstacle.build(parent, params, f"obstacle{i}_{obstacle.name}")

    arena_low, arena_high = arena_bounds(config["scene"])
    # a procedural layout draws its goals at each reset, so a fixed marker would mislead
    markers = config["scene"]["goals"] if config["scene"].get("layout") is None else []
    for k, goal in enumerate(config["scene"]["goals"]):
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"config key 'scene.goals[{k}]' must be 3 finite numbers")
        if np.any(goal < arena_low) or np.any(goal > arena_high):
            raise ValueError(
                f"config key 'scene.goals[{k}]' = {goal.tolist()} is outside the arena "
                f"(scene.arena.low {arena_low.tolist()}, scene.arena.high {arena_high.tolist()})"
            )
        if k >= len(markers):
            continue
        # a marker only: sites never collide and rays ignore them
        spec.worldbody.add_site(name=f"goal{k + 1}", pos=goal.tolist(), size=[0.02, 0, 0], rgba=[0.2, 0.9, 0.3, 0.8])

    proximity = proximity_config(config["proximity"])
    disk_rays, ring = proximity.disk_rays, proximity.ring_fraction
    hubs = np.array([spec.site(f"rotor{i + 1}").pos for i in range(n_rotors)], dtype=float)
    radius = float(spec.geom("rotor_disk1").size[0])
    layout = RayLayout(hubs, radius, disk_rays, ring)
    body = spec.body(VEHICLE_BODY)
    dist = 1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST)
    normal = 1 << int(mujoco.mjtRayDataField.mjRAYDATA_NORMAL)
    period = ray_period_substeps(config, float(spec.option.timestep))
    for ray in layout.sites():
        body.add_site(name=ray.name, pos=list(ray.position), quat=list(ray.quat), group=5)
        sensor = spec.add_sensor(
            name=f"{ray.name}_range",
            type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=ray.name,
        )
        sensor.intprm[0] = dist | (normal if ray.with_normal else 0)
        if period > 1:
            # MuJoCo casts the rays only every `period` substeps, on the last substep of each group:
            # the due times sit half a substep before it, so accumulated rounding in time cannot
            # move a cast to a neighbouring substep (a periodic sensor needs a history slot)
            sensor.nsample = 1
            sensor.interval = [period * spec.option.timestep, -1.5 * spec.option.timestep]
    # every contact of the scene, counted at the position stage of each substep (all contacts
    # involve the vehicle: obstacles are static or mocap bodies, which do not collide with each other)
    contacts = spec.add_sensor(name="contacts", type=mujoco.mjtSensor.mjSENS_CONTACT)
    contacts.intprm[0] = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    contacts.intprm[1] = 0  # no reduction: report matches in the order MuJoCo found them
    contacts.intprm[2] = 1  # one slot; its "found" value is the number of matching contacts

    spec.nuserdata = USERDATA_SIZE  # where the compiled control callback finds the simulator
    model = spec.compile()
    first = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{layout.sites()[0].name}_range")
    offset = int(model.sensor_adr[first])
    if int(model.nsensordata) - offset < layout.n_values:
        raise RuntimeError("ray sensors were not laid out contiguously")
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, VEHICLE_BODY)
    contact_offset = int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "contacts")])
    return BuiltScene(
        model, layout, offset, body_id, gear_yaw, np.array(jitter, dtype=float).reshape(-1, 3), contact_offset
    )


def _obstacle_of_geom(name: str) -> tuple[int, str] | None:
    """(index in ``scene.obstacles``, type) of an obstacle geom's name, None for any other geom."""
    match = _OBSTACLE_GEOM.match(name)
    if match is None:
        return None
    rest = match.group(2)
    # types may hold underscores (ceiling_feature), so the longest registered type the rest starts
    # with is the type and anything after it names a part ("obstacle1_ramp_platform")
    known = [t for t in REGISTRY.names("obstacle") if rest == t or rest.startswith(f"{t}_")]
    return int(match.group(1)), max(known, key=len) if known else rest


def place_obstacles(data: mujoco.MjData, offsets: np.ndarray | None, yaws: np.ndarray | None = None) -> None:
    """Move (``offsets`` (n_mocap, 3) m) and turn (``yaws`` (n_mocap,) rad, about the world z axis)
    the movable obstacles of one vehicle's MjData; None leaves them where the model puts them."""
    if offsets is not None:
        data.mocap_pos[:] = offsets
    if yaws is not None:
        data.mocap_quat[:] = [quat_yaw(float(yaw)) for yaw in np.asarray(yaws, dtype=float).reshape(-1)]


def obstacle_geoms(model: mujoco.MjModel) -> list[int]:
    """Every geom of every obstacle (named ``obstacle{i}_...``), in geom order."""
    return [g for g in range(model.ngeom) if _obstacle_of_geom(model.geom(g).name) is not None]


def pose_vehicle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    position: np.ndarray,
    yaw: float,
    obstacle_offsets: np.ndarray | None = None,
    obstacle_yaws: np.ndarray | None = None,
) -> None:
    """Put the level vehicle at ``position`` (m) and ``yaw`` (rad) in a scratch ``data``, the movable
    obstacles where given, and compute the geoms' poses (``mj_kinematics``, no dynamics)."""
    data.qpos[:3] = position
    data.qpos[3:7] = quat_yaw(float(yaw))
    place_obstacles(data, obstacle_offsets, obstacle_yaws)
    mujoco.mj_kinematics(model, data)


def nearest_geoms(
    model: mujoco.MjModel, data: mujoco.MjData, vehicle_geoms: list[int], geoms: list[int], reach: float
) -> tuple[float, int, int]:
    """(signed distance m, vehicle geom, other geom) of the nearest pair, by MuJoCo's
    ``mj_geomDistance``; (reach, -1, -1) when no pair is nearer than ``reach``."""
    best = (reach, -1, -1)
    for g in geoms:
        for v in vehicle_geoms:
            distance = mujoco.mj_geomDistance(model, data, v, g, reach, None)
            if distance < best[0]:
                best = (distance, v, g)
    return best


def check_clear_of_obstacles(
    model: mujoco.MjModel,
    body_id: int,
    position: np.ndarray,
    yaw: float,
    obstacle_offsets: np.ndarray | None,
    what: str,
    obstacle_yaws: np.ndarray | None = None,
) -> None:
    """ValueError naming the obstacle when the level vehicle at ``position`` (m, centre of mass) and
    ``yaw`` (rad) is inside or touching any obstacle of the compiled scene.

    The test is MuJoCo's signed distance (``mj_geomDistance``) between every vehicle geom and every
    obstacle geom (every geom named ``obstacle{i}_...``, whatever its type or shape), with the
    movable obstacles moved by ``obstacle_offsets`` (n_mocap, 3) m, so it is exact for the planes,
    boxes and other convex geoms obstacles are built from. ``what`` says where the position came
    from, e.g. "reset option 'position'".
    """
    data = mujoco.MjData(model)  # scratch: the simulator's own data stays untouched
    pose_vehicle(model, data, position, yaw, obstacle_offsets, obstacle_yaws)
    vehicle = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body_id]
    distance, v, g = nearest_geoms(model, data, vehicle, obstacle_geoms(model), 0.01)
    if distance > TOUCH_TOLERANCE:
        return
    found = _obstacle_of_geom(model.geom(g).name)
    assert found is not None  # g is one of obstacle_geoms(model)
    index, kind = found
    inside = distance < -TOUCH_TOLERANCE
    moved = "" if obstacle_offsets is None else " (at this reset's obstacle placement)"
    depth = f"reaches {1000 * -distance:.1f} mm into it" if inside else "touches it"
    raise ValueError(
        f"{what} {np.round(position, 6).tolist()} puts the vehicle {'inside' if inside else 'touching'} "
        f"'scene.obstacles[{index}]' (a {kind}){moved}: its geom '{model.geom(v).name}' {depth}; start clear "
        "of every obstacle"
    )
