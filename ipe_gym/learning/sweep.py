"""Train and compare input configurations on one dataset (``ipe-gym train`` / ``ipe-gym evaluate``).

A run folder holds, per configuration, the trained ensemble (``<config>.pt``), its test predictions
(``<config>.npz``) and its per-network accuracies and mean absolute errors, collected in
``accuracy.csv`` (config, network, seed, accuracy, mae_m, data hash), plus the power-model baseline
(``power_model.json``), the constant predictor (``constant.json``: the training split's median
distance, scored on the test split) and the run's settings (``run.json``). Every accuracy of a run
is eq. (11) on one scale, the run's ``d_max``: the far end of the training range
(:func:`ipe_gym.learning.accuracy.accuracy_scale`; ``d_max_source`` says which rule gave it, and
``ray_cap`` keeps the env's cap). A configuration whose files exist is not trained again, so an
interrupted sweep resumes where it stopped. Every file is written atomically. A run is its settings plus the
hashes of its dataset and baseline: a resume naming them by other paths is the same run, and one
with other settings is refused with the settings that differ. A damaged file is named, not a traceback.

A configuration named ``NAME@W`` is the registry's NAME with pseudo-entropy window W: the window
sweep of the paper's Fig. 4(c) is ``sim_a_H@2, sim_a_H@10, ..., sim_a_H@280``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ipe_gym.atomic import write_bytes
from ipe_gym.backends import current_backend, default_workers, resolved, run_units, shared
from ipe_gym.data.collection import Dataset, read_dataset
from ipe_gym.data.inputs import check_configuration, configuration, load_inputs, load_registry
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.learning.accuracy import AccuracyScale, accuracy, accuracy_scale, constant_predictor, mean_absolute_error
from ipe_gym.learning.ensemble import TrainSettings, train_ensemble
from ipe_gym.learning.power_model import PowerModel
from ipe_gym.learning.split import split_by_trial
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.runs import CorruptFile, OtherSettings, file_sha256, first_line, output_lock, read_json, settings_differ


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


def train_sweep(
    data_path: str | Path,
    configurations: Sequence[str],
    out: str | Path,
    networks: int = 200,
    obstacle: str | None = None,
    baseline: str | Path | None = None,
    window: int = 40,
    lowpass_hz: float | None = 2.0,
    seed: int = 0,
    settings: TrainSettings = TrainSettings(),
    progress: bool = True,
) -> Path:
    """Train ``networks`` networks per configuration on a 70/30 split by trial; resumable.

    A run is identified by its settings and the hashes of its data and baseline, not by how their
    paths are spelled: the same run named by a relative and an absolute path resumes."""
    data_path, out = Path(data_path), Path(out)
    if isinstance(networks, bool) or not isinstance(networks, int) or networks < 1:
        raise ValueError(f"networks must be a whole number >= 1, got {networks!r}")
    if settings.epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {settings.epochs!r}: with no epoch the networks stay untrained")
    if not configurations:
        raise ValueError("name at least one input configuration")
    if obstacle is not None and obstacle not in SURFACES:
        raise ValueError(f"obstacle must be one of {', '.join(SURFACES)}, got {obstacle!r}")
    registry = load_registry()
    for name in configurations:  # a mistake in the last name must not wait for the first ones to train
        base, name_window = parse_configuration(name, window)
        if configuration(base, registry).needs_baseline() and baseline is None:
            raise ValueError(f"configuration {name!r} needs a baseline (--baseline; make one with 'ipe-gym baseline')")
        if name_window < 1:
            raise ValueError(f"configuration {name!r}: the window must be >= 1")
    data = read_dataset(data_path)
    surface = data.metadata.get("surface")
    obstacle = obstacle or (surface if surface in SURFACES else None)
    if obstacle is None:
        raise ValueError("say which obstacle's distance to estimate (obstacle=ground, ceiling or wall)")
    check_dataset(data, data_path, obstacle)
    # a term or baseline mistake fails here, before the run folder is written: a run that failed
    # part-way would keep its settings, and refuse the corrected run in the same folder
    loaded = GaussianBaseline.load(baseline) if baseline else None
    for name in configurations:
        try:
            check_configuration(
                configuration(parse_configuration(name, window)[0], registry),
                registry,
                obstacle,
                loaded,
                data.metadata.get("vehicle"),
            )
        except ValueError as error:
            raise ValueError(f"configuration {name!r}: {error}") from None
    data_hash = file_sha256(data_path)
    train, _ = split_by_trial(data.columns["trial"], 0.7, seed)
    scale = accuracy_scale(data.metadata, obstacle, data.columns[f"d_{obstacle}"][train])
    run = {
        "data": str(data_path.resolve()),
        "data_sha256": data_hash,
        "obstacle": obstacle,
        "networks": networks,
        "baseline": str(Path(baseline).resolve()) if baseline else None,
        "baseline_sha256": file_sha256(baseline) if baseline else None,
        "window": window,
        "lowpass_hz": lowpass_hz,
        "seed": seed,
        "settings": asdict(settings),
        "d_max": scale.d_max,
        "d_max_source": scale.source,
        "ray_cap": data.metadata["d_max"],
        "rotor_radius": data.metadata["rotor_radius"],
    }
    run = json.loads(json.dumps(run))  # as stored (tuples become lists), so a resume compares like with like
    with output_lock(out):
        out.mkdir(parents=True, exist_ok=True)
        _check_identity(out / "run.json", run)
        write_bytes(out / "run.json", json.dumps(run, indent=2).encode())
        _train(data, configurations, out, run, registry, progress)
    return out


# paths are where the inputs were found; their hashes say what they are
PATH_KEYS = ("data", "baseline")


def _check_identity(run_file: Path, run: dict[str, Any]) -> None:
    if not run_file.exists():
        return
    previous = read_json(run_file, "run settings")
    if not isinstance(previous, dict):
        raise CorruptFile(f"run settings {run_file} are corrupt (not a JSON object); delete it to start that run again")
    differs = settings_differ(previous, {k: v for k, v in run.items() if k not in PATH_KEYS})
    if differs:
        raise OtherSettings(f"{run_file.parent} holds a run with other settings or data ({differs}); use another --out")


def check_dataset(data: Dataset, path: Path, obstacle: str) -> None:
    """Fail before any training on a dataset that lacks a column or metadata the run reads."""
    needed = {"trial", f"d_{obstacle}"} | {n for names in CHANNELS.values() for n in names}
    missing = sorted(needed - set(data.columns))
    if missing:
        raise ValueError(f"dataset {path} lacks column(s) {', '.join(missing)} (write datasets with 'ipe-gym collect')")
    missing = sorted({"d_max", "rotor_radius"} - set(data.metadata))
    if missing:
        raise ValueError(f"dataset {path} lacks metadata {', '.join(missing)} (write datasets with 'ipe-gym collect')")
    if len(data) == 0:
        raise ValueError(f"dataset {path} is empty")
    if len(np.unique(data.columns["trial"])) < 2:
        raise ValueError(f"dataset {path} holds one trial: the train/test split by trial needs at least 2")
    cap = float(data.metadata["d_max"])
    if np.all(data.columns[f"d_{obstacle}"] >= cap - 1e-9):  # nothing to learn, and eq. (11) would read 100 %
        flown = data.metadata.get("surface")
        raise ValueError(
            f"dataset {path} never comes within the ray cap d_max = {cap:g} m of the {obstacle}: every "
            f"d_{obstacle} is the cap"
            + (f" (its flights follow the {flown}: --obstacle {flown}?)" if flown and flown != obstacle else "")
        )


def _train(
    data: Dataset,
    configurations: Sequence[str],
    out: Path,
    run: dict[str, Any],
    registry: dict[str, Any],
    progress: bool,
) -> None:
    obstacle, seed, data_hash, d_max = run["obstacle"], run["seed"], run["data_sha256"], run["d_max"]
    groups = data.columns["trial"]
    train, test = split_by_trial(groups, 0.7, seed)
    distance = data.columns[f"d_{obstacle}"].astype(float)
    constant = {**constant_predictor(distance[train], distance[test], d_max), "d_max": d_max}
    write_bytes(out / "constant.json", json.dumps(constant).encode())
    if not (out / "power_model.json").exists():
        summary, estimate = _power_model(data, obstacle, train, test, d_max)
        if estimate is not None:
            buffer = io.BytesIO()
            np.savez(buffer, estimate=estimate, trial=groups[test])
            write_bytes(out / "power_model.npz", buffer.getvalue())
        write_bytes(out / "power_model.json", json.dumps(summary).encode())
    pending = []
    for name in configurations:
        if (out / f"{name}.npz").exists() and (out / f"{name}.pt").exists():
            # a damaged file is named now, not after the other configurations trained
            load_npz(out / f"{name}.npz")
            check_checkpoint(out / f"{name}.pt")
            continue  # finished before: resume
        pending.append(name)
    # each configuration is one unit: here, one after another (torch already uses every core), or
    # side by side on a Ray cluster's workers; either way this process writes its files
    remote = current_backend().kind != "local"
    shared_data = shared(data)
    jobs = [(shared_data, name, run, registry, progress and not remote) for name in pending]
    bar = tqdm(total=len(pending), desc="configurations", unit="config", disable=not (progress and remote))

    def save(index: int, files: tuple[bytes, bytes]) -> None:
        write_bytes(out / f"{pending[index]}.pt", files[0])
        write_bytes(out / f"{pending[index]}.npz", files[1])
        bar.update()

    try:
        run_units(_train_configuration, jobs, min(default_workers(), len(pending)) if remote else 1, save)
    finally:
        bar.close()
    _write_accuracy_table(out, data_hash)


def _train_configuration(job: tuple) -> tuple[bytes, bytes]:
    """One configuration's ensemble, trained and scored: the bytes of its ``.pt`` and ``.npz`` files."""
    data, name, run, registry, progress = job
    data = resolved(data)
    obstacle, baseline, window, lowpass_hz, seed = (
        run[k] for k in ("obstacle", "baseline", "window", "lowpass_hz", "seed")
    )
    settings = TrainSettings(**{**run["settings"], "hidden": tuple(run["settings"]["hidden"])})
    groups = data.columns["trial"]
    train, test = split_by_trial(groups, 0.7, seed)
    base, name_window = parse_configuration(name, window)
    arrays = load_inputs(
        data, base, obstacle, baseline=baseline, window=name_window, lowpass_hz=lowpass_hz, registry=registry
    )
    seeds = member_seeds(seed, name, run["networks"])
    # load_inputs orders rows by trial; the masks follow the same order
    order_train, order_test = (
        np.isin(arrays.groups, np.unique(groups[train])),
        np.isin(arrays.groups, np.unique(groups[test])),
    )
    ensemble = train_ensemble(arrays.X[order_train], arrays.y[order_train], seeds, settings, progress=progress)
    prediction = ensemble.predict(arrays.X[order_test])
    scores = accuracy(arrays.y[order_test], prediction, run["d_max"])
    errors = mean_absolute_error(arrays.y[order_test], prediction)
    checkpoint = ensemble.checkpoint_bytes(
        configuration=name, features=list(arrays.feature_names), obstacle=obstacle, lowpass_hz=lowpass_hz
    )
    buffer = io.BytesIO()
    np.savez(
        buffer,
        accuracy=scores,
        mae=errors,
        seeds=np.array(seeds),
        median_prediction=np.median(prediction, axis=0),
        spread=np.percentile(prediction, 75, axis=0) - np.percentile(prediction, 25, axis=0),
        truth=arrays.y[order_test],
        trial=arrays.groups[order_test],
    )
    return checkpoint, buffer.getvalue()


