"""What every IPE env exposes, computed for n vehicles at once: the action modes, the observation
and the info. The single env uses it with n = 1, the vector env with n = num_envs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from ipe_gym.components import ComponentConfig, Positive, validate_config
from ipe_gym.envs.channels import Channel, channel_names, has_compiled_read
from ipe_gym.envs.goal_task import GoalTask
from ipe_gym.envs.readout import ObservationReadout
from ipe_gym.kernels import kernel
from ipe_gym.layouts import LAYOUT_IDS, Layout, LayoutGenerator
from ipe_gym.obstacles import PARKED_OFFSET
from ipe_gym.scene import arena_bounds, check_clear_of_obstacles
from ipe_gym.sim import FlightSimulator
from ipe_gym.sim_state import R_ATTITUDE, R_OUTSIDE, R_POSITION, R_VELOCITY
from ipe_gym.vehicles import base_config

ACTION_MODES = ("velocity", "position", "motors")
# the sensing channels an env observes by default (base.yaml's observations.channels: the paper's
# signals), and the built-in channels of the task and oracle groups; an env's own list is its channels'
OBSERVATION_KEYS = tuple(base_config()["observations"]["channels"])
INFO_KEYS = (
    "d_ground",
    "d_ceiling",
    "d_wall",
    "position",
    "velocity",
    "attitude",
    "collision",
    "thrust_ratio",
    "time",
    "out_of_arena",
)
TASK_OBSERVATION_KEYS = channel_names("task")
ORACLE_OBSERVATION_KEYS = channel_names("oracle")
RESET_OPTIONS = ("position", "yaw", "layout", "without_obstacles")
_START_KEYS = ("position", "yaw", "jitter")


def observation_space(channels: Sequence[Channel]) -> spaces.Dict:
    """The Dict of the env's channels' boxes, in observation order."""
    return spaces.Dict({channel.name: channel.space() for channel in channels})


def action_space(mode: str, arena_low: np.ndarray, arena_high: np.ndarray, rotors: int = 4) -> spaces.Box:
    if mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {mode!r}")
    if mode == "velocity":
        return spaces.Box(-1.0, 1.0, (3,), np.float32)
    if mode == "position":
        return spaces.Box(arena_low.astype(np.float32), arena_high.astype(np.float32), dtype=np.float32)
    return spaces.Box(0.0, 1.0, (rotors,), np.float32)


def apply_actions(
    sim: FlightSimulator,
    mode: str,
    actions: np.ndarray,
    max_speed: float,
    arena_low: np.ndarray,
    arena_high: np.ndarray,
) -> np.ndarray | None:
    """Turn actions (n, k) into setpoints; returns the motor commands in ``motors`` mode, else None."""
    if mode == "velocity":
        _velocity_setpoints(actions, max_speed, sim.control_dt, arena_low, arena_high, sim.position_sp, sim.velocity_sp)
        return None
    if mode == "position":
        sim.position_sp[:] = np.clip(actions, arena_low, arena_high)
        sim.velocity_sp[:] = 0.0
        return None
    return np.clip(actions, 0.0, 1.0)


@kernel
def _velocity_setpoints(
    actions: np.ndarray,
    max_speed: float,
    dt: float,
    low: np.ndarray,
    high: np.ndarray,
    position_sp: np.ndarray,
    velocity_sp: np.ndarray,
) -> None:
    """Velocity actions (n, 3) in [-1, 1] (clipped) times ``max_speed`` m/s move each position
    setpoint for one control step of ``dt`` s, kept inside the arena; the setpoint velocity is the
    move over dt. (NumPy took five array operations per step for this, each a few microseconds.)"""
    for i in range(actions.shape[0]):
        for k in range(3):
            velocity = min(max(actions[i, k], -1.0), 1.0) * max_speed
            target = min(max(position_sp[i, k] + velocity * dt, low[k]), high[k])
            velocity_sp[i, k] = (target - position_sp[i, k]) / dt
            position_sp[i, k] = target


class ObservationReader:
    """An env's observation from its channels: the ones that declare a compiled read
    (:mod:`ipe_gym.envs.readout`) in one call, the others one by one, in observation order."""

    def __init__(self, channels: Sequence[Channel], n: int):
        compiled = [channel for channel in channels if has_compiled_read(channel)]
        self.n = n
        self.readout = ObservationReadout([(c.name, len(c.columns), c.compiled()) for c in compiled], n)
        self._plan = [(c.name, self.readout.slices.get(c.name), len(c.columns), c) for c in channels]

    def _block(self) -> np.ndarray:
        block = np.empty(self.n * self.readout.width, np.float32)  # new every call: the entries view it
        if self.readout.width:
            self.readout.run(block)
        return block

    def read(self) -> dict[str, np.ndarray]:
        """(n, k) float32 observation arrays (see ``ipe_gym.envs.base``), new every call."""
        block = self._block()
        return {
            name: channel.read() if span is None else block[span].reshape(self.n, k)
            for name, span, k, channel in self._plan
        }

    def row(self) -> dict[str, np.ndarray]:
        """The only vehicle's (k,) float32 arrays (n = 1), as a single env observes them, new every call."""
        block = self._block()
        return {name: channel.row() if span is None else block[span] for name, span, _, channel in self._plan}


