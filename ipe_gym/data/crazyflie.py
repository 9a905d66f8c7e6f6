"""Real Crazyflie flights as ipe-gym datasets (``ipe-gym import crazyflie``).

A flight log becomes one trial of a dataset with the columns and metadata of
:mod:`ipe_gym.data.collection`, so ``ipe-gym train``, ``ipe-gym evaluate`` and ``ipe-gym baseline
--data`` read it as they read a simulated one. One log is one trial; several logs are trials
0, 1, ... in the order given.

Log formats (decoded by :mod:`ipe_gym.data.crazyflie_formats`, which describes them): the uSD-card
event log of the Bitcraze micro-SD deck, and the cfclient CSV log, a single file or a cfclient
session folder. A log that ends early is refused unless ``allow_truncated`` keeps its complete part.

Variables read (names as the firmware logs them; ``rename`` maps other names in a log onto these,
e.g. ``{"mocap.x": "locSrv.x"}``), with their Crazyflie units and what they become:

- ``motor.m1`` .. ``motor.m4``: the motor PWM ratios, 0..65535 (``uint16``) -> ``motor_1..4`` =
  PWM / 65535, and ``motor_pairs``.
- ``acc.x``, ``acc.y``, ``acc.z``: specific force in g, body frame (about +1 g on z in hover) ->
  ``acc_x..z`` = g x 9.81 m/s^2.
- ``gyro.x``, ``gyro.y``, ``gyro.z``: body rates in deg/s -> ``gyro_x..z`` in rad/s.
- ``stateEstimate.roll``, ``stateEstimate.pitch``, ``stateEstimate.yaw``: the EKF attitude in
  degrees, the pitch in the legacy CF2 sign (positive nose up) -> the EKF side of ``att_err_*``.
- ``locSrv.x``, ``locSrv.y``, ``locSrv.z`` (m) and ``locSrv.qx``, ``locSrv.qy``, ``locSrv.qz``,
  ``locSrv.qw`` (unit quaternion, body to world): the motion-capture pose the Crazyflie received
  (its external pose) -> ``x, y, z``, ``roll, pitch, yaw``, the mocap side of ``att_err_*`` and
  the true distances.

Frames: the Crazyflie body frame is x forward, y left, z up, and its motors are M1 front-right,
M2 back-right, M3 back-left, M4 front-left: the frame and rotor numbering of ipe-gym's vehicles
(``assets/vehicles/cf134.xml``), so every vector keeps its components. The motion-capture world
frame must be the scene's: z up, metres, with the origin and axes the scene YAML places its
obstacles in. The pose is taken as the pose of the vehicle's body origin (cf134: its centre of
mass); ``pose_offset`` (m, body frame) moves it there from the motion-capture pivot. The
firmware's Euler angles are ZYX like ipe-gym's except for the inverted pitch, so the EKF pitch is
minus ``stateEstimate.pitch``. Then ``att_err`` = EKF minus motion-capture roll, pitch, yaw,
wrapped to [-pi, pi), as in the simulator.

Motor command: the firmware's PWM ratio (0..65535, the duty ratio it commands each motor) divided by
65535 is ipe-gym's normalised command u in [0, 1], which the simulator turns into thrust T_max u^2
(``motor.thrust_curve``); ``motor_pairs`` are the side means of u by the vehicle's rotor layout,
as the simulator's channel computes them. acc and gyro are clipped to the simulated IMU's full
scale (16 g, 2000 deg/s) like the simulated ones.

Sampling: every variable is read at the dataset's rate (``rate_hz``; default the scene config's
position-loop rate, 20 Hz, the paper's f_s): row k at log time t0 + k / rate holds each variable's
latest sample at or before it, as a 20 Hz loop reading the latest values would (the simulator records
the instantaneous state at each control step the same way). The rows span the flight: from the
first to the last instant at which all four motors run (PWM > 0) and every variable has been
logged. A variable whose latest sample is older than ``max_gap`` seconds on some row (the log lost
data there) is refused, naming it and the log time.

Labels: the true ``d_ground``, ``d_ceiling``, ``d_wall`` and ``wall_dir_*`` come from the pose and
the scene: the vehicle is posed in the scene's compiled model (the simulator's own, obstacles at
their scene coordinates, no ``jitter``), MuJoCo casts the simulator's rays and the simulator's
effects code turns them into distances, so a pose gives the distances a simulated dataset records
for it. ``collision`` is any contact of the posed vehicle with the scene; ``vx, vy, vz`` are
central differences of the sampled position. ``thrust_ratio_*`` are NaN: no real flight measures
T/T_inf. No env stepped: ``action_*`` are NaN, ``reward`` 0, ``terminated`` false, ``zone`` 0.

Metadata: as a collection's, with ``env_id`` null, ``source`` ``"crazyflie"``, ``trajectory``
``"real flight"`` (no far bound: eq. (11)'s scale is the largest training distance below the ray
cap), ``control_frequency`` the rate, and per log its path, SHA-256, format, log-time span and
each variable's median logging rate.

:func:`~ipe_gym.data.crazyflie_formats.write_usd_log` and
:func:`~ipe_gym.data.crazyflie_formats.write_cfclient_csv` write the two formats (for tests and
examples: no real log ships with ipe-gym); both are importable from here too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ipe_gym.data.crazyflie_formats import FIXED_FREQUENCY_EVENT as FIXED_FREQUENCY_EVENT
from ipe_gym.data.crazyflie_formats import CrazyflieLog, Series, read_log
from ipe_gym.data.crazyflie_formats import UsdEvent as UsdEvent
from ipe_gym.data.crazyflie_formats import decode_usd_log as decode_usd_log
from ipe_gym.data.crazyflie_formats import write_cfclient_csv as write_cfclient_csv
from ipe_gym.data.crazyflie_formats import write_usd_log as write_usd_log
from ipe_gym.data.pose_labels import PoseLabeller
from ipe_gym.physics.surfaces import SURFACES

PWM_FULL_SCALE = 65535.0
TIME_EPSILON = 1e-6  # s: timestamps are whole microseconds, so a grid time this close to a sample is at it

MOTOR_VARIABLES = ("motor.m1", "motor.m2", "motor.m3", "motor.m4")
ACC_VARIABLES = ("acc.x", "acc.y", "acc.z")
GYRO_VARIABLES = ("gyro.x", "gyro.y", "gyro.z")
ESTIMATE_VARIABLES = ("stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw")
MOCAP_VARIABLES = ("locSrv.x", "locSrv.y", "locSrv.z", "locSrv.qx", "locSrv.qy", "locSrv.qz", "locSrv.qw")
# what each group is, for the message naming a missing variable
VARIABLE_GROUPS = {
    "motor PWM": MOTOR_VARIABLES,
    "accelerometer": ACC_VARIABLES,
    "gyro": GYRO_VARIABLES,
    "EKF attitude": ESTIMATE_VARIABLES,
    "motion-capture pose": MOCAP_VARIABLES,
}
REQUIRED_VARIABLES = tuple(name for names in VARIABLE_GROUPS.values() for name in names)
# channels the importer fills; columns a flight log cannot give keep the recorder's defaults
IMPORTED_CHANNELS = ("motor", "motor_pairs", "acc", "gyro", "att_err")
DEFAULT_MAX_GAP = 0.2  # s


def renamed(log: CrazyflieLog, rename: Mapping[str, str]) -> dict[str, Series]:
    """The log's variables with each ``rename`` key (a name in the log) under its value, all at
    once (``a=b,b=c`` swaps nothing twice); a renamed variable replaces one logged under its new name."""
    for old, new in rename.items():
        if old not in log.variables:
            raise ValueError(f"rename {old}={new}: {log.path} logs no variable {old!r}")
    variables = {name: series for name, series in log.variables.items() if name not in rename}
    variables.update({new: log.variables[old] for old, new in rename.items()})
    return variables


# ------------------------------------------------------------------ the import
def default_surface(config: Mapping[str, Any], scene: str | Path) -> str:
    """The surface a scene's flights are about: a shipped scene's own; else the one surface its
    obstacles other than the floor present (the ground when there is none)."""
    from ipe_gym.data.collection import SURFACE_OF_SCENE
    from ipe_gym.obstacles import parse_obstacles

    if str(scene) in SURFACE_OF_SCENE:
        return SURFACE_OF_SCENE[str(scene)]
    found = {
        cls.surface
        for cls, _ in parse_obstacles(config["scene"]["obstacles"])
        if cls.name != "ground" and cls.surface is not None
    }
    if len(found) > 1:
        raise ValueError(
            f"the scene has obstacles of several surfaces ({', '.join(sorted(found))}): say which one "
            "the flights are about (--surface)"
        )
    return found.pop() if found else "ground"


def _missing_message(log: CrazyflieLog, missing: Sequence[str]) -> str:
    groups = [group for group, names in VARIABLE_GROUPS.items() if any(n in missing for n in names)]
    logged = sorted(log.variables)
    listing = ", ".join(logged[:30]) + (f" and {len(logged) - 30} more" if len(logged) > 30 else "")
    return (
        f"{log.path} lacks the variable(s) {', '.join(missing)} ({', '.join(groups)}), or has no sample of "
        f"them; it logs "
        f"{listing or 'nothing'}; log them, or map the log's names onto them with --rename OLD=NEW"
    )


def _flight_window(variables: Mapping[str, Series], path: Path) -> tuple[float, float]:
    """(first, last) log time (s) at which every motor runs and every variable has a sample."""
    start, end = -math.inf, math.inf
    for name in MOTOR_VARIABLES:
        series = variables[name]
        running = np.flatnonzero(series.values > 0)
        if running.size == 0:
            raise ValueError(f"{path}: {name} never exceeds 0: the log holds no flight")
        start, end = max(start, series.time[running[0]]), min(end, series.time[running[-1]])
    for name in REQUIRED_VARIABLES:
        series = variables[name]
        start, end = max(start, series.time[0]), min(end, series.time[-1])
    if not end > start:
        raise ValueError(f"{path}: the four motors never run at once while every variable is logged")
    return float(start), float(end)


def _hold(series: Series, grid: np.ndarray, name: str, max_gap: float, path: Path) -> np.ndarray:
    """The latest sample at or before each grid time; ValueError if one is older than ``max_gap``."""
    index = np.searchsorted(series.time, grid + TIME_EPSILON, side="right") - 1
    age = grid - series.time[index]
    worst = int(np.argmax(age))
    if age[worst] > max_gap:
        raise ValueError(
            f"{path}: {name} has no sample in the {age[worst]:.3f} s before log time {grid[worst]:.3f} s, "
            f"more than the max gap {max_gap:g} s (--max-gap): the log lost data there"
        )
    values = series.values[index]
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"{path}: {name} is not a finite number at log time {grid[bad[0]]:.3f} s")
    return values


def _median_rate(series: Series) -> float | None:
    steps = np.diff(series.time)
    return round(float(1.0 / np.median(steps)), 3) if steps.size else None


def _table(
    log: CrazyflieLog,
    variables: Mapping[str, Series],
    env: Any,
    labeller: PoseLabeller,
    rate: float,
    max_gap: float,
    pose_offset: np.ndarray,
    trial: int,
) -> tuple[pa.Table, dict[str, Any]]:
    """One log as the dataset rows of trial ``trial``, and its provenance."""
    from ipe_gym.data.collection import FlightRecorder
    from ipe_gym.envs.channels import ACC_LIMIT, GYRO_LIMIT
    from ipe_gym.flight.control import GRAVITY
    from ipe_gym.flight.rotations import qeuler, quat_rotate, wrap_angle

    path = log.path
    start, end = _flight_window(variables, path)
    rows = int(math.floor((end - start) * rate + 1e-9)) + 1
    if rows < 2:
        raise ValueError(f"{path}: the flight lasts {end - start:.3f} s, under two samples at {rate:g} Hz")
    grid = start + np.arange(rows) / rate
    held = {name: _hold(variables[name], grid, name, max_gap, path) for name in REQUIRED_VARIABLES}

    pwm = np.stack([held[n] for n in MOTOR_VARIABLES], axis=1)
    if pwm.min() < 0 or pwm.max() > PWM_FULL_SCALE:
        name = MOTOR_VARIABLES[int(np.argmax((pwm < 0).any(axis=0) | (pwm > PWM_FULL_SCALE).any(axis=0)))]
        raise ValueError(
            f"{path}: {name} leaves the PWM range 0..65535 (values {pwm.min():g} .. {pwm.max():g}); "
            "log the motor PWM ratios motor.m1..m4"
        )
    command = pwm / PWM_FULL_SCALE
    acc = np.clip(np.stack([held[n] for n in ACC_VARIABLES], axis=1) * GRAVITY, -ACC_LIMIT, ACC_LIMIT)
    gyro = np.clip(np.radians(np.stack([held[n] for n in GYRO_VARIABLES], axis=1)), -GYRO_LIMIT, GYRO_LIMIT)
    roll, pitch, yaw = (np.radians(held[n]) for n in ESTIMATE_VARIABLES)
    estimated = np.stack([roll, -pitch, yaw], axis=1)  # the firmware logs the pitch inverted (legacy CF2)

    pivot = np.stack([held[n] for n in MOCAP_VARIABLES[:3]], axis=1)
    qx, qy, qz, qw = (held[n] for n in MOCAP_VARIABLES[3:])
    quat = np.stack([qw, qx, qy, qz], axis=1)
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(norm < 0.5)  # no pose received yet reads as a zero quaternion
    if bad.size:
        raise ValueError(
            f"{path}: the motion-capture quaternion {', '.join(MOCAP_VARIABLES[3:])} has norm "
            f"{norm[bad[0]]:.3g} at log time {grid[bad[0]]:.3f} s: no pose there"
        )
    quat /= norm[:, None]
    position = pivot + quat_rotate(quat, pose_offset)
    labels = labeller.label(position, quat)
    measured = np.array([qeuler(*q) for q in quat]).reshape(rows, 3)

    recorder = FlightRecorder(env, rows)
    columns: dict[str, np.ndarray] = {
        "time": grid - start,
        "x": position[:, 0],
        "y": position[:, 1],
        "z": position[:, 2],
        "roll": measured[:, 0],
        "pitch": measured[:, 1],
        "yaw": measured[:, 2],
        "collision": labels["collision"],
    }
    for axis, name in enumerate(("vx", "vy", "vz")):
        columns[name] = np.gradient(position[:, axis], 1.0 / rate)
    for s, surface in enumerate(SURFACES):
        columns[f"d_{surface}"] = labels["distance"][:, s]
    for c, name in enumerate(recorder.wall_label.columns):
        columns[name] = labels["wall"][:, c]
    for name in recorder.ratios:
        columns[name] = np.full(rows, np.nan)  # a real flight does not measure T/T_inf
    signals = {
        "motor": command,
        "acc": acc,
        "gyro": gyro,
        "att_err": wrap_angle(estimated - measured),
        "motor_pairs": _side_means(env, command),
    }
    for key, names in recorder.signals.items():
        for c, name in enumerate(names):
            columns[name] = signals[key][:, c]
    # what no flight log gives: the env's action, reward and termination (the recorder's defaults)
    untouched = set(getattr(recorder, "actions", ())) | ({"reward", "terminated"} & set(recorder.records))
    unfilled = sorted(set(recorder.records) - set(columns) - untouched)
    if unfilled:  # the dataset schema grew: an import must not leave a label at a made-up zero
        raise RuntimeError(f"the Crazyflie importer does not fill the dataset column(s) {', '.join(unfilled)}")
    for name, values in columns.items():
        recorder.records[name][:, 0] = values
    provenance = {
        "path": str(path.resolve()),
        "sha256": log.sha256,
        "format": log.format,
        "truncated": log.truncated,
        "rows": rows,
        "log_time": [start, start + (rows - 1) / rate],
        "rates_hz": {name: _median_rate(variables[name]) for name in REQUIRED_VARIABLES},
    }
    return recorder.table(0, rows, trial), provenance


def _side_means(env: Any, command: np.ndarray) -> np.ndarray:
    """The ``motor_pairs`` channel's side means of each row's commands: its rotor groups and its
    reduction, into float64 (the channel's observation is float32)."""
    from ipe_gym.envs.readout import side_means

    pairs = next(c for c in env.channels if c.name == "motor_pairs")
    return side_means(command, pairs.members)


def parse_renames(text: str) -> dict[str, str]:
    """The ``rename`` mapping of ``ipe-gym import crazyflie --rename``: ``OLD=NEW`` pairs,
    comma-separated (e.g. ``mocap.x=locSrv.x,mocap.y=locSrv.y``); ValueError for a malformed pair."""
    rename: dict[str, str] = {}
    for pair in (p.strip() for p in text.split(",") if p.strip()):
        old, sep, new = (part.strip() for part in pair.partition("="))
        if not (sep and old and new):
            raise ValueError(f"--rename must be OLD=NEW pairs, comma-separated (e.g. mocap.x=locSrv.x), got {pair!r}")
        rename[old] = new
    return rename


def import_crazyflie(
    logs: Sequence[str | Path],
    scene: str | Path,
    out: str | Path,
    surface: str | None = None,
    rate_hz: float | None = None,
    rename: Mapping[str, str] | None = None,
    max_gap: float = DEFAULT_MAX_GAP,
    pose_offset: Sequence[float] = (0.0, 0.0, 0.0),
    allow_truncated: bool = False,
    config: Any = None,
    overwrite: bool = False,
) -> Path:
    """Turn Crazyflie flight logs into a dataset at ``out`` (Parquet; module docstring).

    ``logs``: uSD-card logs, cfclient CSV files or cfclient session folders, one trial each.
    ``scene``: the room the flights were in (a shipped scene name or a scene YAML), whose obstacles
    give the true distances; ``config`` overrides its config (e.g. the vehicle). ``surface``: the
    one the flights are about (default :func:`default_surface`). ``rate_hz``: rows per second
    (default the config's position-loop rate). ``rename``: log name -> expected name
    (:func:`parse_renames` reads it from ``--rename``).
    ``pose_offset``: body-frame vector (m) from the motion-capture pivot to the body origin.
    An existing ``out`` is refused unless ``overwrite``; the file is written atomically."""
    from ipe_gym.atomic import check_writable
    from ipe_gym.data.collection import write_table
    from ipe_gym.envs.base import IPEEnv
    from ipe_gym.runs import output_lock

    if isinstance(logs, (str, Path)) or not logs:
        raise ValueError("name at least one log (a sequence of paths)")
    if rate_hz is not None and not (0 < rate_hz < math.inf):
        raise ValueError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
    if not 0 < max_gap < math.inf:
        raise ValueError(f"max_gap must be a finite number of seconds > 0, got {max_gap!r}")
    offset = np.asarray(pose_offset, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise ValueError(f"pose_offset must be 3 finite numbers (m, body frame), got {list(pose_offset)!r}")
    if surface is not None and surface not in SURFACES:
        raise ValueError(f"surface must be one of {', '.join(SURFACES)}, got {surface!r}")
    rename = dict(rename or {})
    out = Path(out)
    if Path(str(scene)).suffix in (".yaml", ".yml") and Path(str(scene)).is_file():
        scene = str(Path(scene).resolve())  # one scene file, however its path is spelled
    check_writable(out)  # a folder or an unwritable place, named before --overwrite is advised
    with output_lock(out):
        if out.exists() and not overwrite:
            raise ValueError(f"{out} exists; pass --overwrite to replace it, or use another --out")
        env = IPEEnv(scene=scene, config=config)
        try:
            table = _import(env, logs, scene, surface, rate_hz, rename, max_gap, offset, allow_truncated)
        finally:
            env.close()
        out.parent.mkdir(parents=True, exist_ok=True)
        write_table(table, out)
    return out


def _import(
    env: Any,
    logs: Sequence[str | Path],
    scene: str | Path,
    surface: str | None,
    rate_hz: float | None,
    rename: dict[str, str],
    max_gap: float,
    offset: np.ndarray,
    allow_truncated: bool,
) -> pa.Table:
    """The dataset table of ``logs`` flown in ``env``'s scene (:func:`import_crazyflie`)."""
    import ipe_gym
    from ipe_gym.data.collection import METADATA_KEY

    if env.config["scene"].get("layout") is not None:
        raise ValueError(
            "the scene is procedural (scene.layout): its obstacles move at every reset, so no fixed "
            "geometry gives a real flight's distances; describe the room's obstacles in a scene YAML"
        )
    if env.simulator.n_rotors != len(MOTOR_VARIABLES):
        raise ValueError(
            f"a Crazyflie logs {len(MOTOR_VARIABLES)} motors; vehicle {env.config['vehicle']!r} has "
            f"{env.simulator.n_rotors} rotors"
        )
    sensing = [c.name for c in env.channels if c.group == "sensing"]
    others = [name for name in sensing if name not in IMPORTED_CHANNELS]
    if others:
        raise ValueError(
            f"the config observes the channel(s) {', '.join(others)}, which no Crazyflie log gives "
            f"(the importer fills {', '.join(IMPORTED_CHANNELS)})"
        )
    surface = surface or default_surface(env.config, scene)
    from ipe_gym.data.trajectories import Surface

    sim = env.simulator  # the scene must hold the surface, or every row's distance to it is the cap
    Surface.from_config(env.config, surface, sim.rotor_radius, sim.scene.layout.rotor_positions)
    rate = float(rate_hz or env.control_frequency)
    decoded = [read_log(path, allow_truncated) for path in logs]  # every log is checked before any is labelled
    named = []
    for log in decoded:
        variables = renamed(log, rename)
        missing = [name for name in REQUIRED_VARIABLES if name not in variables or not len(variables[name].time)]
        if missing:
            raise ValueError(_missing_message(log, missing))
        named.append(variables)
    labeller = PoseLabeller(env)
    tables, provenance = [], []
    for trial, (log, variables) in enumerate(zip(decoded, named, strict=True)):
        table, source = _table(log, variables, env, labeller, rate, max_gap, offset, trial)
        tables.append(table)
        provenance.append(source)
    metadata = {
        "env_id": None,
        "source": "crazyflie",
        "scene": str(scene),
        "config": env.config,
        "trajectory": "real flight",
        "trajectory_params": {},
        "surface": surface,
        "trials": len(decoded),
        "package_version": ipe_gym.__version__,
        "vehicle": env.config["vehicle"],
        "rotor_radius": env.rotor_radius,
        "d_max": env.d_max,
        "control_frequency": rate,
        "trajectory_far_ratio": None,
        "logs": provenance,
        "rename": rename,
        "max_gap": max_gap,
        "pose_offset": offset.tolist(),
        "variables": {group: list(names) for group, names in VARIABLE_GROUPS.items()},
    }
    table = pa.concat_tables(tables)
    return table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, default=str).encode()})
