"""The temporal estimator in the loop: inference latency, and its cost next to a vector env's step.

    python benchmarks/temporal_estimator.py MODELS          # MODELS: an 'ipe-gym models' folder
    python benchmarks/temporal_estimator.py MODELS --quick

For N = 1 and 32 vehicles of a native vector env of IPEWallAvoid-v0 (observing the estimator's
channels) it measures, in one process and interleaved, the CPU time of:

- ``step``: ``vec.step`` alone;
- ``step + estimator``: ``vec.step``, then the window push, and at 12.5 Hz (5 of every 8 steps of
  the 20 Hz loop, as the potential field refreshes) one batched evaluation for all N vehicles.

It prints the median per step of each, their ratio minus one (the estimator's share of the step;
the issue's target is under 10 % at 32 vehicles) and the latency of one batched evaluation.
Torch runs on one thread, as stepping does, so the two compare like with like.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import ipe_gym  # noqa: F401
from ipe_gym.avoidance.policies import TEMPORAL_ESTIMATOR
from ipe_gym.learning.temporal import OnlineTemporal, TemporalEstimator
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS

RATE_PATTERN = (True, False, True, True, False, True, False, True)  # 12.5 Hz of 20 Hz: 5 of 8 steps


def measure(estimator: TemporalEstimator, n: int, steps: int, repeats: int) -> dict[str, float]:
    vec = gym.make_vec(
        "IPEWallAvoid-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        config={"observations": {"channels": list(DEFAULT_CHANNELS)}},
        max_episode_steps=None,
    )
    obs, _ = vec.reset(seed=list(range(n)))
    online = OnlineTemporal(estimator, n=n)
    online.push(obs)
    actions = np.zeros((n, 3), np.float32)
    plain, full, latency = [], [], []
    for _ in range(repeats):
        for with_estimator in (False, True):
            start = time.process_time()
            for k in range(steps):
                obs, *_ = vec.step(actions)
                if with_estimator:
                    online.push(obs)
                    if RATE_PATTERN[k % len(RATE_PATTERN)]:
                        online.estimate()
            (full if with_estimator else plain).append((time.process_time() - start) / steps)
        start = time.process_time()
        for _ in range(steps // 4):
            online.estimate()
        latency.append((time.process_time() - start) / (steps // 4))
    vec.close()
    step, both = statistics.median(plain), statistics.median(full)
    return {
        "n": n,
        "step_ms": 1e3 * step,
        "with_estimator_ms": 1e3 * both,
        "share": both / step - 1,
        "latency_ms": 1e3 * statistics.median(latency),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", type=Path)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    estimator = TemporalEstimator.load(args.models / TEMPORAL_ESTIMATOR)
    steps, repeats = (40, 3) if args.quick else (160, 7)
    print(
        f"temporal estimator: {estimator.settings.members} members, window {estimator.window} samples, "
        f"{sum(p.numel() for p in estimator.net.parameters())} parameters"
    )
    print("| vehicles | step (ms) | step + estimator (ms) | estimator share | one batched estimate (ms) |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for n in (1, 32):
        r = measure(estimator, n, steps, repeats)
        print(
            f"| {n} | {r['step_ms']:.2f} | {r['with_estimator_ms']:.2f} | {100 * r['share']:.1f} % | "
            f"{r['latency_ms']:.2f} |"
        )


if __name__ == "__main__":
    main()
