"""Calibrate a free parameter of a realism preset to the paper's raw-motor accuracy
(``ipe-gym calibrate-realism``).

The physical preset pins what the paper and the literature state (the pack, the motors' spread, ...)
and leaves a few parameters free. For one ``reproduce`` study this flies its sinusoid (its env,
trajectory and seed) once per candidate value of one free parameter, trains the study's raw-motor
configuration (I1; ``sim_a`` for the sim study), and reports each candidate's median accuracy
(eq. (11), on the far end of the training range) beside the paper's. The chosen value is the
candidate whose median is nearest the paper's; within ``tolerance`` points counts as calibrated.
Nothing else is tuned: the validation (``ipe-gym reproduce``) then runs on the chosen values as
they are. For the sim study the parameter is the env's noise level (``noise_scale``: its wake and
sensors), and the same sweep says which level, if any, reproduces the paper's [a].
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.asset_files import asset_root
from ipe_gym.atomic import write_bytes
from ipe_gym.config import load_yaml
from ipe_gym.data.collection import collect
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.sweep import read_constant, read_errors, read_scores, run_scale, train_sweep
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.reproduce import STUDIES


@dataclass(frozen=True)
class CalibrationSize:
    trials: int = 20  # the paper's 20 trials of 5 minutes
    duration: float = 300.0  # s
    networks: int = 50
    epochs: int = 30


# the parameter each study calibrates by default: that surface's near-surface turbulence; the sim
# study's noise level
DEFAULT_PARAMETER = {**{surface: f"wake.{surface}.gain" for surface in SURFACES}, "sim-study": "noise_scale"}


def override(dotted: str, value: float) -> dict[str, Any]:
    """``"wake.ground.gain", 0.2`` -> ``{"wake": {"ground": {"gain": 0.2}}}``."""
    node: dict[str, Any] = {}
    parts = dotted.split(".")
    if not all(parts):
        raise ValueError(f"parameter must be a dotted config key such as wake.ground.gain, got {dotted!r}")
    inner = node
    for part in parts[:-1]:
        inner = inner.setdefault(part, {})
    inner[parts[-1]] = value
    return node


def calibrate(
    study_name: str,
    values: list[float],
    out: str | Path,
    parameter: str | None = None,
    size: CalibrationSize = CalibrationSize(),
    seed: int = 0,
    tolerance: float = 3.0,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the calibration (module docstring); writes ``calibration.json`` and ``calibration.md`` in ``out``."""
    if study_name not in STUDIES:
        raise ValueError(f"study must be one of {', '.join(STUDIES)}, got {study_name!r}")
    if not values:
        raise ValueError("give at least one candidate value")
    parameter = parameter or DEFAULT_PARAMETER[study_name]
    study = STUDIES[study_name]
    configuration = study.configs[0]  # the raw motor signals: I1, or the sim study's [a]
    target = float(load_yaml(asset_root() / "paper_results.yaml")[study_name]["median"][configuration])
    out = Path(out)
    rows = []
    for value in values:
        overrides = override(parameter, float(value))
        folder = out / f"{parameter}={value:g}"
        data = collect(
            study.env,
            folder / "data.parquet",
            trials=size.trials,
            duration=size.duration,
            seed=seed,
            workers=workers,
            config=overrides,
            trajectory_params=study.trajectory_params,
            progress=progress,
        )
        run = train_sweep(
            data,
            [configuration],
            folder / "run",
            networks=size.networks,
            seed=seed,
            settings=TrainSettings(epochs=size.epochs),
            progress=progress,
        )
        scores, errors, scale = read_scores(run)[configuration], read_errors(run)[configuration], run_scale(run)
        constant = read_constant(run) or {}
        rows.append(
            {
                "value": float(value),
                "median": 100 * float(np.median(scores)),
                "iqr": 100 * float(np.subtract(*np.percentile(scores, [75, 25]))),
                "mae_mm": 1000 * float(np.median(errors)),
                "constant": 100 * float(constant.get("accuracy", np.nan)),
                "d_max_m": scale.d_max,
            }
        )
    best = min(rows, key=lambda row: abs(row["median"] - target))
    result = {
        "study": study_name,
        "obstacle": study.obstacle,
        "configuration": configuration,
        "parameter": parameter,
        "paper": target,
        "tolerance": tolerance,
        "chosen": best["value"],
        "chosen_median": best["median"],
        "calibrated": abs(best["median"] - target) <= tolerance,
        "size": asdict(size),
        "seed": seed,
        "rows": rows,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_bytes(out / "calibration.json", json.dumps(result, indent=2).encode())
    write_bytes(out / "calibration.md", "\n".join(calibration_table(result)).encode() + b"\n")
    return result


def calibration_table(result: dict[str, Any]) -> list[str]:
    """The candidates of a calibration as a Markdown table, with the verdict."""
    size = result["size"]
    c = result["configuration"]
    lines = [
        f"Calibration of `{result['parameter']}` for the study `{result['study']}` ({result['obstacle']}): "
        f"{size['trials']} trials of {size['duration']:g} s, {size['networks']} networks of {c}, "
        f"{size['epochs']} epochs, seed {result['seed']}; d_max = {result['rows'][0]['d_max_m']:.3f} m.",
        "",
        f"| {result['parameter']} | {c} median % | IQR % | MAE mm | constant predictor % | paper {c} % |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in result["rows"]:
        mark = " (chosen)" if row["value"] == result["chosen"] else ""
        lines.append(
            f"| {row['value']:g}{mark} | {row['median']:.2f} | {row['iqr']:.2f} | {row['mae_mm']:.1f} | "
            f"{row['constant']:.2f} | {result['paper']:.2f} |"
        )
    verdict = "within" if result["calibrated"] else "NOT within"
    lines += [
        "",
        f"Chosen {result['chosen']:g}: {c} {result['chosen_median']:.2f} %, {verdict} "
        f"{result['tolerance']:g} points of the paper's {result['paper']:.2f} %.",
    ]
    return lines
