"""Simulation throughput: one env, bare MuJoCo, and the native vector env, in one run.

    python benchmarks/throughput.py            # full (about 3 minutes on 2 cores)
    python benchmarks/throughput.py --quick    # fewer steps and repeats

For IPECeiling-v0 and IPECourse-v0 it prints the real-time factor (simulated seconds per wall-clock
second) of one env with every default on (IPE rays, wake noise, sensors, EKF, controllers); of a
bare ``mujoco.mj_step(model, data, nstep)`` loop on the same compiled model with the same substeps
and constant controls (rangefinders on every step, as compiled); their ratio; and of the native
vector env at 1, 8, 32 and 128 envs (per env and in total). Each figure is the median of several
repeats; each configuration runs in its own process so its peak memory (max RSS) is its own.

"vs bare" compares the cost of one vehicle-step: for the vector env it is its total throughput
(vehicle-seconds simulated per second) over bare MuJoCo's single-vehicle throughput, i.e. how fast
each vehicle-step is next to a bare mj_step of one vehicle. (Per-env real time necessarily falls as
1/N on one core, for bare MuJoCo too.)
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

TARGETS = {"single_rtf": 100.0, "single_vs_bare": 0.25, "vector32_vs_bare": 0.5}


def _measure(kind: str, env_id: str, n: int, steps: int, repeats: int) -> dict:
    """Run in a child process: real-time factors of ``repeats`` timed runs, and peak RSS."""
    import resource

    import gymnasium as gym
    import mujoco
    import numpy as np

    import ipe_gym  # noqa: F401

    rates = []
    if kind == "single":
        env = gym.make(env_id, max_episode_steps=None)
        env.reset(seed=0)
        action = np.zeros(env.action_space.shape, np.float32)
        dt = env.unwrapped.simulator.control_dt
        env.step(action)  # compile (or load the cache) before timing
        for _ in range(repeats):
            env.reset(seed=0)
            start = time.perf_counter()
            for _ in range(steps):
                env.step(action)
            rates.append(steps * dt / (time.perf_counter() - start))
    elif kind == "bare":
        env = gym.make(env_id).unwrapped
        model, sim = env.model, env.simulator
        data = mujoco.MjData(model)
        data.qpos[:3] = env.config["scene"]["start"]["position"]
        data.ctrl[:] = sim.hover_thrust / sim.curve.max_thrust
        data.act[:] = data.ctrl
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(model, data, nstep=sim.substeps)
            rates.append(steps * sim.control_dt / (time.perf_counter() - start))
    else:
        vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=None)
        vec.reset(seed=0)
        action = np.zeros(vec.action_space.shape, np.float32)
        dt = vec.unwrapped.simulator.control_dt
        vec.step(action)
        for _ in range(repeats):
            vec.reset(seed=0)
            start = time.perf_counter()
            for _ in range(steps):
                vec.step(action)
            rates.append(steps * dt / (time.perf_counter() - start))  # per env
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"rate": statistics.median(rates), "rates": rates, "peak_mb": peak_mb}


def _run_child(kind: str, env_id: str, n: int, steps: int, repeats: int) -> dict:
    code = (f"import json, sys; sys.path.insert(0, {repr(sys.path[0])}); import throughput; "
            f"print(json.dumps(throughput._measure({kind!r}, {env_id!r}, {n}, {steps}, {repeats})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    args = parser.parse_args()
    steps, repeats = (200, 3) if args.quick else (1000, 5)
    sizes = (1, 8, 32, 128)
    print(f"{'env':<15} {'configuration':<22} {'RTF':>9} {'RTF total':>10} {'vs bare':>8} {'peak MB':>8}")
    failures = []
    for env_id in ("IPECeiling-v0", "IPECourse-v0"):
        bare = _run_child("bare", env_id, 1, steps, repeats)
        single = _run_child("single", env_id, 1, steps, repeats)
        print(f"{env_id:<15} {'bare mj_step':<22} {bare['rate']:>9.1f} {bare['rate']:>10.1f} {1.0:>8.2f} {bare['peak_mb']:>8.0f}")
        ratio = single["rate"] / bare["rate"]
        print(f"{env_id:<15} {'one env (gym.make)':<22} {single['rate']:>9.1f} {single['rate']:>10.1f} {ratio:>8.2f} {single['peak_mb']:>8.0f}")
        if single["rate"] < TARGETS["single_rtf"]:
            failures.append(f"{env_id}: one env {single['rate']:.0f}x real time < {TARGETS['single_rtf']:.0f}x")
        if ratio < TARGETS["single_vs_bare"]:
            failures.append(f"{env_id}: one env at {ratio:.2f} of bare MuJoCo < {TARGETS['single_vs_bare']}")
        for n in sizes:
            # keep the simulated time per configuration similar: fewer steps for more envs
            vec = _run_child("vector", env_id, n, max(20, steps // n), repeats)
            vs_bare = vec["rate"] * n / bare["rate"]  # per vehicle-step, see the module docstring
            label = f"vector env, {n} envs"
            print(f"{env_id:<15} {label:<22} {vec['rate']:>9.1f} {vec['rate'] * n:>10.1f} {vs_bare:>8.2f} {vec['peak_mb']:>8.0f}")
            if n == 32 and vs_bare < TARGETS["vector32_vs_bare"]:
                failures.append(f"{env_id}: vector env at 32 envs {vs_bare:.2f} of bare per env < {TARGETS['vector32_vs_bare']}")
    print("\nRTF: simulated seconds per wall-clock second, median of", repeats, "repeats; vector RTF is per env.")
    print("targets:", "all met" if not failures else "; ".join(failures))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
