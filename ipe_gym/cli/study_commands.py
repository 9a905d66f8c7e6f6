"""The subcommands that train, evaluate, benchmark and reproduce: train, evaluate, benchmark,
models, reproduce and calibrate-realism. Each is declared here and runs a handler of
:mod:`ipe_gym.commands`."""

from __future__ import annotations

import argparse

from ipe_gym import commands
from ipe_gym.avoidance.policies import MAX_TEMPORAL_DITHER, TEMPORAL_DITHER, TEMPORAL_STIFFNESS_S
from ipe_gym.cli.arguments import (
    COUNT,
    SEED,
    at_most,
    backend_options,
    non_negative,
    positive,
    seed_workers,
    whole,
    zero_or_whole,
)
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.video import VIDEO_FORMATS


def _policies_help() -> tuple[str, str]:
    """The ``--policies`` help and the benchmark's list of policies, from the registry."""
    from ipe_gym.avoidance.policies import known_specs
    from ipe_gym.components import REGISTRY

    items = list(REGISTRY.items("policy"))
    option = f"comma list of {known_specs()}"
    width = max(len(name) for name, _ in items)
    listing = "\n".join(f"  {name.ljust(width)}  {cls.summary}" for name, cls in items)
    return option, f"policies (registered; ipe-gym --plugin FILE adds more):\n{listing}"


def add_study_commands(sub: argparse._SubParsersAction) -> None:
    """Declare the study subcommands on the top-level parser's subparsers ``sub``."""
    _add_train(sub)
    _add_evaluate(sub)
    _add_benchmark(sub)
    _add_models(sub)
    _add_reproduce(sub)
    _add_calibrate_realism(sub)


