"""Add a vehicle from user code: one class (its MJCF and what differs from the base config), one
registration call. The vehicle is a hexarotor built on cf134's propulsion: six 3-inch rotors on a
9 cm arm, 200 g. The rotor count comes from the MJCF, so the flight stack, the IPE effects, the
motor observation and the motors action mode all have six entries.

    python examples/extend_vehicle.py
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.components import register
from ipe_gym.vehicles import Vehicle

ARM = 0.09  # m, centre of mass to each hub (assumption: a 18 cm hexarotor frame)
ROTOR_HEIGHT = 0.02  # m, rotor plane above the centre of mass (as cf134)
MASS = 0.2  # kg (assumption: cf134's 134 g plus two motors, propellers and longer arms)
# rotors clockwise from front-right, seen from above: -30, -90, -150, 150, 90, 30 degrees
ANGLES = np.radians([-30.0, -90.0, -150.0, 150.0, 90.0, 30.0])
# point masses: 6 x 12.5 g (motor and propeller) at the hubs, the rest (125 g) a 7 x 3.5 x 2 cm box
_HUBS = np.stack([ARM * np.cos(ANGLES), ARM * np.sin(ANGLES)], axis=1)
_ROTOR_MASS, _BODY = 0.0125, (0.07, 0.035, 0.02)
_INERTIA = 6 * _ROTOR_MASS * np.array([np.mean(_HUBS[:, 1] ** 2), np.mean(_HUBS[:, 0] ** 2), ARM**2]) + (
    MASS - 6 * _ROTOR_MASS
) / 12 * np.array([_BODY[1] ** 2 + _BODY[2] ** 2, _BODY[0] ** 2 + _BODY[2] ** 2, _BODY[0] ** 2 + _BODY[1] ** 2])


def _mjcf() -> str:
    rotors, actuators = [], []
    for i, ((x, y), spin) in enumerate(zip(_HUBS, [-1, 1, -1, 1, -1, 1])):
        rotors.append(
            f'<geom name="rotor_disk{i + 1}" class="rotor_disk" pos="{x:.6f} {y:.6f} {ROTOR_HEIGHT}"/>'
            f'<site name="rotor{i + 1}" pos="{x:.6f} {y:.6f} {ROTOR_HEIGHT}"/>'
            f'<geom name="arm{i + 1}" class="arm" fromto="0 0 0.008 {x:.6f} {y:.6f} 0.008"/>'
        )
        # alternate spins cancel the reaction torques; the magnitude is written from the config
        actuators.append(
            f'<general name="motor{i + 1}" class="rotor" site="rotor{i + 1}" gear="0 0 1 0 0 {spin * 0.006}"/>'
        )
    return f"""
<mujoco model="hex200">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" density="1.204" viscosity="1.8e-5"/>
  <default>
    <default class="hex">
      <geom contype="1" conaffinity="1" friction="0.8 0.01 0.001" rgba="0.15 0.15 0.17 1"/>
      <default class="arm"><geom type="capsule" size="0.004" mass="0"/></default>
      <default class="rotor_disk"><geom type="cylinder" size="0.0381 0.002" mass="0" rgba="0.8 0.8 0.85 0.35"/></default>
      <default class="rotor">
        <general dyntype="filterexact" dynprm="0.02" gaintype="fixed" gainprm="0.85" biastype="none" ctrlrange="0 2"/>
      </default>
      <site group="4" size="0.003"/>
    </default>
  </default>
  <worldbody>
    <body name="vehicle" pos="0 0 0.5" childclass="hex">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{MASS}" diaginertia="{_INERTIA[0]:.4e} {_INERTIA[1]:.4e} {_INERTIA[2]:.4e}"/>
      <geom name="body" type="box" size="{_BODY[0] / 2} {_BODY[1] / 2} 0.012" mass="0"/>
      {"".join(rotors)}
      <site name="imu" pos="0 0 0"/>
    </body>
  </worldbody>
  <actuator>{"".join(actuators)}</actuator>
</mujoco>"""


class Hex200(Vehicle):
    """A 200 g hexarotor with cf134's rotors (illustration; its numbers are assumptions)."""

    name, mjcf_xml = "hex200", _mjcf()

    @classmethod
    def overrides(cls):
        # hover u = sqrt(m g / (6 T_max)) = 0.62, as cf134's; d_max: the arm is longer
        return {"proximity": {"d_max": 0.6}}


register(Hex200)


def fly(env_id: str = "IPEGround-v0", steps: int = 40) -> tuple[gym.Env, list[dict]]:
    """Hover the hexarotor for ``steps`` steps from the scene's start; returns the env and the infos."""
    env = gym.make(env_id, config={"vehicle": "hex200"})
    obs, info = env.reset(seed=0)
    infos = [info]
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        infos.append(info)
        if terminated:
            break
    return env, infos


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    env, infos = fly()
    print(f"rotors: {env.unwrapped.simulator.n_rotors}, motor observation {env.observation_space['motor'].shape}")
    drift = np.linalg.norm(infos[-1]["position"] - infos[0]["position"])
    print(
        f"hovered {len(infos) - 1} steps: drift {1000 * drift:.1f} mm, d_ground {infos[-1]['d_ground']:.3f} m, "
        f"thrust ratio {np.round(infos[-1]['thrust_ratio'], 4)}"
    )
