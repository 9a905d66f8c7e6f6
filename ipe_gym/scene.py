"""Build one MuJoCo model from a vehicle MJCF, the vehicle's motor parameters and a scene's obstacles.

Obstacles (``scene.obstacles`` in YAML, each a mapping with ``type``):

- ``ground``: floor plane at ``height`` (m).
- ``ceiling`` / ``ceiling_feature``: horizontal plate, lower face at ``height``, centred at
  ``center`` [x, y], half-extents ``size`` [x, y], ``thickness`` (m).
- ``wall``: vertical plate standing on z = 0, centred at ``center`` [x, y], half-extents ``size``
  [thickness/2, length/2], ``height`` (m), turned by ``yaw`` (rad) about z.
- ``block``: a box standing on z = 0 (a raised floor), the same keys as a wall.
- ``ramp``: a slope that rises ``rise`` over ``length`` along its own +x from ``start`` [x, y],
  ``width`` wide, then a level platform ``platform_length`` long at the top; turned by ``yaw``.

Every obstacle but the ground may carry ``jitter`` [dx, dy, dz] (m, default 0): the half-widths of
a uniform offset drawn at each reset from the env's seed. Each such obstacle is a MuJoCo mocap body
whose geoms keep their scene coordinates, so the offset is a per-vehicle ``data.mocap_pos`` and the
vehicles of one vector env can each see their own placement. Mocap bodies do not collide with the
world or with one another, only with the vehicle.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import mujoco
import numpy as np

from ipe_gym.asset_files import vehicle_file
from ipe_gym.config import positive
from ipe_gym.mujoco_native import USERDATA_SIZE
from ipe_gym.physics.rays import RayLayout

VEHICLE_BODY = "vehicle"
N_ROTORS = 4
_ACRYLIC = (0.62, 0.82, 0.95, 0.45)  # the paper's obstacles are acrylic sheets
_NO_JITTER = (0.0, 0.0, 0.0)
# m: a vehicle geom closer than this to an obstacle counts as touching it (float noise, not a gap)
TOUCH_TOLERANCE = 1e-6
_OBSTACLE_GEOM = re.compile(r"obstacle(\d+)_(.+?)(_platform)?$")
_OBSTACLE_KEYS = {
    "ground": {"height": 0.0},
    "ceiling": {"center": None, "height": None, "size": None, "thickness": 0.006, "jitter": _NO_JITTER},
    "ceiling_feature": {"center": None, "height": None, "size": None, "thickness": 0.006, "jitter": _NO_JITTER},
    "wall": {"center": None, "size": None, "height": None, "yaw": 0.0, "jitter": _NO_JITTER},
    "block": {"center": None, "size": None, "height": None, "yaw": 0.0, "jitter": _NO_JITTER},
    "ramp": {"start": None, "length": None, "width": None, "rise": None, "platform_length": 0.0, "yaw": 0.0,
             "jitter": _NO_JITTER},
}


@dataclass(frozen=True)
class BuiltScene:
    """A compiled model and what the simulator needs to know about it."""

    model: mujoco.MjModel
    layout: RayLayout
    ray_sensor_offset: int  # index of the first ray value in ``data.sensordata``
    body_id: int
    rotor_gear_yaw: np.ndarray  # (4,) yaw torque per newton of thrust, signed
    obstacle_jitter: np.ndarray  # (n_mocap, 3) m, half-widths of each movable obstacle's reset offset
    contact_sensor_offset: int  # index in ``data.sensordata`` of the number of contacts this substep


def _quat_yaw(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _rotate(xy: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


def _obstacle_params(obstacle: Any, index: int) -> tuple[str, dict[str, Any]]:
    key = f"scene.obstacles[{index}]"
    if not isinstance(obstacle, Mapping) or "type" not in obstacle:
        raise ValueError(f"{key} must be a mapping with a 'type' ({', '.join(_OBSTACLE_KEYS)})")
    kind = obstacle["type"]
    if kind not in _OBSTACLE_KEYS:
        raise ValueError(f"config key '{key}.type' must be one of {', '.join(_OBSTACLE_KEYS)}, got {kind!r}")
    spec = _OBSTACLE_KEYS[kind]
    params = {}
    for name, value in obstacle.items():
        if name == "type":
            continue
        if name not in spec:
            raise ValueError(f"unknown config key '{key}.{name}' for a {kind} (known: {', '.join(spec)})")
        params[name] = value
    for name, default in spec.items():
        if name not in params:
            if default is None:
                raise ValueError(f"config key '{key}.{name}' is required for a {kind}")
            params[name] = default
        value = np.asarray(params[name], dtype=float)
        if not np.all(np.isfinite(value)):
            raise ValueError(f"config key '{key}.{name}' must be finite, got {params[name]!r}")
        params[name] = value
    for name in ("size", "center", "start"):
        if name in params and params[name].shape != (2,):
            raise ValueError(f"config key '{key}.{name}' must be a list of 2 numbers")
    if "jitter" in params and (params["jitter"].shape != (3,) or np.any(params["jitter"] < 0)):
        raise ValueError(f"config key '{key}.jitter' must be 3 numbers >= 0 (m)")
    for name in ("size", "thickness", "length", "width", "rise"):
        if name in params:
            for v in np.atleast_1d(params[name]):
                positive(v, f"{key}.{name}")
    if kind in ("wall", "block"):
        positive(params["height"], f"{key}.height")
    return kind, params


def _add_ground(world: Any, p: dict[str, Any], name: str) -> None:
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                   pos=[0, 0, float(p["height"])], material="floor")


def _add_plate(world: Any, p: dict[str, Any], name: str) -> None:
    half_t = float(p["thickness"]) / 2
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[*p["size"], half_t],
                   pos=[*p["center"], float(p["height"]) + half_t], rgba=_ACRYLIC)


def _add_wall(world: Any, p: dict[str, Any], name: str) -> None:
    half_h = float(p["height"]) / 2
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[*p["size"], half_h],
                   pos=[*p["center"], half_h], quat=_quat_yaw(float(p["yaw"])), rgba=_ACRYLIC)


def _add_ramp(world: Any, p: dict[str, Any], name: str) -> None:
    yaw, length, rise, width = float(p["yaw"]), float(p["length"]), float(p["rise"]), float(p["width"])
    slope = float(np.arctan2(rise, length))
    half_len, half_t = float(np.hypot(length, rise)) / 2, 0.005
    # slope: a thin box whose top face runs from (start, 0) to (start + length, rise)
    mid = np.array(p["start"]) + _rotate(np.array([length / 2, 0.0]), yaw)
    drop = half_t / np.cos(slope)
    pitch_quat = np.array([np.cos(-slope / 2), 0.0, np.sin(-slope / 2), 0.0])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, np.array(_quat_yaw(yaw)), pitch_quat)
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[half_len, width / 2, half_t],
                   pos=[*mid, rise / 2 - drop], quat=quat.tolist(), rgba=_ACRYLIC)
    platform = float(p["platform_length"])
    if platform > 0:
        centre = np.array(p["start"]) + _rotate(np.array([length + platform / 2, 0.0]), yaw)
        world.add_geom(name=f"{name}_platform", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[platform / 2, width / 2, rise / 2], pos=[*centre, rise / 2],
                       quat=_quat_yaw(yaw), rgba=_ACRYLIC)


_BUILDERS: dict[str, Callable[[Any, dict[str, Any], str], None]] = {
    "ground": _add_ground,
    "ceiling": _add_plate,
    "ceiling_feature": _add_plate,
    "wall": _add_wall,
    "block": _add_wall,
    "ramp": _add_ramp,
}


def _add_visuals(spec: mujoco.MjSpec) -> None:
    # a brighter headlight, so surfaces lit only from above (a ceiling's underside) stay visible
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.65, 0.8], rgb2=[0.1, 0.12, 0.16], width=256, height=256)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.32, 0.34, 0.36], rgb2=[0.24, 0.26, 0.28], width=300, height=300)
    floor = spec.add_material(name="floor", texrepeat=[8, 8], reflectance=0.1)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8], castshadow=True)
    spec.worldbody.add_light(pos=[2, -2, 3], dir=[-0.5, 0.5, -0.7], diffuse=[0.35, 0.35, 0.35], castshadow=False)
    spec.worldbody.add_camera(name="overview", pos=[1.7, -1.9, 1.25], xyaxes=[0.726, 0.688, -0.000, -0.245, 0.259, 0.934])


def ray_period_substeps(config: Mapping[str, Any], timestep: float) -> int:
    """Physics substeps between two ray casts (``proximity.ray_rate_hz``). The casts must fall on
    the same substeps of every control step, so the rate must split a control step evenly."""
    control_hz = positive(config["control"]["position"]["rate_hz"], "control.position.rate_hz")
    ray_hz = positive(config["proximity"]["ray_rate_hz"], "proximity.ray_rate_hz")
    substeps = 1.0 / (control_hz * timestep)
    period = 1.0 / (ray_hz * timestep)
    if abs(substeps - round(substeps)) > 1e-6:
        raise ValueError(f"config key 'control.position.rate_hz' must divide the physics rate {1 / timestep:g} Hz")
    if abs(period - round(period)) > 1e-6 or round(period) < 1 or round(substeps) % round(period):
        rates = [f"{1 / (p * timestep):g}" for p in range(1, int(round(substeps)) + 1) if int(round(substeps)) % p == 0]
        raise ValueError(f"config key 'proximity.ray_rate_hz' must split a control step into equal parts; with "
                         f"{int(round(substeps))} substeps per control step that is one of {', '.join(rates)} Hz, "
                         f"got {ray_hz:g}")
    return int(round(period))


def build_scene(config: Mapping[str, Any]) -> BuiltScene:
    """Compile the model of a full configuration (see :func:`ipe_gym.config.build_config`)."""
    spec = mujoco.MjSpec.from_file(str(vehicle_file(config["vehicle"], ".xml")))
    motor = config["motor"]
    tau = positive(motor["time_constant"], "motor.time_constant")
    max_thrust = positive(motor["max_thrust"], "motor.max_thrust")
    yaw_ratio = positive(motor["yaw_torque_ratio"], "motor.yaw_torque_ratio")
    gear_yaw = np.empty(N_ROTORS)
    for i in range(N_ROTORS):
        act = spec.actuator(f"motor{i + 1}")
        act.dynprm[0] = tau
        act.gainprm[0] = max_thrust
        act.gear[5] = float(np.sign(act.gear[5])) * yaw_ratio
        gear_yaw[i] = act.gear[5]

    _add_visuals(spec)
    obstacles = config["scene"]["obstacles"]
    if not isinstance(obstacles, list):
        raise ValueError("config key 'scene.obstacles' must be a list")
    jitter = []
    for i, obstacle in enumerate(obstacles):
        kind, params = _obstacle_params(obstacle, i)
        parent = spec.worldbody
        if kind != "ground":
            # at the origin, so its geoms' scene coordinates stay exact; mocap_pos is the reset offset
            parent = spec.worldbody.add_body(name=f"obstacle{i}", mocap=True)
            jitter.append(params.pop("jitter"))
        _BUILDERS[kind](parent, params, f"obstacle{i}_{kind}")

    arena = config["scene"]["arena"]
    arena_low, arena_high = np.asarray(arena["low"], dtype=float), np.asarray(arena["high"], dtype=float)
    for k, goal in enumerate(config["scene"]["goals"]):
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"config key 'scene.goals[{k}]' must be 3 finite numbers")
        if np.any(goal < arena_low) or np.any(goal > arena_high):
            raise ValueError(f"config key 'scene.goals[{k}]' = {goal.tolist()} is outside the arena "
                             f"(scene.arena.low {arena_low.tolist()}, scene.arena.high {arena_high.tolist()})")
        # a marker only: sites never collide and rays ignore them
        spec.worldbody.add_site(name=f"goal{k + 1}", pos=goal.tolist(), size=[0.02, 0, 0], rgba=[0.2, 0.9, 0.3, 0.8])

    proximity = config["proximity"]
    disk_rays = proximity["disk_rays"]
    if isinstance(disk_rays, bool) or not isinstance(disk_rays, int) or disk_rays < 0:
        raise ValueError(f"config key 'proximity.disk_rays' must be a whole number >= 0, got {disk_rays!r}")
    ring = positive(proximity["ring_fraction"], "proximity.ring_fraction")
    if ring > 1:
        raise ValueError(f"config key 'proximity.ring_fraction' must be <= 1, got {ring}")
    hubs = np.array([spec.site(f"rotor{i + 1}").pos for i in range(N_ROTORS)], dtype=float)
    radius = float(spec.geom("rotor_disk1").size[0])
    layout = RayLayout(hubs, radius, disk_rays, ring)
    body = spec.body(VEHICLE_BODY)
    dist = 1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST)
    normal = 1 << int(mujoco.mjtRayDataField.mjRAYDATA_NORMAL)
    period = ray_period_substeps(config, float(spec.option.timestep))
    for ray in layout.sites():
        body.add_site(name=ray.name, pos=list(ray.position), quat=list(ray.quat), group=5)
        sensor = spec.add_sensor(name=f"{ray.name}_range", type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
                                 objtype=mujoco.mjtObj.mjOBJ_SITE, objname=ray.name)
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
    return BuiltScene(model, layout, offset, body_id, gear_yaw, np.array(jitter, dtype=float).reshape(-1, 3),
                      contact_offset)


def _obstacle_of_geom(name: str) -> tuple[int, str] | None:
    """(index in ``scene.obstacles``, type) of an obstacle geom's name, None for any other geom."""
    match = _OBSTACLE_GEOM.match(name)
    return None if match is None else (int(match.group(1)), match.group(2))


