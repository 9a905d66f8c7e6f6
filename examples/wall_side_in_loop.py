"""How the temporal estimator's wall side holds up in closed loop: the tables of
docs/temporal/report.md, "The wall side in the loop".

    python examples/wall_side_in_loop.py runs/models40 --task wall --seeds 1002,1005,1006
    python examples/wall_side_in_loop.py runs/models40 --task maze --seeds 0,2,3,4,5,6

Each seed is one episode flown by ``pf-temporal`` with its default settings (``--config``: the
benchmark's overrides). On the steps with a wall within 6 R and a side given to the field (an
estimate or the memory's), it prints the side error (the angle between the given and the true
side), the share of steps where the given side is turned from the true one toward the goal's way
along the wall, and three speeds along the wall, toward the goal: the vehicle's, the attraction's
and the wall push's (eq. (15) on the side the field was given). A push with a negative part along
the wall holds the vehicle back; where the attraction's part is mostly cancelled, the vehicle
creeps and the episode runs out of time.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import seed_list
from ipe_gym.learning.temporal_evaluation import side_turn_deg

NEAR_R = 6.0  # rotor radii: the steps counted are those with a wall this near


@dataclass(frozen=True)
class AlongWall:
    """One episode's steps near a wall: degrees, a share, and m/s along the wall toward the goal."""

    steps: int
    error_deg: float  # median |estimated - true side|
    toward_goal: float  # share of steps whose estimate is turned toward the goal's way along the wall
    moved: float  # mean speeds along the wall: the vehicle's, the attraction's, the push's
    attraction: float
    push: float


def along_wall(
    true_side: np.ndarray,
    estimated_side: np.ndarray,
    goal_delta: np.ndarray,
    velocity: np.ndarray,
    attraction: np.ndarray,
    push: np.ndarray,
) -> AlongWall:
    """Per step (N, 2) world-frame horizontals: the true and estimated unit sides toward the wall, the
    goal's offset, the vehicle's velocity, and the field's attraction and push (m/s)."""
    error = side_turn_deg(estimated_side, true_side)  # counter-clockwise positive
    along = np.stack([-true_side[:, 1], true_side[:, 0]], axis=1)  # the side turned a quarter counter-clockwise
    flip = np.sum(along * goal_delta, axis=1) < 0
    along[flip] *= -1  # along the wall, toward the goal
    turned_ccw = np.where(flip, -1.0, 1.0)  # the sign of the turn from the true side toward `along`
    return AlongWall(
        steps=len(error),
        error_deg=float(np.median(np.abs(error))),
        toward_goal=float(np.mean(np.sign(error) == turned_ccw)),
        moved=float(np.mean(np.sum(velocity * along, axis=1))),
        attraction=float(np.mean(np.sum(attraction * along, axis=1))),
        push=float(np.mean(np.sum(push * along, axis=1))),
    )


def fly(models: str, task: str, seed: int, config: str | None = None) -> tuple[str, AlongWall]:
    """One ``pf-temporal`` episode of ``task`` at ``seed``: its outcome and its steps near a wall."""
    import gymnasium as gym

    from ipe_gym.avoidance.episodes import task_config, task_env_info
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.envs import TASK_IDS

    policy = make_policy("pf-temporal", task, task_env_info(task), models=models, config=config)
    channels = list(task_config(task)["observations"]["channels"])
    channels += [c for c in policy.sensing_channels if c not in channels]
    env = gym.make(TASK_IDS[task], oracle=True, config={"observations": {"channels": channels}})
    radius, dt = env.unwrapped.rotor_radius, 1.0 / task_env_info(task)["control_hz"]
    simulator = env.unwrapped.simulator
    observation, info = env.reset(seed=seed)
    policy.reset(observation, info)
    columns: list[list[np.ndarray]] = [[] for _ in range(6)]
    before, done, ended = simulator.true_state(0)["position"], False, False
    while not done:
        true_side = np.asarray(observation["wall_direction"], dtype=float)[:2]
        near = info["d_wall"] < NEAR_R * radius and np.linalg.norm(true_side) > 0.5
        goal = np.asarray(observation["goal_delta"], dtype=float)
        action = policy.act(observation)
        given = policy.last  # the distances and side the field was given this step
        observation, _, ended, truncated, info = env.step(action)
        now = simulator.true_state(0)["position"]
        velocity, before = (now - before)[:2] / dt, now
        estimated = np.asarray(given.wall_direction, dtype=float)[:2]
        if near and np.linalg.norm(estimated) > 0.5:
            push = policy.field.repulsion_velocity(given)[:2]
            for column, value in zip(
                columns,
                (true_side, estimated, goal[:2], velocity, policy.field.attraction(goal)[:2], push),
                strict=True,
            ):
                column.append(value)
        done = ended or truncated
    env.close()
    outcome = "success" if info.get("is_success") else ("collision" if ended else "time-out")
    if not columns[0]:
        return outcome, AlongWall(0, float("nan"), float("nan"), float("nan"), float("nan"), float("nan"))
    return outcome, along_wall(*(np.array(column) for column in columns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", help="an 'ipe-gym models' folder with a temporal estimator")
    parser.add_argument(
        "--task", default="wall", choices=("wall", "course", "maze", "procedural"), help="a benchmark task with walls"
    )
    parser.add_argument(
        "--seeds", type=seed_list, default="1000", help="episode seeds, '1000-1009' or '1002,1005' (default: 1000)"
    )
    parser.add_argument("--config", default=None, help="avoidance config overrides (YAML), as ipe-gym benchmark's")
    args = parser.parse_args()
    from ipe_gym.avoidance.episodes import task_env_info
    from ipe_gym.avoidance.policies import make_policy

    # no estimator in the folder (or a bad config) fails before the table's header
    make_policy("pf-temporal", args.task, task_env_info(args.task), models=args.models, config=args.config)
    seeds = args.seeds
    print(
        f"| {args.task} seed | outcome | steps within {NEAR_R:g} R | side error, median | turned toward the goal "
        "| moved | attraction | push |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for seed in seeds:
        outcome, a = fly(args.models, args.task, seed, args.config)
        print(
            f"| {seed} | {outcome} | {a.steps} | {a.error_deg:.1f} degrees | {100 * a.toward_goal:.0f} % "
            f"| {a.moved:.3f} m/s | {a.attraction:.3f} m/s | {a.push:.3f} m/s |",
            flush=True,
        )


if __name__ == "__main__":
    run_script(main)
