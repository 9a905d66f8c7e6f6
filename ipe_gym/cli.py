"""The ``ipe-gym`` command: wires the library's pieces together, adds nothing of its own.

``ipe-gym --plugin FILE COMMAND ...`` runs each FILE before the command (:mod:`ipe_gym.plugins`), so
a component it registers, e.g. a policy, is there for the command, its choices and its help. What
the plugins register is removed again when :func:`main` returns.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.plugins import plugin_paths, plugins
from ipe_gym.runs import (
    CorruptFile,
    OutputBusy,
    Terminated,
    interruption_message,
    output_lock,
    termination_as_exception,
)

# headless machines render through EGL; this must be decided before MuJoCo is imported
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")


def _demo(args: argparse.Namespace) -> int:
    from ipe_gym.demo import run_demo

    paths = run_demo(Path(args.out), duration=args.duration, seed=args.seed)
    for name, path in paths.items():
        print(f"wrote {name}: {path}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from ipe_gym.calibration import DEFAULT_RATIOS, calibrate, format_table

    ratios = _numbers(args.ratios, float, "--ratios") if args.ratios else DEFAULT_RATIOS
    config = {"vehicle": args.vehicle} if args.vehicle else None
    for surface in SURFACES if args.surface == "all" else [args.surface]:
        print(format_table(calibrate(surface, ratios, config=config, seeds=args.seeds, average=args.average)))
        print()
    return 0


def _render(args: argparse.Namespace) -> int:
    import ipe_gym
    from ipe_gym.demo import render_frame

    _known_env(args.env, ipe_gym.ENV_IDS)

    render_frame(args.env, Path(args.out), camera=args.camera, width=args.width, height=args.height)
    print(f"wrote {args.out}")
    return 0


def _known_env(env_id: str, known) -> None:
    if env_id not in known:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(known)}")


def _collect(args: argparse.Namespace) -> int:
    from ipe_gym.data.collection import collect

    if args.pilot:
        from ipe_gym.avoidance.flights import collect_guided

        ignored = [flag for flag, given in (("--trajectory", args.trajectory != "sinusoid"), ("--params", args.params),
                                            ("--yaws", args.yaws), ("--scene", args.scene), ("--surface", args.surface),
                                            ("--config", args.config)) if given]
        if ignored:
            raise ValueError(f"{', '.join(ignored)} do not apply with --pilot: the pilot flies the goal task's episodes")

        channels = [n.strip() for n in args.channels.split(",") if n.strip()] or None
        out = collect_guided(args.env, args.out, pilot=args.pilot, episodes=args.trials, seed=args.seed,
                             split=args.split, channels=channels, overwrite=args.overwrite,
                             models=args.models or None)
        print(f"wrote {out}")
        return 0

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
        config.setdefault("observations", {})["channels"] = [n.strip() for n in args.channels.split(",") if n.strip()]
    out = collect(args.env, args.out, trajectory=args.trajectory, trials=args.trials, duration=args.duration,
                  seed=args.seed, workers=args.workers, config=config, trajectory_params=params, surface=args.surface,
                  scene=args.scene, overwrite=args.overwrite, yaws=_numbers(args.yaws, float, "--yaws") if args.yaws else None)
    print(f"wrote {out}")
    return 0


def _baseline(args: argparse.Namespace) -> int:
    from ipe_gym.data.baseline_flights import make_baseline

    baseline = make_baseline(args.env, args.out, trials=args.trials, duration=args.duration, seed=args.seed,
                             workers=args.workers, lowpass_hz=args.lowpass)
    print(f"wrote {args.out}: {len(baseline.channels)} channels of {baseline.vehicle}, "
          f"{baseline.provenance['samples']} samples")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from ipe_gym.data.plots import plot_dataset

    out = args.out or str(Path(args.path).with_suffix(".png"))
    print(f"wrote {plot_dataset(args.path, out)}")
    return 0


def _train(args: argparse.Namespace) -> int:
    from ipe_gym.learning.ensemble import TrainSettings
    from ipe_gym.learning.evaluation import run_accuracy
    from ipe_gym.learning.sweep import expand_windows, train_sweep

    windows = _numbers(args.windows, int, "--windows") if args.windows else []
    if any(w < 1 for w in windows):
        raise ValueError(f"--windows must be whole numbers >= 1, got {args.windows!r}")
    configs = expand_windows([c.strip() for c in args.configs.split(",") if c.strip()], windows)
    settings = TrainSettings(epochs=args.epochs)
    out = train_sweep(args.data, configs, args.out, networks=args.networks, obstacle=args.obstacle,
                      baseline=args.baseline or None, window=args.window, seed=args.seed, settings=settings)
    print(f"trained {', '.join(configs)} into {out}")
    print("\n".join(run_accuracy(out).table()))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from ipe_gym.learning.evaluation import evaluate_run

    evaluate_run(args.run, correction=args.correction)
    print(f"wrote {Path(args.run) / 'boxplot.png'}, {Path(args.run) / 'traces.png'}, {Path(args.run) / 'report.json'}")
    return 0


def _benchmark(args: argparse.Namespace) -> int:
    import warnings

    from ipe_gym.avoidance.benchmark import benchmark
    from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS

    tasks = list(TASK_IDS) if args.task == "all" else [t.strip() for t in args.task.split(",") if t.strip()]
    if (args.split is not None or args.difficulty is not None) and not any(task in LAYOUT_TASKS for task in tasks):
        raise ValueError(f"--split and --difficulty apply to the procedural tasks ({', '.join(LAYOUT_TASKS)}), none of which "
                         f"is among --task {args.task}")
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    with warnings.catch_warnings():
        # a policy's warning (an agent flown on another task, pf-power without a wall model) as one line
        warnings.showwarning = lambda message, *_, **__: print(f"ipe-gym: warning: {message}", file=sys.stderr)
        for task in tasks:
            benchmark(task, policies, args.episodes, args.out, seed=args.seed, workers=args.workers,
                      models=args.models or None, agents=args.agents or None, video=args.video,
                      config=args.config or None,
                      **({"split": args.split, "difficulty": args.difficulty} if task in LAYOUT_TASKS else {}))
            print(f"wrote {Path(args.out) / task}")
    return 0


def _models(args: argparse.Namespace) -> int:
    from ipe_gym.avoidance.models import train_estimators
    from ipe_gym.learning.evaluation import run_accuracy

    with output_lock(args.out):  # the whole folder: a second run is refused before it flies anything
        runs, folder = train_estimators(
            args.out, [o.strip() for o in args.obstacles.split(",")], temporal=args.temporal, trials=args.trials,
            duration=args.duration, networks=args.networks, epochs=args.epochs, seed=args.seed, workers=args.workers,
            temporal_trials=args.temporal_trials, temporal_duration=args.temporal_duration,
            temporal_episodes=args.temporal_episodes, temporal_epochs=args.temporal_epochs,
            temporal_members=args.temporal_members)
    for obstacle, run in runs.items():
        print(f"{obstacle}: {run}")
        print("\n".join(run_accuracy(run).table()))
    if folder is not None:
        print(f"temporal estimator: {folder}")
        print((folder / "report.md").read_text())
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from ipe_gym.reproduce import reproduce

    report = reproduce(args.study, Path(args.out) / args.study, quick=args.quick, seed=args.seed, workers=args.workers,
                       size=args.size)
    print(f"wrote {report}")
    return 0


def _calibrate_realism(args: argparse.Namespace) -> int:
    from ipe_gym.realism_calibration import CalibrationSize, calibrate, calibration_table

    size = CalibrationSize(trials=args.trials, duration=args.duration, networks=args.networks, epochs=args.epochs)
    result = calibrate(args.study, _numbers(args.values, float, "--values"), Path(args.out) / args.study,
                       parameter=args.parameter, size=size, seed=args.seed, workers=args.workers)
    print("\n".join(calibration_table(result)))
    return 0


def _numbers(text: str, kind: type, option: str) -> list:
    try:
        return [kind(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} must be a comma list of {kind.__name__} numbers, got {text!r}") from None


def _whole(minimum: int):
    """An argparse type: a whole number >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    parse.__name__ = "whole number"
    return parse


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


