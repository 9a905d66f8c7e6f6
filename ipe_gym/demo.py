"""The Quick-start demo: the whole pipeline at a small size, on local files.

1. Feel it: fly IPECeiling-v0 along a slow sinusoid and plot the mean motor command against d_c/R.
2. Learn it: fly short training datasets for ground, ceiling and wall, train a small ensemble per
   obstacle (the paper's best input configuration for each) and print their accuracy (eq. (11) on
   the far end of the training range) and MAE beside the power model's and the constant
   predictor's (the training median: the accuracy of no skill).
3. Use it: fly the ground task (Fig. 8(a)) and the course (Fig. 8(d)) with the potential field on
   the DNN estimates, against the obstacle-blind attraction, the oracle and the power model, and
   print the benchmark tables.
4. Render a frame of the course.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym
import mujoco
import numpy as np
from tqdm import tqdm

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.atomic import refuse_folder
from ipe_gym.envs.base import ipe_env

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class SinusoidFlight:
    time: np.ndarray  # s
    distance_ratio: np.ndarray  # d_c / R
    mean_command: np.ndarray  # mean of u1..u4
    height: np.ndarray  # m, centre of mass


def fly_ceiling_sinusoid(
    duration: float = 60.0, period: float = 20.0, seed: int = 0, near_ratio: float = 1.3, far_ratio: float = 6.3
) -> SinusoidFlight:
    """Flight whose rotor-to-ceiling distance setpoint follows a sinusoid between ``near_ratio``
    and ``far_ratio`` rotor radii, as in the paper's training flights. Velocity mode, so the
    setpoint's velocity is fed forward; the ceiling's pull still makes the vehicle overshoot a little."""
    if duration < 0.75 * period:  # from mid-range, the near end comes at a quarter period, the far one at 3/4
        raise ValueError(
            f"the ceiling flight (--duration) needs {0.75 * period:g} s to reach both ends, got {duration:g}"
        )
    env = gym.make("IPECeiling-v0", action_mode="velocity", max_episode_steps=None)
    base = ipe_env(env)
    sim = base.simulator
    radius = base.rotor_radius
    ceiling = base.config["scene"]["obstacles"][1]["height"]
    rotor_height = float(sim.scene.layout.rotor_positions[:, 2].mean())
    z_near = ceiling - rotor_height - near_ratio * radius
    z_far = ceiling - rotor_height - far_ratio * radius
    mid, amplitude = (z_near + z_far) / 2, (z_near - z_far) / 2
    start = np.array([0.0, 0.0, mid])
    env.reset(seed=seed, options={"position": tuple(start)})
    steps = int(round(duration * base.control_frequency))
    rows = []
    dt, max_speed = sim.control_dt, base.max_speed
    omega = 2 * np.pi / period
    if amplitude * omega > max_speed:
        raise ValueError(
            f"a {period} s period needs {amplitude * omega:.3f} m/s, above env.max_speed = {max_speed} m/s"
        )
    for k in tqdm(range(steps), desc="flying IPECeiling-v0", unit="step"):
        # the setpoint moves by the sinusoid's exact increment over this step
        dz = amplitude * (np.sin(omega * (k + 1) * dt) - np.sin(omega * k * dt))
        action = np.array([0.0, 0.0, dz / dt / max_speed], dtype=np.float32)
        obs, _, terminated, _, info = env.step(action)
        if terminated:
            raise RuntimeError(
                f"the demo flight ended early at t = {info['time']:.2f} s (collision: {info['collision']})"
            )
        rows.append((info["time"], info["d_ceiling"] / radius, float(obs["motor"].mean()), info["position"][2]))
    env.close()
    data = np.array(rows)
    return SinusoidFlight(data[:, 0], data[:, 1], data[:, 2], data[:, 3])


def flight_figure(flight: SinusoidFlight) -> Figure:
    """The demo's two panels: mean command against d_c/R, and d_c/R against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    points = left.scatter(flight.distance_ratio, flight.mean_command, c=flight.time, s=6, cmap="viridis")
    # the mean command per distance bin shows the trend through the wake noise
    bins = np.linspace(flight.distance_ratio.min(), flight.distance_ratio.max(), 16)
    which = np.digitize(flight.distance_ratio, bins)
    centres = [flight.distance_ratio[which == k].mean() for k in np.unique(which)]
    means = [flight.mean_command[which == k].mean() for k in np.unique(which)]
    left.plot(centres, means, "k-", lw=2, label="bin mean")
    left.set_xlabel("ceiling distance $d_c/R$")
    left.set_ylabel("mean motor command $\\bar{u}$")
    left.set_title("IPECeiling-v0: less command near the ceiling")
    left.legend()
    fig.colorbar(points, ax=left, label="time (s)")
    right.plot(flight.time, flight.distance_ratio, lw=1)
    right.set_xlabel("time (s)")
    right.set_ylabel("ceiling distance $d_c/R$")
    # two lines: one line of this length ran past the figure's right edge
    right.set_title("Sinusoidal flight toward and\naway from the ceiling")
    return fig


