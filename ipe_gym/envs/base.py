"""The Gymnasium env shared by every IPE scene: one quadrotor, one scene, the flight stack.

Observation (``Dict`` of float32 boxes), one entry per channel component the env observes
(:mod:`ipe_gym.envs.channels`; ``observations.channels`` chooses the sensing ones, these five by
default). Shapes are for the shipped four-rotor vehicles; a vehicle with N rotors has N motor
commands (the rotor count comes from its MJCF):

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
- ``"motors"``: Box(0, 1, (N,)): motor commands u1..uN directly (controllers bypassed).

With a goal task (a scene with ``task``: the avoidance ids, course and maze; see
:mod:`ipe_gym.envs.goal_task`) the observation adds ``goal_delta`` (3,) m, the active goal minus the
motion-capture position estimate, ``velocity`` (3,) m/s, the estimated velocity (world), and
``attitude`` (3,) rad, the EKF's roll, pitch and yaw.
``oracle=True`` adds ``true_distance`` (3,) m, [d_ground, d_ceiling, d_wall] as in info, and
``wall_direction`` (3,), the unit vector toward the nearest wall (zero for none): for reference
policies only, since a real robot has no such sensor.

Info: ``d_ground``, ``d_ceiling``, ``d_wall`` (m, nearest rotor hub to the surface below, above and
beside, capped at ``d_max``), ``position``, ``velocity`` (m, m/s, world), ``attitude`` (roll, pitch,
yaw, rad), ``collision`` (any vehicle-scene contact during the step), ``thrust_ratio`` (N,) the IPE
factor applied to each rotor, ``time`` (s).

Reset options: ``position`` (3,) m and ``yaw`` rad, the hover setpoint to start at (default: the
scene's ``start``, with its jitter, or a procedural layout's start); ``layout``, the id of a
procedural layout to fly again; ``without_obstacles`` (bool), every movable obstacle parked. The
vehicle starts at rest, trimmed: with the IMU's per-episode biases it rests where its position
estimate reads ``position``, so the true position is off by the estimate's steady error (about 0.03
mm per standard deviation of the accelerometer's bias on cf134), and it rests a few mrad short of
``yaw`` (:mod:`ipe_gym.sim_trim`).

Reward is 0 in the sensing envs. In a task it is the sum of the task's terms, each also in info as
``reward_<term>``, with ``is_success``, ``goal_index``, ``goal`` and ``goal_distance``; reaching
the last goal terminates the episode.
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

from ipe_gym.config import ConfigSource
from ipe_gym.envs import interface
from ipe_gym.envs.channels import make_channels
from ipe_gym.envs.goal_task import GoalTask, GoalTaskSpec
from ipe_gym.envs.interface import ACTION_MODES, OBSERVATION_KEYS, EnvSettings, start_pose  # noqa: F401
from ipe_gym.layout_config import build_env_config
from ipe_gym.layouts import Layout, make_layout_generator
from ipe_gym.sim import FlightSimulator
from ipe_gym.sim_state import R_OUTSIDE, R_POSITION
from ipe_gym.vehicles import vehicle


def check_display() -> None:
    """RuntimeError saying why ``render_mode="human"`` cannot open a window here.

    Without a display, GLFW's window creation fails inside MuJoCo's viewer with an assertion that
    aborts the interpreter, so this is checked before anything renders."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend and backend != "glfw":
        raise RuntimeError(
            f"render_mode='human' opens a window through GLFW, but MUJOCO_GL={backend!r} selects headless "
            "rendering; unset MUJOCO_GL (or set it to 'glfw') on a machine with a display, or use "
            "render_mode='rgb_array'"
        )
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError(
            "render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "use render_mode='rgb_array' (headless, MUJOCO_GL=egl) and save the frames instead"
        )


