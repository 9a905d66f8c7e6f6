"""Where each policy meets the course's ceiling feature, and what the temporal estimator reads over
the platform before it: the tables of docs/temporal/report.md, "What the course's collisions hit".

    python examples/course_feature_height.py runs/models49 --seeds 0-39

For each seed and policy it flies one course episode and records the height at which the vehicle
crosses ``AHEAD`` m before the feature's near edge, as the height below the plate's lower face
(negative: above it, so over the plate). It prints, per policy, the median and quartiles of that
height, its median over the successes and over the rest, the success rate and the share of
episodes that reach the edge at all.

Over the platform, from goal 1 to the platform's end (the scene's values; the 3 cm reset jitter is
left out), it prints the true ground distance and, for a policy on the temporal estimator, the
estimator's median and the bound the field uses (``k`` sigmas down), all in rotor radii, and the
share of those steps on which the given ceiling is within its push range (eq. (15)'s r + s).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import seed_list

AHEAD = 0.05  # m before the feature's near edge: the rotors reach the edge about a rotor arm later


def quartiles(values: np.ndarray, scale: float = 1.0, digits: int = 0, sign: str = "+") -> str:
    """'median [q1, q3]' of the finite values, times ``scale`` (``sign`` "": no plus sign)."""
    values = values[np.isfinite(values)] * scale
    if values.size == 0:
        return "-"
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    spec = f"{sign}.{digits}f"
    return f"{med:{spec}} [{q1:{spec}}, {q3:{spec}}]"


def fly(models: str, policy_name: str, seeds: Sequence[int], config: str | None) -> dict[str, np.ndarray]:
    """One course episode per seed: the crossing heights (m, NaN: never reached), the outcomes and
    the per-step values over the platform (true ground, median, bound, ceiling within reach)."""
    import gymnasium as gym
    import mujoco

    from ipe_gym.avoidance.episodes import task_config, task_env_info
    from ipe_gym.avoidance.policies import make_policy
    from ipe_gym.avoidance.potential_field import load_avoidance_config

    policy = make_policy(policy_name, "course", task_env_info("course"), models=models, config=config)
    channels = list(task_config("course")["observations"]["channels"])
    channels += [c for c in getattr(policy, "sensing_channels", ()) if c not in channels]
    env = gym.make("IPECourse-v0", oracle=True, config={"observations": {"channels": channels}})
    base = env.unwrapped
    scene = base.config["scene"]
    feature = next(i for i, o in enumerate(scene["obstacles"]) if o["type"] == "ceiling_feature")
    ramp = next(o for o in scene["obstacles"] if o["type"] == "ramp")
    platform = (scene["goals"][0][0], ramp["start"][0] + ramp["length"] + ramp["platform_length"])
    repulsion = load_avoidance_config(config)["repulsion"]["ceiling"]
    ceiling_reach = repulsion["r"] + repulsion["s"]
    model, data = base.simulator.model, base.simulator.datas[0]
    plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{feature}_ceiling_feature")
    source = getattr(policy, "source", None)
    heights, ends, over = [], [], []
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        policy.reset(observation, info)
        mujoco.mj_forward(model, data)  # the plate where this reset put it
        edge = data.geom_xpos[plate][0] - model.geom_size[plate][0]
        lower_face = data.geom_xpos[plate][2] - model.geom_size[plate][2]
        crossing, done, ended = np.nan, False, False
        while not done:
            action = policy.act(observation)
            x, z = info["position"][0], info["position"][2]
            estimate = getattr(source, "last", None)
            if platform[0] < x < platform[1]:
                median = bound = np.nan
                if estimate is not None:
                    median = min(float(estimate.bound(0.0)[0, 0]), estimate.d_cap)
                    bound = min(float(estimate.bound(-source.k)[0, 0]), estimate.d_cap)
                ceiling = getattr(policy, "last", None)
                near = ceiling is not None and ceiling.ceiling < ceiling_reach
                over.append((info["d_ground"], median, bound, float(near)))
            if np.isnan(crossing) and x >= edge - AHEAD:
                crossing = lower_face - z
            observation, _, ended, truncated, info = env.step(action)
            done = ended or truncated
        heights.append(crossing)
        ends.append("success" if info.get("is_success") else ("collision" if ended else "time-out"))
    env.close()
    columns = np.array(over, dtype=float).reshape(-1, 4)
    return {
        "height": np.array(heights),
        "end": np.array(ends),
        "true": columns[:, 0],
        "median": columns[:, 1],
        "bound": columns[:, 2],
        "ceiling_near": columns[:, 3],
        "radius": np.array(base.rotor_radius),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", help="an 'ipe-gym models' folder with a temporal estimator")
    parser.add_argument(
        "--seeds", type=seed_list, default="0-39", help="course seeds, '0-39' or '3,5,8' (default: 0-39, tuning seeds)"
    )
    parser.add_argument(
        "--policies", default="pf-oracle,pf-temporal", help="comma-separated (default: pf-oracle,pf-temporal)"
    )
    parser.add_argument("--config", default=None, help="avoidance config overrides (YAML), as ipe-gym benchmark's")
    args = parser.parse_args()
    from ipe_gym.avoidance.episodes import task_env_info
    from ipe_gym.avoidance.policies import make_policy

    policies = [name.strip() for name in args.policies.split(",")]
    for name in policies:  # a policy that cannot be built (a blank name, no estimator) fails before the table
        make_policy(name, "course", task_env_info("course"), models=args.models, config=args.config)
    seeds = args.seeds
    listed = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ",".join(map(str, seeds))
    print(f"course, seeds {listed}: height {AHEAD * 1000:.0f} mm before the feature's edge, below its lower face (mm)")
    print()
    print("| policy | median [quartiles] | successes | the others | success | reaches the edge |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    flown = {name: fly(args.models, name, seeds, args.config) for name in policies}
    for name, run in flown.items():
        h, won = run["height"], run["end"] == "success"
        print(
            f"| {name} | {quartiles(h, 1000)} | {quartiles(h[won], 1000).split(' ')[0]} "
            f"| {quartiles(h[~won], 1000).split(' ')[0]} | {won.mean():.0%} | {np.isfinite(h).mean():.0%} |"
        )
    print()
    print("Over the platform (rotor radii): true ground, the estimator's median and the field's bound;")
    print("the share of steps with the given ceiling within its push range")
    print()
    print("| policy | steps | true ground | median | bound | ceiling within reach |")
    print("| --- | ---: | --- | --- | --- | ---: |")
    for name, run in flown.items():
        r = float(run["radius"])
        print(
            f"| {name} | {len(run['true'])} | {quartiles(run['true'], 1 / r, 2, '')} "
            f"| {quartiles(run['median'], 1 / r, 2, '')} | {quartiles(run['bound'], 1 / r, 2, '')} "
            f"| {run['ceiling_near'].mean():.2f} |"
        )


if __name__ == "__main__":
    run_script(main)
