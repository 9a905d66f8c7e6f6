"""Simulation throughput: one env, bare MuJoCo, and the native vector env, in one run.

    python benchmarks/throughput.py            # full (about 3 minutes on 2 cores)
    python benchmarks/throughput.py --quick    # fewer steps and repeats
    python benchmarks/throughput.py --against f0167c4   # also an older revision, same run

For IPECeiling-v0 and IPECourse-v0 it prints the real-time factor (simulated seconds per second of
the process's CPU time: stepping is single-threaded, and CPU time keeps other load on this shared
machine out of the ratios) of one env with every default on (IPE rays, the physical preset's nuisance
effects, sensors, EKF, controllers) and of the same env on the ideal preset (the wake alone), with their ratio; of a
bare ``mujoco.mj_step(model, data, nstep)`` loop on the same compiled model with the same substeps
and constant controls (rangefinders cast at their compiled rate); their ratio; of bare MuJoCo on the
env's own flight (``mj_step`` from the env's state at each control step, holding the controls and
applied wrench the env ended that step with: a vehicle that moves, tilts and carries a force, which
costs MuJoCo more than one at rest) and the env's ratio to it; and of the native
vector env at 1, 8, 32 and 128 envs (per env and in total). Each figure is the median of several
repeats; each configuration runs in its own process so its peak memory (max RSS) is its own.

The ratios the targets judge (one env against bare MuJoCo, physical against ideal) are measured
*paired*: one process steps the env, the env on the ideal preset and bare MuJoCo in turn, in blocks
of 50 steps, and prints the median over the rounds of each round's ratio. This shared machine's
speed drifts by up to 2x for seconds at a time, so ratios of configurations measured one after the
other in separate processes (the "vs bare" column of the other rows) can be off by tens of percent.
Bare MuJoCo runs as the bindings set it up, with their profiling timer (``mjcb_time``) reading the
clock around every stage; ipe-gym switches it off while it steps (``ipe_gym.mujoco_native``). The
paired run also prints the env against bare MuJoCo with the timer off ("bare untimed", the
like-for-like ratio), and the env's own ``mj_step`` calls alone (the flight stack's compiled phases
inside them, no Python around them) against bare: the most that cutting the Python side could give.

``--against REV`` measures the same configurations of the package as it was at git revision REV
(extracted with ``git archive`` into a temporary folder, run by the same interpreter), interleaved
with the current ones, and prints current / REV per configuration: a before-and-after ratio from
one run. Revisions before the documented-interface native step compiled a model that cast every
ray on every substep, so their bare row is slower; compare the one-env and vector rows.

"vs bare" compares the cost of one vehicle-step: for the vector env it is its total throughput
(vehicle-seconds simulated per second) over bare MuJoCo's single-vehicle throughput, i.e. how fast
each vehicle-step is next to a bare mj_step of one vehicle. (Per-env real time necessarily falls as
1/N on one core, for bare MuJoCo too.)
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

# one env: at least 100x real time and 0.5 of bare MuJoCo (issue #11), 0.8 (issue #16); 32 envs: 0.5
# per vehicle-step; the physical preset (every nuisance effect on, the cf134 default) within 15 % of
# ideal (issue #13)
TARGETS = {
    "single_rtf": 100.0,
    "single_vs_bare": 0.5,
    "single_vs_bare_fast": 0.8,
    "vector32_vs_bare": 0.5,
    "physical_vs_ideal": 0.85,
}
PAIRED_BLOCK = 50  # env steps per block of the paired measurement (2.5 s simulated, about 30 ms)


def _measure(kind: str, env_id: str, n: int, steps: int, repeats: int) -> dict:
    """Run in a child process: real-time factors of ``repeats`` timed runs, and peak RSS."""
    import resource

    import gymnasium as gym
    import mujoco
    import numpy as np

    import ipe_gym  # noqa: F401

    rates = []
    if kind in ("single", "single-ideal"):
        config = {"realism": "ideal"} if kind == "single-ideal" else None
        env = gym.make(env_id, max_episode_steps=None, config=config)
        env.reset(seed=0)
        action = np.zeros(env.action_space.shape, np.float32)
        dt = env.unwrapped.simulator.control_dt
        env.step(action)  # compile (or load the cache) before timing
        for _ in range(repeats):
            env.reset(seed=0)
            start = time.process_time()
            for _ in range(steps):
                env.step(action)
            rates.append(steps * dt / (time.process_time() - start))
    elif kind == "bare":
        env = gym.make(env_id).unwrapped
        model, sim = env.model, env.simulator
        data = mujoco.MjData(model)
        data.qpos[:3] = env.config["scene"]["start"]["position"]
        data.ctrl[:] = sim.hover_thrust / sim.curve.max_thrust
        data.act[:] = data.ctrl
        for _ in range(repeats):
            start = time.process_time()
            for _ in range(steps):
                mujoco.mj_step(model, data, nstep=sim.substeps)
            rates.append(steps * sim.control_dt / (time.process_time() - start))
    elif kind == "paired":
        # one env, the same env on the ideal preset and bare MuJoCo (as in "bare") stepped in turn, in
        # blocks of PAIRED_BLOCK steps, in one process: each round's times see the same state of
        # this shared machine, whose speed was seen to halve for seconds at a time, so the drift that
        # separate processes measure at different moments cancels in the median of the rounds' ratios
        physical = gym.make(env_id, max_episode_steps=None)
        ideal = gym.make(env_id, max_episode_steps=None, config={"realism": "ideal"})
        inner = physical.unwrapped
        model, sim = inner.model, inner.simulator
        data = mujoco.MjData(model)
        data.qpos[:3] = inner.config["scene"]["start"]["position"]
        data.ctrl[:] = sim.hover_thrust / sim.curve.max_thrust
        data.act[:] = data.ctrl
        action = np.zeros(physical.action_space.shape, np.float32)
        timer = _timer_slot()  # MuJoCo's profiling timer (mjcb_time), which the bindings install
        default_timer = timer.value if timer is not None else None
        # the time inside the simulator's mj_step calls (the flight stack's compiled phases
        # included, no Python around them): what one env would cost with no Python at all
        stepping = [0.0]
        timed_inside = hasattr(sim, "_step_vehicles")  # revisions before the native step lack it
        if timed_inside:
            step_vehicles = sim._step_vehicles

            def timed_step_vehicles() -> None:
                start = time.perf_counter()
                step_vehicles()
                stepping[0] += time.perf_counter() - start

            sim._step_vehicles = timed_step_vehicles
        times: dict[str, list[float]] = {k: [] for k in ("single", "single-ideal", "bare", "bare-untimed", "inner")}
        per_episode = max(1, steps // PAIRED_BLOCK)  # reset as often as the "single" runs do
        for r in range(max(1, steps * repeats // PAIRED_BLOCK)):
            if r % per_episode == 0:
                physical.reset(seed=0)
                ideal.reset(seed=0)
                physical.step(action)  # compile (or load the cache) before timing
                ideal.step(action)
            for label, env in (("single", physical), ("single-ideal", ideal)):
                stepping[0] = 0.0
                wall, start = time.perf_counter(), time.process_time()
                for _ in range(PAIRED_BLOCK):
                    env.step(action)
                times[label].append(time.process_time() - start)
                if label == "single":  # the block's CPU time, scaled by the share spent in mj_step
                    times["inner"].append(times[label][-1] * stepping[0] / (time.perf_counter() - wall))
            for label, pointer in (("bare", default_timer), ("bare-untimed", None)):
                if timer is not None:
                    timer.value = pointer
                start = time.process_time()
                for _ in range(PAIRED_BLOCK):
                    mujoco.mj_step(model, data, nstep=sim.substeps)
                times[label].append(time.process_time() - start)
            if timer is not None:
                timer.value = default_timer
        rounds = list(
            zip(
                times["single"],
                times["single-ideal"],
                times["bare"],
                times["bare-untimed"],
                times["inner"],
                strict=True,
            )
        )
        return {
            "single_vs_bare": statistics.median(b / p for p, _, b, _, _ in rounds),
            "ideal_vs_bare": statistics.median(b / i for _, i, b, _, _ in rounds),
            "physical_vs_ideal": statistics.median(i / p for p, i, _, _, _ in rounds),
            "single_vs_untimed_bare": statistics.median(u / p for p, _, _, u, _ in rounds)
            if timer is not None
            else float("nan"),
            "mj_step_vs_bare": statistics.median(b / m for _, _, b, _, m in rounds) if timed_inside else float("nan"),
            "rounds": len(rounds),
        }
    elif kind == "bare-flight":
        # MuJoCo alone on the env's own flight: each control step starts from the state the env
        # had there and holds the controls and applied wrench it ended with, so MuJoCo integrates a
        # moving, tilted vehicle under a force, as in the env, with no ipe-gym code in the loop
        env = gym.make(env_id, max_episode_steps=None)
        env.reset(seed=0)
        sim = env.unwrapped.simulator
        flown, flight = sim.datas[0], []
        action = np.zeros(env.action_space.shape, np.float32)
        for _ in range(steps):
            start = (flown.qpos.copy(), flown.qvel.copy(), flown.act.copy())
            env.step(action)
            flight.append((*start, flown.ctrl.copy(), flown.xfrc_applied.copy()))
        model, data = sim.model, mujoco.MjData(sim.model)
        data.mocap_pos[:], data.mocap_quat[:] = flown.mocap_pos, flown.mocap_quat
        mujoco.set_mjcb_control(None)  # ipe-gym's callback ignores other data, but costs its check
        for _ in range(repeats):
            start = time.process_time()
            for qpos, qvel, act, ctrl, xfrc in flight:
                data.qpos[:], data.qvel[:], data.act[:], data.ctrl[:], data.xfrc_applied[:] = (
                    qpos,
                    qvel,
                    act,
                    ctrl,
                    xfrc,
                )
                mujoco.mj_step(model, data, nstep=sim.substeps)
            rates.append(steps * sim.control_dt / (time.process_time() - start))
    else:
        vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=None)
        vec.reset(seed=0)
        action = np.zeros(vec.action_space.shape, np.float32)
        dt = vec.unwrapped.simulator.control_dt
        vec.step(action)
        for _ in range(repeats):
            vec.reset(seed=0)
            start = time.process_time()
            for _ in range(steps):
                vec.step(action)
            rates.append(steps * dt / (time.process_time() - start))  # per env
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"rate": statistics.median(rates), "rates": rates, "peak_mb": peak_mb}


def _timer_slot():
    """MuJoCo's global ``mjcb_time`` pointer (ctypes), or None where it cannot be reached."""
    import ctypes
    import glob

    import mujoco

    for path in sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))):
        try:
            return ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time")
        except (OSError, ValueError):
            continue
    return None


