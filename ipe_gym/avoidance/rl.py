"""Reinforcement-learning baselines with stable-baselines3 on the avoidance tasks: training.

:func:`train_agent` trains PPO or SAC on the native vector env through the adapter of
:mod:`ipe_gym.avoidance.sb3_env` (wrapped in SB3's ``VecMonitor``), and saves the agent in the safe
format of :mod:`ipe_gym.avoidance.agents` beside SB3's own archive. :func:`main` is the command
line of ``examples/train_ppo.py`` and ``examples/train_sac.py``.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.agents import ALGORITHMS, activation_class, describe_policy, require_sb3, save_safe_agent
from ipe_gym.avoidance.encoding import ObservationEncoder
from ipe_gym.avoidance.residual import ResidualBase
from ipe_gym.avoidance.sb3_env import make_sb3_vec_env
from ipe_gym.envs import task_of_env
from ipe_gym.runs import user_error_message


def train_agent(
    algorithm: str,
    env_id: str,
    out: str | Path,
    timesteps: int,
    num_envs: int = 8,
    seed: int = 0,
    oracle: bool = False,
    information_baseline: str | Path | None = None,
    hyperparameters: dict[str, Any] | None = None,
    progress: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    frames: int = 1,
    tensorboard: str | Path | None = None,
    residual: str | None = None,
    models: str | Path | None = None,
    residual_scale: float = 0.5,
    residual_max_speed: float | None = None,
) -> Path:
    """Train a PPO or SAC agent; writes ``<out>/agent.zip`` (SB3's archive), ``agent.pt`` and
    ``agent.json`` (the safe pair the benchmark loads: weights, and encoder, policy settings, env,
    budget), ``learning_curve.csv`` and ``learning_curve.png``. Returns the agent.zip path.
    ``env_kwargs`` go to the env (e.g. ``layout_split="train"`` for a procedural task). ``frames``
    > 1 shows the agent the last ``frames`` encoded observations (SB3's ``VecFrameStack``; zeros
    before an episode's first), a history from which it can read how the signals move.
    ``tensorboard`` is a folder for SB3's own TensorBoard logger: each run writes
    ``<tensorboard>/<out's name>_<n>/`` (n counts up from 1 per run) with SB3's ``rollout/``
    (``ep_rew_mean``, ``ep_len_mean``, ``success_rate``), ``train/`` and ``time/`` scalars, and
    ``rollout/collision_rate``; all but ``train/`` are over the last 100 episodes.
    ``residual`` names a field policy (``pf-temporal``, on ``models``) whose action the agent corrects:
    each vehicle flies the base's action plus ``residual_scale`` times the agent's, and the agent also
    sees the base's action and sensed surfaces (:mod:`ipe_gym.avoidance.residual`);
    ``residual_max_speed`` (m/s) caps the flown speed wherever the base flies slower. Its PPO starts
    with log_std_init -1 (an exploration of 0.37 times the scale about the base) unless
    ``hyperparameters`` set it: SB3's default of 0 would shake the base's flight by half its range."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    if not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be a whole number >= 1, got {timesteps!r}")
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ValueError(f"frames must be a whole number >= 1, got {frames!r}")
    sb3 = require_sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    if tensorboard is not None:
        try:  # what SB3's logger writes with; checked before training, not after the budget
            from torch.utils.tensorboard import SummaryWriter  # noqa: F401
        except ImportError:
            raise ValueError(
                'logging to TensorBoard needs the tensorboard package: pip install "ipe-gym[learning]"'
            ) from None

    out = Path(out)
    if (out / "agent.json").is_file():  # a trained agent, which training again would replace
        raise FileExistsError(f"{out} holds a trained agent: use another --out")
    base = None
    if residual is None and models is not None:
        raise ValueError("models is the residual base's models folder: pass residual= too, or no models")
    if residual is None and residual_max_speed is not None:
        raise ValueError("residual_max_speed caps a residual agent's speed: pass residual= too, or no cap")
    if residual is not None:
        task = task_of_env(env_id)
        if task is None:
            raise ValueError(f"a residual agent trains on an avoidance task's env, and {env_id} is none")
        # resolved, so that agent.json's record works from any folder
        models = None if models is None else Path(models).resolve()
        base = ResidualBase(residual, task, models, scale=residual_scale, n=num_envs, max_speed=residual_max_speed)
    encoder = ObservationEncoder(oracle=oracle, baseline=information_baseline)
    params = {"seed": seed, "device": "cpu", "verbose": 0, **(hyperparameters or {})}
    if tensorboard is not None:
        params["tensorboard_log"] = str(tensorboard)
    if algorithm == "ppo":
        params = {
            "n_steps": 256,
            "batch_size": 256,
            "learning_rate": 3e-4,
            "gamma": 0.99,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [64, 64]},
            **params,
        }
    else:
        # gradient_steps -1: one update per transition collected (8 per vector step on 8 vehicles).
        # With 1, SAC made one update per 8 transitions and at 100k steps still flew out of the arena
        # on the ground task (0 % success); with one per transition it reaches the goal (96 %).
        params = {
            "learning_starts": 2000,
            "batch_size": 256,
            "train_freq": 1,
            "gradient_steps": -1,
            "policy_kwargs": {"net_arch": [64, 64]},
            **params,
        }
    policy_kwargs = dict(params.get("policy_kwargs") or {})
    if base is not None and algorithm == "ppo":
        policy_kwargs.setdefault("log_std_init", -1.0)
    if isinstance(policy_kwargs.get("activation_fn"), str):  # by name, as agent.json stores it
        policy_kwargs["activation_fn"] = activation_class(
            policy_kwargs["activation_fn"], "hyperparameters.policy_kwargs.activation_fn"
        )
    params["policy_kwargs"] = policy_kwargs
    # checked before training, so an unsaveable setting fails in a second, not after the budget
    policy_settings = describe_policy(algorithm, policy_kwargs, bool(params.get("use_sde", False)))
    env_kwargs = dict(env_kwargs or {})
    env = make_sb3_vec_env(env_id, num_envs, encoder, seed=seed, residual=base, **env_kwargs)
    if frames > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        env = VecFrameStack(env, frames)
    out.mkdir(parents=True, exist_ok=True)  # after the checks: a mistake leaves no empty folder
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # small networks: threads cost more than they give, and the env runs beside
    model = (sb3.PPO if algorithm == "ppo" else sb3.SAC)("MlpPolicy", env, **params)
    episodes: list[dict[str, float]] = []

    from tqdm import tqdm

    recent_collisions: deque[float] = deque(maxlen=100)  # the window of SB3's own rollout/ statistics

    class Curve(BaseCallback):
        """Collects finished episodes (VecMonitor's ``episode`` infos) for the learning curve; drives a progress bar."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=timesteps, desc=f"training {algorithm.upper()}", unit="step", disable=not progress)

        def _on_training_end(self) -> None:
            self.bar.close()

        def _on_step(self) -> bool:
            self.bar.update(min(self.training_env.num_envs, timesteps - self.bar.n))  # the bar's total
            ended = False
            for info in self.locals["infos"]:
                if "episode" in info:
                    episodes.append(
                        {
                            "timestep": self.num_timesteps,
                            "return": float(info["episode"]["r"]),
                            "length": int(info["episode"]["l"]),
                            "success": float(info["is_success"]),
                            "collision": float(info["collision"]),
                        }
                    )
                    recent_collisions.append(float(info["collision"]))
                    ended = True
            if ended:  # SB3 logs the success rate; the collision rate beside it (kept until the next dump)
                self.logger.record("rollout/collision_rate", float(np.mean(recent_collisions)))
            return True

    started = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=Curve(), tb_log_name=out.name or algorithm)
    elapsed = time.perf_counter() - started
    env.close()
    agent = out / "agent.zip"
    model.save(out / "agent.tmp.zip")
    (out / "agent.tmp.zip").replace(agent)  # atomic: a crash leaves no half-written agent
    meta = {
        "algorithm": algorithm,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "task": task_of_env(env_id),
        "frames": frames,
        "timesteps": timesteps,
        "num_envs": num_envs,
        "seed": seed,
        "encoder": encoder.describe(),
        "residual": None if base is None else base.describe(),
        **save_safe_agent(model, out, algorithm, policy_settings),
        "train_seconds": round(elapsed, 1),
        "episodes": len(episodes),
        "hyperparameters": {k: v for k, v in params.items() if k != "policy_kwargs"},
    }
    write_bytes(out / "agent.json", json.dumps(meta, indent=2, default=str).encode())
    _write_curve(out, episodes, f"{algorithm.upper()} on {env_id} ({timesteps} steps, {num_envs} envs)")
    return agent


def _write_curve(out: Path, episodes: Sequence[dict[str, float]], title: str) -> None:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=["timestep", "return", "length", "success", "collision"])
    writer.writeheader()
    writer.writerows(episodes)
    write_bytes(out / "learning_curve.csv", text.getvalue().encode())
    if not episodes:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([e["timestep"] for e in episodes])
    window = max(1, len(episodes) // 20)

    def trailing_mean(values: np.ndarray) -> np.ndarray:
        """Mean of the last ``window`` episodes (fewer at the start), one value per episode."""
        total = np.cumsum(np.concatenate([[0.0], values]))
        k = np.arange(1, len(values) + 1)
        start = np.maximum(0, k - window)
        return (total[k] - total[start]) / (k - start)

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    returns = np.array([e["return"] for e in episodes])
    top.plot(steps, returns, ".", alpha=0.25, ms=3)
    top.plot(steps, trailing_mean(returns), "k-", label=f"mean of the last {window} episodes")
    top.set_ylabel("episode return")
    top.legend()
    top.set_title(title)
    bottom.plot(steps, trailing_mean(np.array([e["success"] for e in episodes])), label="success")
    bottom.plot(steps, trailing_mean(np.array([e["collision"] for e in episodes])), label="collision")
    bottom.set_ylabel(f"rate (last {window} episodes)")
    bottom.set_xlabel("environment steps")
    bottom.set_ylim(-0.05, 1.05)
    bottom.legend()
    fig.savefig(out / "learning_curve.png", dpi=120)
    plt.close(fig)


# the documented training budgets of the examples: (timesteps, vehicles in the vector env)
BUDGETS = {"ppo": (300_000, 16), "sac": (100_000, 8)}


def main(algorithm: str, argv: Sequence[str] | None = None) -> Path:
    """The command line of ``examples/train_ppo.py`` and ``examples/train_sac.py``."""
    import argparse

    from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS
    from ipe_gym.layout_config import SPLITS

    timesteps, envs = BUDGETS[algorithm]
    prog = f"train_{algorithm}.py"  # the example script's name, as its error lines say
    parser = argparse.ArgumentParser(prog=prog, description=f"Train a {algorithm.upper()} agent on an avoidance task.")
    parser.add_argument("--task", default="ground", choices=sorted(TASK_IDS), help="avoidance task (default: ground)")
    parser.add_argument(
        "--timesteps", type=int, default=timesteps, help=f"environment steps to train for (default: {timesteps})"
    )
    parser.add_argument("--envs", type=int, default=envs, help=f"vehicles in the vector env (default: {envs})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the vehicles and the networks (default: 0)")
    parser.add_argument(
        "--oracle", action="store_true", help="also observe the true distances (reference agent; default: off)"
    )
    parser.add_argument(
        "--information", default=None, help="baseline JSON: add the motor commands' information (default: none)"
    )
    parser.add_argument(
        "--split",
        choices=SPLITS,
        default=None,
        help="a procedural task's layouts to train on (default train; the benchmark tests on test)",
    )
    parser.add_argument(
        "--difficulty", type=int, default=None, help="a procedural task's difficulty (default the scene's)"
    )
    parser.add_argument(
        "--frames", type=int, default=1, help="observations the agent sees at once (history; default 1)"
    )
    parser.add_argument("--net", default="64,64", help="hidden layer widths of the MLP (default 64,64)")
    parser.add_argument(
        "--gamma",
        type=float,
        default=None,
        help="discount factor, in (0, 1]; 0.99 looks about 5 s ahead at 20 Hz, 0.999 about 50 s (default 0.99)",
    )
    parser.add_argument(
        "--residual",
        default=None,
        metavar="POLICY",
        help="train a correction to this field policy's action, e.g. pf-temporal (needs --models; default: none)",
    )
    parser.add_argument("--models", default=None, help="models folder of the --residual policy's estimator")
    parser.add_argument(
        "--residual-scale",
        type=float,
        default=None,
        help="share of the agent's action added to the base's, in normalised action units (default 0.5)",
    )
    parser.add_argument(
        "--residual-max-speed",
        type=float,
        default=None,
        metavar="M",
        help="m/s: fly no faster than this or the base, whichever is faster, so the agent steers the base "
        "but does not outrun it (pf-temporal approaches at 0.10; default: no cap)",
    )
    parser.add_argument("--out", default=None, help=f"default: runs/agents/{algorithm}_<task>[_oracle]")
    parser.add_argument(
        "--tensorboard",
        default=None,
        metavar="DIR",
        help="also log training to TensorBoard through SB3's logger, into DIR/<out's name>_<n>/ "
        "(view with: tensorboard --logdir DIR; default: no TensorBoard log)",
    )
    args = parser.parse_args(argv)
    suffix = ("_oracle" if args.oracle else "") + (f"_residual_{args.residual}" if args.residual else "")
    out = args.out or f"runs/agents/{algorithm}_{args.task}{suffix}"
    try:
        net = [int(width) for width in args.net.split(",")]
        if not net or min(net) < 1:
            raise ValueError
    except ValueError:
        parser.exit(2, f"{prog}: error: --net must be a comma list of positive widths, got {args.net!r}\n")
    if args.gamma is not None and not 0.0 < args.gamma <= 1.0:
        parser.exit(2, f"{prog}: error: --gamma must lie in (0, 1], got {args.gamma!r}\n")
    if args.models is not None and args.residual is None:
        parser.exit(2, f"{prog}: error: --models is the --residual policy's models folder: pass --residual too\n")
    if args.residual_scale is not None and args.residual is None:
        parser.exit(2, f"{prog}: error: --residual-scale scales a residual agent's action: pass --residual too\n")
    if args.residual_max_speed is not None and args.residual is None:
        parser.exit(2, f"{prog}: error: --residual-max-speed caps a residual agent: pass --residual too\n")
    env_kwargs = {}
    if args.task in LAYOUT_TASKS:
        env_kwargs = {
            "layout_split": args.split or "train",
            **({} if args.difficulty is None else {"difficulty": args.difficulty}),
        }
    elif args.split is not None or args.difficulty is not None:
        parser.exit(
            2, f"{prog}: error: --split and --difficulty apply to the procedural tasks ({', '.join(LAYOUT_TASKS)})\n"
        )
    try:
        path = train_agent(
            algorithm,
            TASK_IDS[args.task],
            out,
            args.timesteps,
            num_envs=args.envs,
            seed=args.seed,
            oracle=args.oracle,
            information_baseline=args.information,
            env_kwargs=env_kwargs,
            frames=args.frames,
            hyperparameters={
                "policy_kwargs": {"net_arch": net},
                **({} if args.gamma is None else {"gamma": args.gamma}),
            },
            tensorboard=args.tensorboard,
            residual=args.residual,
            models=args.models,
            residual_scale=0.5 if args.residual_scale is None else args.residual_scale,
            residual_max_speed=args.residual_max_speed,
        )
    except (ValueError, OSError) as exc:  # a user's mistake (a path too): one line, like the ipe-gym command
        parser.exit(2, f"{prog}: error: {user_error_message(exc)}\n")
    print(f"wrote {path}, agent.pt, agent.json and the learning curve beside it")
    if args.tensorboard:
        print(f"TensorBoard log under {args.tensorboard} (tensorboard --logdir {args.tensorboard})")
    return path
