"""The Gymnasium env shared by every IPE scene: one quadrotor, one scene, the flight stack.

Observation (``Dict`` of float32 boxes):

- ``motor`` (4,): normalised motor commands u1..u4 in [0, 1] (rotor numbering in
  ``assets/vehicles/cf134.xml``: M1 front-right, M2 back-right, M3 back-left, M4 front-left).
- ``motor_pairs`` (4,): the paper's wall inputs of eq. (5), the mean command of each side pair:
  tau_12 = (u1 + u2)/2 (right side), tau_34 = (u3 + u4)/2 (left), tau_14 = (u1 + u4)/2 (front),
  tau_23 = (u2 + u3)/2 (back).
- ``acc`` (3,): accelerometer specific force, body frame, m/s^2 (about [0, 0, 9.81] in hover).
- ``gyro`` (3,): body rates, rad/s.
- ``att_err`` (3,): the paper's Theta_e, EKF roll/pitch/yaw minus motion-capture ones, rad.

Action (``action_mode``):

- ``"velocity"`` (default): Box(-1, 1, (3,)), times ``env.max_speed`` m/s, moves the position
  setpoint; zero holds position.
- ``"position"``: Box(arena low, arena high): absolute position setpoint (m).
- ``"motors"``: Box(0, 1, (4,)): motor commands u1..u4 directly (controllers bypassed).

Info: ``d_ground``, ``d_ceiling``, ``d_wall`` (m, nearest rotor hub to the surface below, above and
beside, capped at ``d_max``), ``position``, ``velocity`` (m, m/s, world), ``attitude`` (roll, pitch,
yaw, rad), ``collision`` (any vehicle-scene contact during the step), ``thrust_ratio`` (4,) the IPE
factor applied to each rotor, ``time`` (s).

Reward is 0: these are sensing envs; the avoidance tasks define rewards.
"""

from __future__ import annotations

from typing import Any, Mapping

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

from ipe_gym.asset_files import vehicle_file
from ipe_gym.config import ConfigSource, build_config, positive
from ipe_gym.sim import FlightSimulator

ACTION_MODES = ("velocity", "position", "motors")
OBSERVATION_KEYS = ("motor", "motor_pairs", "acc", "gyro", "att_err")
_ACC_LIMIT, _GYRO_LIMIT = 160.0, 35.0  # m/s^2 and rad/s: the IMU's full-scale ranges (16 g, 2000 deg/s)
_RESET_OPTIONS = ("position", "yaw")


