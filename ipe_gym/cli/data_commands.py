"""The subcommands that fly the simulator and handle its data: demo, calibrate, render, collect,
baseline, plot, export and import. Each is declared here and runs a handler of
:mod:`ipe_gym.commands`."""

from __future__ import annotations

import argparse

from ipe_gym import commands
from ipe_gym.cli.arguments import COUNT, SEED, backend_options, non_negative, positive, seed_workers
from ipe_gym.physics.surfaces import SURFACES


def add_data_commands(sub: argparse._SubParsersAction) -> None:
    """Declare the data subcommands on the top-level parser's subparsers ``sub``."""
    _add_demo(sub)
    _add_calibrate(sub)
    _add_render(sub)
    _add_collect(sub)
    _add_baseline(sub)
    _add_plot(sub)
    _add_export(sub)
    _add_import(sub)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym demo``."""
    demo = sub.add_parser(
        "demo", help="the pipeline at a small size: feel the ceiling, train estimators, fly the course"
    )
    demo.add_argument("--out", default="outputs/demo", help="output folder (default: outputs/demo)")
    demo.add_argument(
        "--duration", type=positive, default=60.0, help="simulated seconds of the ceiling flight (default: 60)"
    )
    seed_workers(demo, "seed of the flights, the networks and the episodes", workers=False)
    demo.set_defaults(func=commands.demo_command)


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym calibrate``."""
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
    cal.add_argument("--average", type=positive, default=2.0, help="seconds of hover averaged per distance")
    cal.set_defaults(func=commands.calibrate_command)


def _add_render(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym render``."""
    ren = sub.add_parser("render", help="render one frame of an env to PNG")
    ren.add_argument("--env", default="IPECourse-v0", help="env id")
    ren.add_argument("--out", default="outputs/frame.png", help="PNG path")
    ren.add_argument(
        "--camera",
        default="overview",
        help="a named camera of the scene (overview, chase), or free (also None): the free camera that follows "
        "the vehicle (default: overview)",
    )
    ren.add_argument("--width", type=COUNT, default=800, help="image width in pixels")
    ren.add_argument("--height", type=COUNT, default=600, help="image height in pixels")
    ren.set_defaults(func=commands.render_command)


def _add_collect(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym collect``."""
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
    col.add_argument(
        "--duration",
        type=positive,
        default=300.0,
        help="seconds per trial (default: 300; with --pilot each episode runs to its task's time limit)",
    )
    seed_workers(col, "seed from which every trial's seed is drawn")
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
    col.add_argument(
        "--split", default=None, help="with --pilot on IPEProcedural-v0: the layouts' split (default: train)"
    )
    col.add_argument(
        "--dither",
        type=non_negative,
        default=None,
        help="with --pilot: m, the vertical dither added to the pilot's flight at 0.5 Hz (default: 0.01, or "
        "none to a pilot that flies its own, as pf-temporal does; "
        "a trajectory takes its own in --params)",
    )
    col.add_argument(
        "--models",
        default="",
        help="with --pilot: the models folder a pf-dnn or pf-temporal pilot needs (default: none)",
    )
    col.add_argument(
        "--agents",
        default="",
        help="with --pilot: the agents folder a ppo or sac pilot needs, <agents>/<algo>_<task>/ (default: none; "
        "or --pilot ppo=PATH)",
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
    backend_options(col)
    col.set_defaults(func=commands.collect_command)


def _add_baseline(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym baseline``."""
    base = sub.add_parser("baseline", help="fit the obstacle-free Gaussian baseline of a vehicle")
    base.add_argument("--env", default="IPECeiling-v0", help="env whose vehicle and config to use")
    base.add_argument("--trials", type=COUNT, default=4, help="obstacle-free flights")
    base.add_argument("--duration", type=positive, default=60.0, help="seconds per flight")
    seed_workers(base, "seed from which every flight's seed is drawn")
    base.add_argument(
        "--lowpass",
        type=positive,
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
    base.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out fitted on other flights (default: refuse it, and keep one fitted "
        "on the same flights)",
    )
    backend_options(base)
    base.set_defaults(func=commands.baseline_command)


def _add_plot(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym plot``."""
    plot = sub.add_parser("plot", help="draw pictures of data")
    plot_sub = plot.add_subparsers(dest="what", required=True)
    pds = plot_sub.add_parser("dataset", help="motor command vs d/R with its spread (paper Fig. 2(d)-(f))")
    pds.add_argument("path", help="a dataset written by ipe-gym collect")
    pds.add_argument("--out", default="", help="PNG path (default: beside the dataset)")
    pds.set_defaults(func=commands.plot_command)


def _add_export(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym export``."""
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


def _add_import(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym import``."""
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
        type=positive,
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
        type=positive,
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