def check_camera(model: mujoco.MjModel, camera_name: str) -> None:
    """ValueError naming the known cameras when ``camera_name`` is not a camera of ``model``."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) < 0:
        known = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(
            f"unknown camera_name {camera_name!r}; this scene's cameras are {', '.join(known)} "
            "(or None for the free camera that follows the vehicle)"
        )


class IPEEnv(MujocoEnv, utils.EzPickle):
    """A quadrotor near ground, ceiling or wall surfaces (see module docstring).

    Args:
        scene: shipped scene name or path to a scene YAML; subclasses fix their own.
        config: overrides of the vehicle and scene YAML (mapping or YAML path); unknown keys and
            bad values raise ValueError naming the key.
        action_mode: ``"velocity"``, ``"position"`` or ``"motors"``.
        terminate_on_collision: end the episode on contact; None takes ``env.terminate_on_collision``.
        render_mode: ``"human"``, ``"rgb_array"`` or ``"depth_array"``; ``"human"`` without a display
            raises RuntimeError (see :func:`check_display`).
        width, height: render size in pixels.
        camera_name: a named camera (``"overview"``, ``"chase"``), an unknown name raises ValueError;
            default a free camera following the vehicle.
        oracle: add the true distances and the wall direction to the observation (reference only).
        layout_split: ``"train"`` or ``"test"``, the stream of procedural layouts (a scene with
            ``scene.layout`` only, e.g. IPEProcedural-v0; None keeps the scene's, ``test``).
        difficulty: the row of ``scene.layout.levels`` (obstacle count, clearances, slopes); None
            keeps the scene's.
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
        oracle: bool = False,
        layout_split: str | None = None,
        difficulty: int | None = None,
    ):
        scene = self.default_scene if scene is None else scene
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {', '.join(self.metadata['render_modes'])} or None, got {render_mode!r}"
            )
        if render_mode == "human":
            check_display()
        utils.EzPickle.__init__(
            self,
            scene,
            config,
            action_mode,
            terminate_on_collision,
            render_mode,
            width,
            height,
            camera_name,
            oracle,
            layout_split,
            difficulty,
        )
        self.config, self.action_mode = build_env_config(scene, config, layout_split, difficulty), action_mode
        settings = EnvSettings.from_config(self.config, action_mode, terminate_on_collision)
        self.max_speed, self.terminate_on_collision = settings.max_speed, settings.terminate_on_collision
        self.arena_low, self.arena_high = settings.arena_low, settings.arena_high
        self._sim = FlightSimulator(self.config, 1)
        spec = GoalTaskSpec.from_config(self.config["scene"])
        self.task = None if spec is None else GoalTask(spec, 1)
        self._layouts = make_layout_generator(self.config, self._sim.scene)
        self.layout: Layout | None = None  # the procedural layout of the current episode
        self.oracle = bool(oracle)
        self._task_info: dict[str, Any] = {}
        control_hz = 1.0 / self._sim.control_dt
        self.metadata = {**type(self).metadata, "render_fps": int(round(control_hz))}
        self._channels = make_channels(self.config, self._sim, self.task, self.oracle)
        self._reader = interface.ObservationReader(self._channels, 1)
        observation_space = interface.observation_space(self._channels)
        if camera_name is not None:
            check_camera(self._sim.model, camera_name)
        camera_config = (
            None
            if camera_name
            else {"trackbodyid": self._sim.body_id, "distance": 1.2, "elevation": -20.0, "azimuth": 135.0}
        )
        MujocoEnv.__init__(
            self,
            str(vehicle(self.config["vehicle"]).source()),  # informational: the model is the simulator's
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
        self._was_reset = False

    def __deepcopy__(self, memo: dict[int, Any]) -> IPEEnv:
        # The simulator's state (MuJoCo data, flight stack, noise streams) cannot be copied yet, and
        # EzPickle's reconstruction would silently hand back an env that was never reset.
        if self._was_reset:
            raise TypeError(
                f"copy.deepcopy of this {type(self).__name__} is not supported once it has been reset: its "
                "simulator state (MuJoCo data, flight stack, noise streams) is not copied. For a "
                "reproducible copy, make a new env with gym.make and the same arguments and call "
                "reset(seed=...) with the same seed and options, then replay the same actions."
            )
        args: Any = copy.deepcopy(self._ezpickle_args, memo)  # EzPickle types them as plain objects
        kwargs: Any = copy.deepcopy(self._ezpickle_kwargs, memo)
        clone = type(self)(*args, **kwargs)
        memo[id(self)] = clone
        return clone

    # MujocoEnv hooks ------------------------------------------------------------------
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = self._sim.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, self._sim.datas[0]

    def _set_action_space(self) -> spaces.Box:
        self.action_space = interface.action_space(
            self.action_mode, self.arena_low, self.arena_high, self._sim.n_rotors
        )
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

    @property
    def channels(self) -> tuple:
        """The observation channels (:mod:`ipe_gym.envs.channels`), in observation order."""
        return tuple(self._channels)

    # Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._reset_options = dict(options or {})
        start_pose(self.config, self._reset_options, self.arena_low, self.arena_high)  # validate before resetting
        self._was_reset = True
        return super().reset(seed=seed, options=None if options is None else dict(options))

    # MujocoEnv types the observation as one array; this env's is a Dict space
    def reset_model(self) -> dict[str, np.ndarray]:  # type: ignore[override]
        plan = interface.draw_reset(
            self.config, self._sim, self._reset_options, self.np_random, self.arena_low, self.arena_high, self._layouts
        )
        self.layout = plan.layout
        self._time = 0.0
        self._sim.reset(0, plan.position, plan.yaw, self.np_random, plan.obstacle_offsets, plan.obstacle_yaws)
        for channel in self._channels:
            channel.reset(0, self.np_random)
        self._task_info = {}
        if self.task is not None:
            start = self._sim.true_state(0)["position"]
            self.task.reset(0, start, plan.goals)
            self._task_info = self.task.vehicle_infos(start[None])
        return self._observation()

    def _get_reset_info(self) -> dict[str, Any]:
        return self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be {self.action_space.shape} numbers, got {action!r}") from None
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        values = action.tolist()  # a few numbers: checked in Python faster than by a NumPy reduction
        if not all(map(math.isfinite, values)):
            raise ValueError(f"action must be finite, got {values}")
        sim = self._sim
        motors = interface.apply_actions(
            sim, self.action_mode, action[None], self.max_speed, self.arena_low, self.arena_high
        )
        sim.step([self.np_random], motors)
        self._time += sim.control_dt
        info, rows = interface.vehicle_info(sim, self._time)
        reward, success = 0.0, False
        if self.task is not None:
            reward, success, self._task_info = self.task.step_vehicle(
                rows[:, R_POSITION : R_POSITION + 3], sim.state.collided, rows[:, R_OUTSIDE]
            )
            info.update(self._task_info)
        observation = self._observation()
        terminated = info["out_of_arena"] or (info["collision"] and self.terminate_on_collision) or success
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, False, info

    # readouts ---------------------------------------------------------------------------
    def _observation(self) -> dict[str, np.ndarray]:
        return self._reader.row()

    def _info(self) -> dict[str, Any]:
        info = interface.vehicle_info(self._sim, self._time)[0]
        info.update(self._task_info)
        return info


def ipe_env(env: Any) -> IPEEnv:
    """The :class:`IPEEnv` under ``env``'s wrappers (``gym.make`` adds some); TypeError for an env of
    another suite, whose attributes the caller would otherwise miss one by one."""
    inner = env.unwrapped
    if not isinstance(inner, IPEEnv):
        raise TypeError(f"expected an ipe-gym env, got {type(inner).__name__}")
    return inner
