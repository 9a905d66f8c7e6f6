"""The temporal estimator's median estimate and its share of "nothing within d_max" answers, by true
distance, on the test trials of an ``ipe-gym models`` run (the tables of docs/temporal/report.md).

    python examples/temporal_by_distance.py runs/models27
    python examples/temporal_by_distance.py runs/models28 --task course --episodes 8
    python examples/temporal_by_distance.py runs/models28 --task wall --pilot none --episodes 40

Rows: the DNNs' sinusoid flights and the manoeuvre flights of each surface, split by trial with the
sweep's rule (70 % train, seed 0), as ``ipe-gym models`` splits them. A cell is the median estimate
of that surface's distance (in rotor radii) and the share of rows with P(none) > 0.5.

With ``--task``, the rows are instead the episodes of that benchmark task (held-out seeds 1000 and
up) flown by ``--pilot`` (default ``pf-oracle``: a path that gets through; ``none``: straight at the
goal, a steady approach) with ``pf-temporal``'s vertical dither, the estimator running beside it in
the loop as ``pf-temporal`` runs it, without steering. Each estimate is compared with the true
distances of the observation it read.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import COUNT
from ipe_gym.data.collection import read_dataset
from ipe_gym.learning.split import split_by_trial
from ipe_gym.learning.temporal import TemporalEstimator
from ipe_gym.learning.temporal_inputs import windowed_data
from ipe_gym.physics.surfaces import SURFACES

BINS = ((1.3, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 6.0), (6.0, 8.0))  # d/R
FLIGHTS = (("sinusoid", "{surface}/data.parquet"), ("manoeuvres", "temporal/data/{surface}.parquet"))


def row(label: str, true: np.ndarray, read: np.ndarray, nothing: np.ndarray) -> str:
    """One table row: per bin of true distance (R), the median estimate (R) and the "nothing" share."""
    cells = []
    for low, high in BINS:
        inside = (true >= low) & (true < high)
        cells.append(f"{np.median(read[inside]):.1f} R / {100 * nothing[inside].mean():.0f} %" if inside.any() else "-")
    return f"| {label} | " + " | ".join(cells) + " |"


def along_episodes(estimator: TemporalEstimator, task: str, episodes: int, pilot_name: str = "pf-oracle") -> None:
    """The table's rows on ``task``'s episodes flown by ``pilot_name``, the estimator refreshed at 12.5 Hz beside it."""
    import gymnasium as gym

    from ipe_gym.avoidance.episodes import task_config, task_env_info
    from ipe_gym.avoidance.field_policies import TemporalPolicy, trained_dither
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.avoidance.potential_field import load_avoidance_config
    from ipe_gym.avoidance.sources import TemporalSource
    from ipe_gym.envs import TASK_IDS

    info_of_task = task_env_info(task)
    pilot = make_policy(pilot_name, task, info_of_task)
    rate_hz = float(load_avoidance_config()["estimate_rate_hz"])
    source = TemporalSource(estimator, rate_hz=rate_hz, control_hz=info_of_task["control_hz"], memory=0.0)
    # pf-temporal's dither: the estimator tells a ground from a ceiling by it
    dither, w = trained_dither(estimator), 2 * np.pi * TemporalPolicy.Config().dither_hz
    dt = 1.0 / info_of_task["control_hz"]
    channels = list(task_config(task)["observations"]["channels"])
    channels += [c for c in source.online.keys if c not in channels]
    env = gym.make(TASK_IDS[task], oracle=True, config={"observations": {"channels": channels}})
    radius = env.unwrapped.rotor_radius
    true, read, nothing = [], [], []
    for k in range(episodes):
        obs, info = env.reset(seed=1000 + k)
        pilot.reset(obs, info)
        source.reset()
        done, step = False, 0
        while not done:
            source.update(obs)  # reads obs; info holds the true distances of that same state
            if source.last is not None:  # the estimate the field would fly on at this step
                true.append([info[f"d_{s}"] for s in SURFACES])
                read.append(source.last.distance[0])
                nothing.append(source.last.p_none[0] > 0.5)
            action = pilot.act(obs)
            action[2] += dither * w * np.cos(w * step * dt) / info_of_task["max_speed"]
            obs, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
            done, step = terminated or truncated, step + 1
    env.close()
    t, r, n = (np.array(v) for v in (true, read, nothing))
    for k, surface in enumerate(SURFACES):
        print(row(f"{surface}, {task} {pilot_name} episodes", t[:, k] / radius, r[:, k] / radius, n[:, k]), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", type=Path, help="an 'ipe-gym models' output folder")
    parser.add_argument("--task", help="instead of the test trials: a benchmark task's episodes")
    parser.add_argument("--pilot", default="pf-oracle", choices=("pf-oracle", "none"), help="who flies --task")
    parser.add_argument("--episodes", type=COUNT, default=8, help="episodes of --task (seeds 1000 and up)")
    args = parser.parse_args()
    estimator = TemporalEstimator.load(args.models / "temporal" / "estimator.pt")
    if not args.task:  # every dataset is there before the table starts
        for _, pattern in FLIGHTS:
            for surface in SURFACES:
                if not (args.models / pattern.format(surface=surface)).is_file():
                    raise FileNotFoundError(
                        f"{args.models / pattern.format(surface=surface)} is missing: the folder holds an "
                        "estimator without the flights 'ipe-gym models' trained it on"
                    )
    print("| flights | " + " | ".join(f"{a:g}-{b:g} R" for a, b in BINS) + " |")
    print("| --- |" + " --- |" * len(BINS))
    if args.task:
        along_episodes(estimator, args.task, args.episodes, args.pilot)
        return
    for kind, pattern in FLIGHTS:
        for k, surface in enumerate(SURFACES):
            dataset = read_dataset(args.models / pattern.format(surface=surface))
            radius = float(dataset.metadata["rotor_radius"])
            data = windowed_data([dataset], estimator.channels)
            _, held = split_by_trial(dataset.columns["trial"], 0.7, 0)
            rows = np.flatnonzero(held)
            estimate = estimator.predict_rows(data, rows)
            true, read = data.distance[rows, k] / radius, estimate.distance[:, k] / radius
            print(row(f"{surface} {kind}", true, read, estimate.p_none[:, k] > 0.5), flush=True)


if __name__ == "__main__":
    run_script(main)
