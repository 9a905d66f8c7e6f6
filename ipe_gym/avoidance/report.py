"""What a benchmark reports: the summary statistics, the tables, the files and the plots.

Rates get Wilson 95 % intervals and means Student-t ones; the memorisation score compares a
policy's path change with pf-oracle's (:mod:`ipe_gym.avoidance.benchmark` says how both are flown).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.episodes import EPISODE_ARRAYS, EpisodeResult, LayoutChoice, task_config
from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS
from ipe_gym.obstacles import outlines

PLOTTED_EPISODES = 5


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a rate."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and its 95 % Student-t interval (nan bounds below two values)."""
    finite = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if finite.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(finite.mean())
    if finite.size < 2:
        return (mean, math.nan, math.nan)
    half = float(stats.t.ppf(0.975, finite.size - 1) * finite.std(ddof=1) / math.sqrt(finite.size))
    return (mean, mean - half, mean + half)


def memorisation_score(change: float, oracle_change: float) -> float:
    """``1 - change / oracle_change`` clipped to [0, 1] (module docstring); nan without a reference."""
    if not (np.isfinite(change) and np.isfinite(oracle_change)) or oracle_change <= 0:
        return math.nan
    return float(np.clip(1.0 - change / oracle_change, 0.0, 1.0))


def summarize(results: Sequence[EpisodeResult], oracle_change: float = math.nan) -> dict[str, Any]:
    """A policy's summary over its episodes; ``oracle_change`` (m) is pf-oracle's mean path change."""
    n = len(results)
    successes = sum(r.success for r in results)
    collisions = sum(r.collision for r in results)
    won = [r for r in results if r.success]
    change = mean_interval([r.path_change for r in results])
    return {
        "episodes": n,
        "success_rate": successes / n,
        "success_ci": wilson(successes, n),
        "collision_rate": collisions / n,
        "collision_ci": wilson(collisions, n),
        "min_clearance": mean_interval([r.min_clearance for r in results]),
        "time_to_goal": mean_interval([r.time_to_goal for r in won]),
        "path_length": mean_interval([r.path_length for r in won]),
        "path_change": change,
        "oracle_path_change": oracle_change,
        "memorisation": memorisation_score(change[0], oracle_change),
    }


def _fmt_rate(rate: float, ci: tuple[float, float]) -> str:
    return f"{100 * rate:.0f} % [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


def _fmt_mean(m: tuple[float, float, float], scale: float = 1.0, digits: int = 2) -> str:
    if not np.isfinite(m[0]):
        return "-"
    if not np.isfinite(m[1]):
        return f"{scale * m[0]:.{digits}f}"
    return f"{scale * m[0]:.{digits}f} [{scale * m[1]:.{digits}f}, {scale * m[2]:.{digits}f}]"


HEADER = (
    "policy",
    "episodes",
    "success",
    "collision",
    "min clearance (mm)",
    "time to goal (s)",
    "path length (m)",
    "path change (mm)",
    "memorisation",
)


def table_rows(summaries: dict[str, dict[str, Any]]) -> list[tuple[str, ...]]:
    return [
        (
            name,
            str(s["episodes"]),
            _fmt_rate(s["success_rate"], s["success_ci"]),
            _fmt_rate(s["collision_rate"], s["collision_ci"]),
            _fmt_mean(s["min_clearance"], 1000, 0),
            _fmt_mean(s["time_to_goal"], 1, 1),
            _fmt_mean(s["path_length"], 1, 2),
            _fmt_mean(s["path_change"], 1000, 0),
            "-" if not np.isfinite(s["memorisation"]) else f"{s['memorisation']:.2f}",
        )
        for name, s in summaries.items()
    ]


def _task_label(task: str, layouts: LayoutChoice | None) -> str:
    return f"{task} ({TASK_IDS[task]}{'' if layouts is None else f', {layouts.label()}'})"


def format_table(
    task: str, summaries: dict[str, dict[str, Any]], layouts: LayoutChoice | None = None, realism: str | None = None
) -> str:
    rows = [HEADER] + table_rows(summaries)
    widths = [max(len(r[k]) for r in rows) for k in range(len(HEADER))]
    preset = "" if realism is None else f", realism preset {realism}"
    lines = [f"task {_task_label(task, layouts)}{preset}; 95 % intervals in brackets"]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)


