"""How well the dither's vertical stiffness tells a ground, a ceiling and free air apart, in one
estimator window: the tables of docs/temporal/report.md, "What the procedural collisions hit" and
"The vertical stiffness as an input".

    python examples/vertical_stiffness.py runs/models40
    python examples/vertical_stiffness.py --hover
    python examples/vertical_stiffness.py --task procedural --episodes 40

Near a ground the rotors' thrust grows as the vehicle descends, and near a ceiling as it climbs,
so the mean motor command falls with height less steeply near a ground than in free air, and more
steeply below a ceiling. This script measures that slope where an estimator would: in each 3 s
window (the temporal estimator's) of the temporal estimator's manoeuvre flights
(``<models>/temporal/data/{ground,ceiling}.parquet``, which dither by 1 cm at 0.5 Hz), it fits the
mean command against the height the flight stack's estimated vertical velocity integrates to, with
a linear trend in time. Then it prints the slopes' quartiles per surface and distance, and how
well one window's slope separates two classes: the probability that a window of the first class
has the smaller slope (the area under the ROC curve; 0.5 is chance, 1 perfect).

``--hover`` flies instead position hovers of 12 s (8 seeds each) 2, 3 and 4 R below IPECeiling-v0's
plate, above IPEGround-v0's floor and in free air, still or cruising at 0.10 m/s, with the dither at
1, 1.5 and 2 cm, and reads the slope as the temporal estimator's stiffness input does
(:func:`ipe_gym.learning.temporal_inputs.stiffness_features`, the observer's vertical velocity).
``--task`` reads it along a benchmark task's episodes (seeds 1000 and up) flown by ``pf-oracle``
with a dither of ``--dither`` m (default 1 cm, as the report measured it), and compares the windows
that end under a ceiling with those far from every surface; "all under" counts only windows under
the ceiling from their first row to their last.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import COUNT

WINDOW_S = 3.0  # s, the temporal estimator's window
STEP_S = 0.5  # s between the windows' starts
FREE_R = 8.0  # rotor radii: beyond this from both vertical surfaces a window counts as free air
BANDS = ((1.5, 2.5), (2.5, 4.0))  # rotor radii


def window_slopes(
    command: np.ndarray, vertical_velocity: np.ndarray, trial: np.ndarray, dt: float, window: int, step: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per window of ``window`` rows (starting every ``step`` rows, within each trial): the slope of
    ``command`` against the height ``vertical_velocity`` (m/s) integrates to (1/m), fitted with an
    intercept and a linear trend in time, and the index of the window's last row."""
    slopes, ends = [], []
    for value in np.unique(trial):
        rows = np.flatnonzero(trial == value)
        height = np.cumsum(vertical_velocity[rows]) * dt
        time = np.arange(len(rows)) * dt
        for start in range(0, len(rows) - window + 1, step):
            part = slice(start, start + window)
            design = np.column_stack(
                [np.ones(window), time[part] - time[part].mean(), height[part] - height[part].mean()]
            )
            coefficients, *_ = np.linalg.lstsq(design, command[rows][part], rcond=None)
            slopes.append(coefficients[2])
            ends.append(rows[start + window - 1])
    return np.array(slopes), np.array(ends, dtype=np.int64)


def separation(lower: np.ndarray, higher: np.ndarray) -> float:
    """P(a value of ``lower`` < a value of ``higher``), ties counting half: the ROC curve's area."""
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(higher, lower).statistic / (len(lower) * len(higher)))


def input_slopes(command: list[float], velocity: list[float], dt: float) -> np.ndarray:
    """The stiffness input's slope (1/m) of every 3 s window of one flight."""
    from ipe_gym.learning.temporal_inputs import stiffness_features

    rows = round(WINDOW_S / dt)
    windows = np.lib.stride_tricks.sliding_window_view
    command_w, velocity_w = (np.ascontiguousarray(windows(np.asarray(v), rows)) for v in (command, velocity))
    return stiffness_features(command_w, velocity_w, dt)[:, 0]


