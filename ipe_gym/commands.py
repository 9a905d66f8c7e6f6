"""What each ``ipe-gym`` command does: one function per command, taking the parsed arguments.

:mod:`ipe_gym.cli` holds the command line's grammar (options, types, help) and calls these. Each
imports the library it needs when it runs, so ``ipe-gym --help`` stays quick.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from pathlib import Path

from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.runs import output_lock


def demo_command(args: argparse.Namespace) -> int:
    from ipe_gym.demo import run_demo

    paths = run_demo(Path(args.out), duration=args.duration, seed=args.seed)
    for name, path in paths.items():
        print(f"wrote {name}: {path}")
    return 0


def calibrate_command(args: argparse.Namespace) -> int:
    from ipe_gym.calibration import DEFAULT_RATIOS, calibrate, format_table

    ratios = numbers(args.ratios, float, "--ratios", distinct=True) if args.ratios else DEFAULT_RATIOS
    config = {"vehicle": args.vehicle} if args.vehicle else None
    for surface in SURFACES if args.surface == "all" else [args.surface]:
        print(format_table(calibrate(surface, ratios, config=config, seeds=args.seeds, average=args.average)))
        print()
    return 0


def render_command(args: argparse.Namespace) -> int:
    import ipe_gym
    from ipe_gym.demo import render_frame

    known_env(args.env, ipe_gym.ENV_IDS)

    camera = None if args.camera in ("free", "None") else args.camera  # the env's name for the free camera: None
    render_frame(args.env, Path(args.out), camera=camera, width=args.width, height=args.height)
    print(f"wrote {args.out}")
    return 0


def known_env(env_id: str, known: Iterable[str]) -> None:
    if env_id not in known:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(known)}")


def collect_command(args: argparse.Namespace) -> int:
    from ipe_gym.data.collection import collect
    from ipe_gym.data.minari_export import export_collection, minari_collection

    minari = minari_collection(
        args.format,
        args.env,
        f"guided:{args.pilot}" if args.pilot else args.trajectory,
        out=args.out,
        dataset_id=args.dataset_id,
        root=args.minari_root,
        overwrite=args.overwrite,
    )
    out_path = args.out or (minari and str(minari.parquet))
    if not out_path:
        raise ValueError("--out is required (the Parquet dataset to write), unless --format minari")
    # a finished dataset there is kept as it is (or refused, if of other settings)
    done = "kept" if Path(out_path).is_file() and not args.overwrite else "wrote"
    if args.pilot:
        from ipe_gym.avoidance.flights import collect_guided

        channels = names(args.channels) or None
        out = collect_guided(
            args.env,
            out_path,
            pilot=args.pilot,
            episodes=args.trials,
            seed=args.seed,
            split=args.split,
            channels=channels,
            overwrite=args.overwrite,
            models=args.models or None,
            agents=args.agents or None,
            **({} if args.dither is None else {"dither": args.dither}),
            trajectory_options={
                "--trajectory": args.trajectory != "sinusoid",
                "--params": bool(args.params),
                "--yaws": bool(args.yaws),
                "--scene": bool(args.scene),
                "--surface": bool(args.surface),
                "--config": bool(args.config),
                # the goal task's episodes are flown one after another, each to the env's time limit
                "--duration": args.duration != 300.0,
                "--workers": args.workers is not None,
                "--backend": getattr(args, "backend", "local") != "local",
                "--address": getattr(args, "address", None) is not None,
            },
        )
    else:
        if args.dither is not None:
            raise ValueError(
                "--dither applies with --pilot; a trajectory takes its dither in --params, e.g. '{\"dither\": 0.015}'"
            )
        if args.split is not None:
            raise ValueError("--split applies with --pilot (a goal task's layouts); a trajectory flies no layouts")
        if args.models or args.agents:
            raise ValueError(
                "--models and --agents apply with --pilot (what its policy loads); a trajectory loads none"
            )
        try:
            params = json.loads(args.params) if args.params else {}
        except ValueError as exc:
            raise ValueError(f"--params must be JSON, e.g. '{{\"near\": 1.2}}' ({exc})") from None
        if not isinstance(params, dict):
            raise ValueError(f"--params must be a JSON object of trajectory parameters, got {args.params!r}")
        config = args.config or None
        if args.channels:
            from ipe_gym.config import as_mapping

            config = as_mapping(config)  # the env's merge checks the names against the registry
            config.setdefault("observations", {})["channels"] = names(args.channels)
        out = collect(
            args.env,
            out_path,
            trajectory=args.trajectory,
            trials=args.trials,
            duration=args.duration,
            seed=args.seed,
            workers=args.workers,
            config=config,
            trajectory_params=params,
            surface=args.surface,
            scene=args.scene,
            overwrite=args.overwrite,
            yaws=numbers(args.yaws, float, "--yaws") if args.yaws else None,
        )
    if minari is None:
        print(f"{done} {out}")
        return 0
    folder = export_collection(minari, out, overwrite=args.overwrite)
    if not minari.staged:
        print(f"{done} {out}")
    print(f"wrote Minari dataset {minari.dataset_id}: {folder}")
    return 0


def export_minari_command(args: argparse.Namespace) -> int:
    from ipe_gym.data.minari_export import export_minari, minari_root

    folder = export_minari(
        args.data,
        args.dataset_id or None,
        root=args.root or None,
        overwrite=args.overwrite,
        author=args.author or None,
        author_email=args.author_email or None,
        code_permalink=args.code_permalink or None,
    )
    print(f"wrote Minari dataset {folder.relative_to(minari_root(args.root or None)).as_posix()}: {folder}")
    return 0


def import_crazyflie_command(args: argparse.Namespace) -> int:
    from ipe_gym.data.crazyflie import import_crazyflie, parse_renames

    rename = parse_renames(args.rename)
    offset = numbers(args.pose_offset, float, "--pose-offset")
    if len(offset) != 3:
        raise ValueError(f"--pose-offset must be 3 numbers x,y,z (m, body frame), got {args.pose_offset!r}")
    out = import_crazyflie(
        args.logs,
        args.scene,
        args.out,
        surface=args.surface,
        rate_hz=args.rate,
        rename=rename,
        max_gap=args.max_gap,
        pose_offset=offset,
        allow_truncated=args.allow_truncated,
        config=args.config or None,
        overwrite=args.overwrite,
    )
    print(f"wrote {out}")
    return 0


def baseline_command(args: argparse.Namespace) -> int:
    from ipe_gym.data.baseline_flights import baseline_of_dataset, make_baseline

    kept = Path(args.out).exists() and not args.overwrite  # then it is kept as it is, or refused
    if args.data:  # fit on a dataset's flights (e.g. imported real ones) instead of flying
        baseline = baseline_of_dataset(
            args.data,
            args.out,
            lowpass_hz=args.lowpass,
            flying_options={
                "--env": args.env != "IPECeiling-v0",
                "--trials": args.trials != 4,
                "--duration": args.duration != 60.0,
                "--seed": args.seed != 0,
                "--workers": args.workers is not None,
                "--backend": getattr(args, "backend", "local") != "local",
                "--address": getattr(args, "address", None) is not None,
            },
            overwrite=args.overwrite,
        )
    else:
        baseline = make_baseline(
            args.env,
            args.out,
            trials=args.trials,
            duration=args.duration,
            seed=args.seed,
            workers=args.workers,
            lowpass_hz=args.lowpass,
            overwrite=args.overwrite,
        )
    print(
        f"{'kept' if kept else 'wrote'} {args.out}: {len(baseline.channels)} channels of {baseline.vehicle}, "
        f"{baseline.provenance['samples']} samples" + (" (fitted on these flights before)" if kept else "")
    )
    return 0


def plot_command(args: argparse.Namespace) -> int:
    from ipe_gym.data.plots import plot_dataset

    out = args.out or str(Path(args.path).with_suffix(".png"))
    print(f"wrote {plot_dataset(args.path, out)}")
    return 0


def train_command(args: argparse.Namespace) -> int:
    from ipe_gym.learning.ensemble import ENGINES, TrainSettings
    from ipe_gym.learning.evaluation import run_accuracy
    from ipe_gym.learning.sweep import expand_windows, train_sweep

    if args.engine not in ENGINES:
        raise ValueError(f"--engine must be one of {', '.join(ENGINES)}, got {args.engine!r}")

    windows = numbers(args.windows, int, "--windows", distinct=True) if args.windows else []
    if any(w < 1 for w in windows):
        raise ValueError(f"--windows must be whole numbers >= 1, got {args.windows!r}")
    configs = expand_windows(names(args.configs, "--configs"), windows)
    settings = TrainSettings(epochs=args.epochs, batch_size=args.batch_size, engine=args.engine)
    out = train_sweep(
        args.data,
        configs,
        args.out,
        networks=args.networks,
        obstacle=args.obstacle,
        baseline=args.baseline or None,
        window=args.window,
        seed=args.seed,
        settings=settings,
    )
    print(f"trained {', '.join(configs)} into {out}")
    print("\n".join(run_accuracy(out).table()))
    return 0


def evaluate_command(args: argparse.Namespace) -> int:
    from ipe_gym.learning.evaluation import evaluate_run

    evaluate_run(args.run, correction=args.correction)
    print(f"wrote {Path(args.run) / 'boxplot.png'}, {Path(args.run) / 'traces.png'}, {Path(args.run) / 'report.json'}")
    return 0


def benchmark_command(args: argparse.Namespace) -> int:
    import warnings

    from ipe_gym.avoidance.benchmark import benchmark
    from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS

    tasks = list(TASK_IDS) if args.task == "all" else names(args.task, "--task")
    if not tasks:
        raise ValueError(f"--task names no task; give one of {', '.join(TASK_IDS)}, a comma list, or all")
    if (args.split is not None or args.difficulty is not None) and not any(task in LAYOUT_TASKS for task in tasks):
        raise ValueError(
            f"--split and --difficulty apply to the procedural tasks ({', '.join(LAYOUT_TASKS)}), none of which "
            f"is among --task {args.task}"
        )
    policies = names(args.policies, "--policies")
    if not policies:
        raise ValueError("--policies names no policy; give a comma list, e.g. none,pf-oracle")
    with warnings.catch_warnings():
        # a policy's warning (an agent flown on another task, pf-power without a wall model) as one line
        warnings.showwarning = lambda message, *_, **__: print(f"ipe-gym: warning: {message}", file=sys.stderr)

        def run(task: str, check_only: bool = False) -> None:
            benchmark(
                task,
                policies,
                args.episodes,
                args.out,
                seed=args.seed,
                workers=args.workers,
                models=args.models or None,
                agents=args.agents or None,
                video=args.video,
                config=args.config or None,
                overwrite=args.overwrite,
                check_only=check_only,
                **({"split": args.split, "difficulty": args.difficulty} if task in LAYOUT_TASKS else {}),
            )

        for task in tasks:  # every task's folder first: a refusal comes before any task flies
            run(task, check_only=True)
        for task in tasks:
            run(task)
            print(f"wrote {Path(args.out) / task}")
    return 0


def models_command(args: argparse.Namespace) -> int:
    from ipe_gym.avoidance.models import train_estimators
    from ipe_gym.learning.evaluation import run_accuracy

    with output_lock(args.out):  # the whole folder: a second run is refused before it flies anything
        runs, folder = train_estimators(
            args.out,
            [o.strip() for o in args.obstacles.split(",")],
            temporal=args.temporal,
            trials=args.trials,
            duration=args.duration,
            networks=args.networks,
            epochs=args.epochs,
            seed=args.seed,
            workers=args.workers,
            temporal_trials=args.temporal_trials,
            temporal_duration=args.temporal_duration,
            temporal_approaches=args.temporal_approaches,
            temporal_episodes=args.temporal_episodes,
            temporal_features=args.temporal_features,
            temporal_epochs=args.temporal_epochs,
            temporal_members=args.temporal_members,
            temporal_relative_motors=args.temporal_relative_motors,
            temporal_validation_by_dataset=args.temporal_validation_by_dataset,
            temporal_reference_s=args.temporal_reference,
            temporal_stiffness_s=args.temporal_stiffness,
            temporal_dither=args.temporal_dither,
            temporal_dithered_sinusoids=args.temporal_dithered_sinusoids,
            temporal_seed=args.temporal_seed,
        )
    for obstacle, run in runs.items():
        print(f"{obstacle}: {run}")
        print("\n".join(run_accuracy(run).table()))
    if folder is not None:
        print(f"temporal estimator: {folder}")
        print((folder / "report.md").read_text())
    return 0


def reproduce_command(args: argparse.Namespace) -> int:
    from ipe_gym.reproduce import reproduce

    report = reproduce(
        args.study, Path(args.out) / args.study, quick=args.quick, seed=args.seed, workers=args.workers, size=args.size
    )
    print(f"wrote {report}")
    return 0


def calibrate_realism_command(args: argparse.Namespace) -> int:
    from ipe_gym.realism_calibration import CalibrationSize, calibrate, calibration_table

    size = CalibrationSize(trials=args.trials, duration=args.duration, networks=args.networks, epochs=args.epochs)
    result = calibrate(
        args.study,
        numbers(args.values, float, "--values", distinct=True),
        Path(args.out) / args.study,
        parameter=args.parameter,
        size=size,
        seed=args.seed,
        workers=args.workers,
    )
    print("\n".join(calibration_table(result)))
    return 0


def names(text: str, option: str = "") -> list[str]:
    """A comma-separated option as its names, blanks dropped: "I1, I4," -> ["I1", "I4"]; with its
    ``option`` name, a name given twice is refused (it would be trained or flown twice)."""
    listed = [name.strip() for name in text.split(",") if name.strip()]
    twice = sorted({name for name in listed if listed.count(name) > 1})
    if option and twice:
        raise ValueError(f"{option} names {', '.join(twice)} twice, got {text!r}")
    return listed


def numbers(text: str, kind: type, option: str, distinct: bool = False) -> list:
    """A comma list of ``kind`` numbers; ``distinct``: a value given twice is refused (a doubled row)."""
    try:
        values = [kind(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} must be a comma list of {kind.__name__} numbers, got {text!r}") from None
    if distinct and len(set(values)) < len(values):
        raise ValueError(f"{option} gives a value twice, got {text!r}")
    return values