def _power_model(
    data: Dataset, obstacle: str, train: np.ndarray, test: np.ndarray, d_max: float
) -> tuple[dict[str, Any], np.ndarray | None]:
    """Gao et al.'s power model on the same split (ground and ceiling; the paper compares no wall
    model), scored on the run's ``d_max``: its summary and its estimates on the test rows."""
    if obstacle == "wall":
        return {"obstacle": obstacle, "fitted": False, "reason": "the paper compares no model for the wall"}, None
    c = data.columns
    mean_u = np.mean([c[f"motor_{k}"] for k in range(1, 5)], axis=0).astype(float)
    d = c[f"d_{obstacle}"].astype(float)
    model = PowerModel.fit(d[train], mean_u[train], float(data.metadata["rotor_radius"]))
    estimate = model.distance(mean_u[test])
    return {
        "obstacle": obstacle,
        "fitted": True,
        **model.summary(),
        "accuracy": float(accuracy(d[test], estimate, d_max)),
        "mae_m": float(mean_absolute_error(d[test], estimate)),
        "test_trials": np.unique(c["trial"][test]).tolist(),
    }, estimate


def _write_accuracy_table(out: Path, data_hash: str) -> None:
    rows = []
    for path in sorted(out.glob("*.npz")):
        if path.stem == "power_model":
            continue
        saved = load_npz(path)
        for k, (score, error, seed) in enumerate(zip(saved["accuracy"], saved["mae"], saved["seeds"], strict=True)):
            rows.append(
                {
                    "config": path.stem,
                    "network": k,
                    "seed": int(seed),
                    "accuracy": float(score),
                    "mae_m": float(error),
                    "data_sha256": data_hash,
                }
            )
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=["config", "network", "seed", "accuracy", "mae_m", "data_sha256"])
    writer.writeheader()
    writer.writerows(rows)
    write_bytes(out / "accuracy.csv", text.getvalue().encode())