def hover_slopes(
    env_id: str, surface: str | None, ratio: float, amplitude: float, cruise: float, seed: int
) -> np.ndarray:
    """Window slopes of a 12 s position hover (after its first second) at ``ratio`` R from
    ``surface`` (None: 0.75 m up, free air), the dither of ``amplitude`` m at 0.5 Hz on top, and
    back and forth along x within 0.2 m at ``cruise`` m/s."""
    import gymnasium as gym

    from ipe_gym.data.trajectories import Surface
    from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS

    env = gym.make(env_id, action_mode="position", config={"observations": {"channels": list(DEFAULT_CHANNELS)}})
    sim = env.unwrapped.simulator
    if surface is None:
        home = np.array([0.0, 0.0, 0.75])
    else:
        face = Surface.from_config(env.unwrapped.config, surface, sim.rotor_radius, sim.scene.layout.rotor_positions)
        home = face.position(ratio)
    dt = sim.control_dt
    obs, _ = env.reset(seed=seed, options={"position": tuple(home)})
    command, velocity = [], []
    for k in range(1, int(12.0 / dt) + 1):
        command.append(float(np.mean(obs["motor"])))
        velocity.append(float(obs["heading_velocity"][2]))
        t = k * dt
        sweep = 0.2 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * t * cruise / 0.8)) if cruise else 0.0
        target = home + [sweep, 0.0, amplitude * np.sin(np.pi * t)]
        obs, *_ = env.step(target.astype(np.float32))
    env.close()
    skip = round(1.0 / dt)
    return input_slopes(command[skip:], velocity[skip:], dt)


def _pooled(env_id: str, surface: str | None, ratio: float, motion: tuple[float, float], seeds: range) -> np.ndarray:
    """hover_slopes over ``seeds``, pooled; ``motion`` is (dither amplitude, cruise speed)."""
    return np.concatenate([hover_slopes(env_id, surface, ratio, *motion, seed) for seed in seeds])


def hover_table() -> None:
    seeds = range(100, 108)
    print(
        "| motion | dither | free air, median (1/m) | ceiling 2 / 3 / 4 R, median (1/m) | "
        "ceiling below free air, ROC area | ground 2 / 3 / 4 R, median (1/m) | "
        "ground above free air, ROC area |"
    )
    print("| --- | --- | ---: | --- | --- | --- | --- |")
    for cruise in (0.0, 0.10):
        for amplitude in (0.01, 0.015, 0.02):
            motion_of = (amplitude, cruise)
            free = _pooled("IPECeiling-v0", None, 0.0, motion_of, seeds)
            ceiling = [_pooled("IPECeiling-v0", "ceiling", r, motion_of, seeds) for r in (2.0, 3.0, 4.0)]
            ground = [_pooled("IPEGround-v0", "ground", r, motion_of, seeds) for r in (2.0, 3.0, 4.0)]
            motion = "hover" if not cruise else f"cruise {cruise:.2f} m/s"
            print(
                f"| {motion} | {100 * amplitude:g} cm | {np.median(free):+.3f} | "
                + " / ".join(f"{np.median(c):+.3f}" for c in ceiling)
                + " | "
                + " / ".join(f"{separation(c, free):.2f}" for c in ceiling)
                + " | "
                + " / ".join(f"{np.median(g):+.3f}" for g in ground)
                + " | "
                + " / ".join(f"{separation(free, g):.2f}" for g in ground)
                + " |",
                flush=True,
            )


