"""Train and compare input configurations on one dataset (``ipe-gym train`` / ``ipe-gym evaluate``).

A run folder holds, per configuration, the trained ensemble (``<config>.pt``), its test predictions
(``<config>.npz``) and its per-network accuracies, collected in ``accuracy.csv`` (config, network,
seed, accuracy, data hash), plus the power-model baseline (``power_model.json``) and the run's
settings (``run.json``). A configuration whose files exist is not trained again, so an interrupted
sweep resumes where it stopped. Every file is written atomically.

A configuration named ``NAME@W`` is the registry's NAME with pseudo-entropy window W: the window
sweep of the paper's Fig. 4(c) is ``sim_a_H@2, sim_a_H@10, ..., sim_a_H@280``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import zlib
from dataclasses import asdict
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ipe_gym.atomic import write_bytes
from ipe_gym.data.collection import read_dataset
from ipe_gym.data.inputs import load_inputs
from ipe_gym.learning.accuracy import accuracy
from ipe_gym.learning.ensemble import TrainSettings, train_ensemble
from ipe_gym.learning.power_model import PowerModel
from ipe_gym.learning.split import split_by_trial

OBSTACLE_OF_SURFACE = {"ground": "ground", "ceiling": "ceiling", "wall": "wall"}


def parse_configuration(name: str, default_window: int) -> tuple[str, int]:
    """``"I5@80"`` -> ("I5", 80); ``"I5"`` -> ("I5", default_window)."""
    base, _, window = name.partition("@")
    if not window:
        return base, default_window
    if not window.isdigit():
        raise ValueError(f"configuration {name!r}: the window after '@' must be a whole number")
    return base, int(window)


def expand_windows(configurations: Sequence[str], windows: Sequence[int]) -> list[str]:
    """Each configuration at each window: ["sim_a_H"], [2, 40] -> ["sim_a_H@2", "sim_a_H@40"]."""
    return [f"{c}@{w}" for c in configurations for w in windows] if windows else list(configurations)


def member_seeds(seed: int, configuration: str, networks: int) -> list[int]:
    """Each configuration's networks get their own seeds, fixed by (seed, configuration name)."""
    sequence = np.random.SeedSequence([seed, zlib.crc32(configuration.encode())])
    return [int(s) for s in sequence.generate_state(networks, dtype=np.uint32)]


