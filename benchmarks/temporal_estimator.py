"""The temporal estimator in the loop: inference latency, and its cost next to a vector env's step.

    python benchmarks/temporal_estimator.py MODELS          # MODELS: an 'ipe-gym models' folder
    python benchmarks/temporal_estimator.py MODELS --quick
    python benchmarks/temporal_estimator.py MODELS --against 178bdfa  # also that revision's online estimator
    python benchmarks/temporal_estimator.py --untrained     # no folder: an untrained net of the default size

For N = 1 and 32 vehicles of a native vector env of IPEWallAvoid-v0 (observing the estimator's
channels) it measures, in one process and interleaved, the CPU time of:

- ``step``: ``vec.step`` alone;
- ``step + estimator``: ``vec.step``, then the streaming online estimator's push
  (:class:`ipe_gym.learning.temporal_online.OnlineTemporal`: one new column per layer), and at
  12.5 Hz (5 of every 8 steps of the 20 Hz loop, as the potential field refreshes) one batched
  estimate for all N vehicles;
- ``step + whole windows``: the same with the previous form, which kept each vehicle's 60-sample
  window and evaluated the whole network on it at each estimate (:class:`WholeWindows`).

- with ``--against REV``, ``step + REV``: the online estimator of git revision REV
  (``ipe_gym/learning/temporal_online.py`` as it was there), the same way.

It prints the median per step of each and the estimator's share of the step two ways: from the
blocks (step + estimator over step alone, minus one), and in the loop (within the estimator's own
blocks, the time in push and estimate over the time in ``vec.step``, the median of the repeats).
The second is paired, step by step, so the machine's drift between blocks cancels; it is the one
the issue's target, under 10 % at 32 vehicles, is judged by. Block shares moved by 2-4 points
between runs of the same code; the paired share includes what the env's step does to the
estimator's caches and the reverse. Last, the latency of one batched estimate, for every form.
Torch and the compiled push run on one thread, as stepping does, so they compare like with like.
The arithmetic depends on the network's shapes only, not on its weights, so ``--untrained`` (an
estimator of the default settings, randomly initialised) times the same work as a trained one of the
default size, on a machine with no ``ipe-gym models`` folder.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from revisions import module_at

import ipe_gym  # noqa: F401
from ipe_gym.avoidance.policies import TEMPORAL_ESTIMATOR, TEMPORAL_STIFFNESS_S
from ipe_gym.envs.channels import columns_of
from ipe_gym.learning.temporal import TemporalEstimator, TemporalNet, TemporalSettings
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS, SIDE_SHIFT_COLUMNS, STIFFNESS_COLUMNS, RunningReference
from ipe_gym.learning.temporal_online import OnlineTemporal

RATE_PATTERN = (True, False, True, True, False, True, False, True)  # 12.5 Hz of 20 Hz: 5 of 8 steps


class WholeWindows:
    """The online estimator before streaming: a window of raw rows per vehicle, and the whole
    network on it at each estimate (the offline computation itself). An estimator with the stiffness
    input also keeps each vehicle's window of it, computed per row as the streaming form does."""

    def __init__(self, estimator: TemporalEstimator, n: int):
        self.estimator, self.keys = estimator, tuple(estimator.channels)
        shape = (n, estimator.window, len(estimator.columns))
        self.buffer, self.references = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
        self.reference = RunningReference(n, shape[2], estimator.reference_count)
        self.stiffness = estimator.running_stiffness(n)
        self.stiffness_windows = np.zeros((n, estimator.window, len(STIFFNESS_COLUMNS)), np.float32)
        self.fresh = np.ones(n, bool)

    def push(self, observation) -> None:
        row = np.concatenate([np.asarray(observation[key], np.float32) for key in self.keys], axis=1)
        reference = self.reference.update(row, self.fresh)
        buffers = [(self.buffer, row), (self.references, reference)]
        if self.stiffness is not None:
            buffers.append((self.stiffness_windows, self.stiffness.update(row, self.fresh)))
        for buffer, value in buffers:
            buffer[:, :-1] = buffer[:, 1:]
            buffer[:, -1] = value
            buffer[self.fresh] = value[self.fresh, None, :]  # the reset: the first row fills the window
        self.fresh[:] = False

    def estimate(self):
        stiffness = None if self.stiffness is None else self.stiffness_windows
        return self.estimator.predict(self.buffer, self.references, stiffness=stiffness)