def _run_child(kind: str, env_id: str, n: int, steps: int, repeats: int, package: str | None = None) -> dict:
    """``_measure`` in a fresh process; ``package``: a folder holding another ``ipe_gym`` to import."""
    code = (
        f"import json, sys; sys.path.insert(0, {repr(sys.path[0])}); import throughput; "
        f"print(json.dumps(throughput._measure({kind!r}, {env_id!r}, {n}, {steps}, {repeats})))"
    )
    env = dict(os.environ)
    if package is not None:
        env["PYTHONPATH"] = package + os.pathsep + env.get("PYTHONPATH", "")
    # run from the package's own folder: "python -c" puts the working folder first on sys.path
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=package)
    if out.returncode != 0:
        raise RuntimeError(f"measuring {kind} {env_id} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _extract_revision(revision: str, folder: Path) -> str:
    """The package at git revision ``revision``, laid out as in the wheel (assets inside ipe_gym)."""
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run(
        ["git", "-C", str(root), "archive", "--format=tar", revision, "ipe_gym", "assets"], capture_output=True
    )
    if result.returncode != 0:
        raise ValueError(f"--against {revision}: git archive failed ({result.stderr.decode().strip()})")
    archive = result.stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "assets").rename(folder / "ipe_gym" / "assets")
    return str(folder)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats (default: off)")
    parser.add_argument("--against", metavar="REV", help="also measure git revision REV, interleaved (default: none)")
    parser.add_argument("--sizes", default="1,8,32,128", help="vector env sizes (default: 1,8,32,128)")
    args = parser.parse_args()
    steps, repeats = (200, 3) if args.quick else (1000, 5)
    try:
        sizes = [int(n) for n in args.sizes.split(",")]
    except ValueError:
        raise ValueError(f"--sizes must be a comma list of whole numbers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 1:
        raise ValueError(f"--sizes must be vector env sizes >= 1, got {args.sizes!r}")
    with tempfile.TemporaryDirectory() as scratch:
        old = _extract_revision(args.against, Path(scratch)) if args.against else None
        return _report(steps, repeats, sizes, old, args.against)


def _report(steps: int, repeats: int, sizes: list[int], old: str | None, revision: str | None) -> int:
    head = f"{'env':<15} {'configuration':<22} {'RTF':>9} {'RTF total':>10} {'vs bare':>8} {'peak MB':>8}"
    print(head + (f" {'RTF ' + revision[:8]:>13} {'now/then':>9}" if old else ""))
    failures = []

    def row(env_id: str, label: str, kind: str, n: int, n_steps: int, bare_rate: float | None) -> dict:
        now = _run_child(kind, env_id, n, n_steps, repeats)
        then = _run_child(kind, env_id, n, n_steps, repeats, old) if old else None
        total = now["rate"] * n
        vs_bare = 1.0 if bare_rate is None else total / bare_rate
        line = f"{env_id:<15} {label:<22} {now['rate']:>9.1f} {total:>10.1f} {vs_bare:>8.2f} {now['peak_mb']:>8.0f}"
        if then is not None:
            line += f" {then['rate']:>13.1f} {now['rate'] / then['rate']:>9.2f}"
        print(line, flush=True)
        return {"rate": now["rate"], "vs_bare": vs_bare}

    for env_id in ("IPECeiling-v0", "IPECourse-v0"):
        bare = row(env_id, "bare mj_step", "bare", 1, steps, None)["rate"]
        flight = row(env_id, "bare, the env's flight", "bare-flight", 1, steps, bare)["rate"]
        single = row(env_id, "one env (gym.make)", "single", 1, steps, bare)
        print(f"{'':<15} {'one env / bare flight':<22} {single['rate'] / flight:>9.2f}", flush=True)
        ideal = row(env_id, "one env, realism ideal", "single-ideal", 1, steps, bare)
        print(f"{'':<15} {'physical / ideal':<22} {single['rate'] / ideal['rate']:>9.2f}", flush=True)
        # the targets' ratios: measured paired, in one process (see _measure's "paired")
        paired = _run_child("paired", env_id, 1, steps, repeats)
        then = _run_child("paired", env_id, 1, steps, repeats, old) if old else None
        single["vs_bare"] = paired["single_vs_bare"]
        for label, key in (
            ("one env / bare, paired", "single_vs_bare"),
            ("one env / bare untimed", "single_vs_untimed_bare"),
            ("its mj_step / bare", "mj_step_vs_bare"),
            ("ideal / bare, paired", "ideal_vs_bare"),
            ("physical / ideal, paired", "physical_vs_ideal"),
        ):
            line = f"{'':<15} {label:<24} {paired[key]:>7.2f}   (median of {paired['rounds']} rounds)"
            if then is not None:
                line += f"   {revision[:8]}: {then[key]:.2f}, now/then {paired[key] / then[key]:.2f}"
            print(line, flush=True)
        if paired["physical_vs_ideal"] < TARGETS["physical_vs_ideal"]:
            failures.append(
                f"{env_id}: physical preset at {paired['physical_vs_ideal']:.2f} of ideal "
                f"< {TARGETS['physical_vs_ideal']} (issue 13)"
            )
        if single["rate"] < TARGETS["single_rtf"]:
            failures.append(
                f"{env_id}: one env {single['rate']:.0f}x real time < {TARGETS['single_rtf']:.0f}x (issue 6: an absolute "
                "rate, set and met on a machine about 2.4x faster than the slow one of benchmarks/README.md)"
            )
        if single["vs_bare"] < TARGETS["single_vs_bare"]:
            failures.append(
                f"{env_id}: one env at {single['vs_bare']:.2f} of bare MuJoCo, paired, < {TARGETS['single_vs_bare']} (issue 11)"
            )
        if single["vs_bare"] < TARGETS["single_vs_bare_fast"]:
            failures.append(
                f"{env_id}: one env at {single['vs_bare']:.2f} of bare MuJoCo, paired, "
                f"< {TARGETS['single_vs_bare_fast']} (issue 16; its mj_step calls alone, with no Python "
                f"around them, are at {paired['mj_step_vs_bare']:.2f})"
            )
        for n in sizes:
            # keep the simulated time per configuration similar: fewer steps for more envs
            vec = row(env_id, f"vector env, {n} envs", "vector", n, max(20, steps // n), bare)
            if n == 32 and vec["vs_bare"] < TARGETS["vector32_vs_bare"]:
                failures.append(
                    f"{env_id}: vector env at 32 envs {vec['vs_bare']:.2f} of bare per env "
                    f"< {TARGETS['vector32_vs_bare']} (issue 6)"
                )
    print("\nRTF: simulated seconds per CPU second, median of", repeats, "repeats; vector RTF is per env.")
    print("targets:", "all met" if not failures else "; ".join(failures))
    return 0 if not failures else 1


if __name__ == "__main__":
    # imported here: a child process of --against imports this file beside an older ipe_gym
    from ipe_gym.cli import run_script

    run_script(main)
