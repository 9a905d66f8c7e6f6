"""Add an observation channel from user code: one class, one registration call.

The channel is the battery voltage of a LiPo pack that powers the rotors. A rotor's shaft power is
set by its speed, which is what its thrust out of any surface effect, T_inf, measures; momentum
theory gives the ideal power P = T_inf^1.5 / sqrt(2 rho A), divided here by an overall efficiency
(propeller figure of merit times motor and ESC efficiency). The current I = P/V drains the charge,
and the terminal voltage is the open-circuit voltage of the state of charge minus the sag
I * R_internal. In ground effect a rotor holds the same thrust at a lower speed, so the sag is a
small in-proximity signal of its own.

    python examples/extend_channel.py
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.components import ComponentConfig, Positive, register
from ipe_gym.envs.channels import Channel

AIR_DENSITY = 1.225  # kg/m^3, sea level, 15 C (ISA)
CELL_FULL, CELL_EMPTY = 4.2, 3.5  # V per LiPo cell at 100 % and 0 % charge (linear in between, a simplification)


class BatteryVoltage(Channel):
    """Terminal voltage of the vehicle's battery, V."""

    name, columns, low, high = "battery_voltage", ("battery_voltage",), 0.0, 30.0

    class Config(ComponentConfig):
        cells: Positive = 2  # in series: cf134 flies a 2S pack (cf134.md)
        capacity_mah: Positive = 1100.0  # mAh (cf134.md)
        internal_resistance: Positive = 0.08  # ohm, whole pack (typical of a small 2S LiPo; assumption)
        efficiency: Positive = 0.5  # electrical to ideal induced power (assumption)

    def __init__(self, config, env_config, sim, task=None):
        super().__init__(config, env_config, sim, task)
        self.disk_area = np.pi * sim.rotor_radius**2  # m^2
        self.charge = np.ones(sim.n)  # state of charge, 0..1
        self.last_time = np.zeros(sim.n)  # s, simulation time of the last read

    def reset(self, i, rng):
        self.charge[i], self.last_time[i] = 1.0, 0.0

    def current(self) -> np.ndarray:
        """(n,) A drawn by the rotors at their present thrust and the present voltage."""
        sim, c = self.sim, self.config
        thrust = sim.state.fraction * sim.curve.max_thrust  # (n, rotors) N, T_inf: the command's thrust in free air
        power = (np.maximum(thrust, 0.0) ** 1.5).sum(axis=1) / np.sqrt(2 * AIR_DENSITY * self.disk_area) / c.efficiency
        return power / self.open_circuit()

    def open_circuit(self) -> np.ndarray:
        return self.config.cells * (CELL_EMPTY + (CELL_FULL - CELL_EMPTY) * self.charge)

    def read(self) -> np.ndarray:
        now = np.array([d.time for d in self.sim.datas])
        current = self.current()
        self.charge -= current * (now - self.last_time) / (3.6 * self.config.capacity_mah)  # mAh -> A s: x 3.6
        self.last_time = now
        voltage = self.open_circuit() - current * self.config.internal_resistance
        return voltage.astype(np.float32)[:, None]


register(BatteryVoltage)

# the ideal preset: this pack is the example's own model, so the built-in battery (and the payload, which
# would change the hover power) of the physical preset stay off
CONFIG = {
    "realism": "ideal",
    "observations": {"channels": ["motor", "motor_pairs", "acc", "gyro", "att_err", "battery_voltage"]},
}


def hover_voltages(heights=(0.06, 0.5), steps: int = 40) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """(voltage, state of charge) traces while hovering at each centre-of-mass height (m) over the ground."""
    env = gym.make("IPEGround-v0", config=CONFIG)
    battery = next(c for c in env.unwrapped.channels if c.name == "battery_voltage")
    traces = {}
    for z in heights:
        obs, _ = env.reset(seed=0, options={"position": (0.0, 0.0, z)})
        voltage, charge = [obs["battery_voltage"][0]], [battery.charge[0]]
        for _ in range(steps):
            obs, *_ = env.step(np.zeros(3, dtype=np.float32))
            voltage.append(obs["battery_voltage"][0])
            charge.append(battery.charge[0])
        traces[z] = np.array(voltage), np.array(charge)
    env.close()
    return traces


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    for z, (voltage, charge) in hover_voltages().items():
        print(
            f"hover at z = {z:.2f} m: {voltage[1]:.4f} V after one step, {voltage[-1]:.4f} V and "
            f"{100 * charge[-1]:.3f} % charge after {len(voltage) - 1} steps"
        )
