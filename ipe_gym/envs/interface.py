"""What every IPE env exposes, computed for n vehicles at once: the action modes, the observation
and the info. The single env uses it with n = 1, the vector env with n = num_envs."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from gymnasium import spaces

from ipe_gym.config import positive
from ipe_gym.envs.goal_task import REWARD_TERMS, GoalTask
from ipe_gym.flight.rotations import wrap
from ipe_gym.kernels import kernel
from ipe_gym.physics.effects import nearest_wall_direction
from ipe_gym.scene import check_clear_of_obstacles
from ipe_gym.sim import FlightSimulator

ACTION_MODES = ("velocity", "position", "motors")
OBSERVATION_KEYS = ("motor", "motor_pairs", "acc", "gyro", "att_err")
INFO_KEYS = ("d_ground", "d_ceiling", "d_wall", "position", "velocity", "attitude", "collision",
             "thrust_ratio", "time", "out_of_arena")
TASK_OBSERVATION_KEYS = ("goal_delta", "velocity", "attitude")
ORACLE_OBSERVATION_KEYS = ("true_distance", "wall_direction")
RESET_OPTIONS = ("position", "yaw")
_START_KEYS = ("position", "yaw", "jitter")
ARENA_SPAN = 10.0  # m, bound of the goal_delta box (every shipped arena is smaller)
SPEED_LIMIT = 5.0  # m/s, bound of the estimated-velocity box
ACC_LIMIT, GYRO_LIMIT = 160.0, 35.0  # m/s^2 and rad/s: the IMU's full-scale ranges (16 g, 2000 deg/s)


def observation_space(task: bool = False, oracle: bool = False, d_max: float = 1.0) -> spaces.Dict:
    """The IPE signals; a task adds ``goal_delta``, ``velocity`` and ``attitude``, ``oracle`` the true distances."""
    boxes = {
        "motor": spaces.Box(0.0, 1.0, (4,), np.float32),
        "motor_pairs": spaces.Box(0.0, 1.0, (4,), np.float32),
        "acc": spaces.Box(-ACC_LIMIT, ACC_LIMIT, (3,), np.float32),
        "gyro": spaces.Box(-GYRO_LIMIT, GYRO_LIMIT, (3,), np.float32),
        "att_err": spaces.Box(-np.pi, np.pi, (3,), np.float32),
    }
    if task:
        boxes["goal_delta"] = spaces.Box(-ARENA_SPAN, ARENA_SPAN, (3,), np.float32)
        boxes["velocity"] = spaces.Box(-SPEED_LIMIT, SPEED_LIMIT, (3,), np.float32)
        boxes["attitude"] = spaces.Box(-np.pi, np.pi, (3,), np.float32)
    if oracle:
        boxes["true_distance"] = spaces.Box(0.0, np.float32(d_max), (3,), np.float32)
        boxes["wall_direction"] = spaces.Box(-1.0, 1.0, (3,), np.float32)
    return spaces.Dict(boxes)


def action_space(mode: str, arena_low: np.ndarray, arena_high: np.ndarray) -> spaces.Box:
    if mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {mode!r}")
    if mode == "velocity":
        return spaces.Box(-1.0, 1.0, (3,), np.float32)
    if mode == "position":
        return spaces.Box(arena_low.astype(np.float32), arena_high.astype(np.float32), dtype=np.float32)
    return spaces.Box(0.0, 1.0, (4,), np.float32)


def apply_actions(sim: FlightSimulator, mode: str, actions: np.ndarray, max_speed: float,
                  arena_low: np.ndarray, arena_high: np.ndarray) -> np.ndarray | None:
    """Turn actions (n, k) into setpoints; returns the motor commands in ``motors`` mode, else None."""
    dt = sim.control_dt
    # np.minimum(np.maximum(...)) is np.clip for the finite actions the envs accept, at a third of its cost
    if mode == "velocity":
        velocity = np.minimum(np.maximum(actions, -1.0), 1.0) * max_speed
        target = np.minimum(np.maximum(sim.position_sp + velocity * dt, arena_low), arena_high)
        sim.velocity_sp[:] = (target - sim.position_sp) / dt
        sim.position_sp[:] = target
        return None
    if mode == "position":
        sim.position_sp[:] = np.clip(actions, arena_low, arena_high)
        sim.velocity_sp[:] = 0.0
        return None
    return np.clip(actions, 0.0, 1.0)


@kernel
def _signals(command, acc, gyro, estimated_euler, measured_euler, motor, pairs, acc_out, gyro_out, att_err):
    """The IPE signals of every vehicle into new float32 arrays, in one compiled pass (the NumPy
    version spent about 25 us per step in a dozen small calls): the commands, eq. (5)'s side-pair
    means, the IMU readings clipped to its full scale, and Theta_e wrapped to [-pi, pi)."""
    for i in range(command.shape[0]):
        u = command[i]
        for r in range(4):
            motor[i, r] = u[r]
        pairs[i, 0], pairs[i, 1] = (u[0] + u[1]) / 2, (u[2] + u[3]) / 2
        pairs[i, 2], pairs[i, 3] = (u[0] + u[3]) / 2, (u[1] + u[2]) / 2
        for k in range(3):
            acc_out[i, k] = min(max(acc[i, k], -ACC_LIMIT), ACC_LIMIT)
            gyro_out[i, k] = min(max(gyro[i, k], -GYRO_LIMIT), GYRO_LIMIT)
            att_err[i, k] = wrap(estimated_euler[i, k] - measured_euler[i, k])


def observations(sim: FlightSimulator, task: GoalTask | None = None, oracle: bool = False) -> dict[str, np.ndarray]:
    """(n, k) float32 observation arrays (see ``ipe_gym.envs.base``), new arrays every call."""
    n, s = sim.n, sim.state
    out = {"motor": np.empty((n, 4), np.float32), "motor_pairs": np.empty((n, 4), np.float32),
           "acc": np.empty((n, 3), np.float32), "gyro": np.empty((n, 3), np.float32),
           "att_err": np.empty((n, 3), np.float32)}
    _signals(s.command, s.acc, s.gyro, s.estimated_euler, s.measured_euler, *out.values())
    if task is not None:
        # what the flight controller knows: the motion-capture observer's position and velocity
        delta = task.active_goal() - sim.observer.position
        out["goal_delta"] = np.clip(delta, -ARENA_SPAN, ARENA_SPAN).astype(np.float32)
        out["velocity"] = np.clip(sim.observer.velocity, -SPEED_LIMIT, SPEED_LIMIT).astype(np.float32)
        out["attitude"] = sim.state.estimated_euler.astype(np.float32)  # EKF roll, pitch, yaw
    if oracle:
        out["true_distance"] = sim.effects.distance.astype(np.float32)
        out["wall_direction"] = wall_directions(sim).astype(np.float32)
    return out


def wall_directions(sim: FlightSimulator) -> np.ndarray:
    """(n, 3) unit vectors, world frame, from each vehicle toward its nearest wall (zero for none)."""
    layout, offset = sim.scene.layout, sim.scene.ray_sensor_offset
    return np.array([nearest_wall_direction(d.sensordata[offset:offset + layout.n_values], d.xmat[sim.body_id], layout)
                     for d in sim.datas])


def task_infos(task: GoalTask, terms: dict[str, np.ndarray] | None, success: np.ndarray | None,
               position: np.ndarray) -> dict[str, Any]:
    """(n, ...) task info arrays: ``reward_<term>``, ``is_success``, ``goal_index``, ``goal``,
    ``goal_distance``; no terms and no success (a reset) give zeros."""
    n = len(position)
    goal = task.active_goal()
    out: dict[str, Any] = {f"reward_{name}": np.zeros(n) if terms is None else terms[name].copy() for name in REWARD_TERMS}
    out.update(is_success=np.zeros(n, dtype=bool) if success is None else success.copy(), goal_index=task.goal_index.copy(),
               goal=goal.copy(), goal_distance=np.linalg.norm(goal - position, axis=1))
    return out


def task_update(task: GoalTask, info: Mapping[str, np.ndarray], stepped: np.ndarray,
                previous: Mapping[str, np.ndarray] | None = None, reset: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Step the task of the vehicles that ``stepped``, from their ``infos`` (true position, collision).

    Returns rewards (n,) (zero where not stepped), success (n,) and the task info arrays. Vehicles
    that neither stepped nor were ``reset`` keep their ``previous`` info."""
    rewards, terms, success = task.step(info["position"], info["collision"], active=stepped)
    fresh = task_infos(task, terms, success, info["position"])
    if previous:
        keep = ~(stepped | (np.zeros_like(stepped) if reset is None else reset))
        for key, value in fresh.items():
            value[keep] = previous[key][keep]
    return np.where(stepped, rewards, 0.0), success, fresh


