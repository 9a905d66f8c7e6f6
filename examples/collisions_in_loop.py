"""What ``pf-temporal``'s collisions hit, and what the field was given before each: the table of
docs/temporal/report.md, "What the procedural collisions hit".

    python examples/collisions_in_loop.py runs/models40 --task procedural --split train --seeds 0-99
    python examples/collisions_in_loop.py runs/models40 --task procedural --split test --seeds 1000-1099

Each seed is one episode flown by ``pf-temporal`` with its default settings (``--config``: the
benchmark's overrides). For each episode that ends in a collision it finds the obstacle hit: the
one MuJoCo's contacts after the last step name or, when the vehicle has already come off it, the
scene geom nearest to the vehicle (``mj_geomDistance``). Its type's surface (a ramp's and a block's
is the ground, a ceiling feature's the ceiling) is the surface hit. Before, the surface hit was
the nearest of the three true distances at the end; that misnames a hit on an obstacle's side
edge, which no distance ray sees (all three at the cap read "ground"). It then looks at the steps
before the hit while that surface was within ``NEAR_R`` rotor radii ("under it", for a ceiling),
and puts the collision in the first class that fits:

- **entered and hit**: under it for less than ``REACTION_S`` s, shorter than the estimator's
  refresh and lag, so no estimate could have come in time;
- **pushed into it**: on most of those steps the field's push along the surface's normal pointed
  toward it (a phantom of the opposite surface, or a wall side turned the wrong way, outweighed
  the push away);
- **not sensed**: on most of those steps the field was given no distance within that surface's
  push range (eq. (15)'s r + s);
- **sensed, too late**: the rest (sensed and pushed away, but not enough).

It prints the obstacle types hit, then one row per class: the episodes, the vertical speed at the
hit and, on the steps counted, the median of the true and the given distance to the surface that
was hit (at a side edge, under which the vehicle never was, the last step's: the cap). On a
procedural task it also prints the outcomes per primary obstacle (the layout's motif: the obstacle
the straight line runs into). Last come each class's seeds, each with the obstacle it hit.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import seed_list

NEAR_R = 4.0  # rotor radii: the steps before the hit counted as near the surface hit
REACTION_S = 0.25  # s: about two refreshes of the 12.5 Hz estimate
CLASSES = ("entered and hit", "pushed into it", "not sensed", "sensed, too late")


@dataclass(frozen=True)
class Collision:
    """One collision: the obstacle type and surface hit, its class, the vertical speed at the hit
    (m/s) and, on the steps counted, the median true and given distance to that surface (rotor radii)."""

    seed: int
    obstacle: str
    surface: str
    kind: str
    vertical_speed: float
    true_r: float
    given_r: float


def classify(
    k: int,
    true: np.ndarray,
    given: np.ndarray,
    push: np.ndarray,
    away: np.ndarray,
    reach: np.ndarray,
    dt: float,
    near: float,
) -> tuple[str, np.ndarray]:
    """The class of a collision with surface ``k`` (its index) from the steps (N, ...) before the
    hit: ``true`` and ``given`` (N, 3) distances (rotor radii; inf: none), the field's push (N, 3,
    m/s), each step's unit vector away from the surface hit (N, 3), and ``reach`` (3,) each
    surface's push range r + s (rotor radii). Returns the class and the mask of the steps counted."""
    counted = np.zeros(len(true), bool)
    for step in range(len(true) - 1, -1, -1):  # the last unbroken run within `near` of the surface hit
        if true[step, k] >= near:
            break
        counted[step] = True
    if counted.sum() * dt < REACTION_S:
        return CLASSES[0], counted
    toward = np.sum(push[counted] * away[counted], axis=1) < 0
    if toward.mean() > 0.5:
        return CLASSES[1], counted
    if np.mean(given[counted, k] >= reach[k]) > 0.5:
        return CLASSES[2], counted
    return CLASSES[3], counted


def obstacle_hit(env) -> str | None:
    """The type of the scene obstacle that vehicle 0 of the unwrapped ``env`` touches, else of the
    one nearest to it (None: no obstacle geom in the scene)."""
    import mujoco

    from ipe_gym.obstacles.base import parse_obstacles

    sim = env.simulator
    model, data = sim.model, sim.datas[0]
    mine = model.body_rootid[model.geom_bodyid] == model.body_rootid[sim.body_id]
    types = [cls.name for cls, _ in parse_obstacles(env.config["scene"]["obstacles"])]

    def kind(geom: int) -> str | None:  # geoms are named obstacle<i>_<type>... (ipe_gym.scene.build_scene)
        match = re.match(r"obstacle(\d+)_", mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or "")
        return types[int(match.group(1))] if match else None

    for contact in data.contact[: data.ncon]:
        for geom in (contact.geom1, contact.geom2):
            if not mine[geom] and kind(geom) is not None:
                return kind(geom)
    best, nearest = np.inf, None
    for scene_geom in np.flatnonzero(~mine):
        if kind(scene_geom) is None:
            continue
        for own in np.flatnonzero(mine):
            gap = mujoco.mj_geomDistance(model, data, int(own), int(scene_geom), 0.5, None)
            if gap < best:
                best, nearest = gap, kind(scene_geom)
    return nearest


