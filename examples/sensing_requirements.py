"""What must an estimator deliver for the field to get through? The oracle field, made to see less.

    python examples/sensing_requirements.py --task wall --episodes 30
    python examples/sensing_requirements.py --task course --ranges 3,4,5 --delays 0,0.5

The policy ``pf-oracle-limited`` (registered here, from user code) is the potential field on the
true distances, with two of an estimator's limits put back. It senses a surface only within
``sensing_range`` (m, hub to surface; beyond, "nothing"; the script sweeps it in rotor radii). It
sees each distance ``delay`` seconds late (rounded to control steps; until the episode is that
old, its first distance). Like the estimators, its distances refresh at ``estimate_rate_hz``
(12.5 Hz) and are held in between, which adds up to one refresh period (80 ms) to the delay.
With ``memory`` > 0 s it keeps each sensed surface that long (ipe_gym.avoidance.memory), and with
``compensate`` the memory knows the delay. Every other part (eq. (15), the wall direction, the
env) is the oracle's.

The script flies the policy on held-out seeds for each range, delay and memory and prints success
and collision in % (Wilson 95 % intervals). docs/temporal/report.md reads the wall's and the
course's tables beside the temporal estimator's measured range and lag.
"""

from __future__ import annotations

import argparse
import collections
from collections.abc import Mapping

import gymnasium as gym
import numpy as np

from ipe_gym.avoidance.episodes import run_episode
from ipe_gym.avoidance.field_policies import FieldPolicy
from ipe_gym.avoidance.memory import SurfaceMemory
from ipe_gym.avoidance.policies import PolicySetup
from ipe_gym.avoidance.potential_field import Distances
from ipe_gym.avoidance.report import wilson
from ipe_gym.avoidance.sources import OracleSource, RefreshSchedule
from ipe_gym.backends import run_units
from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import COUNT, SEED, WORKERS
from ipe_gym.components import ComponentConfig, NonNegative, Positive, register
from ipe_gym.envs import TASK_IDS


class LimitedOracleSource:
    """True distances, only within ``sensing_range`` (m), ``delay_steps`` control steps late,
    refreshed at ``rate_hz``."""

    needs_oracle = True

    def __init__(
        self,
        d_max: float,
        sensing_range: float,
        delay_steps: int,
        rate_hz: float,
        control_hz: float,
        memory: float,
        compensate: bool,
    ):
        self.oracle, self.sensing_range = OracleSource(d_max), sensing_range
        self.schedule = RefreshSchedule(rate_hz, control_hz)
        self.memory = SurfaceMemory(memory, 1.0 / control_hz, delay_steps / control_hz if compensate else 0.0)
        self.past: collections.deque[Distances] = collections.deque(maxlen=delay_steps + 1)
        self.reset()

    def reset(self) -> None:
        self.schedule.reset()
        self.memory.reset()
        self.past.clear()
        self.held = Distances()

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances:
        now = self.oracle.update(observation)
        d = [np.inf if v > self.sensing_range else v for v in (now.ground, now.ceiling, now.wall)]
        self.past.append(Distances(*d, now.wall_direction))
        fresh = self.schedule()
        if fresh:
            self.held = self.past[0]  # the oldest kept: delay_steps ago once the buffer is full
        return self.memory.update(self.held, observation["velocity"], fresh)


@register
class LimitedOraclePolicy(FieldPolicy):
    name = "pf-oracle-limited"
    summary = "the oracle field, sensing only within a range and with a delay (what an estimator must deliver)"
    needs_oracle = True

    class Config(ComponentConfig):
        sensing_range: Positive = 1.0  # m, hub to surface
        delay: NonNegative = 0.0  # s
        memory: NonNegative = 0.0  # s, how long a sensed surface is kept (ipe_gym.avoidance.memory); 0: off
        compensate: bool = False  # the memory knows the delay and moves each estimate by it

    @classmethod
    def build(cls, setup: PolicySetup) -> LimitedOraclePolicy:
        settings = setup.settings(cls)
        assert isinstance(settings, LimitedOraclePolicy.Config)
        source = LimitedOracleSource(
            setup.d_max,
            settings.sensing_range,
            int(round(settings.delay * setup.control_hz)),
            float(setup.avoidance_config()["estimate_rate_hz"]),
            setup.control_hz,
            settings.memory,
            settings.compensate,
        )
        return cls(setup.field(), source, setup.max_speed)


def _episode(job: tuple) -> tuple[bool, bool]:
    task, seed, episode, config = job
    result = run_episode(task, LimitedOraclePolicy.name, seed, episode, config=config)[0]
    return result.success, result.collision


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TASK_IDS), default="wall")
    parser.add_argument("--episodes", type=COUNT, default=30)
    parser.add_argument("--seed", type=SEED, default=1000, help="first seed (held-out seeds start at 1000)")
    parser.add_argument("--ranges", default="3,4,5,13", help="sensing ranges in rotor radii")
    parser.add_argument("--delays", default="0,0.5,1", help="delays in s")
    parser.add_argument("--memories", default="0", help="memory holds in s (0: no memory); one table each")
    parser.add_argument("--compensate", action="store_true", help="the memory knows the delay (lag = delay)")
    parser.add_argument("--workers", type=WORKERS, default=2)
    args = parser.parse_args()
    ranges, delays, memories = (
        [float(v) for v in text.split(",")] for text in (args.ranges, args.delays, args.memories)
    )
    cells = [(r, d, m) for m in memories for r in ranges for d in delays]
    env = gym.make(TASK_IDS[args.task])
    radius = env.unwrapped.rotor_radius  # m
    env.close()
    jobs = [
        (
            args.task,
            args.seed,
            k,
            {
                "policies": {
                    LimitedOraclePolicy.name: {
                        "sensing_range": r * radius,
                        "delay": d,
                        "memory": m,
                        "compensate": args.compensate,
                    }
                }
            },
        )
        for r, d, m in cells
        for k in range(args.episodes)
    ]
    outcomes: list[tuple[bool, bool]] = [(False, False)] * len(jobs)

    def keep(index: int, outcome: tuple[bool, bool]) -> None:
        outcomes[index] = outcome

    run_units(_episode, jobs, args.workers, keep)
    print(f"{args.task}: success [95 % interval] / collision in % over {args.episodes} episodes (seeds {args.seed}+)")
    for m in memories:
        print(f"\nmemory {m:g} s; sensing range (rotor radii) by row, delay by column\n")
        print("| range | " + " | ".join(f"delay {d:g} s" for d in delays) + " |")
        print("| --- |" + " --- |" * len(delays))
        for r in ranges:
            row = []
            for d in delays:
                first = cells.index((r, d, m)) * args.episodes
                chunk = outcomes[first : first + args.episodes]
                success, collision = (sum(o[k] for o in chunk) for k in (0, 1))
                low, high = wilson(success, args.episodes)
                rate, hits = 100 * success / args.episodes, 100 * collision / args.episodes
                row.append(f"{rate:.0f} [{100 * low:.0f}, {100 * high:.0f}] / {hits:.0f}")
            print(f"| {r:g} R | " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    run_script(main)
