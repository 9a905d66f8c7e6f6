"""True labels of logged poses: a flight log (``ipe-gym import crazyflie``) gives the vehicle's
poses, and the simulator's model of the scene, posed there, gives what a simulated flight records:
each rotor's distances, the wall direction and contacts."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np


class PoseLabeller:
    """The simulator's model of a scene, posed at logged poses: the rays, distances, wall
    direction and contacts the simulator computes there."""

    def __init__(self, env: Any):
        sim = env.simulator
        self.model, self.sim = sim.model, sim
        # cast every ray at every pose, whatever their period (as the simulator's reset does)
        self.model.sensor_interval[:] = 0.0
        self.data = mujoco.MjData(self.model)
        self.offset, self.layout = sim.scene.ray_sensor_offset, sim.scene.layout

    def label(self, position: np.ndarray, quat: np.ndarray) -> dict[str, np.ndarray]:
        """Labels of poses: ``position`` (n, 3) m of the body origin, ``quat`` (n, 4) w, x, y, z."""
        from ipe_gym.physics.effects import nearest_wall_direction

        model, data, n = self.model, self.data, len(position)
        readings = np.empty((n, self.layout.n_values))
        rotation = np.empty((n, 9))
        contact = np.zeros(n, bool)
        for k in range(n):
            data.qpos[:3], data.qpos[3:7] = position[k], quat[k]
            mujoco.mj_fwdPosition(model, data)  # kinematics and collisions
            mujoco.mj_sensorPos(model, data)  # the rangefinders
            readings[k] = data.sensordata[self.offset : self.offset + self.layout.n_values]
            rotation[k] = data.xmat[self.sim.body_id]
            contact[k] = data.ncon > 0
        effects = self.sim.effects_model.evaluate(readings, rotation.reshape(n, 3, 3), np.zeros((n, self.sim.n_rotors)))
        wall = np.array([nearest_wall_direction(readings[k], rotation[k], self.layout) for k in range(n)]).reshape(n, 3)
        return {"distance": effects.distance, "wall": wall, "collision": contact}