def _read_table(run: Path) -> dict[str, dict[str, list[float]]]:
    """config -> {"accuracy": per-network accuracies, "mae_m": per-network MAE (m), empty in a table
    written before the column existed}."""
    table = run / "accuracy.csv"
    if run.is_file():  # e.g. the dataset given for the run
        raise NotADirectoryError(f"{run} is a file, not a run folder (one that 'ipe-gym train --out' wrote)")
    if not table.is_file():
        raise FileNotFoundError(f"{table} does not exist: train the run first ('ipe-gym train ... --out {run}')")
    columns: dict[str, dict[str, list[float]]] = {}
    try:
        with table.open() as stream:
            for row in csv.DictReader(stream):
                score = float(row["accuracy"])
                if not math.isfinite(score) or score > 1 or not row["config"]:  # eq. (11) is at most 1
                    raise ValueError(f"row {row}")
                config = columns.setdefault(row["config"], {"accuracy": [], "mae_m": []})
                config["accuracy"].append(score)
                if row.get("mae_m") is not None:
                    error = float(row["mae_m"])
                    if not math.isfinite(error) or error < 0:
                        raise ValueError(f"row {row}")
                    config["mae_m"].append(error)
    except (ValueError, KeyError, TypeError, UnicodeDecodeError, csv.Error) as exc:
        raise CorruptFile(
            f"accuracy table {table} is corrupt ({exc}); delete it and run 'ipe-gym train' "
            f"with the run's arguments to write it again"
        ) from None
    if not columns:
        raise CorruptFile(
            f"accuracy table {table} holds no scores; train the run first ('ipe-gym train ... --out {run}')"
        )
    return columns


