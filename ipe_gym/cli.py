"""The ``ipe-gym`` command: wires the library's pieces together, adds nothing of its own.

``ipe-gym --plugin FILE COMMAND ...`` runs each FILE before the command (:mod:`ipe_gym.plugins`), so
a component it registers, e.g. a policy, is there for the command, its choices and its help. What
the plugins register is removed again when :func:`main` returns.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import os
import sys
from collections.abc import Callable
from typing import Any, NoReturn

from ipe_gym import commands
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.plugins import plugin_paths, plugins
from ipe_gym.runs import CorruptFile, OutputBusy, Terminated, interruption_message, termination_as_exception
from ipe_gym.video import VIDEO_FORMATS

# headless machines render through EGL; this must be decided before MuJoCo is imported
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")


def _zero_or_whole(minimum: int) -> Callable[[str], int]:
    """An argparse type: 0 or a whole number >= ``minimum``."""
    whole = _whole(0)

    def parse(text: str) -> int:
        value = whole(text)
        if 0 < value < minimum:
            raise argparse.ArgumentTypeError(f"must be 0 or >= {minimum}, got {value}")
        return value

    parse.__name__ = "whole number"
    return parse


def _whole(minimum: int) -> Callable[[str], int]:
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


def _seed_workers(parser: argparse.ArgumentParser, seed_help: str, workers: bool = True) -> None:
    """``--seed`` (default 0; ``seed_help`` says what it seeds) and, when ``workers``, ``--workers``:
    declared alike by every command that draws seeds or runs in parallel."""
    parser.add_argument("--seed", type=SEED, default=0, help=seed_help)
    if workers:
        parser.add_argument("--workers", type=WORKERS, default=None, help="processes (default: all cores)")


def _backend_options(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--address``: where the command's units (trials, episodes, configurations) run."""
    from ipe_gym.backends import BACKENDS

    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: processes on this machine; ray: a Ray cluster's workers, with byte-identical "
        "results (needs the ray extra; default: local)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster's address, HOST:6379 or auto (default: none, a Ray "
        "instance on this machine for the run)",
    )


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help in which every option states its default: ``(default: X)`` is added unless the text
    already names it. A default of None or "" stands for something only words say ("all cores",
    "the env's"), so such an option's help says it itself (``envs_tests/test_cli_help.py`` checks
    every option of every subcommand). A flag's default is off; a required option is marked so.
    Descriptions and epilogs keep their line breaks (the benchmark's list of policies)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not action.option_strings or action.default is argparse.SUPPRESS:
            return text  # a positional argument, -h, --version
        if action.required:
            return f"{text} (required)"
        if "default" in text.lower():
            return text
        if action.nargs == 0:  # store_true, store_false, store_const
            return f"{text} (default: off)"
        if action.default is None or action.default == "" or action.default == []:
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """Reports a bad argument as every other user mistake: one ``ipe-gym: error:`` line (after the usage).
    Subcommands' parsers are of this class too, so all of them format help with :class:`_HelpFormatter`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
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


def version_line() -> str:
    """What ``ipe-gym --version`` prints: ``ipe-gym <version>`` of the installed package's metadata."""
    try:
        return f"ipe-gym {importlib.metadata.version('ipe-gym')}"
    except importlib.metadata.PackageNotFoundError:  # imported from a source tree never installed
        return "ipe-gym (version unknown: the package is not installed; pip install -e .)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ipe-gym", description="Quadrotors that feel ground, ceiling and wall.")
    parser.add_argument(
        "--version", action="version", version=version_line(), help="print the installed version and exit"
    )
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="FILE",
        help="a Python file to run before the command, e.g. one registering a policy (repeatable; default: none)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="the pipeline at a small size: feel the ceiling, train estimators, fly the course"
    )
    demo.add_argument("--out", default="outputs/demo", help="output folder (default: outputs/demo)")
    demo.add_argument(
        "--duration", type=_positive, default=60.0, help="simulated seconds of the ceiling flight (default: 60)"
    )
    _seed_workers(demo, "seed of the flights, the networks and the episodes", workers=False)
    demo.set_defaults(func=commands.demo_command)
    cal = sub.add_parser("calibrate", help="print the hover command vs d/R table of the IPE calibration")
    cal.add_argument("--surface", choices=[*SURFACES, "all"], default="all", help="surface to calibrate against")
    cal.add_argument("--ratios", default="", help="comma-separated d/R values (default: 1.2,1.5,2,3,4,6,8)")
    cal.add_argument("--vehicle", default="", help="vehicle name (default: the scene's, cf134)")
    cal.add_argument(
        "--seeds",
        type=SEED,
        default=0,
        help="0 (default): noiseless; N: with noise and nuisance effects, averaged over N seeds",
    )
    cal.add_argument("--average", type=_positive, default=2.0, help="seconds of hover averaged per distance")
    cal.set_defaults(func=commands.calibrate_command)
    ren = sub.add_parser("render", help="render one frame of an env to PNG")
    ren.add_argument("--env", default="IPECourse-v0", help="env id")
    ren.add_argument("--out", default="outputs/frame.png", help="PNG path")
    ren.add_argument("--camera", default="overview", help="a named camera of the scene: overview or chase")
    ren.add_argument("--width", type=COUNT, default=800, help="image width in pixels")
    ren.add_argument("--height", type=COUNT, default=600, help="image height in pixels")
    ren.set_defaults(func=commands.render_command)
    col = sub.add_parser("collect", help="fly trials and write a labelled Parquet dataset")
    col.add_argument("--env", default="IPECeiling-v0", help="env id to fly")
    col.add_argument(
        "--trajectory", default="sinusoid", help="sinusoid, hover, waypoints, manoeuvre, approach, free or route"
    )
    col.add_argument(
        "--params",
        default="",
        help='trajectory parameters as JSON, e.g. \'{"near": 1.2, "far": 6.3}\' (default: the trajectory\'s own)',
    )
    col.add_argument("--surface", default=None, help="surface the distances refer to (default: the env's)")
    col.add_argument(
        "--scene",
        default=None,
        help="scene name or YAML replacing the env's, e.g. ceiling_multi (default: the env's scene)",
    )
    col.add_argument("--trials", type=COUNT, default=20, help="flights (with --pilot: episodes)")
    col.add_argument("--duration", type=_positive, default=300.0, help="seconds per trial")
    _seed_workers(col, "seed from which every trial's seed is drawn")
    col.add_argument("--config", default="", help="YAML file of config overrides (default: none)")
    col.add_argument(
        "--channels",
        default="",
        help="sensing channels to record, comma-separated (default: the config's, the paper's five)",
    )
    col.add_argument(
        "--pilot",
        default="",
        help="fly a goal-task env's episodes with this policy (e.g. pf-oracle) instead of a trajectory "
        "(default: none, fly --trajectory)",
    )
    col.add_argument("--split", default="train", help="with --pilot on IPEProcedural-v0: the layouts' split")
    col.add_argument(
        "--models",
        default="",
        help="with --pilot: the models folder a pf-dnn or pf-temporal pilot needs (default: none)",
    )
    col.add_argument(
        "--yaws",
        default="",
        help="start yaws in degrees, comma-separated; trial k takes the k-th, cyclically (default: the "
        "env's start yaw)",
    )
    col.add_argument(
        "--out",
        default=None,
        help="Parquet dataset to write; required, except with --format minari, which keeps the Parquet "
        "there too (default: none; with --format minari a hidden file of the Minari root, removed "
        "after the export)",
    )
    col.add_argument(
        "--format",
        choices=("parquet", "minari"),
        default="parquet",
        help="parquet: the --out dataset; minari: also a Minari dataset, as 'ipe-gym export minari' "
        "writes it (needs the minari extra; default: parquet)",
    )
    col.add_argument(
        "--dataset-id",
        default="",
        help="with --format minari: the Minari dataset id (default: ipe/<env>-<trajectory>-v0, e.g. "
        "ipe/ceiling-sinusoid-v0)",
    )
    col.add_argument(
        "--minari-root",
        default="",
        help="with --format minari: the Minari datasets folder (default: $MINARI_DATASETS_PATH, else "
        "~/.minari/datasets)",
    )
    col.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out (or its unfinished trials) of a different collection, and with "
        "--format minari an existing Minari dataset of the id (default: refuse)",
    )
    _backend_options(col)
    col.set_defaults(func=commands.collect_command)
    base = sub.add_parser("baseline", help="fit the obstacle-free Gaussian baseline of a vehicle")
    base.add_argument("--env", default="IPECeiling-v0", help="env whose vehicle and config to use")
    base.add_argument("--trials", type=COUNT, default=4, help="obstacle-free flights")
    base.add_argument("--duration", type=_positive, default=60.0, help="seconds per flight")
    _seed_workers(base, "seed from which every flight's seed is drawn")
    base.add_argument(
        "--lowpass",
        type=_positive,
        default=None,
        help="zero-phase low-pass cutoff (Hz) before fitting (default: none, unfiltered)",
    )
    base.add_argument("--out", required=True, help="baseline JSON to write")
    base.add_argument(
        "--data",
        default="",
        help="fit on this dataset's obstacle-free flights instead of flying --env's, e.g. a real flight "
        "from 'ipe-gym import crazyflie' (default: none, fly)",
    )
    _backend_options(base)
    base.set_defaults(func=commands.baseline_command)
    plot = sub.add_parser("plot", help="draw pictures of data")
    plot_sub = plot.add_subparsers(dest="what", required=True)
    pds = plot_sub.add_parser("dataset", help="motor command vs d/R with its spread (paper Fig. 2(d)-(f))")
    pds.add_argument("path", help="a dataset written by ipe-gym collect")
    pds.add_argument("--out", default="", help="PNG path (default: beside the dataset)")
    pds.set_defaults(func=commands.plot_command)
    export = sub.add_parser("export", help="write a dataset in another library's format")
    export_sub = export.add_subparsers(dest="format", required=True)
    emin = export_sub.add_parser("minari", help="a Minari dataset for offline RL (needs the minari extra)")
    emin.add_argument("data", help="a Parquet dataset written by ipe-gym collect")
    emin.add_argument(
        "--dataset-id",
        default="",
        help="Minari dataset id, [namespace/]name-vN (default: ipe/<env>-<trajectory>-v0 from the "
        "dataset, e.g. ipe/ceiling-sinusoid-v0)",
    )
    emin.add_argument(
        "--root",
        default="",
        help="Minari datasets folder to write into; minari.load_dataset reads it when "
        "MINARI_DATASETS_PATH names it (default: $MINARI_DATASETS_PATH, else ~/.minari/datasets)",
    )
    emin.add_argument(
        "--overwrite", action="store_true", help="replace an existing Minari dataset of the id (default: refuse)"
    )
    emin.add_argument("--author", default="", help="the dataset's author, in its metadata (default: none)")
    emin.add_argument("--author-email", default="", help="the author's email, in its metadata (default: none)")
    emin.add_argument(
        "--code-permalink", default="", help="link to the code that made the data, in its metadata (default: none)"
    )
    emin.set_defaults(func=commands.export_minari_command)
    imp = sub.add_parser("import", help="turn another tool's flight logs into a dataset")
    imp_sub = imp.add_subparsers(dest="source", required=True)
    icf = imp_sub.add_parser(
        "crazyflie",
        help="Crazyflie logs (uSD-card binary, cfclient CSV) into a labelled Parquet dataset",
        description="Each LOG (a uSD-card log file, a cfclient CSV file, or a cfclient session folder of CSV files) "
        "becomes one trial. Variables read: motor.m1..m4 (PWM), acc.x/y/z (g), gyro.x/y/z (deg/s), "
        "stateEstimate.roll/pitch/yaw (deg), locSrv.x/y/z and locSrv.qx/qy/qz/qw (the motion-capture "
        "pose); the true distances come from the pose and the scene's obstacles (README: 'Real "
        "Crazyflie flights').",
    )
    icf.add_argument("logs", nargs="+", metavar="LOG", help="flight logs, one trial each, in this order")
    icf.add_argument(
        "--scene",
        required=True,
        help="the room the flights were in: a shipped scene name or a scene YAML, in the motion-capture frame",
    )
    icf.add_argument("--out", required=True, help="Parquet dataset to write")
    icf.add_argument(
        "--surface",
        choices=SURFACES,
        default=None,
        help="surface the flights are about (default: the scene's: its one obstacle surface other than "
        "the floor, else ground)",
    )
    icf.add_argument(
        "--rate",
        type=_positive,
        default=None,
        help="dataset rows per second; each row holds every variable's latest sample (default: the "
        "config's position-loop rate, 20 Hz)",
    )
    icf.add_argument(
        "--rename",
        default="",
        help="OLD=NEW pairs, comma-separated: read the log's variable OLD as NEW, e.g. "
        "mocap.x=locSrv.x (default: none)",
    )
    icf.add_argument(
        "--max-gap",
        type=_positive,
        default=0.2,
        help="seconds a variable may go without a sample before the log counts as broken there",
    )
    icf.add_argument(
        "--pose-offset",
        default="0,0,0",
        help="x,y,z (m, body frame) from the motion-capture pivot to the vehicle's body origin",
    )
    icf.add_argument(
        "--allow-truncated",
        action="store_true",
        help="import the complete part of a log that ends early (no CRC, a cut record or row) instead of refusing it",
    )
    icf.add_argument("--config", default="", help="YAML file of config overrides, e.g. the vehicle (default: none)")
    icf.add_argument("--overwrite", action="store_true", help="replace an existing --out (default: refuse)")
    icf.set_defaults(func=commands.import_crazyflie_command)
    tr = sub.add_parser("train", help="train DNN ensembles for input configurations on a dataset")
    tr.add_argument("--data", required=True, help="Parquet dataset (ipe-gym collect)")
    tr.add_argument("--configs", default="I1,I4,I6", help="comma-separated input configurations")
    tr.add_argument("--networks", type=COUNT, default=200, help="networks (ensemble members) per configuration")
    tr.add_argument("--epochs", type=COUNT, default=30, help="training epochs per network")
    tr.add_argument("--batch-size", type=COUNT, default=256, help="samples per Adam step, shared by every network")
    tr.add_argument(
        "--engine",
        default="fused",
        help="fused: one compiled kernel per epoch; torch: the batched PyTorch loop before it",
    )
    tr.add_argument(
        "--obstacle", default=None, choices=SURFACES, help="ground, ceiling or wall (default: the dataset's surface)"
    )
    tr.add_argument(
        "--baseline",
        default="",
        help="baseline JSON (ipe-gym baseline), for information and entropy inputs (default: none)",
    )
    tr.add_argument("--window", type=COUNT, default=40, help="pseudo-entropy window w_h")
    tr.add_argument(
        "--windows",
        default="",
        help="sweep the window: e.g. 2,10,20,40,80,160,280 (Fig. 4(c); default: no sweep, --window only)",
    )
    _seed_workers(tr, "seed of the data split and the networks", workers=False)
    tr.add_argument("--out", required=True, help="run folder to write")
    _backend_options(tr)
    tr.set_defaults(func=commands.train_command)
    ev = sub.add_parser("evaluate", help="accuracy table, ASO matrix, box plots and traces of a trained run")
    ev.add_argument("run", help="a run folder written by ipe-gym train")
    ev.add_argument(
        "--correction",
        choices=("bonferroni", "deepsig"),
        default="bonferroni",
        help="multiple-comparison correction of the ASO matrix: bonferroni (alpha/m, the paper's) or "
        "deepsig (deepsig's level + (1 - level)/m, for comparison with results computed by deepsig); "
        "default: bonferroni",
    )
    ev.set_defaults(func=commands.evaluate_command)
    from ipe_gym.envs import TASK_IDS
    from ipe_gym.layouts import SPLITS

    policies_option, policies_listing = _policies_help()
    bench = sub.add_parser(
        "benchmark",
        help="benchmark avoidance policies on the goal tasks (table, trajectories)",
        epilog=policies_listing,
    )
    bench.add_argument("--task", default="course", help=f"{', '.join(TASK_IDS)}, a comma list, or all")
    bench.add_argument(
        "--split",
        choices=SPLITS,
        default=None,
        help="layouts of the procedural task: test (default, never seen in training) or train",
    )
    bench.add_argument(
        "--difficulty",
        type=int,
        default=None,
        help="the procedural task's difficulty, a row of scene.layout.levels (default: the scene's, 1)",
    )
    bench.add_argument("--policies", default="none,pf-oracle", help=policies_option)
    bench.add_argument("--episodes", type=COUNT, default=100, help="episodes per policy and task")
    bench.add_argument(
        "--models",
        default="",
        help="estimators: a folder with ground/, ceiling/, wall/ runs ('ipe-gym models'; default: none)",
    )
    bench.add_argument(
        "--agents", default="", help="folder of trained agents <algo>_<task>/ (examples/train_ppo.py; default: none)"
    )
    _seed_workers(bench, "episode k is reset with seed + k")
    bench.add_argument(
        "--video",
        nargs="?",
        choices=VIDEO_FORMATS,
        const=True,
        default=False,
        help="also write a video of the first policy's episode 0: episode.mp4 when imageio-ffmpeg is "
        'installed (pip install "ipe-gym[video]"), else episode.gif; --video gif or --video mp4 '
        "asks for one (default: no video)",
    )
    bench.add_argument(
        "--config",
        default="",
        help="YAML overriding assets/avoidance.yaml (r_o, s_o, beta_o, senses, ...; default: none)",
    )
    bench.add_argument("--out", default="outputs/benchmark", help="output folder; each task writes OUT/<task>/")
    _backend_options(bench)
    bench.set_defaults(func=commands.benchmark_command)
    mod = sub.add_parser(
        "models", help="fly training data; train the per-sample DNNs (pf-dnn) and the temporal estimator (pf-temporal)"
    )
    mod.add_argument("--out", required=True, help="models folder to write (its ground/, ceiling/, wall/ runs)")
    mod.add_argument(
        "--obstacles", default=",".join(SURFACES), help="surfaces to train estimators for, comma-separated"
    )
    mod.add_argument("--trials", type=COUNT, default=20, help="training flights per surface")
    mod.add_argument("--duration", type=_positive, default=300.0, help="seconds per training flight")
    mod.add_argument("--networks", type=COUNT, default=200, help="DNNs (ensemble members) per surface")
    mod.add_argument("--epochs", type=COUNT, default=30, help="training epochs per DNN")
    _seed_workers(mod, "seed of the flights and the networks")
    mod.add_argument(
        "--no-temporal",
        dest="temporal",
        action="store_false",
        help="train only the per-sample DNNs (by default the temporal estimator for pf-temporal is "
        "trained too, when --obstacles names all three)",
    )
    mod.add_argument("--temporal-trials", type=_whole(2), default=400, help="manoeuvre flights per surface")
    mod.add_argument("--temporal-duration", type=_positive, default=15.0, help="seconds per manoeuvre flight")
    mod.add_argument(
        "--temporal-approaches",
        type=_zero_or_whole(2),
        default=0,
        help="approach flights per surface, 20 s each (0, the default: none; else at least 2, as each "
        "is split by trial; docs/temporal/report.md measures 160)",
    )
    mod.add_argument(
        "--temporal-relative-motors",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="the temporal estimator reads the motor commands less the flight's first row (default: raw)",
    )
    mod.add_argument(
        "--temporal-episodes", type=_whole(2), default=120, help="pf-oracle episodes on the procedural train split"
    )
    mod.add_argument("--temporal-epochs", type=COUNT, default=16, help="training epochs of the temporal estimator")
    mod.add_argument("--temporal-members", type=COUNT, default=4, help="ensemble members of the temporal estimator")
    _backend_options(mod)
    mod.set_defaults(func=commands.models_command)
    rep = sub.add_parser("reproduce", help="reproduce a study of the paper in simulation, with a report")
    rep.add_argument("study", choices=["sim-study", *SURFACES], help="the study: sim-study, ground, ceiling or wall")
    rep.add_argument("--quick", action="store_true", help="a small size that runs in minutes (= --size quick)")
    rep.add_argument(
        "--size",
        choices=["quick", "medium", "full"],
        default=None,
        help="quick: minutes; medium: the paper's flights, 50 networks; full (default): 200 networks",
    )
    rep.add_argument("--out", default="outputs/reproduce", help="output folder; the study writes OUT/<study>/")
    _seed_workers(rep, "seed of the flights, the networks and the statistics")
    _backend_options(rep)
    rep.set_defaults(func=commands.reproduce_command)
    crl = sub.add_parser(
        "calibrate-realism", help="fit a free parameter of the physical preset to the paper's I1 accuracy"
    )
    crl.add_argument("study", choices=[*SURFACES, "sim-study"], help="the study: ground, ceiling, wall or sim-study")
    crl.add_argument("--values", required=True, help="candidate values, comma-separated")
    crl.add_argument(
        "--parameter", default=None, help="dotted config key (default: wake.<obstacle>.gain; noise_scale for sim-study)"
    )
    crl.add_argument("--trials", type=COUNT, default=20, help="flights per candidate value")
    crl.add_argument("--duration", type=_positive, default=300.0, help="seconds per flight")
    crl.add_argument("--networks", type=COUNT, default=50, help="I1 networks trained per candidate value")
    crl.add_argument("--epochs", type=COUNT, default=30, help="training epochs per network")
    crl.add_argument("--out", default="outputs/calibrate-realism", help="output folder; the study writes OUT/<study>/")
    _seed_workers(crl, "seed of the flights and the networks")
    _backend_options(crl)
    crl.set_defaults(func=commands.calibrate_realism_command)
    return parser


# a user's mistake (a bad argument, a missing or damaged file, a busy output) is one line, no traceback
USER_ERRORS = (
    ValueError,
    FileNotFoundError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    OutputBusy,
    CorruptFile,
)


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
            if getattr(args, "backend", None) is None:
                return args.func(args)
            from ipe_gym.backends import use_backend

            with use_backend(args.backend, args.address):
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