def untrained_estimator() -> TemporalEstimator:
    """An estimator of the settings and channels ``ipe-gym models`` trains by default (the stiffness
    input included) with its initial weights, standardised to unit scale: the same shapes, so the
    same arithmetic, as a trained one."""
    torch.manual_seed(0)
    settings = TemporalSettings(stiffness_s=TEMPORAL_STIFFNESS_S)
    channels = columns_of(DEFAULT_CHANNELS)
    features = (
        sum(len(v) for v in channels.values())
        + (len(SIDE_SHIFT_COLUMNS) if settings.side_shift else 0)
        + len(STIFFNESS_COLUMNS)
    )
    net = TemporalNet(features, settings)
    return TemporalEstimator(net, settings, channels, np.zeros(features), np.ones(features), 0.5, 20.0)


def measure(estimator: TemporalEstimator, n: int, steps: int, repeats: int, against: dict) -> dict[str, float]:
    vec = gym.make_vec(
        "IPEWallAvoid-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        config={"observations": {"channels": list(DEFAULT_CHANNELS)}},
        max_episode_steps=None,
    )
    obs, _ = vec.reset(seed=list(range(n)))
    forms = {"streaming": OnlineTemporal(estimator, n=n), "whole": WholeWindows(estimator, n)}
    forms.update({name: online(estimator, n=n) for name, online in against.items()})
    for form in forms.values():
        form.push(obs)
    actions = np.zeros((n, 3), np.float32)
    times: dict[str, list[float]] = {"step": [], **{name: [] for name in forms}}
    paired: dict[str, list[float]] = {name: [] for name in forms}
    latency: dict[str, list[float]] = {name: [] for name in forms}
    clock = time.process_time
    for _ in range(repeats):
        for name in times:
            form = forms.get(name)
            stepping = estimating = 0.0
            start = clock()
            for k in range(steps):
                before = clock()
                obs, *_ = vec.step(actions)
                if form is not None:
                    stepped = clock()
                    form.push(obs)
                    if RATE_PATTERN[k % len(RATE_PATTERN)]:
                        form.estimate()
                    stepping, estimating = stepping + stepped - before, estimating + clock() - stepped
            times[name].append((clock() - start) / steps)
            if form is not None:
                paired[name].append(estimating / stepping)
        for name, form in forms.items():
            start = clock()
            for _ in range(steps // 4):
                form.estimate()
            latency[name].append((clock() - start) / (steps // 4))
    vec.close()
    step = statistics.median(times["step"])
    out: dict[str, float] = {"n": n, "step_ms": 1e3 * step}
    for name in forms:
        both = statistics.median(times[name])
        out[f"{name}_ms"] = 1e3 * both
        out[f"{name}_share"] = both / step - 1
        out[f"{name}_paired"] = statistics.median(paired[name])
        out[f"{name}_latency_ms"] = 1e3 * statistics.median(latency[name])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", type=Path, nargs="?", help="an 'ipe-gym models' folder")
    parser.add_argument("--untrained", action="store_true", help="no folder: an untrained net of the default size")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--against", metavar="REV", help="also time git revision REV's online estimator")
    args = parser.parse_args()
    if (args.models is None) == (not args.untrained):
        parser.error("give an 'ipe-gym models' folder or --untrained, not both")
    torch.set_num_threads(1)
    estimator = untrained_estimator() if args.untrained else TemporalEstimator.load(args.models / TEMPORAL_ESTIMATOR)
    steps, repeats = (40, 3) if args.quick else (160, 7)
    print(
        f"temporal estimator: {estimator.settings.members} members, window {estimator.window} samples, "
        f"{sum(p.numel() for p in estimator.net.parameters())} parameters"
    )
    with tempfile.TemporaryDirectory() as folder:
        against = {}
        if args.against:
            module = module_at(args.against, "ipe_gym/learning/temporal_online.py", Path(folder))
            against[args.against] = module.OnlineTemporal
        labels = {
            "streaming": "streaming (this tree)",
            "whole": "whole windows",
            **{r: f"streaming ({r})" for r in against},
        }
        print(
            "| vehicles | step (ms) | form | step + estimator (ms) | share, blocks | share, in the loop "
            "| one batched estimate (ms) |"
        )
        print("| ---: | ---: | --- | ---: | ---: | ---: | ---: |")
        for n in (1, 32):
            r = measure(estimator, n, steps, repeats, against)
            for name, label in labels.items():
                print(
                    f"| {n} | {r['step_ms']:.2f} | {label} | {r[name + '_ms']:.2f} | "
                    f"{100 * r[name + '_share']:.1f} % | {100 * r[name + '_paired']:.1f} % | "
                    f"{r[name + '_latency_ms']:.2f} |"
                )


if __name__ == "__main__":
    from ipe_gym.cli import run_script

    run_script(main)