def infos(sim: FlightSimulator, time: np.ndarray, arena_low: np.ndarray, arena_high: np.ndarray) -> dict[str, Any]:
    """(n, ...) info arrays; ``out_of_arena`` tells whether the centre of mass left the arena."""
    position, velocity, attitude = sim.true_states()
    distance = sim.effects.distance
    return {
        "d_ground": distance[:, 0].copy(),
        "d_ceiling": distance[:, 1].copy(),
        "d_wall": distance[:, 2].copy(),
        "position": position,
        "velocity": velocity,
        "attitude": attitude,
        "collision": sim.state.collided > 0,
        "thrust_ratio": sim.effects.thrust_ratio.copy(),
        "time": np.asarray(time, dtype=float).copy(),
        "out_of_arena": np.any((position < arena_low) | (position > arena_high), axis=1),
    }


class EnvSettings:
    """The env-level settings of a config, validated (shared by the single and vector envs)."""

    def __init__(self, max_speed: float, terminate_on_collision: bool, arena_low: np.ndarray, arena_high: np.ndarray):
        self.max_speed, self.terminate_on_collision = max_speed, terminate_on_collision
        self.arena_low, self.arena_high = arena_low, arena_high

    @classmethod
    def from_config(cls, config: Mapping[str, Any], action_mode: str, terminate_on_collision: bool | None) -> "EnvSettings":
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {action_mode!r}")
        env_cfg = config["env"]
        arena = config["scene"]["arena"]
        low, high = np.asarray(arena["low"], dtype=float), np.asarray(arena["high"], dtype=float)
        if low.shape != (3,) or high.shape != (3,) or np.any(low >= high):
            raise ValueError("config keys 'scene.arena.low' and 'scene.arena.high' must be 3 numbers each, low < high")
        terminate = bool(env_cfg["terminate_on_collision"]) if terminate_on_collision is None else bool(terminate_on_collision)
        return cls(positive(env_cfg["max_speed"], "env.max_speed"), terminate, low, high)