def along_episodes(task: str, episodes: int, amplitude: float = 0.01) -> None:
    """The slopes of the windows of ``task``'s pf-oracle episodes (with a dither of ``amplitude`` m): under a
    ceiling (the other surfaces beyond FREE_R) against far from every surface."""
    import gymnasium as gym

    from ipe_gym.avoidance.episodes import task_config, task_env_info
    from ipe_gym.avoidance.field_policies import TemporalPolicy
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.envs import TASK_IDS
    from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS
    from ipe_gym.physics.surfaces import SURFACES

    env_info = task_env_info(task)
    pilot = make_policy("pf-oracle", task, env_info)
    w, dt = 2 * np.pi * TemporalPolicy.Config().dither_hz, 1.0 / env_info["control_hz"]
    channels = list(dict.fromkeys([*task_config(task)["observations"]["channels"], *DEFAULT_CHANNELS]))
    env = gym.make(TASK_IDS[task], oracle=True, config={"observations": {"channels": channels}})
    radius, rows = env.unwrapped.rotor_radius, round(WINDOW_S / dt)
    slopes, ends, highest = [], [], []
    for k in range(episodes):
        obs, info = env.reset(seed=1000 + k)
        pilot.reset(obs, info)
        command, velocity, distance = [], [], []
        done, step = False, 0
        while not done:
            command.append(float(np.mean(obs["motor"])))
            velocity.append(float(obs["heading_velocity"][2]))
            distance.append([info[f"d_{s}"] / radius for s in SURFACES])
            action = pilot.act(obs)
            action[2] += amplitude * w * np.cos(w * step * dt) / env_info["max_speed"]
            obs, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
            done, step = terminated or truncated, step + 1
        if len(command) >= rows:
            d = np.array(distance)
            slopes.append(input_slopes(command, velocity, dt))
            ends.append(d[rows - 1 :])
            highest.append(np.lib.stride_tricks.sliding_window_view(d[:, 1], rows).max(axis=1))
    env.close()
    slope, end, high = np.concatenate(slopes), np.concatenate(ends), np.concatenate(highest)
    ground, ceiling, wall = end.T
    free = (ground > FREE_R) & (ceiling > FREE_R) & (wall > FREE_R)
    print(f"{task}, {episodes} pf-oracle episodes: {free.sum()} free-air windows, median {np.median(slope[free]):+.3f}")
    print(
        "| window's end | windows | slope, median (1/m) | below free air | all under: windows | all under: ROC area |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for low, high_r in ((2.0, 3.0), (3.0, 4.0), (4.0, 6.0)):
        under = (ceiling >= low) & (ceiling < high_r) & (ground > FREE_R) & (wall > FREE_R)
        whole = under & (high < high_r)
        if under.sum() < 5:
            continue
        area = f"{separation(slope[whole], slope[free]):.2f}" if whole.sum() >= 5 else "-"
        print(
            f"| ceiling {low:g}-{high_r:g} R | {under.sum()} | {np.median(slope[under]):+.3f} | "
            f"{separation(slope[under], slope[free]):.2f} | {whole.sum()} | {area} |"
        )


def main() -> None:
    from ipe_gym.data.collection import read_dataset

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="?", help="an 'ipe-gym models' folder with a temporal estimator's flights")
    parser.add_argument("--hover", action="store_true", help="instead: dithered hovers near each surface")
    parser.add_argument("--task", help="instead: along this benchmark task's pf-oracle episodes")
    parser.add_argument("--episodes", type=COUNT, default=40, help="episodes of --task (seeds 1000 and up)")
    parser.add_argument("--dither", type=float, default=0.01, help="m, the dither of --task's episodes")
    args = parser.parse_args()
    if not (np.isfinite(args.dither) and args.dither >= 0):
        parser.error(f"--dither must be a finite number of metres >= 0, got {args.dither}")
    if args.hover:
        hover_table()
        return
    if args.task:
        along_episodes(args.task, args.episodes, args.dither)
        return
    if args.models is None:
        parser.error("give a models folder, --hover or --task")
    folder = Path(args.models) / "temporal" / "data"
    slopes, near = {}, {}
    for surface in ("ground", "ceiling"):
        path = folder / f"{surface}.parquet"
        if not path.is_file():
            parser.error(f"{path} not found: train the temporal estimator with 'ipe-gym models' first")
        data = read_dataset(path)
        c, radius = data.columns, float(data.metadata["rotor_radius"])
        dt = 1.0 / float(data.metadata["control_frequency"])
        command = np.mean([c[f"motor_{k}"] for k in range(1, 5)], axis=0)
        s, end = window_slopes(command, c["vel_up"], c["trial"], dt, round(WINDOW_S / dt), round(STEP_S / dt))
        slopes[surface], near[surface] = s, (c["d_ground"][end] / radius, c["d_ceiling"][end] / radius)
    print("| flights | window's end | windows | slope, median (1/m) | quartiles (1/m) |")
    print("| --- | --- | ---: | ---: | --- |")
    free = {}
    for surface in ("ground", "ceiling"):
        ground, ceiling = near[surface]
        free[surface] = slopes[surface][(ground > FREE_R) & (ceiling > FREE_R)]
        own, other = (ground, ceiling) if surface == "ground" else (ceiling, ground)
        for label, chosen in [
            (f"free air (both beyond {FREE_R:g} R)", (ground > FREE_R) & (ceiling > FREE_R)),
            *((f"{surface} {low:g}-{high:g} R", (own >= low) & (own < high) & (other > FREE_R)) for low, high in BANDS),
        ]:
            s = slopes[surface][chosen]
            q1, q3 = np.percentile(s, [25, 75])
            print(f"| {surface} manoeuvres | {label} | {len(s)} | {np.median(s):+.3f} | [{q1:+.3f}, {q3:+.3f}] |")
    print()
    print("| distance | ceiling below free air | ground above free air | ground above ceiling |")
    print("| --- | ---: | ---: | ---: |")
    for low, high in BANDS:
        g_ground, g_ceiling = near["ground"]
        c_ground, c_ceiling = near["ceiling"]
        ground = slopes["ground"][(g_ground >= low) & (g_ground < high) & (g_ceiling > FREE_R)]
        ceiling = slopes["ceiling"][(c_ceiling >= low) & (c_ceiling < high) & (c_ground > FREE_R)]
        print(
            f"| {low:g}-{high:g} R | {separation(ceiling, free['ceiling']):.2f} | "
            f"{separation(free['ground'], ground):.2f} | {separation(ceiling, ground):.2f} |"
        )


if __name__ == "__main__":
    run_script(main)
