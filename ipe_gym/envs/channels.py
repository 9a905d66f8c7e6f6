"""Observation channels as components: one class per observation key.

A channel has a ``name`` (its observation key), a ``group`` that says when an env observes it,
``columns`` (one dataset column name per element, in order), its Box bounds, and a ``Config``
for its own block ``observations.<name>`` (most built-ins have none). An instance belongs to one
env: :meth:`Channel.reset` is called for each vehicle the env resets and :meth:`Channel.read`
once per reset and step, for all n vehicles at once, returning a new (n, k) float32 array. A channel
implements ``read``; or ``write``, which fills a flat (n * k,) float32 array the base class hands
it; or, when its value is one of the operations of :mod:`ipe_gym.envs.readout` on arrays that live
as long as the env, ``compiled``, which declares that operation: an env then reads all such
channels in one compiled call per step.

Groups:

- ``"sensing"``: what the robot feels; an env observes the ones ``observations.channels`` lists
  (default: the paper's five signals, motor, motor_pairs, acc, gyro, att_err).
- ``"task"``: added by a goal task (goal_delta, velocity, attitude).
- ``"oracle"``: added with ``oracle=True`` (true_distance, wall_direction).

A user's channel is one class plus ``register(...)``; then ``config={"observations": {"channels":
[..., "<name>"]}}`` adds it (see ``examples/extend_channel.py``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ipe_gym.components import REGISTRY, Component, ComponentConfig, register, validate_config
from ipe_gym.envs.readout import (
    CLIP,
    COPY,
    GOAL_DIFFERENCE,
    SIDE_MEANS,
    WRAPPED_DIFFERENCE,
    CompiledRead,
    ObservationReadout,
)
from ipe_gym.kernels import kernel
from ipe_gym.physics.effects import nearest_wall_direction

GROUPS = ("sensing", "task", "oracle")
HOVER = "hover"  # an encoding offset: the vehicle's hover command
ARENA_SPAN = 10.0  # m, bound of the goal_delta box (every shipped arena is smaller)
SPEED_LIMIT = 5.0  # m/s, bound of the estimated-velocity box
ACC_LIMIT, GYRO_LIMIT = 160.0, 35.0  # m/s^2 and rad/s: the IMU's full-scale ranges (16 g, 2000 deg/s)


class Channel(Component):
    """Base of every observation channel (module docstring)."""

    kind: ClassVar[str] = "channel"
    group: ClassVar[str] = "sensing"
    columns: tuple[str, ...]  # a class default; a channel may set its own per instance (the motors)
    low: ClassVar[float] = -np.inf
    high: ClassVar[float] = np.inf
    # how an RL encoder normalises it: (value - offset) / scale; offset HOVER is the hover command of
    # the vehicle flown; None: the channel is not part of the standard RL encoding
    encoding: ClassVar[tuple[Any, float] | None] = None
    Config = ComponentConfig

    def __init__(self, config: ComponentConfig, env_config: Mapping[str, Any], sim: Any, task: Any = None):
        self.config, self.sim, self.task = config, sim, task

    @classmethod
    def validate_component(cls) -> None:
        if cls.group not in GROUPS:
            raise ValueError(f"channel '{cls.name}': group must be one of {', '.join(GROUPS)}, got {cls.group!r}")
        columns = getattr(cls, "columns", None)
        if not columns or not all(isinstance(c, str) and c.isidentifier() for c in columns):
            raise ValueError(f"channel '{cls.name}' needs 'columns', a tuple of identifiers (one per element)")
        if cls.read is Channel.read and cls.write is Channel.write and cls.compiled is Channel.compiled:
            raise ValueError(f"channel '{cls.name}' must implement read(), write(out) or compiled()")

    @classmethod
    def config_blocks(cls) -> Iterator[tuple[tuple[str, ...], dict[str, Any]]]:
        if cls.Config.model_fields:
            yield ("observations", cls.name), cls.Config().model_dump()

    def space(self) -> spaces.Box:
        return spaces.Box(np.float32(self.low), np.float32(self.high), (len(self.columns),), np.float32)

    def reset(self, i: int, rng: np.random.Generator) -> None:
        """Vehicle i was reset (its simulator state is the start's); channels with memory clear it."""

    def read(self) -> np.ndarray:
        """(n, k) float32, a new array: the channel's value for every vehicle now."""
        n = self.sim.n
        out = np.empty(n * len(self.columns), np.float32)
        self.write(out)
        return out.reshape(n, len(self.columns))

    def write(self, out: np.ndarray) -> None:
        """Fill ``out`` (n * k,) float32, vehicle by vehicle, with what :meth:`read` returns."""
        if has_compiled_read(self):
            if getattr(self, "_readout", None) is None:
                self._readout = ObservationReadout([(self.name, len(self.columns), self.compiled())], self.sim.n)
            self._readout.run(out)
        else:
            out[:] = self.read().reshape(-1)

    def compiled(self) -> CompiledRead:
        """The channel's value as an operation of the compiled readout (:mod:`ipe_gym.envs.readout`);
        only for channels that define it (see :func:`has_compiled_read`)."""
        raise NotImplementedError

    def row(self) -> np.ndarray:
        """(k,) float32, a new array: the value of the only vehicle (n = 1), as a single env observes it."""
        if type(self).write is Channel.write and not has_compiled_read(self):  # it implements read
            return self.read()[0]
        out = np.empty(len(self.columns), np.float32)
        self.write(out)
        return out


def has_compiled_read(channel: Channel) -> bool:
    """Whether ``channel`` declares its value for the compiled readout (defines ``compiled``)."""
    return type(channel).compiled is not Channel.compiled


def channel_names(group: str) -> tuple[str, ...]:
    """Registered channels of ``group``, in registration order."""
    return tuple(name for name, cls in REGISTRY.items("channel") if cls.group == group)


def columns_of(names: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """observation key -> its dataset columns, for the registered channels ``names``."""
    return {name: REGISTRY.get("channel", name).columns for name in names}


def make_channels(env_config: Mapping[str, Any], sim: Any, task: Any, oracle: bool) -> list[Channel]:
    """The channels an env observes, in observation order: the configured sensing channels, then the
    task's, then the oracle's. Unknown or misplaced names raise ValueError naming the key."""
    section = env_config.get("observations") or {}
    chosen = section.get("channels")
    if not isinstance(chosen, list) or not chosen:
        raise ValueError("config key 'observations.channels' must be a non-empty list of channel names")
    sensing = channel_names("sensing")
    for k, name in enumerate(chosen):
        if name not in sensing:
            raise ValueError(
                f"config key 'observations.channels[{k}]' must be one of {', '.join(sensing)}, got {name!r}"
            )
    if len(set(chosen)) != len(chosen):
        raise ValueError("config key 'observations.channels' names a channel twice")
    names = (
        list(chosen)
        + (list(channel_names("task")) if task is not None else [])
        + (list(channel_names("oracle")) if oracle else [])
    )
    out = []
    for name in names:
        cls = REGISTRY.get("channel", name)
        config = validate_config(cls.Config, section.get(name) or {}, f"observations.{name}")
        out.append(cls(config, env_config, sim, task))
    return out


# ------------------------------------------------------------------ compiled readouts
# ------------------------------------------------------------------ the paper's signals
@register
class Motor(Channel):
    """Normalised motor commands u1..uN in [0, 1] (rotor numbering in the vehicle's MJCF)."""

    name, low, high = "motor", 0.0, 1.0
    columns: tuple[str, ...] = (
        "motor_1",
        "motor_2",
        "motor_3",
        "motor_4",
    )  # a quadrotor's; __init__ sets the vehicle's
    encoding = (HOVER, 0.1)

    def __init__(self, config: ComponentConfig, env_config: Mapping[str, Any], sim: Any, task: Any = None) -> None:
        super().__init__(config, env_config, sim, task)
        self.columns = tuple(f"motor_{r + 1}" for r in range(sim.n_rotors))

    def compiled(self) -> CompiledRead:
        return CompiledRead(COPY, (self.sim.state.command,))


SIDE_TOLERANCE = 1e-6  # m: a hub this close to a body axis belongs to neither side of it


@register
class MotorPairs(Channel):
    """Eq. (5)'s side means: right, left, front, back. For the paper's quadrotor they are the pair
    means tau_12 (M1, M2), tau_34 (M3, M4), tau_14 (M1, M4), tau_23 (M2, M3); for any other rotor
    layout, the mean over the rotors whose hub lies on that side of the body's x or y axis."""

    name, columns, low, high = "motor_pairs", ("pair_12", "pair_34", "pair_14", "pair_23"), 0.0, 1.0
    encoding = (HOVER, 0.1)

    def __init__(self, config: ComponentConfig, env_config: Mapping[str, Any], sim: Any, task: Any = None) -> None:
        super().__init__(config, env_config, sim, task)
        hubs = sim.scene.layout.rotor_positions
        sides = [
            hubs[:, 1] < -SIDE_TOLERANCE,
            hubs[:, 1] > SIDE_TOLERANCE,  # right (-y), left (+y)
            hubs[:, 0] > SIDE_TOLERANCE,
            hubs[:, 0] < -SIDE_TOLERANCE,
        ]  # front (+x), back (-x)
        if not all(side.any() for side in sides):
            raise ValueError("channel 'motor_pairs' needs rotors on every side of the body axes")
        self.members = np.full((4, len(hubs)), -1, dtype=np.int64)
        for g, side in enumerate(sides):
            rotors = np.flatnonzero(side)
            self.members[g, : len(rotors)] = rotors

    def compiled(self) -> CompiledRead:
        return CompiledRead(SIDE_MEANS, (self.sim.state.command,), table=self.members)


@register
class Accelerometer(Channel):
    """Accelerometer specific force, body frame, m/s^2 (about [0, 0, 9.81] in hover), clipped to full scale."""

    name, columns, low, high = "acc", ("acc_x", "acc_y", "acc_z"), -ACC_LIMIT, ACC_LIMIT
    encoding = ((0.0, 0.0, 9.81), 2.0)  # m/s^2

    def compiled(self) -> CompiledRead:
        return CompiledRead(CLIP, (self.sim.state.acc,), ACC_LIMIT)


@register
class Gyro(Channel):
    """Body rates, rad/s, clipped to the gyro's full scale."""

    name, columns, low, high = "gyro", ("gyro_x", "gyro_y", "gyro_z"), -GYRO_LIMIT, GYRO_LIMIT
    encoding = (0.0, 1.0)  # rad/s

    def compiled(self) -> CompiledRead:
        return CompiledRead(CLIP, (self.sim.state.gyro,), GYRO_LIMIT)


@register
class AttitudeError(Channel):
    """The paper's Theta_e: EKF roll, pitch, yaw minus the motion-capture ones, wrapped to [-pi, pi), rad."""

    name, columns, low, high = "att_err", ("att_err_roll", "att_err_pitch", "att_err_yaw"), -np.pi, np.pi
    encoding = (0.0, 0.02)  # rad

    def compiled(self) -> CompiledRead:
        return CompiledRead(WRAPPED_DIFFERENCE, (self.sim.state.estimated_euler, self.sim.state.measured_euler))


# ------------------------------------------------------------------ the flight stack's own signals
@kernel
def _in_heading_frame(world: np.ndarray, yaw: np.ndarray, out: np.ndarray) -> None:
    """Vehicle i's three entries: world[i] turned by -yaw[i] about z, i.e. forward, left, up in the
    vehicle's heading frame."""
    for i in range(world.shape[0]):
        c, s = np.cos(yaw[i]), np.sin(yaw[i])
        out[3 * i] = c * world[i, 0] + s * world[i, 1]
        out[3 * i + 1] = -s * world[i, 0] + c * world[i, 1]
        out[3 * i + 2] = world[i, 2]


class HeadingFrameChannel(Channel):
    """A world-frame vector the flight stack holds, read in its heading frame (the EKF's yaw), so it
    lines up with the body-frame side pairs of ``motor_pairs``. Not observed by default: a temporal
    estimator asks for these (``observations.channels``) to tell its own manoeuvres from a surface."""

    encoding = None

    def world(self) -> np.ndarray:
        raise NotImplementedError

    def write(self, out: np.ndarray) -> None:
        _in_heading_frame(np.clip(self.world(), self.low, self.high), self.sim.state.estimated_euler[:, 2], out)


@register
class SetpointError(HeadingFrameChannel):
    """Position setpoint minus the observer's position, heading frame, m: where the flight is asked to go."""

    name, columns, low, high = "setpoint_error", ("sp_err_fwd", "sp_err_left", "sp_err_up"), -ARENA_SPAN, ARENA_SPAN

    def world(self) -> np.ndarray:
        return self.sim.position_sp - self.sim.observer.position


@register
class AccelerationCommand(HeadingFrameChannel):
    """The position loop's commanded acceleration (gravity excluded), heading frame, m/s^2."""

    name, columns, low, high = "acc_command", ("acc_cmd_fwd", "acc_cmd_left", "acc_cmd_up"), -ACC_LIMIT, ACC_LIMIT

    def world(self) -> np.ndarray:
        return self.sim.position_ctrl.acceleration


@register
class HeadingVelocity(HeadingFrameChannel):
    """The observer's velocity estimate, heading frame, m/s."""

    name, columns, low, high = "heading_velocity", ("vel_fwd", "vel_left", "vel_up"), -SPEED_LIMIT, SPEED_LIMIT

    def world(self) -> np.ndarray:
        return self.sim.observer.velocity


# ------------------------------------------------------------------ a goal task's channels
@register
class GoalDelta(Channel):
    """Active goal minus the motion-capture observer's position, m (what the flight controller knows)."""

    name, group, columns, low, high = "goal_delta", "task", ("goal_dx", "goal_dy", "goal_dz"), -ARENA_SPAN, ARENA_SPAN
    encoding = (0.0, 1.0)  # m

    def compiled(self) -> CompiledRead:
        goals = self.task.goals  # (n, goals, 3), updated in place at each reset
        flat = goals.reshape(len(goals), -1)
        if not np.shares_memory(flat, goals):  # a copy would be read stale, never updated
            raise ValueError("channel 'goal_delta' needs the task's goals as one contiguous array")
        return CompiledRead(
            GOAL_DIFFERENCE,
            (flat, self.sim.observer.position),
            ARENA_SPAN,
            table=self.task.goal_index,
        )


@register
class EstimatedVelocity(Channel):
    """The observer's velocity estimate, world frame, m/s."""

    name, group, columns, low, high = "velocity", "task", ("est_vx", "est_vy", "est_vz"), -SPEED_LIMIT, SPEED_LIMIT
    encoding = (0.0, 0.25)  # m/s

    def compiled(self) -> CompiledRead:
        return CompiledRead(CLIP, (self.sim.observer.velocity,), SPEED_LIMIT)


@register
class EstimatedAttitude(Channel):
    """The EKF's roll, pitch and yaw, rad."""

    name, group, columns, low, high = "attitude", "task", ("est_roll", "est_pitch", "est_yaw"), -np.pi, np.pi
    encoding = (0.0, 0.5)  # rad

    def compiled(self) -> CompiledRead:
        return CompiledRead(COPY, (self.sim.state.estimated_euler,))


# ------------------------------------------------------------------ oracle channels (reference policies only)
@register
class TrueDistance(Channel):
    """[d_ground, d_ceiling, d_wall], m, as in info, capped at d_max: no real robot has this sensor."""

    name, group, columns, low = "true_distance", "oracle", ("true_d_ground", "true_d_ceiling", "true_d_wall"), 0.0
    encoding = (0.25, 0.25)  # m

    def space(self) -> spaces.Box:
        return spaces.Box(0.0, np.float32(self.sim.effects_model.d_max), (3,), np.float32)

    def compiled(self) -> CompiledRead:
        return CompiledRead(COPY, (self.sim.effects.distance,))


@register
class WallDirection(Channel):
    """Unit vector, world frame, toward the nearest wall (zero for none)."""

    name, group, columns, low, high = "wall_direction", "oracle", ("wall_dir_x", "wall_dir_y", "wall_dir_z"), -1.0, 1.0
    encoding = (0.0, 1.0)

    def read(self) -> np.ndarray:
        sim = self.sim
        layout, offset = sim.scene.layout, sim.scene.ray_sensor_offset
        return np.array(
            [
                nearest_wall_direction(d.sensordata[offset : offset + layout.n_values], d.xmat[sim.body_id], layout)
                for d in sim.datas
            ]
        ).astype(np.float32)
