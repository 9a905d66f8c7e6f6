"""Train the estimators the avoidance policies load (``ipe-gym models``): the paper's per-sample
DNNs for ``pf-dnn`` and ``pf-power``, and the temporal estimator for ``pf-temporal``.

``train_models(out)`` flies, for ground, ceiling and wall, the baseline flights and the sinusoidal
training flights of the paper's protocol (the envs and distance ranges of ``ipe-gym reproduce``),
and trains one input configuration per obstacle: by default the paper's best one (I4 ground, I6
ceiling, I5 wall, Table III). The layout is the one :func:`ipe_gym.avoidance.policies.model_runs`
reads: ``<out>/<obstacle>/{baseline.json, data.parquet, run/}``. The sinusoid flights also record
the flight stack's channels, so both estimators are tested on the same test trials.

``train_temporal_model(out, ...)`` then writes ``<out>/temporal/``. Its recipe, each step an
``ipe-gym collect`` run (the commands are in the README; the constants named here are set in
:mod:`ipe_gym.avoidance.temporal_recipe`):

1. per surface, ``trajectory=manoeuvre`` flights (``TEMPORAL_TRIALS`` short trials, random
   waypoints from near the surface to 12 R at up to 0.2 m/s, pauses, the dither) at
   the yaws of ``YAWS``: many short trials, because with few long ones the network learns each
   trial's battery and motor spread instead of the surface;
2. only with ``approaches`` > 0 (``--temporal-approaches``; off by default, as measured in
   docs/temporal/report.md), per surface, ``trajectory=approach`` flights of 20 s at the same yaws:
   straight level legs from 12 R in to 1.5-3 R (the wall 2-3 R), a slide along the surface and out,
   at 0.08-0.2 m/s and 20-90 degrees to it, the steady oblique approach an avoidance episode flies;
3. ``pf-oracle`` flying the procedural layouts' **train** split with wander and dither
   (:mod:`ipe_gym.avoidance.flights`): ramp to platform, plates over ramps, wall corners;
4. only with ``features`` > 0 (``--temporal-features``), ``trajectory=manoeuvre`` flights under a
   small ceiling feature (``TEMPORAL_FEATURE``), whose edges the rotors pass;
5. the training trials of the DNNs' sinusoid flights (their test trials stay held out);
6. with a dither, those sinusoids flown again with it (the same trial seeds, so the same vehicles;
   :func:`ipe_gym.avoidance.temporal_recipe.fly_dithered_sinusoid`): the flight ``pf-temporal``
   flies, so their test trials are a second accuracy table, with the DNNs scored on them too.
   Only with ``dithered_sinusoids`` (``--temporal-dithered-sinusoids``) do their training trials
   train the estimator.

Flights 1-4 carry a vertical dither of ``dither`` m at 0.5 Hz (``--temporal-dither``, default
``TEMPORAL_DITHER``, 1.5 cm; 1 cm before it, which a recipe leaves out), and ``pf-temporal`` asks
for the same dither (:func:`ipe_gym.avoidance.field_policies.trained_dither`). By default the
estimator also reads the vertical stiffness over ``TEMPORAL_STIFFNESS_S`` (``--temporal-stiffness``).

Every dataset is split by trial with the sweep's rule (70 % train, ``seed``); the estimator trains
on the training trials and is evaluated (:mod:`ipe_gym.learning.temporal_evaluation`) on the test
trials: ``report.json`` and ``report.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.policies import TEMPORAL_DITHER, TEMPORAL_STIFFNESS_S, UNRECORDED_DITHER
from ipe_gym.avoidance.temporal_recipe import (
    APPROACH_DURATION,
    APPROACH_TRIALS,
    FEATURE_SEED,
    FEATURE_TRIALS,
    GUIDED_EPISODES,
    TEMPORAL_APPROACHES,
    TEMPORAL_CONFIG,
    TEMPORAL_DURATION,
    TEMPORAL_FEATURE,
    TEMPORAL_FLIGHTS,
    TEMPORAL_TRIALS,
    YAWS,
    check_dither,
    check_dithered_sinusoids,
    dataset_names,
    flown_dither,
    fly_dithered_sinusoid,
)
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.sweep import train_sweep
from ipe_gym.learning.temporal import TemporalSettings
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS
from ipe_gym.physics.surfaces import SURFACES

# env id, sinusoid range (d/R), the paper's best input configuration
TRAINING = {
    "ground": ("IPEGround-v0", {"near": 1.3, "far": 8.0, "period": 60.0}, "I4"),
    "ceiling": ("IPECeiling-v0", {"near": 1.3, "far": 8.0, "period": 60.0}, "I6"),
    "wall": ("IPEWall-v0", {"near": 2.0, "far": 8.0, "period": 60.0}, "I5"),
}


# the paper's best accuracy on its physical robot (Table III), %
PAPER_BEST = {"ground": 93.35, "ceiling": 89.22, "wall": 90.67}


def train_models(
    out: str | Path,
    obstacles: Sequence[str] = SURFACES,
    trials: int = 6,
    duration: float = 60.0,
    networks: int = 16,
    epochs: int = 10,
    seed: int = 0,
    configurations: Mapping[str, str] | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, Path]:
    """Fly and train one run per obstacle; returns obstacle -> run folder. Resumable like its parts."""
    out = Path(out)
    runs = {}
    for obstacle in obstacles:
        if obstacle not in TRAINING:
            raise ValueError(f"unknown obstacle {obstacle!r}; known: {', '.join(TRAINING)}")
        env_id, params, best = TRAINING[obstacle]
        config = (configurations or {}).get(obstacle, best)
        folder = out / obstacle
        folder.mkdir(parents=True, exist_ok=True)
        # both keep what this run flew before and refuse flights of other settings (another --trials)
        baseline = folder / "baseline.json"
        make_baseline(
            env_id, baseline, trials=2, duration=min(duration, 30.0), seed=seed, workers=workers, progress=progress
        )
        data = folder / "data.parquet"
        collect(
            env_id,
            data,
            trajectory="sinusoid",
            trials=trials,
            duration=duration,
            seed=seed,
            workers=workers,
            trajectory_params=params,
            progress=progress,
            config=TEMPORAL_CONFIG,
        )
        runs[obstacle] = train_sweep(
            data,
            [config],
            folder / "run",
            networks=networks,
            baseline=baseline,
            seed=seed,
            settings=TrainSettings(epochs=epochs),
            progress=progress,
        )
    return runs


def train_temporal_model(
    out: str | Path,
    runs: Mapping[str, Path],
    trials: int = TEMPORAL_TRIALS,
    duration: float = TEMPORAL_DURATION,
    approaches: int = APPROACH_TRIALS,
    guided_episodes: int = GUIDED_EPISODES,
    features: int = FEATURE_TRIALS,
    dither: float = TEMPORAL_DITHER,
    dithered_sinusoids: bool = False,
    seed: int = 0,
    settings: TemporalSettings | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> Path:
    """Fly the temporal estimator's flights, train it and evaluate it (module docstring).

    ``runs``: surface -> DNN run folder (from :func:`train_models`), whose datasets add their
    training trials and whose test trials are the accuracy comparison's. Returns the folder.
    Resumable: finished datasets are kept, and a finished estimator of the same recipe is not retrained.
    """
    import numpy as np

    from ipe_gym.avoidance.flights import collect_guided
    from ipe_gym.avoidance.policies import TEMPORAL_ESTIMATOR, best_configuration
    from ipe_gym.envs.channels import columns_of
    from ipe_gym.learning.sweep import run_scale
    from ipe_gym.learning.temporal import TemporalEstimator, TemporalSettings, train_temporal, validation_split
    from ipe_gym.learning.temporal_calibration import fit_lag
    from ipe_gym.learning.temporal_evaluation import (
        DNNRun,
        evaluate_flights,
        evaluate_temporal,
        report_markdown,
        training_distances,
    )
    from ipe_gym.learning.temporal_inputs import held_out_rows, windowed_data

    counts = (
        ("trials", trials),
        ("approaches", approaches),
        ("guided_episodes", guided_episodes),
        ("features", features),
    )
    for name, count in counts:
        if name in ("approaches", "features") and count == 0:
            continue  # none of these flights
        if isinstance(count, bool) or not isinstance(count, int) or count < 2:
            raise ValueError(
                f"the temporal estimator's {name} must be a whole number >= 2 (every dataset is "
                f"split by trial), got {count!r}"
            )
    check_dither(dither)
    check_dithered_sinusoids(dithered_sinusoids, dither)
    settings = settings or TemporalSettings(seed=seed, stiffness_s=TEMPORAL_STIFFNESS_S)  # the recipe's default
    out = Path(out)
    folder = out / TEMPORAL_ESTIMATOR.parent
    (folder / "data").mkdir(parents=True, exist_ok=True)
    paths, names = [], []

    def fly(env_id: str, name: str, label: str, trajectory: str, count: int, seconds: float, **options: Any) -> None:
        """One trajectory collection at the manoeuvres' yaws, added to the training data."""
        path = folder / "data" / f"{name}.parquet"
        collect(
            env_id,
            path,
            trajectory=trajectory,
            trials=count,
            duration=seconds,
            workers=workers,
            config=TEMPORAL_CONFIG,
            yaws=YAWS,
            progress=progress,
            **options,
        )
        paths.append(path)
        names.append(label)

    # (trajectory, file suffix, trials, s per trial, parameters per surface, label) of each kind of flight
    kinds: list[tuple[str, str, int, float, Mapping[str, Mapping[str, Any]], str]]
    kinds = [("manoeuvre", "", trials, duration, {k: v[1] for k, v in TEMPORAL_FLIGHTS.items()}, "manoeuvres")]
    if approaches:
        kinds.append(("approach", "_approaches", approaches, APPROACH_DURATION, TEMPORAL_APPROACHES, "approaches"))
    # recorded unless it is what recipes without it flew, so that their folders still resume
    dithered = {"dither": float(dither)} if dither != UNRECORDED_DITHER else {}
    flown = flown_dither(folder / "data" / "ground.parquet")
    if flown is not None and flown != dither:
        raise ValueError(
            f"{folder} holds temporal flights with a {flown:g} m dither, not {dither:g}: resume it with "
            f"--temporal-dither {flown:g}"
            + (" --temporal-stiffness 0 (the recipe before the 1.5 cm default)" if flown == UNRECORDED_DITHER else "")
            + ", or use another --out"
        )
    for trajectory, suffix, count, seconds, parameters, label in kinds:
        for surface, params in parameters.items():
            env_id = TEMPORAL_FLIGHTS[surface][0]
            fly(
                env_id,
                surface + suffix,
                f"{surface} {label}",
                trajectory,
                count,
                seconds,
                seed=seed,
                trajectory_params={**params, **dithered},
            )
    guided = folder / "data" / "procedural.parquet"
    collect_guided(
        "IPEProcedural-v0",
        guided,
        episodes=guided_episodes,
        seed=seed,
        split="train",
        channels=DEFAULT_CHANNELS,
        progress=progress,
        dither=float(dither),
    )
    paths.append(guided)
    names.append("pf-oracle on the procedural train split")
    if features:
        env_id, scene, params = TEMPORAL_FEATURE
        label = "ceiling feature manoeuvres"
        options = {"seed": seed + FEATURE_SEED, "trajectory_params": {**params, **dithered}, "scene": scene}
        fly(env_id, "ceiling_feature", label, "manoeuvre", features, duration, **options)
    surface_sets = {}
    for surface, run in runs.items():
        surface_sets[surface] = len(paths)
        paths.append(Path(run).parent / "data.parquet")
        names.append(f"{surface} sinusoid (the DNN's)")
    datasets = [read_dataset(p) for p in paths]
    # the DNNs' sinusoids again, flown as pf-temporal flies, with the dither it asks for: test
    # flights, and with dithered_sinusoids training flights too (their test trials held out)
    dithered_flights = []
    for surface, k in surface_sets.items() if dither else ():
        sinusoid = datasets[k].metadata
        flight = fly_dithered_sinusoid(folder, surface, sinusoid, dither, workers=workers, progress=progress)
        dithered_flights.append(read_dataset(flight))
        if dithered_sinusoids:
            paths.append(flight)
            names.append(f"{surface} sinusoid, dithered")
            datasets.append(dithered_flights[-1])
    channels = columns_of(DEFAULT_CHANNELS)
    data = windowed_data(datasets, channels)
    test = held_out_rows(data, seed)
    d_cap = float(datasets[0].metadata["d_max"])
    hz = float(datasets[0].metadata["control_frequency"])
    recipe = {
        "settings": settings.model_dump(),
        "datasets": dataset_names(paths, out),
        "seed": seed,
        "trials": trials,
        "duration": duration,
        "guided_episodes": guided_episodes,
        **({"approaches": approaches} if approaches else {}),  # a recipe from before them has none
        **({"features": features} if features else {}),
        **({"dithered_sinusoids": True} if dithered_sinusoids else {}),
        **dithered,
    }
    recipe = json.loads(json.dumps(recipe))
    checkpoint = out / TEMPORAL_ESTIMATOR
    estimator = None
    if checkpoint.is_file():
        estimator = TemporalEstimator.load(checkpoint)
        # the settings as loaded: a checkpoint from before a setting has its old default filled in
        stored = {**estimator.meta.get("recipe", {}), "settings": estimator.settings.model_dump()}
        if "datasets" in stored:  # where the folder was when it trained does not matter
            stored["datasets"] = dataset_names(stored["datasets"])
        if json.loads(json.dumps(stored)) != recipe:
            print(f"{checkpoint} was trained on another recipe: training it again")
            estimator = None
    if estimator is None:
        estimator = train_temporal(
            data, np.flatnonzero(~test), channels, d_cap, hz, settings, progress=progress, meta={"recipe": recipe}
        )
        estimator.save(checkpoint)
    elif estimator.lag is None:  # trained before the lag fit: fit it on the same validation trials
        _, val_rows = validation_split(data, np.flatnonzero(~test), estimator.settings)
        estimate = estimator.predict_rows(data, val_rows)
        estimator.lag = fit_lag(estimate, data.distance[val_rows], data.group[val_rows], hz, val_rows)
        estimator.save(checkpoint)
    dnn = {
        surface: DNNRun(surface, Path(run), best_configuration(Path(run)), run_scale(run).d_max)
        for surface, run in runs.items()
    }
    report = evaluate_temporal(estimator, data, test, datasets, names, surface_sets, dnn, seed=seed)
    if dithered_flights:
        dithered_data = windowed_data(dithered_flights, channels)
        report["dithered"] = {
            "dither_m": float(dither),
            **evaluate_flights(
                estimator,
                dithered_data,
                held_out_rows(dithered_data, seed),
                dithered_flights,
                {surface: k for k, surface in enumerate(surface_sets)},
                training_distances(data, test, surface_sets),
                dnn,
                report["near_m"],
                seed,
            ),
        }
    write_bytes(folder / "report.json", json.dumps(report, indent=1).encode())
    write_bytes(folder / "report.md", (report_markdown(report, PAPER_BEST) + "\n").encode())
    return folder