COUNT, WORKERS, SEED = _whole(1), _whole(1), _whole(0)


class _Parser(argparse.ArgumentParser):
    """Reports a bad argument as every other user mistake: one ``ipe-gym: error:`` line (after the usage)."""

    def error(self, message: str):
        self.print_usage(sys.stderr)
        command = self.prog.removeprefix("ipe-gym").strip()
        self.exit(2, f"ipe-gym: error: {command + ': ' if command else ''}{message}\n")


def _policies_help() -> tuple[str, str]:
    """The ``--policies`` help and the benchmark's list of policies, from the registry."""
    from ipe_gym.avoidance.policies import known_specs
    from ipe_gym.components import REGISTRY

    items = list(REGISTRY.items("policy"))
    option = f"comma list of {known_specs()}"
    width = max(len(name) for name, _ in items)
    listing = "\n".join(f"  {name.ljust(width)}  {cls.summary}" for name, cls in items)
    return option, f"policies (registered; ipe-gym --plugin FILE adds more):\n{listing}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ipe-gym", description="Quadrotors that feel ground, ceiling and wall.")
    parser.add_argument("--plugin", action="append", default=[], metavar="FILE",
                        help="a Python file to run before the command, e.g. one registering a policy (repeatable)")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the pipeline at a small size: feel the ceiling, train estimators, fly the course")
    demo.add_argument("--out", default="outputs/demo", help="output folder (default: outputs/demo)")
    demo.add_argument("--duration", type=_positive, default=60.0, help="simulated seconds of the ceiling flight (default: 60)")
    demo.add_argument("--seed", type=SEED, default=0)
    demo.set_defaults(func=_demo)
    cal = sub.add_parser("calibrate", help="print the hover command vs d/R table of the IPE calibration")
    cal.add_argument("--surface", choices=[*SURFACES, "all"], default="all")
    cal.add_argument("--ratios", default="", help="comma-separated d/R values (default: 1.2,1.5,2,3,4,6,8)")
    cal.add_argument("--vehicle", default="", help="vehicle name (default: the scene's, cf134)")
    cal.add_argument("--seeds", type=SEED, default=0,
                     help="0 (default): noiseless; N: with noise and nuisance effects, averaged over N seeds")
    cal.add_argument("--average", type=_positive, default=2.0, help="seconds of hover averaged per distance")
    cal.set_defaults(func=_calibrate)
    ren = sub.add_parser("render", help="render one frame of an env to PNG")
    ren.add_argument("--env", default="IPECourse-v0")
    ren.add_argument("--out", default="outputs/frame.png")
    ren.add_argument("--camera", default="overview")
    ren.add_argument("--width", type=COUNT, default=800)
    ren.add_argument("--height", type=COUNT, default=600)
    ren.set_defaults(func=_render)
    col = sub.add_parser("collect", help="fly trials and write a labelled Parquet dataset")
    col.add_argument("--env", default="IPECeiling-v0")
    col.add_argument("--trajectory", default="sinusoid", help="sinusoid, hover, waypoints, manoeuvre, free or route")
    col.add_argument("--params", default="", help='trajectory parameters as JSON, e.g. \'{"near": 1.2, "far": 6.3}\'')
    col.add_argument("--surface", default=None, help="surface the distances refer to (default: the env's)")
    col.add_argument("--scene", default=None, help="scene name or YAML replacing the env's (e.g. ceiling_multi)")
    col.add_argument("--trials", type=COUNT, default=20)
    col.add_argument("--duration", type=_positive, default=300.0, help="seconds per trial")
    col.add_argument("--seed", type=SEED, default=0)
    col.add_argument("--workers", type=WORKERS, default=None, help="processes (default: all cores)")
    col.add_argument("--config", default="", help="YAML file of config overrides")
    col.add_argument("--channels", default="",
                     help="sensing channels to record, comma-separated (default: the config's, the paper's five)")
    col.add_argument("--pilot", default="",
                     help="fly a goal-task env's episodes with this policy (e.g. pf-oracle) instead of a trajectory")
    col.add_argument("--split", default="train", help="with --pilot on IPEProcedural-v0: the layouts' split")
    col.add_argument("--models", default="", help="with --pilot: the models folder a pf-dnn or pf-temporal pilot needs")
    col.add_argument("--yaws", default="", help="start yaws in degrees, comma-separated; trial k takes the k-th, cyclically")
    col.add_argument("--out", required=True)
    col.add_argument("--overwrite", action="store_true",
                     help="replace an existing --out (or its unfinished trials) of a different collection")
    col.set_defaults(func=_collect)
    base = sub.add_parser("baseline", help="fit the obstacle-free Gaussian baseline of a vehicle")
    base.add_argument("--env", default="IPECeiling-v0", help="env whose vehicle and config to use")
    base.add_argument("--trials", type=COUNT, default=4)
    base.add_argument("--duration", type=_positive, default=60.0)
    base.add_argument("--seed", type=SEED, default=0)
    base.add_argument("--workers", type=WORKERS, default=None)
    base.add_argument("--lowpass", type=_positive, default=None, help="zero-phase low-pass cutoff (Hz) before fitting")
    base.add_argument("--out", required=True)
    base.set_defaults(func=_baseline)
    plot = sub.add_parser("plot", help="draw pictures of data")
    plot_sub = plot.add_subparsers(dest="what", required=True)
    pds = plot_sub.add_parser("dataset", help="motor command vs d/R with its spread (paper Fig. 2(d)-(f))")
    pds.add_argument("path")
    pds.add_argument("--out", default="", help="PNG path (default: beside the dataset)")
    pds.set_defaults(func=_plot)
    tr = sub.add_parser("train", help="train DNN ensembles for input configurations on a dataset")
    tr.add_argument("--data", required=True)
    tr.add_argument("--configs", default="I1,I4,I6", help="comma-separated input configurations")
    tr.add_argument("--networks", type=COUNT, default=200)
    tr.add_argument("--epochs", type=COUNT, default=30)
    tr.add_argument("--obstacle", default=None, choices=SURFACES, help="ground, ceiling or wall (default: the dataset's surface)")
    tr.add_argument("--baseline", default="", help="baseline JSON (for information and entropy inputs)")
    tr.add_argument("--window", type=COUNT, default=40, help="pseudo-entropy window w_h")
    tr.add_argument("--windows", default="", help="sweep the window: e.g. 2,10,20,40,80,160,280 (Fig. 4(c))")
    tr.add_argument("--seed", type=SEED, default=0)
    tr.add_argument("--out", required=True)
    tr.set_defaults(func=_train)
    ev = sub.add_parser("evaluate", help="accuracy table, ASO matrix, box plots and traces of a trained run")
    ev.add_argument("run")
    ev.add_argument("--correction", choices=("bonferroni", "deepsig"), default="bonferroni",
                    help="multiple-comparison correction of the ASO matrix: bonferroni (alpha/m, the paper's) or "
                         "deepsig (deepsig's level + (1 - level)/m, for comparison with results computed by deepsig); "
                         "default: bonferroni")
    ev.set_defaults(func=_evaluate)
    from ipe_gym.envs import TASK_IDS
    from ipe_gym.layouts import SPLITS

    policies_option, policies_listing = _policies_help()
    bench = sub.add_parser("benchmark", help="benchmark avoidance policies on the goal tasks (table, trajectories)",
                           epilog=policies_listing, formatter_class=argparse.RawDescriptionHelpFormatter)
    bench.add_argument("--task", default="course", help=f"{', '.join(TASK_IDS)}, a comma list, or all")
    bench.add_argument("--split", choices=SPLITS, default=None,
                       help="layouts of the procedural task: test (default, never seen in training) or train")
    bench.add_argument("--difficulty", type=int, default=None,
                       help="the procedural task's difficulty, a row of scene.layout.levels (default: the scene's, 1)")
    bench.add_argument("--policies", default="none,pf-oracle", help=policies_option)
    bench.add_argument("--episodes", type=COUNT, default=100)
    bench.add_argument("--models", default="", help="estimators: a folder with ground/, ceiling/, wall/ runs ('ipe-gym models')")
    bench.add_argument("--agents", default="", help="folder of trained agents <algo>_<task>/ (examples/train_ppo.py)")
    bench.add_argument("--seed", type=SEED, default=0, help="episode k is reset with seed + k")
    bench.add_argument("--workers", type=WORKERS, default=None, help="processes (default: all cores)")
    bench.add_argument("--video", action="store_true", help="also write episode.gif of the first policy's episode 0")
    bench.add_argument("--config", default="", help="YAML overriding assets/avoidance.yaml (r_o, s_o, beta_o, senses, ...)")
    bench.add_argument("--out", default="outputs/benchmark")
    bench.set_defaults(func=_benchmark)
    mod = sub.add_parser("models", help="fly training data; train the per-sample DNNs (pf-dnn) and the temporal estimator (pf-temporal)")
    mod.add_argument("--out", required=True)
    mod.add_argument("--obstacles", default=",".join(SURFACES))
    mod.add_argument("--trials", type=COUNT, default=20)
    mod.add_argument("--duration", type=_positive, default=300.0, help="seconds per training flight")
    mod.add_argument("--networks", type=COUNT, default=200)
    mod.add_argument("--epochs", type=COUNT, default=30)
    mod.add_argument("--seed", type=SEED, default=0)
    mod.add_argument("--workers", type=WORKERS, default=None)
    mod.add_argument("--no-temporal", dest="temporal", action="store_false",
                     help="train only the per-sample DNNs (by default the temporal estimator for pf-temporal is "
                          "trained too, when --obstacles names all three)")
    mod.add_argument("--temporal-trials", type=_whole(2), default=400, help="manoeuvre flights per surface")
    mod.add_argument("--temporal-duration", type=_positive, default=15.0, help="seconds per manoeuvre flight")
    mod.add_argument("--temporal-episodes", type=_whole(2), default=120,
                     help="pf-oracle episodes on the procedural train split")
    mod.add_argument("--temporal-epochs", type=COUNT, default=16)
    mod.add_argument("--temporal-members", type=COUNT, default=4)
    mod.set_defaults(func=_models)
    rep = sub.add_parser("reproduce", help="reproduce a study of the paper in simulation, with a report")
    rep.add_argument("study", choices=["sim-study", *SURFACES])
    rep.add_argument("--quick", action="store_true", help="a small size that runs in minutes (= --size quick)")
    rep.add_argument("--size", choices=["quick", "medium", "full"], default=None,
                     help="quick: minutes; medium: the paper's flights, 50 networks; full (default): 200 networks")
    rep.add_argument("--out", default="outputs/reproduce")
    rep.add_argument("--seed", type=SEED, default=0)
    rep.add_argument("--workers", type=WORKERS, default=None)
    rep.set_defaults(func=_reproduce)
    crl = sub.add_parser("calibrate-realism", help="fit a free parameter of the physical preset to the paper's I1 accuracy")
    crl.add_argument("study", choices=[*SURFACES, "sim-study"])
    crl.add_argument("--values", required=True, help="candidate values, comma-separated")
    crl.add_argument("--parameter", default=None,
                     help="dotted config key (default: wake.<obstacle>.gain; noise_scale for sim-study)")
    crl.add_argument("--trials", type=COUNT, default=20)
    crl.add_argument("--duration", type=_positive, default=300.0)
    crl.add_argument("--networks", type=COUNT, default=50)
    crl.add_argument("--epochs", type=COUNT, default=30)
    crl.add_argument("--out", default="outputs/calibrate-realism")
    crl.add_argument("--seed", type=SEED, default=0)
    crl.add_argument("--workers", type=WORKERS, default=None)
    crl.set_defaults(func=_calibrate_realism)
    return parser


# a user's mistake (a bad argument, a missing or damaged file, a busy output) is one line, no traceback
USER_ERRORS = (ValueError, FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError, OutputBusy,
               CorruptFile)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(plugins(plugin_paths(argv)))
        except USER_ERRORS as exc:
            print(f"ipe-gym: error: {exc}", file=sys.stderr)
            return 2
        return _run(build_parser().parse_args(argv))


def _run(args: argparse.Namespace) -> int:
    # the handlers stay until the message is out: a second signal then cannot raise a traceback
    with termination_as_exception():
        try:
            return args.func(args)
        except (KeyboardInterrupt, Terminated) as exc:
            code, message = interruption_message(exc)
            print(message, file=sys.stderr)
            return code
        except USER_ERRORS as exc:
            print(f"ipe-gym: error: {exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