def check_clear_of_obstacles(model: mujoco.MjModel, body_id: int, position: np.ndarray, yaw: float,
                             obstacle_offsets: np.ndarray | None, what: str) -> None:
    """ValueError naming the obstacle when the level vehicle at ``position`` (m, centre of mass) and
    ``yaw`` (rad) is inside or touching any obstacle of the compiled scene.

    The test is MuJoCo's signed distance (``mj_geomDistance``) between every vehicle geom and every
    obstacle geom, with the movable obstacles moved by ``obstacle_offsets`` (n_mocap, 3) m, so it is
    exact for the boxes, ramps and planes the scenes are built from. ``what`` says where the
    position came from, e.g. "reset option 'position'".
    """
    data = mujoco.MjData(model)  # scratch: the simulator's own data stays untouched
    data.qpos[:3] = position
    data.qpos[3:7] = _quat_yaw(float(yaw))
    if obstacle_offsets is not None:
        data.mocap_pos[:] = obstacle_offsets
    mujoco.mj_kinematics(model, data)
    vehicle = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body_id]
    worst: tuple[float, int, int] | None = None  # (signed distance, vehicle geom, obstacle geom)
    for g in range(model.ngeom):
        if _obstacle_of_geom(model.geom(g).name) is None:
            continue
        for v in vehicle:
            distance = mujoco.mj_geomDistance(model, data, v, g, 0.01, None)
            if distance <= TOUCH_TOLERANCE and (worst is None or distance < worst[0]):
                worst = (distance, v, g)
    if worst is None:
        return
    distance, v, g = worst
    index, kind = _obstacle_of_geom(model.geom(g).name)
    inside = distance < -TOUCH_TOLERANCE
    moved = "" if obstacle_offsets is None else " (at this reset's obstacle placement)"
    depth = f"reaches {1000 * -distance:.1f} mm into it" if inside else "touches it"
    raise ValueError(
        f"{what} {np.round(position, 6).tolist()} puts the vehicle {'inside' if inside else 'touching'} "
        f"'scene.obstacles[{index}]' (a {kind}){moved}: its geom '{model.geom(v).name}' {depth}; start clear "
        "of every obstacle")