def task_update(
    task: GoalTask,
    info: Mapping[str, np.ndarray],
    stepped: np.ndarray,
    previous: Mapping[str, np.ndarray] | None = None,
    reset: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Step the task of the vehicles that ``stepped``, from their ``infos`` (true position, collision).

    Returns rewards (n,) (zero where not stepped), success (n,) and the task info arrays. Vehicles
    that neither stepped nor were ``reset`` keep their ``previous`` info."""
    rewards, success, fresh = task.step(
        info["position"], info["collision"], active=stepped, out_of_arena=info["out_of_arena"]
    )
    if previous:
        keep = ~(stepped | (np.zeros_like(stepped) if reset is None else reset))
        for key, value in fresh.items():
            value[keep] = previous[key][keep]
    return rewards, success, fresh  # zero where not stepped: the task's step pays only the active


def vehicle_info(sim: FlightSimulator, time: float, i: int = 0) -> tuple[dict[str, Any], np.ndarray]:
    """Vehicle i's entries of :func:`infos` as a single env reports them (numbers as Python scalars,
    arrays as rows), new every call, and the fresh readout block (n, R_*) its rows view, whose
    position and arena columns a goal task reads. The same keys as :func:`infos`, built without the
    (n, ...) arrays in between: a single env's step spent about 20 us turning those into scalars."""
    r = sim.readout.copy()
    row = r[i]
    d_ground, d_ceiling, d_wall = sim.effects.distance[i].tolist()
    info = {
        "d_ground": d_ground,
        "d_ceiling": d_ceiling,
        "d_wall": d_wall,
        "position": row[R_POSITION : R_POSITION + 3],
        "velocity": row[R_VELOCITY : R_VELOCITY + 3],
        "attitude": row[R_ATTITUDE : R_ATTITUDE + 3],
        "collision": bool(sim.state.collided[i] > 0),
        "thrust_ratio": sim.effects.thrust_ratio[i].copy(),
        "time": float(time),
        "out_of_arena": bool(row[R_OUTSIDE] > 0.0),
    }
    return info, r


def infos(sim: FlightSimulator, time: np.ndarray) -> dict[str, Any]:
    """(n, ...) info arrays, new arrays every call, from the simulator's readout of its last step or
    reset; ``out_of_arena`` tells whether the centre of mass left the scene's arena."""
    # two fresh arrays, and the entries views of them: a copy per entry cost a microsecond each
    r, distance = sim.readout.copy(), sim.effects.distance.copy()
    return {
        "d_ground": distance[:, 0],
        "d_ceiling": distance[:, 1],
        "d_wall": distance[:, 2],
        "position": r[:, R_POSITION : R_POSITION + 3],
        "velocity": r[:, R_VELOCITY : R_VELOCITY + 3],
        "attitude": r[:, R_ATTITUDE : R_ATTITUDE + 3],
        "collision": sim.state.collided > 0,
        "thrust_ratio": sim.effects.thrust_ratio.copy(),
        "time": np.array(time, dtype=float),
        "out_of_arena": r[:, R_OUTSIDE] > 0.0,
    }


class EnvConfig(ComponentConfig):
    """``env``."""

    max_speed: Positive  # m/s, velocity action of magnitude 1
    terminate_on_collision: bool


class EnvSettings:
    """The env-level settings of a config, validated (shared by the single and vector envs)."""

    def __init__(self, max_speed: float, terminate_on_collision: bool, arena_low: np.ndarray, arena_high: np.ndarray):
        self.max_speed, self.terminate_on_collision = max_speed, terminate_on_collision
        self.arena_low, self.arena_high = arena_low, arena_high

    @classmethod
    def from_config(
        cls, config: Mapping[str, Any], action_mode: str, terminate_on_collision: bool | None
    ) -> EnvSettings:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {action_mode!r}")
        env_cfg = validate_config(EnvConfig, config["env"], "env")
        low, high = arena_bounds(config["scene"])
        terminate = env_cfg.terminate_on_collision if terminate_on_collision is None else bool(terminate_on_collision)
        return cls(env_cfg.max_speed, terminate, low, high)