class IPEEnv(MujocoEnv, utils.EzPickle):
    """A quadrotor near ground, ceiling or wall surfaces (see module docstring).

    Args:
        scene: shipped scene name or path to a scene YAML; subclasses fix their own.
        config: overrides of the vehicle and scene YAML (mapping or YAML path); unknown keys and
            bad values raise ValueError naming the key.
        action_mode: ``"velocity"``, ``"position"`` or ``"motors"``.
        terminate_on_collision: end the episode on contact; None takes ``env.terminate_on_collision``.
        render_mode: ``"human"``, ``"rgb_array"`` or ``"depth_array"``.
        width, height: render size in pixels.
        camera_name: a named camera (``"overview"``, ``"chase"``); default a free camera following the vehicle.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 20}
    default_scene = "ceiling"

    def __init__(
        self,
        scene: ConfigSource = None,
        config: ConfigSource = None,
        action_mode: str = "velocity",
        terminate_on_collision: bool | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str | None = None,
    ):
        scene = self.default_scene if scene is None else scene
        utils.EzPickle.__init__(self, scene, config, action_mode, terminate_on_collision, render_mode, width, height, camera_name)
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {', '.join(ACTION_MODES)}, got {action_mode!r}")
        self.action_mode = action_mode
        self.config = build_config(scene, config)
        env_cfg = self.config["env"]
        self.max_speed = positive(env_cfg["max_speed"], "env.max_speed")
        self.terminate_on_collision = (
            bool(env_cfg["terminate_on_collision"]) if terminate_on_collision is None else bool(terminate_on_collision)
        )
        arena = self.config["scene"]["arena"]
        self.arena_low = np.asarray(arena["low"], dtype=float)
        self.arena_high = np.asarray(arena["high"], dtype=float)
        if self.arena_low.shape != (3,) or self.arena_high.shape != (3,) or np.any(self.arena_low >= self.arena_high):
            raise ValueError("config keys 'scene.arena.low' and 'scene.arena.high' must be 3 numbers each, low < high")
        self._sim = FlightSimulator(self.config, 1)
        control_hz = 1.0 / self._sim.control_dt
        self.metadata = {**type(self).metadata, "render_fps": int(round(control_hz))}

        observation_space = spaces.Dict(
            {
                "motor": spaces.Box(0.0, 1.0, (4,), np.float32),
                "motor_pairs": spaces.Box(0.0, 1.0, (4,), np.float32),
                "acc": spaces.Box(-_ACC_LIMIT, _ACC_LIMIT, (3,), np.float32),
                "gyro": spaces.Box(-_GYRO_LIMIT, _GYRO_LIMIT, (3,), np.float32),
                "att_err": spaces.Box(-np.pi, np.pi, (3,), np.float32),
            }
        )
        camera_config = None if camera_name else {"trackbodyid": self._sim.body_id, "distance": 1.2,
                                                  "elevation": -20.0, "azimuth": 135.0}
        MujocoEnv.__init__(
            self,
            str(vehicle_file(self.config["vehicle"], ".xml")),
            self._sim.substeps,
            observation_space=observation_space,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
            default_camera_config=camera_config,
            visual_options={mujoco.mjtVisFlag.mjVIS_RANGEFINDER: False},
        )
        self._reset_options: dict[str, Any] = {}
        self._time = 0.0

    # MujocoEnv hooks ------------------------------------------------------------------
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = self._sim.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, self._sim.datas[0]

    def _set_action_space(self) -> spaces.Box:
        if self.action_mode == "velocity":
            self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        elif self.action_mode == "position":
            self.action_space = spaces.Box(self.arena_low.astype(np.float32), self.arena_high.astype(np.float32), dtype=np.float32)
        else:
            self.action_space = spaces.Box(0.0, 1.0, (4,), np.float32)
        return self.action_space

    # public properties ----------------------------------------------------------------
    @property
    def rotor_radius(self) -> float:
        """Rotor radius R (m)."""
        return self._sim.rotor_radius

    @property
    def d_max(self) -> float:
        """Cap of the reported distances (m)."""
        return self._sim.effects_model.d_max

    @property
    def control_frequency(self) -> float:
        """Env steps (position-loop updates) per second, Hz."""
        return 1.0 / self._sim.control_dt

    @property
    def physics_frequency(self) -> float:
        """MuJoCo steps per second, Hz."""
        return 1.0 / self._sim.timestep

    @property
    def simulator(self) -> FlightSimulator:
        return self._sim

    # Gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        options = dict(options or {})
        for key in options:
            if key not in _RESET_OPTIONS:
                raise ValueError(f"unknown reset option {key!r} (known: {', '.join(_RESET_OPTIONS)})")
        self._reset_options = options
        return super().reset(seed=seed, options=options)

    def reset_model(self) -> dict[str, np.ndarray]:
        start = self.config["scene"]["start"]
        position = np.asarray(self._reset_options.get("position", start["position"]), dtype=float)
        yaw = float(self._reset_options.get("yaw", start.get("yaw", 0.0)))
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ValueError(f"reset option 'position' must be 3 finite numbers, got {position.tolist()}")
        if np.any(position < self.arena_low) or np.any(position > self.arena_high):
            raise ValueError(f"reset position {position.tolist()} is outside the arena {self.arena_low.tolist()}..{self.arena_high.tolist()}")
        if not np.isfinite(yaw):
            raise ValueError("reset option 'yaw' must be finite")
        self._time = 0.0
        self._sim.reset(0, position, yaw, self.np_random)
        return self._observation()

    def _get_reset_info(self) -> dict[str, Any]:
        return self._info()

    def step(self, action: np.ndarray):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action.tolist()}")
        sim, dt = self._sim, self._sim.control_dt
        motors = None
        if self.action_mode == "velocity":
            velocity = np.clip(action, -1.0, 1.0) * self.max_speed
            target = np.clip(sim.position_sp[0] + velocity * dt, self.arena_low, self.arena_high)
            sim.velocity_sp[0] = (target - sim.position_sp[0]) / dt
            sim.position_sp[0] = target
        elif self.action_mode == "position":
            sim.position_sp[0] = np.clip(action, self.arena_low, self.arena_high)
            sim.velocity_sp[0] = 0.0
        else:
            motors = np.clip(action, 0.0, 1.0)[None]
        sim.step([self.np_random], motors)
        self._time += dt

        observation, info = self._observation(), self._info()
        outside = bool(np.any(info["position"] < self.arena_low) or np.any(info["position"] > self.arena_high))
        terminated = outside or (info["collision"] and self.terminate_on_collision)
        info["out_of_arena"] = outside
        if self.render_mode == "human":
            self.render()
        return observation, 0.0, terminated, False, info

    # readouts ---------------------------------------------------------------------------
    def _observation(self) -> dict[str, np.ndarray]:
        sim = self._sim
        u = sim.command[0]
        pairs = np.array([u[0] + u[1], u[2] + u[3], u[0] + u[3], u[1] + u[2]]) / 2
        return {
            "motor": u.astype(np.float32),
            "motor_pairs": pairs.astype(np.float32),
            "acc": np.clip(sim.acc[0], -_ACC_LIMIT, _ACC_LIMIT).astype(np.float32),
            "gyro": np.clip(sim.gyro[0], -_GYRO_LIMIT, _GYRO_LIMIT).astype(np.float32),
            "att_err": sim.attitude_error[0].astype(np.float32),
        }

    def _info(self) -> dict[str, Any]:
        sim, effects = self._sim, self._sim.effects
        info: dict[str, Any] = {
            "d_ground": float(effects.d_ground[0]),
            "d_ceiling": float(effects.d_ceiling[0]),
            "d_wall": float(effects.d_wall[0]),
            **sim.true_state(0),
            "collision": bool(sim.collided[0]),
            "thrust_ratio": effects.thrust_ratio[0].copy(),
            "time": self._time,
        }
        return info
