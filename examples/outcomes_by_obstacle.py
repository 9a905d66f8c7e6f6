"""Success per primary obstacle, for every policy of one or more procedural benchmark runs: the
README's "What the residual trades".

    ipe-gym benchmark --task procedural --policies pf-oracle,pf-temporal --models runs/models40 --out runs/bench
    python examples/outcomes_by_obstacle.py runs/bench/procedural [more task folders ...]

A procedural layout's primary obstacle is the motif its straight start-goal line was drawn to
cross (a ramp, a wall, a corner, a ceiling plate or a small ceiling feature; ``Layout.primary``).
The benchmark's ``episodes.csv`` keeps each episode's seed and layout id, and its ``summary.json``
the split and the difficulty; this script draws each seed's layout again from those and counts the
episodes per policy and primary obstacle. A layout is its split's draw of its id, so the id check
here confirms that the seed still gives the id flown (the env's seeding is unchanged); the split
and the difficulty are the summary's. Folders
are pooled by policy name, so two batches of seeds (e.g. ``--seed 1000`` and ``--seed 2000``) give
one row per policy over both; a policy named in several folders must not repeat a seed.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import defaultdict
from pathlib import Path

from ipe_gym.cli import run_script


def read_runs(folders: list[Path]) -> tuple[dict, dict[str, dict[int, bool]]]:
    """The layouts' choice shared by the folders, and per policy {seed: success}."""
    choice = None
    outcomes: dict[str, dict[int, bool]] = defaultdict(dict)
    layout_ids: dict[int, int] = {}
    for folder in folders:
        summary_path, episodes_path = folder / "summary.json", folder / "episodes.csv"
        for path in (summary_path, episodes_path):
            if not path.is_file():
                raise ValueError(f"{folder}: no {path.name}; give the task folder a benchmark wrote (<out>/procedural)")
        try:
            summary = json.loads(summary_path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(
                f"{summary_path} is not the JSON a benchmark writes ({exc}); rerun the benchmark"
            ) from None
        if not isinstance(summary, dict) or not isinstance(summary.get("layouts") or {}, dict):
            raise ValueError(f"{summary_path} is not a benchmark summary; rerun the benchmark")
        if not summary.get("layouts"):
            raise ValueError(f"{folder}: task {summary.get('task')!r} has a fixed layout, not procedural ones")
        these = {"task": summary.get("task"), **summary["layouts"]}
        if set(these) != {"task", "split", "difficulty"}:
            raise ValueError(f"{summary_path}: its layouts lack a task, split or difficulty; rerun the benchmark")
        if choice is not None and these != choice:
            raise ValueError(f"{folder}: layouts {these} differ from the first folder's {choice}")
        choice = these
        with episodes_path.open(newline="") as handle:
            reader = csv.DictReader(handle)
            missing = {"policy", "seed", "success", "layout"} - set(reader.fieldnames or ())
            if missing:
                raise ValueError(f"{episodes_path}: no column {', '.join(sorted(missing))}; rerun the benchmark")
            for line, row in enumerate(reader, start=2):
                try:
                    seed, policy, layout = int(row["seed"]), row["policy"], int(row["layout"])
                except (TypeError, ValueError):
                    raise ValueError(f"{episodes_path}, line {line}: seed and layout must be whole numbers") from None
                if seed in outcomes[policy]:
                    raise ValueError(f"{folder}: policy {policy!r} flew seed {seed} in two folders")
                outcomes[policy][seed] = row["success"] == "True"
                layout_ids[seed] = layout
    assert choice is not None
    if not layout_ids:
        raise ValueError(f"{', '.join(map(str, folders))}: no episodes in episodes.csv; rerun the benchmark")
    return {**choice, "layout_ids": layout_ids}, dict(outcomes)


def primary_obstacles(task: str, split: str, difficulty: int | None, layout_ids: dict[int, int]) -> dict[int, str]:
    """Each seed's primary obstacle, from its layout drawn again; a different layout id is an error."""
    import gymnasium as gym

    import ipe_gym  # noqa: F401  (registers the envs)
    from ipe_gym.envs import TASK_IDS

    env = gym.make(TASK_IDS[task], layout_split=split, difficulty=difficulty)
    primary = {}
    try:
        for seed, flown in sorted(layout_ids.items()):
            env.reset(seed=seed)
            layout = env.unwrapped.layout
            if int(layout.layout_id) != flown:
                raise ValueError(
                    f"seed {seed}: the layout drawn again ({layout.layout_id}) is not the one flown ({flown}); "
                    "was the benchmark run with another version of ipe-gym?"
                )
            primary[seed] = layout.primary
    finally:
        env.close()
    return primary


def table(outcomes: dict[str, dict[int, bool]], primary: dict[int, str]) -> list[str]:
    """Markdown rows: per policy, successes / episodes under each primary obstacle, and overall."""
    kinds = sorted(set(primary.values()))
    counts = {kind: sum(1 for seed in primary if primary[seed] == kind) for kind in kinds}
    lines = [
        "| policy | " + " | ".join(f"{kind} ({counts[kind]})" for kind in kinds) + f" | all ({len(primary)}) |",
        "| --- |" + " ---: |" * (len(kinds) + 1),
    ]
    for policy, runs in outcomes.items():
        cells = []
        for kind in kinds:
            flown = [ok for seed, ok in runs.items() if primary[seed] == kind]
            cells.append(f"{sum(flown)} / {len(flown)}")
        cells.append(f"{sum(runs.values())} / {len(runs)}")
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="benchmark task folders (<out>/procedural)")
    args = parser.parse_args(argv)
    choice, outcomes = read_runs(args.folders)
    primary = primary_obstacles(choice["task"], choice["split"], choice["difficulty"], choice["layout_ids"])
    print(f"{choice['task']}, {choice['split']} split, {len(primary)} layouts")
    print("\n".join(table(outcomes, primary)))


if __name__ == "__main__":
    run_script(main)