def write_files(
    folder: Path,
    task: str,
    results: Sequence[EpisodeResult],
    summaries: dict,
    seed: int,
    layouts: LayoutChoice | None,
    realism: str,
) -> None:
    text = io.StringIO()
    fields = [k for k in asdict(results[0]) if k not in EPISODE_ARRAYS]
    writer = csv.DictWriter(text, fieldnames=fields)
    writer.writeheader()
    for r in results:
        writer.writerow({k: getattr(r, k) for k in fields})
    write_bytes(folder / "episodes.csv", text.getvalue().encode())
    text = io.StringIO()
    table = csv.writer(text)
    table.writerow(HEADER)
    table.writerows(table_rows(summaries))
    write_bytes(folder / "summary.csv", text.getvalue().encode())
    rows = [HEADER] + table_rows(summaries)
    md = [
        f"# Benchmark: {_task_label(task, layouts)}, seed {seed}, realism preset `{realism}`",
        "",
        "| " + " | ".join(HEADER) + " |",
        "|" + " --- |" * len(HEADER),
    ]
    md += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    md += [
        "",
        "95 % intervals in brackets (Wilson for rates, Student t for means); time to goal and path length "
        "over successful episodes; clearance is the smallest rotor-hub distance to any surface.",
        "Path change: mean distance from each point of an episode's path to its rerun's with the obstacles "
        "removed; memorisation = 1 - change / pf-oracle's change (0 responds as the oracle does, 1 flies the "
        "same path with nothing there: a memorised route, or no sensing at all).",
    ]
    write_bytes(folder / "summary.md", ("\n".join(md) + "\n").encode())
    write_bytes(
        folder / "summary.json",
        json.dumps(
            {
                "task": task,
                "env_id": TASK_IDS[task],
                "layouts": None if layouts is None else asdict(layouts),
                "seed": seed,
                "realism": realism,
                "policies": summaries,
            },
            indent=2,
        ).encode(),
    )


def draw_obstacles(top: Any, side: Any, config: dict, offsets: np.ndarray, yaws: np.ndarray | None = None) -> None:
    """Grey patches of the scene's obstacles, placed by ``offsets`` (n_movable, 3) m and ``yaws``
    (n_movable,) rad as the mocap bodies were, on a top (x-y) and a side (x-z) matplotlib axes; each
    type draws itself (:meth:`ipe_gym.obstacles.base.Obstacle.outline`)."""
    from matplotlib.patches import Polygon

    for _, poly_top, poly_side in outlines(config["scene"]["obstacles"], offsets, yaws):
        top.add_patch(Polygon(poly_top, closed=True, color="0.6", alpha=0.5))
        side.add_patch(Polygon(poly_side, closed=True, color="0.6", alpha=0.5))


def plot_trajectories(
    path: Path,
    task: str,
    results: Sequence[EpisodeResult],
    free: Sequence[EpisodeResult],
    layouts: LayoutChoice | None = None,
) -> None:
    """Top (x-y) and side (x-z) views per policy, like Fig. 8: blue with obstacles, red dashed the
    same episodes without. A fixed task overlays the first episodes; a procedural one draws episode
    0 alone, since every episode has its own layout."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = task_config(task, layouts)
    shown = 1 if task in LAYOUT_TASKS else PLOTTED_EPISODES
    policies = list(dict.fromkeys(r.policy for r in results))
    fig, axes = plt.subplots(
        2, len(policies), figsize=(max(7.0, 4.2 * len(policies)), 6.5), squeeze=False, constrained_layout=True
    )
    low, high = config["scene"]["arena"]["low"], config["scene"]["arena"]["high"]
    for col, name in enumerate(policies):
        top, side = axes[0, col], axes[1, col]
        mine = [r for r in results if r.policy == name]
        reruns = {r.episode: r for r in free if r.policy == name}
        draw_obstacles(top, side, config, mine[0].obstacle_offsets, mine[0].obstacle_yaws)
        for k, r in enumerate(mine[:shown]):
            style = dict(color="tab:blue", lw=1.2 if k == 0 else 0.6, alpha=1.0 if k == 0 else 0.5)
            top.plot(r.trajectory[:, 0], r.trajectory[:, 1], **style)
            side.plot(r.trajectory[:, 0], r.trajectory[:, 2], **style)
            end = "x" if r.collision else ("o" if r.success else "s")
            top.plot(*r.trajectory[-1, :2], end, color="tab:blue", ms=5)
            rerun = reruns.get(r.episode)
            if rerun is not None:
                dashed = dict(color="tab:red", lw=1.0 if k == 0 else 0.6, ls="--", alpha=1.0 if k == 0 else 0.5)
                top.plot(rerun.trajectory[:, 0], rerun.trajectory[:, 1], **dashed)
                side.plot(rerun.trajectory[:, 0], rerun.trajectory[:, 2], **dashed)
        goals = mine[0].goals
        top.plot(goals[:, 0], goals[:, 1], "*", color="tab:green", ms=10)
        side.plot(goals[:, 0], goals[:, 2], "*", color="tab:green", ms=10)
        summary = summarize(mine)
        top.set_title(
            f"{name}: success {100 * summary['success_rate']:.0f} %, collision {100 * summary['collision_rate']:.0f} %",
            fontsize=9,
        )
        top.set_xlim(low[0], high[0])
        top.set_ylim(low[1], high[1])
        top.set_aspect("equal")
        side.set_xlim(low[0], high[0])
        side.set_ylim(0, min(high[2], max(1.0, float(np.max([r.trajectory[:, 2].max() for r in mine])) + 0.3)))
        top.set_xlabel("x (m)")
        top.set_ylabel("y (m)")
        side.set_xlabel("x (m)")
        side.set_ylabel("z (m)")
    which = (
        "episode 0 (its layout)"
        if shown == 1
        else f"first {min(PLOTTED_EPISODES, len(results) // len(policies))} episodes"
    )
    fig.suptitle(
        f"{_task_label(task, layouts)}: blue with obstacles ({which}; x collision, o success),\n"
        "red dashed the same episodes without obstacles; goals green",
        fontsize=10,
    )
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buffer.getvalue())
