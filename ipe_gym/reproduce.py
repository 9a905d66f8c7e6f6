"""Reproduce the paper's studies in simulation (``ipe-gym reproduce``), each with a report that puts
our numbers beside the paper's (``assets/paper_results.yaml``).

- ``sim-study`` (section IV): IPECeilingSim-v0 (quad1250, eq. (1) in-ceiling effect), sinusoidal
  flights over d_c/R in [1.2, 6.3], the pseudo-entropy window sweep of Fig. 4(c) on [a, H~], the four
  averaged input configurations of Fig. 4(d), Table II.
- ``ground``, ``ceiling``, ``wall`` (section VI): the cf134 envs, I1..I6 (Fig. 6, Table III), the
  power model of section VI-C, and the generalization flights of section VI-D over the multi-obstacle
  scenes, accuracy per zone (Fig. 7).

Every accuracy is eq. (11) on the training run's d_max, the far end of the training sinusoid
(:func:`ipe_gym.learning.accuracy.accuracy_scale`), and every table carries each configuration's
mean absolute error in mm and in R and the accuracy of the constant predictor (the training
split's median distance), so a reader sees how much skill each input set has.

``size="quick"`` runs every step at a small size (minutes; the test suite runs it); ``"medium"`` flies the
paper's flights with a quarter of its networks (the physical preset's validation); the full size
is the paper's protocol: 20 trials of 5 minutes, 200 networks per configuration.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.asset_files import asset_root
from ipe_gym.config import load_yaml
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.inputs import load_inputs
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.learning.accuracy import AccuracyScale, accuracy, mean_absolute_error
from ipe_gym.learning.ensemble import Ensemble, TrainSettings
from ipe_gym.learning.evaluation import MAE_NOTE, evaluate_run
from ipe_gym.learning.sweep import (
    expand_windows,
    parse_configuration,
    read_constant,
    read_settings,
    run_scale,
    train_sweep,
)


@dataclass(frozen=True)
class Study:
    env: str
    obstacle: str
    configs: tuple[str, ...]
    trajectory_params: dict
    window_config: str | None = None  # swept over the size's windows (Fig. 4(c))
    zone_scene: str | None = None  # generalization flights (Fig. 7)
    zone_configs: tuple[str, ...] = ("I1", "I3", "I4", "I5", "I6")


@dataclass(frozen=True)
class Size:
    trials: int
    duration: float
    networks: int
    epochs: int
    baseline_trials: int
    baseline_duration: float
    windows: tuple[int, ...]
    zone_trials: int
    zone_duration: float


SIX = ("I1", "I2", "I3", "I4", "I5", "I6")
STUDIES = {
    "sim-study": Study(
        "IPECeilingSim-v0",
        "ceiling",
        ("sim_a", "sim_a_I", "sim_a_H", "sim_a_I_H"),
        {"near": 1.2, "far": 6.3, "period": 60.0},
        window_config="sim_a_H",
    ),
    "ground": Study(
        "IPEGround-v0", "ground", SIX, {"near": 1.3, "far": 8.0, "period": 60.0}, zone_scene="ground_multi"
    ),
    "ceiling": Study(
        "IPECeiling-v0", "ceiling", SIX, {"near": 1.3, "far": 8.0, "period": 60.0}, zone_scene="ceiling_multi"
    ),
    "wall": Study("IPEWall-v0", "wall", SIX, {"near": 2.0, "far": 8.0, "period": 60.0}, zone_scene="wall_multi"),
}
#: The sizes a study runs at (flights, networks, epochs, windows), by name.
SIZES = {
    "full": Size(20, 300.0, 200, 30, 4, 60.0, (2, 5, 10, 20, 40, 80, 160, 280), 10, 270.0),
    "quick": Size(4, 40.0, 6, 2, 2, 10.0, (2, 40), 1, 110.0),
    # the paper's flights at full size, a quarter of its networks: the physical preset's validation
    "medium": Size(20, 300.0, 50, 30, 4, 60.0, (2, 5, 10, 20, 40, 80, 160, 280), 10, 270.0),
}


def _zone_scores(
    run: Path, zone_data: Path, configs: Sequence[str], obstacle: str, baseline: GaussianBaseline, window: int
) -> dict[str, dict]:
    """Per zone of the generalization flights, on the training run's d_max: ``accuracy`` (config ->
    zone -> median over members of each member's accuracy, %), ``mae_mm`` (config -> zone -> median
    over members of each member's MAE, mm), ``constant`` and ``constant_mae_mm`` (zone -> the
    accuracy, %, and MAE, mm, of the run's constant predictor, the training split's median distance)."""
    data = read_dataset(zone_data)
    d_max, constant = run_scale(run).d_max, read_constant(run)
    if constant is None:
        raise ValueError(f"run {run} has no constant predictor (constant.json): train it again")
    zones = data.columns["zone"][np.argsort(data.columns["trial"], kind="stable")]
    zone_ids = [int(z) for z in np.unique(zones) if z > 0]
    out: dict[str, dict] = {"accuracy": {}, "mae_mm": {}}
    for name in configs:
        ensemble, meta = Ensemble.load(run / f"{name}.pt")
        base, w = parse_configuration(name, window)
        arrays = load_inputs(data, base, obstacle, baseline=baseline, window=w, lowpass_hz=meta.get("lowpass_hz"))
        prediction = ensemble.predict(arrays.X)
        in_zone = {z: zones == z for z in zone_ids}
        out["accuracy"][name] = {
            z: float(100 * np.median(accuracy(arrays.y[m], prediction[:, m], d_max))) for z, m in in_zone.items()
        }
        out["mae_mm"][name] = {
            z: float(1000 * np.median(mean_absolute_error(arrays.y[m], prediction[:, m]))) for z, m in in_zone.items()
        }
    truth = data.columns[f"d_{obstacle}"][np.argsort(data.columns["trial"], kind="stable")].astype(float)
    guess = {z: np.full((zones == z).sum(), constant["prediction_m"]) for z in zone_ids}
    out["constant"] = {z: float(100 * accuracy(truth[zones == z], guess[z], d_max)) for z in zone_ids}
    out["constant_mae_mm"] = {z: float(1000 * mean_absolute_error(truth[zones == z], guess[z])) for z in zone_ids}
    return out


def reproduce(
    study_name: str,
    out: str | Path,
    quick: bool = False,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    size: str | None = None,
) -> Path:
    """Run a study end to end; returns the path of its Markdown report. ``size`` is one of
    :data:`SIZES` (default: ``quick`` if ``quick`` else ``full``)."""
    if study_name not in STUDIES:
        raise ValueError(f"unknown study {study_name!r}; known: {', '.join(STUDIES)}")
    if quick and size not in (None, "quick"):
        raise ValueError(f"quick and size={size!r} contradict each other: give one of them")
    size_name = size or ("quick" if quick else "full")
    if size_name not in SIZES:
        raise ValueError(f"unknown size {size_name!r}; known: {', '.join(SIZES)}")
    quick = size_name == "quick"
    study, size = STUDIES[study_name], SIZES[size_name]
    paper = load_yaml(asset_root() / "paper_results.yaml")[study_name]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    baseline = make_baseline(
        study.env,
        out / "baseline.json",
        trials=size.baseline_trials,
        duration=size.baseline_duration,
        seed=seed,
        workers=workers,
        progress=progress,
    )
    data = collect(
        study.env,
        out / "data.parquet",
        trajectory="sinusoid",
        trials=size.trials,
        duration=size.duration,
        seed=seed,
        workers=workers,
        trajectory_params=study.trajectory_params,
        progress=progress,
    )
    configs = list(study.configs)
    if study.window_config:
        configs += expand_windows([study.window_config], size.windows)
    settings = TrainSettings(epochs=size.epochs)
    run = train_sweep(
        data,
        configs,
        out / "run",
        networks=size.networks,
        baseline=out / "baseline.json",
        seed=seed,
        settings=settings,
        progress=progress,
    )
    # the paper's tables compare the study's own configurations, so the Bonferroni count is theirs
    result = evaluate_run(run, seed=seed, compare=paper["configs"])
    zones = None
    if study.zone_scene:
        zone_data = collect(
            study.env,
            out / "zones.parquet",
            trajectory="route",
            scene=study.zone_scene,
            trials=size.zone_trials,
            duration=size.zone_duration,
            seed=seed + 1,
            workers=workers,
            progress=progress,
        )
        zones = _zone_scores(run, zone_data, study.zone_configs, study.obstacle, baseline, 40)
    elapsed = time.perf_counter() - start
    realism = read_dataset(data).metadata["config"].get("realism", "ideal")
    report = _write_report(
        out,
        study_name,
        study,
        size_name,
        paper,
        result,
        zones,
        elapsed,
        run_scale(run),
        float(read_settings(run)["ray_cap"]),
        realism,
    )
    return report


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.2f}"


def _write_report(
    out: Path,
    name: str,
    study: Study,
    size_name: str,
    paper: dict,
    result: dict,
    zones: dict | None,
    elapsed: float,
    scale: AccuracyScale,
    ray_cap: float,
    realism: str,
) -> Path:
    summary, names = result["summary"], result["configs"]
    size, quick = SIZES[size_name], size_name == "quick"
    lines = [
        f"# Reproduction: {name} ({size_name} size, realism preset `{realism}`)",
        "",
        f"Env `{study.env}`, estimating the {study.obstacle} distance. {size.trials} trials of "
        f"{size.duration:g} s, a 70/30 split by trial, {size.networks} networks per input configuration, "
        f"{size.epochs} epochs. Run time: {elapsed / 60:.1f} min on this machine.",
        "",
        "## Accuracy, eq. (11)",
        "",
        f"Eq. (11) on {scale.describe()}.",
        "",
        "| configuration | ours: median % | ours: IQR % | ours: MAE mm | ours: MAE R | paper: median % "
        "| paper: IQR % |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n in names:
        lines.append(
            f"| {n} | {summary[n]['median']:.2f} | {summary[n]['iqr']:.2f} | {summary[n]['mae_mm']:.1f} | "
            f"{summary[n]['mae_R']:.2f} | {_fmt(paper.get('median', {}).get(n))} | "
            f"{_fmt(paper.get('iqr', {}).get(n))} |"
        )
    for row in result["references"]:
        lines.append(
            f"| {row['label']} | {row['accuracy']:.2f} | - | {row['mae_mm']:.1f} | {row['mae_R']:.2f} | - | - |"
        )
    lines += ["", MAE_NOTE]
    constant = result.get("constant")
    if constant is not None:
        lines += [
            "",
            f"Constant: the training split's median distance, {constant['prediction_m']:.3f} m = "
            f"{constant['prediction_m'] / scale.rotor_radius:.1f} R, predicted for every test sample: the "
            "accuracy an estimator with no skill gets on this scale.",
        ]
    power = result.get("power_model") or {}
    if power.get("fitted"):
        lines += [
            "",
            f"Power model (Gao et al.) on the same test trials: {100 * power['accuracy']:.2f} % "
            f"(paper, as the average over its trials: {_fmt(paper.get('power_model_trials'))} %).",
        ]
    core, ours = result["compared"], result["aso"]
    if len(core) >= 2:
        position = {n: k for k, n in enumerate(paper["configs"])}
        lines += [
            "",
            "## ASO eps_min (row vs column; < 0.2: the row dominates), ours / paper",
            "",
            f"Bonferroni-corrected over the {len(core) * (len(core) - 1) // 2} pairs, alpha = 0.05.",
            "",
            "| | " + " | ".join(core) + " |",
            "|" + " --- |" * (len(core) + 1),
        ]
        for r, row in enumerate(core):
            cells = [
                "-" if r == c else f"{_fmt(ours[r][c])} / {_fmt(paper['aso'][position[row]][position[col]])}"
                for c, col in enumerate(core)
            ]
            lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines += ["", "![accuracy per configuration](run/boxplot.png)", "", "![distance traces](run/traces.png)"]
    if (out / "run" / "windows.png").exists():
        lines += ["", f"![window sweep](run/windows.png) (paper: best window {paper.get('best_window')})"]
    if zones:
        zone_ids = sorted({z for per in zones["accuracy"].values() for z in per})
        header = "| configuration | " + " | ".join(f"zone {z}" for z in zone_ids) + " |"
        rule = "|" + " --- |" * (len(zone_ids) + 1)
        lines += [
            "",
            "## Generalization flights, median accuracy % per zone (section VI-D, Fig. 7)",
            "",
            f"Eq. (11) on the training run's {scale.describe()}; constant: the training split's median distance.",
            "",
            header,
            rule,
        ]
        for n, per in zones["accuracy"].items():
            lines.append(f"| {n} | " + " | ".join(f"{per.get(z, float('nan')):.2f}" for z in zone_ids) + " |")
        lines.append("| constant | " + " | ".join(f"{zones['constant'][z]:.2f}" for z in zone_ids) + " |")
        lines += [
            "",
            f"Paper: the median accuracy falls by {paper.get('generalization_drop')} % on average on these flights.",
            "",
            "## Generalization flights, median MAE per zone, mm (R)",
            "",
            MAE_NOTE,
            "",
            header,
            rule,
        ]
        for n, per in {**zones["mae_mm"], "constant": zones["constant_mae_mm"]}.items():
            lines.append(
                f"| {n} | "
                + " | ".join(
                    f"{per.get(z, float('nan')):.1f} ({per.get(z, float('nan')) / 1000 / scale.rotor_radius:.2f})"
                    for z in zone_ids
                )
                + " |"
            )
    earlier = ""
    if constant is not None:
        # the scale of the earlier reports, and what it made of an estimator with no skill
        earlier = (
            f"Earlier reports used the env's ray cap instead ({ray_cap:.3f} m = "
            f"{ray_cap / scale.rotor_radius:.1f} R here), on which the constant predictor above would score "
            f"{100 * (1 - constant['mae_m'] / ray_cap):.2f} %. "
        )
    lines += [
        "",
        "## Why ours differ",
        "",
        "The vehicle, its IPE and wake models are our calibration to the magnitudes the paper reports, not the "
        "paper's robot or simulator. The accuracy of eq. (11) is relative to d_max, which the paper defines as "
        "an upper bound on its DNNs' prediction range, read from its Fig. 2(e). We take the same bound from our "
        f"training flights: {scale.describe()}. {earlier}The paper states no number for its d_max, so absolute "
        "percentages compare only roughly; the MAE in mm and R and the constant predictor say how much skill "
        "each input set has. The comparison that carries over is the ordering of input configurations and "
        "their spread.",
    ]
    if quick:
        lines += [
            "",
            "This is the quick size: a handful of networks trained for a few epochs on little data; its "
            "numbers show that every step runs, not what the full protocol gives.",
        ]
    (out / "results.json").write_text(
        json.dumps(
            {
                "summary": summary,
                "references": result["references"],
                "constant": result.get("constant"),
                "d_max": result["d_max"],
                "zones": zones,
                "elapsed_s": elapsed,
            },
            indent=2,
        )
    )
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