def start_pose(config: Mapping[str, Any], options: Mapping[str, Any], arena_low: np.ndarray,
               arena_high: np.ndarray) -> tuple[np.ndarray, float]:
    """The reset position (m) and yaw (rad) from reset options or the scene's start; clear errors."""
    for key in options:
        if key not in RESET_OPTIONS:
            raise ValueError(f"unknown reset option {key!r} (known: {', '.join(RESET_OPTIONS)})")
    start = config["scene"]["start"]
    for key in start:
        if key not in _START_KEYS:
            raise ValueError(f"unknown config key 'scene.start.{key}' (known: {', '.join(_START_KEYS)})")
    position = np.asarray(options.get("position", start["position"]), dtype=float)
    yaw = float(options.get("yaw", start.get("yaw", 0.0)))
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ValueError(f"reset option 'position' must be 3 finite numbers, got {position.tolist()}")
    if np.any(position < arena_low) or np.any(position > arena_high):
        raise ValueError(f"reset position {position.tolist()} is outside the arena {arena_low.tolist()}..{arena_high.tolist()}")
    if not np.isfinite(yaw):
        raise ValueError("reset option 'yaw' must be finite")
    return position, yaw


def start_jitter(config: Mapping[str, Any]) -> np.ndarray:
    """(3,) m, half-widths of the uniform offset of the scene's start (``scene.start.jitter``)."""
    jitter = np.asarray(config["scene"]["start"].get("jitter", (0.0, 0.0, 0.0)), dtype=float)
    if jitter.shape != (3,) or np.any(jitter < 0) or not np.all(np.isfinite(jitter)):
        raise ValueError("config key 'scene.start.jitter' must be 3 numbers >= 0 (m)")
    return jitter


def draw_reset(config: Mapping[str, Any], sim: FlightSimulator, options: Mapping[str, Any], rng: np.random.Generator,
               arena_low: np.ndarray, arena_high: np.ndarray) -> tuple[np.ndarray, float, np.ndarray | None]:
    """The reset's start (m), yaw (rad) and movable-obstacle offsets (m, or None), drawn from ``rng``.

    Start jitter applies unless ``options`` fixes the position; nothing is drawn when every jitter
    is zero, so scenes without randomization keep their random streams."""
    position, yaw = start_pose(config, options, arena_low, arena_high)
    jitter = start_jitter(config)
    if "position" not in options and np.any(jitter > 0):
        position = np.clip(position + rng.uniform(-jitter, jitter), arena_low, arena_high)
    obstacle_jitter = sim.scene.obstacle_jitter
    offsets = rng.uniform(-obstacle_jitter, obstacle_jitter) if np.any(obstacle_jitter > 0) else None
    if "position" in options:
        what = "reset option 'position'"
    elif np.any(jitter > 0):
        what = "the start drawn from 'scene.start.position' and 'scene.start.jitter',"
    else:
        what = "config key 'scene.start.position'"
    check_clear_of_obstacles(sim.scene.model, sim.scene.body_id, position, yaw, offsets, what)
    return position, yaw, offsets