def start_pose(
    config: Mapping[str, Any], options: Mapping[str, Any], arena_low: np.ndarray, arena_high: np.ndarray
) -> tuple[np.ndarray, float]:
    """The reset position (m) and yaw (rad) from reset options or the scene's start; clear errors."""
    for key in options:
        if key not in RESET_OPTIONS:
            raise ValueError(f"unknown reset option {key!r} (known: {', '.join(RESET_OPTIONS)})")
    start = config["scene"]["start"]
    for key in start:
        if key not in _START_KEYS:
            raise ValueError(f"unknown config key 'scene.start.{key}' (known: {', '.join(_START_KEYS)})")
    try:
        position = np.asarray(options.get("position", start["position"]), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"reset option 'position' must be 3 finite numbers, got {options.get('position')!r}") from None
    try:
        yaw = float(options.get("yaw", start.get("yaw", 0.0)))
    except (TypeError, ValueError):
        raise ValueError(f"reset option 'yaw' must be a number (rad), got {options.get('yaw')!r}") from None
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ValueError(f"reset option 'position' must be 3 finite numbers, got {position.tolist()}")
    if np.any(position < arena_low) or np.any(position > arena_high):
        raise ValueError(
            f"reset position {position.tolist()} is outside the arena {arena_low.tolist()}..{arena_high.tolist()}"
        )
    if not np.isfinite(yaw):
        raise ValueError("reset option 'yaw' must be finite")
    return position, yaw


def start_jitter(config: Mapping[str, Any]) -> np.ndarray:
    """(3,) m, half-widths of the uniform offset of the scene's start (``scene.start.jitter``)."""
    jitter = np.asarray(config["scene"]["start"].get("jitter", (0.0, 0.0, 0.0)), dtype=float)
    if jitter.shape != (3,) or np.any(jitter < 0) or not np.all(np.isfinite(jitter)):
        raise ValueError("config key 'scene.start.jitter' must be 3 numbers >= 0 (m)")
    return jitter


@dataclass(frozen=True)
class ResetPlan:
    """What a reset puts a vehicle into: its start (m), yaw (rad), the movable obstacles' offsets
    (n_mocap, 3) m and yaws (n_mocap,) rad (None: where the model has them), its goals (g, 3) m
    (None: the scene's) and the procedural layout they came from (None for a fixed scene)."""

    position: np.ndarray
    yaw: float
    obstacle_offsets: np.ndarray | None = None
    obstacle_yaws: np.ndarray | None = None
    goals: np.ndarray | None = None
    layout: Layout | None = None


def draw_reset(
    config: Mapping[str, Any],
    sim: FlightSimulator,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    arena_low: np.ndarray,
    arena_high: np.ndarray,
    layouts: LayoutGenerator | None = None,
) -> ResetPlan:
    """The reset's start, yaw, obstacle placement and goals, drawn from ``rng``.

    A scene with a procedural layout (``layouts``) draws one layout id from ``rng`` (or takes reset
    option ``layout``) and flies that layout. Otherwise start jitter applies unless ``options`` fixes
    the position, and nothing is drawn when every jitter is zero, so scenes without randomization
    keep their random streams. Reset option ``without_obstacles=True`` parks every movable obstacle
    after the draw: the same start, goals and random streams, with nothing to avoid."""
    position, yaw = start_pose(config, options, arena_low, arena_high)
    yaws = goals = layout = None
    if layouts is None and options.get("layout") is not None:
        raise ValueError(
            "reset option 'layout' applies to a scene with a procedural layout ('scene.layout', e.g. "
            "IPEProcedural-v0); this scene's obstacles are fixed"
        )
    if layouts is not None:
        layout_id = options.get("layout")
        if layout_id is None:
            layout_id = int(rng.integers(LAYOUT_IDS))
        elif (
            isinstance(layout_id, bool)
            or not isinstance(layout_id, (int, np.integer))
            or not 0 <= int(layout_id) < LAYOUT_IDS
        ):
            raise ValueError(f"reset option 'layout' must be a whole number in [0, {LAYOUT_IDS}), got {layout_id!r}")
        layout = layouts.draw(int(layout_id))
        position = position if "position" in options else layout.start
        yaw = yaw if "yaw" in options else layout.yaw
        offsets, yaws, goals = layout.offsets.copy(), layout.yaws.copy(), layout.goals.copy()
    else:
        jitter = start_jitter(config)
        if "position" not in options and np.any(jitter > 0):
            position = np.clip(position + rng.uniform(-jitter, jitter), arena_low, arena_high)
        obstacle_jitter = sim.scene.obstacle_jitter
        offsets = rng.uniform(-obstacle_jitter, obstacle_jitter) if np.any(obstacle_jitter > 0) else None
    without = options.get("without_obstacles", False)
    if not isinstance(without, (bool, np.bool_)):
        raise ValueError(f"reset option 'without_obstacles' must be True or False, got {without!r}")
    if without:
        offsets = np.tile(np.asarray(PARKED_OFFSET, dtype=float), (len(sim.scene.obstacle_jitter), 1))
    if "position" in options:
        what = "reset option 'position'"
    elif layout is not None:
        what = f"the start of layout {layout.layout_id} ({layout.split} split)"
    elif np.any(start_jitter(config) > 0):
        what = "the start drawn from 'scene.start.position' and 'scene.start.jitter',"
    else:
        what = "config key 'scene.start.position'"
    check_clear_of_obstacles(sim.scene.model, sim.scene.body_id, position, yaw, offsets, what, yaws)
    return ResetPlan(position, yaw, offsets, yaws, goals, layout)
