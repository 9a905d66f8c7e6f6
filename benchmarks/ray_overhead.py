"""What the Ray backend costs against the local one, on this machine, in one run.

    python benchmarks/ray_overhead.py            # a 20-trial collect and reproduce ground --quick
    python benchmarks/ray_overhead.py --repeats 3

Each workload runs with ``--backend local`` and ``--backend ray`` (a local Ray instance of the same
CPU count, started once and kept, as a cluster would be), alternately, each into a fresh folder; the
wall-clock medians and their ratio ray / local are printed, and the two outputs (written to the same
path, since runs record their inputs' resolved paths) are checked to be byte-identical, but for the
reproduction report's stated run time. Ray's start-up (``ray.init``) is timed on its own: a command that starts its own
Ray instance pays it once per run; one pointed at a running cluster (``--address``) does not.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

# the reproduction report states its own run time; every other file must match byte for byte
TIMED_FILES = ("report.md", "results.json")


def _digest(folder: Path) -> str:
    """One hash of every file under ``folder`` (paths and bytes) but the timed reports."""
    sha = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and p.name not in TIMED_FILES):
        sha.update(str(path.relative_to(folder)).encode())
        sha.update(path.read_bytes())
    return sha.hexdigest()


def _collect(out: Path, workers: int) -> None:
    from ipe_gym.data import collect

    collect(
        "IPECeiling-v0",
        out / "ceiling.parquet",
        trials=20,
        duration=30.0,
        seed=0,
        workers=workers,
        progress=False,
        trajectory_params={"period": 30.0},
    )


def _reproduce(out: Path, workers: int) -> None:
    from ipe_gym.reproduce import reproduce

    reproduce("ground", out / "ground", quick=True, seed=0, workers=workers, progress=False)


WORKLOADS = {"collect 20 trials x 30 s": _collect, "reproduce ground --quick": _reproduce}


def main() -> None:
    from ipe_gym.cli.arguments import COUNT

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=COUNT, default=1, help="runs per backend and workload (default: 1)")
    args = parser.parse_args()
    import ray

    from ipe_gym.backends import use_backend

    workers = os.cpu_count() or 1
    start = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
    print(f"ray.init of a local instance ({workers} CPUs): {time.perf_counter() - start:.1f} s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, workload in WORKLOADS.items():
            times: dict[str, list[float]] = {"local": [], "ray": []}
            digests: dict[str, set[str]] = {"local": set(), "ray": set()}
            for repeat in range(args.repeats):
                for backend in ("local", "ray"):
                    out = Path(tmp) / "run"
                    with use_backend(backend):
                        start = time.perf_counter()
                        workload(out, workers)
                        times[backend].append(time.perf_counter() - start)
                    digests[backend].add(_digest(out))
                    shutil.rmtree(out)
            local, remote = statistics.median(times["local"]), statistics.median(times["ray"])
            same = digests["local"] == digests["ray"] and len(digests["local"]) == 1
            rows.append((name, local, remote, same))
            print(
                f"{name}: local {local:.1f} s, ray {remote:.1f} s, ray/local {remote / local:.2f}, "
                f"byte-identical: {'yes' if same else 'NO'}",
                flush=True,
            )
    ray.shutdown()
    if not all(row[3] for row in rows):
        sys.exit("the two backends wrote different files")


if __name__ == "__main__":
    from ipe_gym.cli import run_script

    run_script(main)