def train_sweep(data_path: str | Path, configurations: Sequence[str], out: str | Path, networks: int = 200,
                obstacle: str | None = None, baseline: str | Path | None = None, window: int = 40,
                lowpass_hz: float | None = 2.0, seed: int = 0, settings: TrainSettings = TrainSettings(),
                progress: bool = True) -> Path:
    """Train ``networks`` networks per configuration on a 70/30 split by trial; resumable."""
    data_path, out = Path(data_path), Path(out)
    data = read_dataset(data_path)
    obstacle = obstacle or OBSTACLE_OF_SURFACE.get(data.metadata.get("surface", ""))
    if obstacle is None:
        raise ValueError("say which obstacle's distance to estimate (obstacle=ground, ceiling or wall)")
    data_hash = hashlib.sha256(data_path.read_bytes()).hexdigest()
    run = {"data": str(data_path), "data_sha256": data_hash, "obstacle": obstacle, "networks": networks,
           "baseline": str(baseline) if baseline else None, "window": window, "lowpass_hz": lowpass_hz,
           "seed": seed, "settings": asdict(settings), "d_max": data.metadata["d_max"],
           "rotor_radius": data.metadata["rotor_radius"]}
    run = json.loads(json.dumps(run))  # as stored (tuples become lists), so a resume compares like with like
    out.mkdir(parents=True, exist_ok=True)
    run_file = out / "run.json"
    if run_file.exists():
        previous = json.loads(run_file.read_text())
        if {k: previous.get(k) for k in run} != run:
            raise ValueError(f"{out} holds a run with other settings or data; use another folder")
    write_bytes(run_file, json.dumps(run, indent=2).encode())

    groups = data.columns["trial"]
    train, test = split_by_trial(groups, 0.7, seed)
    if not (out / "power_model.json").exists():
        summary, estimate = _power_model(data, obstacle, train, test)
        if estimate is not None:
            buffer = io.BytesIO()
            np.savez(buffer, estimate=estimate, trial=groups[test])
            write_bytes(out / "power_model.npz", buffer.getvalue())
        write_bytes(out / "power_model.json", json.dumps(summary).encode())
    for name in configurations:
        if (out / f"{name}.npz").exists() and (out / f"{name}.pt").exists():
            continue  # finished before: resume
        base, name_window = parse_configuration(name, window)
        arrays = load_inputs(data, base, obstacle, baseline=baseline, window=name_window, lowpass_hz=lowpass_hz)
        seeds = member_seeds(seed, name, networks)
        # load_inputs orders rows by trial; the masks follow the same order
        order_train, order_test = np.isin(arrays.groups, np.unique(groups[train])), np.isin(arrays.groups, np.unique(groups[test]))
        ensemble = train_ensemble(arrays.X[order_train], arrays.y[order_train], seeds, settings, progress=progress)
        prediction = ensemble.predict(arrays.X[order_test])
        scores = accuracy(arrays.y[order_test], prediction, run["d_max"])
        ensemble.save(out / f"{name}.pt", configuration=name, features=list(arrays.feature_names), obstacle=obstacle,
                      lowpass_hz=lowpass_hz)
        buffer = io.BytesIO()
        np.savez(buffer, accuracy=scores, seeds=np.array(seeds), median_prediction=np.median(prediction, axis=0),
                 spread=np.percentile(prediction, 75, axis=0) - np.percentile(prediction, 25, axis=0),
                 truth=arrays.y[order_test], trial=arrays.groups[order_test])
        write_bytes(out / f"{name}.npz", buffer.getvalue())
    _write_accuracy_table(out, data_hash)
    return out


def _power_model(data, obstacle: str, train: np.ndarray, test: np.ndarray) -> tuple[dict[str, Any], np.ndarray | None]:
    """Gao et al.'s power model on the same split (ground and ceiling; the paper compares no wall
    model): its summary and its estimates on the test rows."""
    if obstacle == "wall":
        return {"obstacle": obstacle, "fitted": False, "reason": "the paper compares no model for the wall"}, None
    c = data.columns
    mean_u = np.mean([c[f"motor_{k}"] for k in range(1, 5)], axis=0).astype(float)
    d = c[f"d_{obstacle}"].astype(float)
    model = PowerModel.fit(d[train], mean_u[train], float(data.metadata["rotor_radius"]))
    estimate = model.distance(mean_u[test])
    return {"obstacle": obstacle, "fitted": True, **model.summary(),
            "accuracy": float(accuracy(d[test], estimate, float(data.metadata["d_max"]))),
            "test_trials": np.unique(c["trial"][test]).tolist()}, estimate


def _write_accuracy_table(out: Path, data_hash: str) -> None:
    rows = []
    for path in sorted(out.glob("*.npz")):
        if path.stem == "power_model":
            continue
        saved = np.load(path)
        for k, (score, seed) in enumerate(zip(saved["accuracy"], saved["seeds"])):
            rows.append({"config": path.stem, "network": k, "seed": int(seed), "accuracy": float(score),
                         "data_sha256": data_hash})
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=["config", "network", "seed", "accuracy", "data_sha256"])
    writer.writeheader()
    writer.writerows(rows)
    write_bytes(out / "accuracy.csv", text.getvalue().encode())


def read_scores(run: str | Path) -> dict[str, np.ndarray]:
    run = Path(run)
    table = run / "accuracy.csv"
    if not table.is_file():
        raise FileNotFoundError(f"{table} does not exist: train the run first ('ipe-gym train ... --out {run}')")
    scores: dict[str, list[float]] = {}
    with table.open() as stream:
        for row in csv.DictReader(stream):
            scores.setdefault(row["config"], []).append(float(row["accuracy"]))
    return {name: np.array(values) for name, values in scores.items()}