def train_estimators(
    out: str | Path,
    obstacles: Sequence[str] = SURFACES,
    temporal: bool = True,
    temporal_trials: int = TEMPORAL_TRIALS,
    temporal_duration: float = TEMPORAL_DURATION,
    temporal_approaches: int = APPROACH_TRIALS,
    temporal_episodes: int = GUIDED_EPISODES,
    temporal_features: int = FEATURE_TRIALS,
    temporal_epochs: int = 16,
    temporal_members: int = 4,
    temporal_relative_motors: bool = False,
    temporal_validation_by_dataset: bool = False,
    temporal_reference_s: float = 1.0,
    temporal_stiffness_s: float = TEMPORAL_STIFFNESS_S,
    temporal_dither: float = TEMPORAL_DITHER,
    temporal_dithered_sinusoids: bool = False,
    temporal_seed: int | None = None,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    **dnn: Any,
) -> tuple[dict[str, Path], Path | None]:
    """What ``ipe-gym models`` trains: the DNN runs (:func:`train_models`, ``dnn`` its other
    arguments), then the temporal estimator's folder, or None. The temporal estimator learns every
    surface at once and is tested beside every surface's DNN, so with fewer ``obstacles`` it is
    skipped, with a printed note. ``temporal_seed`` seeds the estimator's training alone (default:
    ``seed``, which also draws every flight), so that it can be trained again on the same flights."""
    from ipe_gym.learning.temporal import TemporalSettings

    check_dither(temporal_dither)  # before the DNNs' minutes, not after
    check_dithered_sinusoids(temporal_dithered_sinusoids, temporal_dither)
    obstacles = list(obstacles)
    if temporal and sorted(obstacles) != sorted(SURFACES):
        print(f"the temporal estimator is trained only with all of --obstacles {','.join(SURFACES)}: skipped")
        temporal = False
    runs = train_models(out, obstacles=obstacles, seed=seed, workers=workers, progress=progress, **dnn)
    if not temporal:
        return runs, None
    settings = TemporalSettings(
        epochs=temporal_epochs,
        members=temporal_members,
        relative_motors=temporal_relative_motors,
        validation_by_dataset=temporal_validation_by_dataset,
        reference_s=temporal_reference_s,
        stiffness_s=temporal_stiffness_s,
        seed=seed if temporal_seed is None else temporal_seed,
    )
    folder = train_temporal_model(
        out,
        runs,
        trials=temporal_trials,
        duration=temporal_duration,
        approaches=temporal_approaches,
        guided_episodes=temporal_episodes,
        features=temporal_features,
        dither=temporal_dither,
        dithered_sinusoids=temporal_dithered_sinusoids,
        seed=seed,
        settings=settings,
        workers=workers,
        progress=progress,
    )
    return runs, folder