def fly(
    models: str, task: str, seeds: Sequence[int], split: str, config: str | None
) -> tuple[list[Collision], list[tuple[str, str]]]:
    """Fly ``pf-temporal`` on each seed: its collisions, and each episode's primary obstacle (a
    procedural layout's motif, else the task) and outcome."""
    import gymnasium as gym

    from ipe_gym.avoidance.episodes import task_config, task_env_info
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.avoidance.potential_field import AWAY_FROM, load_avoidance_config
    from ipe_gym.components import REGISTRY
    from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS
    from ipe_gym.physics.surfaces import SURFACES

    policy = make_policy("pf-temporal", task, task_env_info(task), models=models, config=config)
    channels = list(task_config(task)["observations"]["channels"])
    channels += [c for c in policy.sensing_channels if c not in channels]
    kwargs = {"layout_split": split} if task in LAYOUT_TASKS else {}
    env = gym.make(TASK_IDS[task], oracle=True, config={"observations": {"channels": channels}}, **kwargs)
    radius, dt = env.unwrapped.rotor_radius, 1.0 / task_env_info(task)["control_hz"]
    repulsion = load_avoidance_config(config)["repulsion"]
    reach = np.array([(repulsion[s]["r"] + repulsion[s]["s"]) / radius for s in SURFACES])
    collisions, outcomes = [], []
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        policy.reset(observation, info)
        layout = env.unwrapped.layout
        motif = task if layout is None else layout.primary
        steps: list[tuple[np.ndarray, ...]] = []
        done = ended = False
        while not done:
            action = policy.act(observation)
            given = policy.last
            wall = np.asarray(observation["wall_direction"], dtype=float)  # toward the true nearest wall
            steps.append(
                (
                    np.array([info[f"d_{s}"] for s in SURFACES]) / radius,
                    np.array([getattr(given, s) for s in SURFACES]) / radius,
                    policy.field.repulsion_velocity(given),
                    -wall,
                )
            )
            observation, _, ended, truncated, info = env.step(action)
            done = ended or truncated
        outcomes.append((motif, "success" if info.get("is_success") else ("collision" if ended else "time-out")))
        if not ended or info.get("is_success"):
            continue
        hit = obstacle_hit(env.unwrapped)
        surface = None if hit is None else REGISTRY.get("obstacle", hit, "obstacle").surface
        # else the nearest of the true distances at the end, the only guess without a typed obstacle
        k = SURFACES.index(surface) if surface else int(np.argmin([info[f"d_{s}"] for s in SURFACES]))
        true, given, push, wall_away = (np.array(column) for column in zip(*steps, strict=True))
        away = wall_away if SURFACES[k] == "wall" else np.tile(AWAY_FROM[SURFACES[k]], (len(true), 1))
        kind, counted = classify(k, true, given, push, away, reach, dt, NEAR_R)
        rows = counted if counted.any() else np.arange(len(true)) == len(true) - 1  # else the last step
        collisions.append(
            Collision(
                seed,
                hit or "unknown",
                SURFACES[k],
                kind,
                float(observation["velocity"][2]),
                float(np.median(true[rows, k])),
                float(np.median(given[rows, k])),
            )
        )
    env.close()
    return collisions, outcomes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", help="an 'ipe-gym models' folder with a temporal estimator")
    parser.add_argument("--task", default="procedural", help="a benchmark task (default: procedural)")
    parser.add_argument("--split", default="train", help="a procedural task's layouts (default: train)")
    parser.add_argument("--seeds", default="0-99", help="a range 'a-b' or comma-separated seeds (default: 0-99)")
    parser.add_argument("--config", default=None, help="avoidance config overrides (YAML), as ipe-gym benchmark's")
    args = parser.parse_args()
    try:
        seeds = seed_list(args.seeds)
    except ValueError:
        parser.error(f"--seeds must be a range a-b or comma-separated integers, got {args.seeds!r}")
    collisions, outcomes = fly(args.models, args.task, seeds, args.split, args.config)
    from ipe_gym.envs import LAYOUT_TASKS

    split = f" ({args.split} split)" if args.task in LAYOUT_TASKS else ""
    print(f"{args.task}{split}, seeds {args.seeds}: {len(collisions)} collisions in {len(outcomes)} episodes")
    hit = {s: sum(c.surface == s for c in collisions) for s in ("ground", "ceiling", "wall")}
    print("surface hit: " + ", ".join(f"{s} {n}" for s, n in hit.items()))
    kinds = sorted({c.obstacle for c in collisions})
    print("obstacle hit: " + ", ".join(f"{o} {sum(c.obstacle == o for c in collisions)}" for o in kinds))
    print()
    print(
        "| class | collisions | ground / ceiling / wall | vertical speed at the hit (m/s, median) "
        "| true distance (R, median) | given distance (R, median) |"
    )
    print("| --- | ---: | --- | ---: | ---: | ---: |")
    for kind in CLASSES:
        mine = [c for c in collisions if c.kind == kind]
        if not mine:
            print(f"| {kind} | 0 | | | | |")
            continue
        split = " / ".join(str(sum(c.surface == s for c in mine)) for s in ("ground", "ceiling", "wall"))
        print(
            f"| {kind} | {len(mine)} | {split} | {np.median([c.vertical_speed for c in mine]):+.3f} "
            f"| {np.median([c.true_r for c in mine]):.2f} | {np.median([c.given_r for c in mine]):.2f} |"
        )
    print()
    print("| primary obstacle | episodes | success | collision | time-out |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for motif in sorted({m for m, _ in outcomes}):
        ends = [o for m, o in outcomes if m == motif]
        print(
            f"| {motif} | {len(ends)} | "
            + " | ".join(str(ends.count(o)) for o in ("success", "collision", "time-out"))
            + " |"
        )
    print()
    print(
        "seeds (obstacle hit): "
        + "; ".join(
            f"{kind}: {', '.join(f'{c.seed} ({c.obstacle})' for c in collisions if c.kind == kind)}" for kind in CLASSES
        )
    )


if __name__ == "__main__":
    run_script(main)