def _add_train(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym train``."""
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
    seed_workers(tr, "seed of the data split and the networks", workers=False)
    tr.add_argument("--out", required=True, help="run folder to write")
    backend_options(tr)
    tr.set_defaults(func=commands.train_command)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym evaluate``."""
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


def _add_benchmark(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym benchmark``."""
    from ipe_gym.envs import TASK_IDS
    from ipe_gym.layout_config import SPLITS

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
    seed_workers(bench, "episode k is reset with seed + k")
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
        help="YAML overriding assets/avoidance.yaml: eq. (15)'s repulsion.<surface>.{r, s, beta} (r_o, s_o, beta_o), "
        "attraction, senses, policies.<name>, ... (default: none)",
    )
    bench.add_argument("--out", default="outputs/benchmark", help="output folder; each task writes OUT/<task>/")
    bench.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a task folder that holds a finished benchmark of other settings (default: refuse it)",
    )
    backend_options(bench)
    bench.set_defaults(func=commands.benchmark_command)


def _add_models(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym models``."""
    mod = sub.add_parser(
        "models", help="fly training data; train the per-sample DNNs (pf-dnn) and the temporal estimator (pf-temporal)"
    )
    mod.add_argument("--out", required=True, help="models folder to write (its ground/, ceiling/, wall/ runs)")
    mod.add_argument(
        "--obstacles", default=",".join(SURFACES), help="surfaces to train estimators for, comma-separated"
    )
    mod.add_argument(
        "--trials", type=whole(2), default=20, help="training flights per surface (at least 2: the split is by trial)"
    )
    mod.add_argument("--duration", type=positive, default=300.0, help="seconds per training flight")
    mod.add_argument("--networks", type=COUNT, default=200, help="DNNs (ensemble members) per surface")
    mod.add_argument("--epochs", type=COUNT, default=30, help="training epochs per DNN")
    seed_workers(mod, "seed of the flights and the networks")
    mod.add_argument(
        "--no-temporal",
        dest="temporal",
        action="store_false",
        help="train only the per-sample DNNs (by default the temporal estimator for pf-temporal is "
        "trained too, when --obstacles names all three)",
    )
    mod.add_argument("--temporal-trials", type=whole(2), default=400, help="manoeuvre flights per surface")
    mod.add_argument("--temporal-duration", type=positive, default=15.0, help="seconds per manoeuvre flight")
    mod.add_argument(
        "--temporal-approaches",
        type=zero_or_whole(2),
        default=0,
        help="approach flights per surface, 20 s each (0, the default: none; else at least 2, as each "
        "is split by trial; docs/temporal/report.md measures 160)",
    )
    mod.add_argument(
        "--temporal-features",
        type=zero_or_whole(2),
        default=0,
        help="manoeuvre flights under a small ceiling feature, 15 s each (0, the default: none; else at "
        "least 2; docs/temporal/report.md, 'What the procedural collisions hit', measures 200)",
    )
    mod.add_argument(
        "--temporal-relative-motors",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="the temporal estimator reads the motor commands less the flight's start, the side shift's "
        "reference (default: raw)",
    )
    mod.add_argument(
        "--temporal-validation-by-dataset",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="hold each dataset's share of trials out for the temperature fit, not a share of all "
        "trials at once (default: all at once; docs/temporal/report.md, 'Twelve members')",
    )
    mod.add_argument(
        "--temporal-reference",
        type=non_negative,
        default=1.0,
        help="seconds of each flight's first rows whose mean the side shift subtracts (0: the first row "
        "alone, as estimators trained before this option; docs/temporal/report.md, 'An averaged reference')",
    )
    mod.add_argument(
        "--temporal-stiffness",
        type=non_negative,
        default=TEMPORAL_STIFFNESS_S,
        help="seconds of each row's past over which the temporal estimator also reads the vertical "
        f"stiffness, the slope of the mean command against height (default: {TEMPORAL_STIFFNESS_S:g}; 0: not "
        "read, the previous default; docs/temporal/report.md, 'A larger dither and the stiffness')",
    )
    mod.add_argument(
        "--temporal-dither",
        type=at_most(MAX_TEMPORAL_DITHER),
        default=TEMPORAL_DITHER,
        help=f"m, the 0.5 Hz vertical dither of every temporal flight (default: {TEMPORAL_DITHER:g}; the previous "
        f"default: 0.01), at most {MAX_TEMPORAL_DITHER:g}, as its speed shares the velocity cap with the "
        "manoeuvres'; pf-temporal then asks for the same dither (docs/temporal/report.md, 'A larger "
        "dither and the stiffness')",
    )
    mod.add_argument(
        "--temporal-dithered-sinusoids",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="train the temporal estimator on the training trials of the DNNs' sinusoids flown again with "
        "--temporal-dither too (default: they are only its test flights, beside the undithered ones)",
    )
    mod.add_argument(
        "--temporal-seed",
        type=SEED,
        default=None,
        help="seed of the temporal estimator's initial weights, batches and validation trials only "
        "(default: --seed); the same flights, so that estimators trained again on them can be compared "
        "(docs/temporal/report.md, 'The vertical stiffness as an input')",
    )
    mod.add_argument(
        "--temporal-episodes", type=whole(2), default=120, help="pf-oracle episodes on the procedural train split"
    )
    mod.add_argument("--temporal-epochs", type=COUNT, default=16, help="training epochs of the temporal estimator")
    mod.add_argument("--temporal-members", type=COUNT, default=4, help="ensemble members of the temporal estimator")
    backend_options(mod)
    mod.set_defaults(func=commands.models_command)


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym reproduce``."""
    rep = sub.add_parser("reproduce", help="reproduce a study of the paper in simulation, with a report")
    rep.add_argument("study", choices=["sim-study", *SURFACES], help="the study: sim-study, ground, ceiling or wall")
    rep.add_argument(
        "--quick", action="store_true", help="a small size that runs in seconds to a minute (= --size quick)"
    )
    rep.add_argument(
        "--size",
        choices=["quick", "medium", "full"],
        default=None,
        help="quick: minutes; medium: the paper's flights, 50 networks; full (default): 200 networks",
    )
    rep.add_argument("--out", default="outputs/reproduce", help="output folder; the study writes OUT/<study>/")
    seed_workers(rep, "seed of the flights, the networks and the statistics")
    backend_options(rep)
    rep.set_defaults(func=commands.reproduce_command)


def _add_calibrate_realism(sub: argparse._SubParsersAction) -> None:
    """``ipe-gym calibrate-realism``."""
    crl = sub.add_parser(
        "calibrate-realism", help="fit a free parameter of the physical preset to the paper's I1 accuracy"
    )
    crl.add_argument("study", choices=[*SURFACES, "sim-study"], help="the study: ground, ceiling, wall or sim-study")
    crl.add_argument("--values", required=True, help="candidate values, comma-separated")
    crl.add_argument(
        "--parameter", default=None, help="dotted config key (default: wake.<obstacle>.gain; noise_scale for sim-study)"
    )
    crl.add_argument(
        "--trials", type=whole(2), default=20, help="flights per candidate value (at least 2: the split is by trial)"
    )
    crl.add_argument("--duration", type=positive, default=300.0, help="seconds per flight")
    crl.add_argument("--networks", type=COUNT, default=50, help="I1 networks trained per candidate value")
    crl.add_argument("--epochs", type=COUNT, default=30, help="training epochs per network")
    crl.add_argument("--out", default="outputs/calibrate-realism", help="output folder; the study writes OUT/<study>/")
    seed_workers(crl, "seed of the flights and the networks")
    backend_options(crl)
    crl.set_defaults(func=commands.calibrate_realism_command)
