"""The validation tables of the physical preset (docs/reproduction/physical/report.md), computed from
three ``ipe-gym reproduce <obstacle> --size medium`` folders and the calibration of
``ipe-gym calibrate-realism``; each table puts the paper's numbers (assets/paper_results.yaml) beside ours.

    python examples/physical_validation.py --runs runs/physical --calibration runs/calibrate/ground
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ipe_gym.asset_files import asset_root
from ipe_gym.cli import run_script
from ipe_gym.config import load_yaml
from ipe_gym.learning.evaluation import TAU

OBSTACLES = ("ground", "ceiling", "wall")
INFORMATION = ("I4", "I5", "I6")


def load(runs: Path, obstacle: str) -> tuple[dict, dict]:
    folder = runs / obstacle
    return json.loads((folder / "run" / "report.json").read_text()), json.loads((folder / "results.json").read_text())


def tables(runs: Path, calibration: Path | None) -> list[str]:
    paper = load_yaml(asset_root() / "paper_results.yaml")
    out: list[str] = []
    if calibration is not None:
        out += ["## Calibration", "", *(calibration / "calibration.md").read_text().splitlines(), ""]
    out += [
        "## Raw motors (I1) and the best information-based input",
        "",
        "| obstacle | I1 ours % | I1 paper % | constant ours % | I1 MAE mm (R) | best I4-I6 ours | gain ours | "
        "best paper | gain paper |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for obstacle in OBSTACLES:
        report, _ = load(runs, obstacle)
        s, p = report["summary"], paper[obstacle]
        constant = 100 * report["constant"]["accuracy"]
        best = max(INFORMATION, key=lambda n: s[n]["median"])
        paper_best = p["best"]
        out.append(
            f"| {obstacle} | {s['I1']['median']:.2f} | {p['median']['I1']:.2f} | {constant:.2f} | "
            f"{s['I1']['mae_mm']:.1f} ({s['I1']['mae_R']:.2f}) | {best} {s[best]['median']:.2f} | "
            f"{s[best]['median'] - s['I1']['median']:+.2f} | {paper_best} {p['median'][paper_best]:.2f} | "
            f"{p['median'][paper_best] - p['median']['I1']:+.2f} |"
        )
    out += [
        "",
        "## IQR of the information-based inputs (I4-I6, mean) against I1's",
        "",
        "| obstacle | I1 IQR ours | I4-I6 IQR ours | change ours | change paper |",
        "| --- | --- | --- | --- | --- |",
    ]
    for obstacle in OBSTACLES:
        report, _ = load(runs, obstacle)
        s = report["summary"]
        info = float(np.mean([s[n]["iqr"] for n in INFORMATION]))
        out.append(
            f"| {obstacle} | {s['I1']['iqr']:.2f} | {info:.2f} | {info - s['I1']['iqr']:+.2f} | "
            f"{-paper[obstacle]['iqr_reduction_information']:+.2f} |"
        )
    out += [
        "",
        f"## ASO against Table III: cells where ours and the paper's agree on eps_min < {TAU}",
        "",
        "| obstacle | agree | ours < 0.2 | paper < 0.2 | both < 0.2 |",
        "| --- | --- | --- | --- | --- |",
    ]
    for obstacle in OBSTACLES:
        report, _ = load(runs, obstacle)
        ours = np.array(report["aso"], dtype=float)
        theirs = np.array(paper[obstacle]["aso"], dtype=float)
        mask = ~np.eye(len(ours), dtype=bool)
        a, b = ours[mask] < TAU, theirs[mask] < TAU
        out.append(
            f"| {obstacle} | {int((a == b).sum())} of {mask.sum()} | {int(a.sum())} | {int(b.sum())} | "
            f"{int((a & b).sum())} |"
        )
    out += [
        "",
        "## Power model against the DNN (section VI-C)",
        "",
        "| obstacle | best DNN ours % | power model ours % | DNN paper % | power model paper % |",
        "| --- | --- | --- | --- | --- |",
    ]
    for obstacle in ("ground", "ceiling"):
        report, _ = load(runs, obstacle)
        s, p = report["summary"], paper[obstacle]
        best = p["best"]
        power = 100 * report["power_model"]["accuracy"] if report["power_model"].get("fitted") else float("nan")
        out.append(
            f"| {obstacle} | {best} {s[best]['median']:.2f} | {power:.2f} | {p['power_model_dnn_trials']:.2f} | "
            f"{p['power_model_trials']:.2f} |"
        )
    out += [
        "",
        "## Generalization flights (section VI-D, Fig. 7): median accuracy per zone, and the drop",
        "",
        "The drop is each configuration's sinusoid test median minus the median of its zone medians, "
        "averaged over the configurations flown on the routes.",
        "",
        "| obstacle | configurations | drop ours (points) | drop paper (points) | zones where I1 >= mean of I4-I6 |",
        "| --- | --- | --- | --- | --- |",
    ]
    for obstacle in OBSTACLES:
        report, results = load(runs, obstacle)
        per = results["zones"]["accuracy"]  # config -> zone -> median accuracy, %
        names = [n for n in per if n in report["summary"]]
        drops = [report["summary"][n]["median"] - float(np.median(list(per[n].values()))) for n in names]
        info = [n for n in names if n in INFORMATION]
        zone_ids = sorted(per[names[0]], key=int)
        better = [z for z in zone_ids if per["I1"][z] >= np.mean([per[n][z] for n in info])] if info else []
        out.append(
            f"| {obstacle} | {', '.join(names)} | {np.mean(drops):.2f} | {paper[obstacle]['generalization_drop']:.2f} "
            f"| {', '.join(str(z) for z in better) or 'none'} |"
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True, help="a folder of 'ipe-gym reproduce' runs")
    parser.add_argument("--calibration", type=Path, default=None, help="an 'ipe-gym calibrate-realism' folder")
    args = parser.parse_args()
    for folder in (args.runs, args.calibration):
        if folder is not None and not folder.is_dir():
            raise FileNotFoundError(f"{folder} is not a folder")
    print("\n".join(tables(args.runs, args.calibration)))


if __name__ == "__main__":
    run_script(main)