def read_scores(run: str | Path) -> dict[str, np.ndarray]:
    """config -> per-network accuracies (fractions) of a run's ``accuracy.csv``."""
    return {name: np.array(values["accuracy"]) for name, values in _read_table(Path(run)).items()}


def read_errors(run: str | Path) -> dict[str, np.ndarray]:
    """config -> per-network mean absolute errors (m) of a run's ``accuracy.csv``. A table written
    before it had the ``mae_m`` column gives them by eq. (11) from its accuracies and the run's
    d_max: MAE = (1 - accuracy) d_max."""
    run = Path(run)
    columns = _read_table(run)
    if all(len(values["mae_m"]) == len(values["accuracy"]) for values in columns.values()):
        return {name: np.array(values["mae_m"]) for name, values in columns.items()}
    d_max = run_scale(run).d_max
    return {name: (1.0 - np.array(values["accuracy"])) * d_max for name, values in columns.items()}


def read_settings(run: str | Path) -> dict[str, Any]:
    """A run's ``run.json``; FileNotFoundError if it is not there, :class:`~ipe_gym.runs.CorruptFile` if
    it is damaged."""
    run_file = Path(run) / "run.json"
    if not run_file.is_file():
        raise FileNotFoundError(f"{run_file} does not exist: train the run first ('ipe-gym train ... --out {run}')")
    settings = read_json(run_file, "run settings")
    if not isinstance(settings, dict) or not {"d_max", "rotor_radius"} <= set(settings):
        raise CorruptFile(
            f"run settings {run_file} are corrupt (no d_max and rotor_radius); delete the run to train it again"
        )
    return settings


def run_scale(run: str | Path) -> AccuracyScale:
    """The d_max every accuracy of a run is scored on. A run trained before ``d_max_source`` existed
    was scored on the env's ray cap, and says so."""
    settings = read_settings(run)
    source = settings.get(
        "d_max_source", "the env's ray cap (a run trained before d_max was the far end of the training range)"
    )
    return AccuracyScale(float(settings["d_max"]), float(settings["rotor_radius"]), source)


def read_constant(run: str | Path) -> dict[str, float] | None:
    """A run's constant predictor (``constant.json``); None for a run trained before it was stored."""
    path = Path(run) / "constant.json"
    if not path.exists():
        return None
    constant = read_json(path, "constant predictor")
    if not isinstance(constant, dict) or not {"prediction_m", "accuracy", "mae_m"} <= set(constant):
        raise CorruptFile(
            f"constant predictor {path} is corrupt; delete it and run 'ipe-gym train' with the run's "
            "arguments to write it again"
        )
    return constant


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a run's ``.npz``; :class:`~ipe_gym.runs.CorruptFile` naming it if it is truncated or damaged."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing; run 'ipe-gym train' into that folder again to compute it")
    try:
        with np.load(path, allow_pickle=False) as saved:
            return {key: saved[key] for key in saved.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise CorruptFile(f"{path} is corrupt ({first_line(exc)}); delete it to compute it again") from None


def check_checkpoint(path: str | Path) -> None:
    """:class:`~ipe_gym.runs.CorruptFile` naming ``path`` unless it is an intact checkpoint (``torch.save`` writes
    a zip: its CRCs catch truncation and damage without loading torch)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except (OSError, zipfile.BadZipFile) as exc:
        raise CorruptFile(
            f"checkpoint {path} is corrupt ({exc}); delete it to train that configuration again"
        ) from None
    if bad is not None:
        raise CorruptFile(f"checkpoint {path} is corrupt (member {bad}); delete it to train that configuration again")
