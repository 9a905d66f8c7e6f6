"""How far a 30 s position hold 3 R from each surface strays, every effect on (the default preset):
the numbers of docs/reproduction/physical/report.md, "What still holds".

    python examples/hover_excursions.py --seeds 11-50
    python examples/hover_excursions.py --surfaces wall --config no_wake.yaml  # one effect off

For each surface and seed the vehicle is reset where the surface is 3 rotor radii away, holds that
point for 30 s in position mode, and its largest distance from it (true position) is the seed's
excursion. It prints, per surface, the median and largest excursion and the seeds past the bound
(the realism issue asks for 2 cm), and over all holds how many reach their largest excursion in the
first 3 s: a tenth of them if the hold's wander is stationary, more if the reset starts a transient.
``envs_tests/test_realism.py::test_thirty_second_hover_at_three_radii`` flies seeds 11-13.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import positive, seed_list

HOLDS = {  # surface: env id, a start near it, the axis and sign that lead away from it
    "ground": ("IPEGround-v0", (0.0, 0.0, 0.12), 2, -1.0),
    "ceiling": ("IPECeiling-v0", (0.0, 0.0, 1.35), 2, 1.0),
    "wall": ("IPEWall-v0", (0.35, 0.0, 1.0), 0, 1.0),
}
COLUMNS = ("ground", "ceiling", "wall")  # the effects' distance columns
EARLY = 3.0  # s: the first tenth of a 30 s hold


def excursion(surface: str, seed: int, seconds: float = 30.0, config: str | None = None) -> tuple[float, float]:
    """The largest distance (m) from the hold point, 3 R from ``surface``, over ``seconds``, and the
    time (s) at which it was reached; ``config`` is a YAML file of config overrides. A hold that
    ends early (a collision, or out of the arena) has an infinite excursion at the time it ended; a
    non-finite observation raises FloatingPointError."""
    env_id, near, axis, sign = HOLDS[surface]
    env = gym.make(env_id, action_mode="position", config=config)
    sim = env.unwrapped.simulator
    env.reset(seed=seed, options={"position": near})
    target = np.array(near)
    target[axis] += sign * (sim.effects.distance[0, COLUMNS.index(surface)] - 3 * sim.rotor_radius)
    env.reset(seed=seed, options={"position": tuple(target)})
    if abs(sim.effects.distance[0, COLUMNS.index(surface)] - 3 * sim.rotor_radius) > 1e-3:
        raise RuntimeError(f"seed {seed}: the hold point is not 3 R from the {surface}")
    steps = round(seconds / env.unwrapped.dt)
    distances = np.empty(steps)
    for step in range(steps):
        obs, _, terminated, _, _ = env.step(target.astype(np.float32))
        if not all(np.isfinite(value).all() for value in obs.values()):
            raise FloatingPointError(f"seed {seed}: a non-finite observation at step {step} by the {surface}")
        distances[step] = np.inf if terminated else np.linalg.norm(sim.true_state(0)["position"] - target)
        if terminated:
            distances = distances[: step + 1]
            break
    env.close()
    worst = int(np.argmax(distances))
    return float(distances[worst]), (worst + 1) * env.unwrapped.dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_list, default="11-50", help="seeds, '11-50' or '11,12' (default: 11-50)")
    parser.add_argument("--bound", type=positive, default=0.02, help="excursion bound, m (default: 0.02)")
    parser.add_argument("--surfaces", default="ground,ceiling,wall", help="default: ground,ceiling,wall")
    parser.add_argument(
        "--config", default="", help="YAML file of config overrides, e.g. an effect switched off (default: none)"
    )
    args = parser.parse_args()
    seeds = args.seeds
    surfaces = [name.strip() for name in args.surfaces.split(",")]
    for surface in surfaces:
        if surface not in HOLDS:
            parser.error(f"unknown surface {surface!r}: choose from {', '.join(HOLDS)}")
    try:  # a missing file or an unknown key: say so before flying
        gym.make(HOLDS[surfaces[0]][0], config=args.config or None).close()
    except (OSError, ValueError) as error:
        parser.error(str(error))
    total_past = early = 0
    for surface in surfaces:
        holds = np.array([excursion(surface, seed, config=args.config or None) for seed in seeds])
        values = holds[:, 0]
        early += int(np.sum(holds[:, 1] <= EARLY))
        past = [(seed, value) for seed, value in zip(seeds, values, strict=True) if value > args.bound]
        total_past += len(past)
        listed = ", ".join(f"{seed} ({100 * value:.2f} cm)" for seed, value in past) or "none"
        print(
            f"{surface:8s} median {100 * np.median(values):.2f} cm, largest {100 * values.max():.2f} cm; "
            f"past {100 * args.bound:g} cm: {listed}",
            flush=True,
        )
    count = len(seeds) * len(surfaces)
    print(f"{total_past} of {count} holds past {100 * args.bound:g} cm")
    print(f"{early} of {count} reach their largest excursion in the first {EARLY:g} s (stationary: {count / 10:g})")


if __name__ == "__main__":
    run_script(main)