def plot_flight(flight: SinusoidFlight, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = flight_figure(flight)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def render_frame(env_id: str, path: Path, camera: str | None = "overview", width: int = 640, height: int = 480) -> None:
    """Write one ``rgb_array`` frame of ``env_id`` after reset to an image file (PNG, JPEG, ... by its
    suffix), seen by the scene's ``camera`` (None: the free camera that follows the vehicle); the
    path and the frame's size are checked before anything is written."""
    from PIL import Image

    Image.init()
    refuse_folder(path)
    if Image.registered_extensions().get(path.suffix.lower()) not in Image.SAVE:
        raise ValueError(f"{path}: give an image file name ending in .png, .jpg or another suffix Pillow writes")
    env = gym.make(env_id, render_mode="rgb_array", camera_name=camera, width=width, height=height)
    try:
        env.reset(seed=0)
        try:
            frame = np.asarray(env.render())
        except mujoco.FatalError as exc:  # e.g. a frame larger than the GL driver's offscreen buffer
            raise ValueError(f"MuJoCo cannot render a {width} x {height} frame ({exc}); try a smaller size") from None
    finally:
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame).save(path)


@dataclass(frozen=True)
class DemoSize:
    trials: int = 8  # training flights per obstacle
    trial_duration: float = 60.0  # s
    networks: int = 32  # per ensemble
    epochs: int = 15
    episodes: int = 10  # benchmark episodes per policy


def run_demo(
    out: Path, duration: float = 60.0, seed: int = 0, size: DemoSize = DemoSize(), workers: int | None = None
) -> dict[str, Path]:
    from ipe_gym.avoidance.benchmark import benchmark
    from ipe_gym.avoidance.models import train_models
    from ipe_gym.config import build_config
    from ipe_gym.learning.evaluation import evaluate_run

    out.mkdir(parents=True, exist_ok=True)
    print(
        f"realism preset: {build_config('ceiling')['realism']} (cf134's default; config={{'realism': 'ideal'}} "
        "flies the wake alone)"
    )
    print("[1/4] flying IPECeiling-v0 along a sinusoid")
    flight = fly_ceiling_sinusoid(duration=duration, seed=seed)
    paths = {"plot": out / "ceiling_motor_vs_distance.png"}
    plot_flight(flight, paths["plot"])
    near = flight.mean_command[flight.distance_ratio < 1.6].mean()
    far = flight.mean_command[flight.distance_ratio > 5.5].mean()
    print(
        f"mean motor command: {near:.4f} at d_c/R < 1.6, {far:.4f} at d_c/R > 5.5 "
        f"({100 * (near / far - 1):+.1f} % near the ceiling)"
    )

    print(
        f"[2/4] training distance estimators: {size.trials} flights x {size.trial_duration:g} s and "
        f"{size.networks} networks per obstacle"
    )
    runs = train_models(
        out / "models",
        trials=size.trials,
        duration=size.trial_duration,
        networks=size.networks,
        epochs=size.epochs,
        seed=seed,
        workers=workers,
    )
    for obstacle, run in runs.items():
        print(f"--- {obstacle} ({run})")
        evaluate_run(run, num_bootstrap=200, seed=seed)
        paths[f"{obstacle}_traces"] = run / "traces.png"

    print(f"[3/4] flying the ground task and the course, {size.episodes} episodes per policy")
    for task in ("ground", "course"):
        benchmark(
            task,
            ["none", "pf-oracle", "pf-dnn", "pf-power"],
            size.episodes,
            out / "benchmark",
            seed=seed,
            workers=workers,
            models=out / "models",
        )
        paths[f"{task}_trajectories"] = out / "benchmark" / task / "trajectories.png"
        paths[f"{task}_benchmark"] = out / "benchmark" / task / "summary.md"

    print("[4/4] rendering the course")
    paths["frame"] = out / "course_frame.png"
    render_frame("IPECourse-v0", paths["frame"], camera="overview")
    return paths
