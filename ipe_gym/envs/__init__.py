"""Gymnasium envs of ipe-gym; ``import ipe_gym`` registers their ids."""

from ipe_gym.envs.base import ACTION_MODES, OBSERVATION_KEYS, IPEEnv
from ipe_gym.envs.ceiling import IPECeilingEnv
from ipe_gym.envs.ceiling_avoid import IPECeilingAvoidEnv
from ipe_gym.envs.ceiling_sim import IPECeilingSimEnv
from ipe_gym.envs.course import IPECourseEnv
from ipe_gym.envs.ground import IPEGroundEnv
from ipe_gym.envs.ground_avoid import IPEGroundAvoidEnv
from ipe_gym.envs.maze import IPEMazeEnv
from ipe_gym.envs.procedural import IPEProceduralEnv
from ipe_gym.envs.vector import IPEVectorEnv
from ipe_gym.envs.wall import IPEWallEnv
from ipe_gym.envs.wall_avoid import IPEWallAvoidEnv

# id -> (entry point, scene, episode length in control steps at 20 Hz)
ENV_IDS: dict[str, tuple[str, str, int]] = {
    "IPEGround-v0": ("ipe_gym.envs.ground:IPEGroundEnv", "ground", 1200),
    "IPECeiling-v0": ("ipe_gym.envs.ceiling:IPECeilingEnv", "ceiling", 1200),
    "IPEWall-v0": ("ipe_gym.envs.wall:IPEWallEnv", "wall", 1200),
    "IPECeilingSim-v0": ("ipe_gym.envs.ceiling_sim:IPECeilingSimEnv", "ceiling_sim", 6000),
    "IPECourse-v0": ("ipe_gym.envs.course:IPECourseEnv", "course", 2400),
    "IPEMaze-v0": ("ipe_gym.envs.maze:IPEMazeEnv", "maze", 2400),
    "IPEGroundAvoid-v0": ("ipe_gym.envs.ground_avoid:IPEGroundAvoidEnv", "ground_avoid", 1200),
    "IPECeilingAvoid-v0": ("ipe_gym.envs.ceiling_avoid:IPECeilingAvoidEnv", "ceiling_avoid", 1200),
    "IPEWallAvoid-v0": ("ipe_gym.envs.wall_avoid:IPEWallAvoidEnv", "wall_avoid", 1200),
    "IPEProcedural-v0": ("ipe_gym.envs.procedural:IPEProceduralEnv", "procedural", 1600),
}
# ids with a goal task (reward, success): the avoidance benchmark's tasks
TASK_IDS = {
    "ground": "IPEGroundAvoid-v0",
    "ceiling": "IPECeilingAvoid-v0",
    "wall": "IPEWallAvoid-v0",
    "course": "IPECourse-v0",
    "maze": "IPEMaze-v0",
    "procedural": "IPEProcedural-v0",
}
#: tasks whose layouts are drawn per episode from a train or a test split (ipe_gym.layouts)
LAYOUT_TASKS = ("procedural",)


def task_of_env(env_id: str) -> str | None:
    """The benchmark task whose env is ``env_id``; None for a sensing env (no goal task)."""
    return next((task for task, task_env in TASK_IDS.items() if task_env == env_id), None)


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent); each has a native vector entry point."""
    import gymnasium as gym

    for env_id, (entry_point, scene, steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=steps,
                vector_entry_point="ipe_gym.envs.vector:IPEVectorEnv",
                kwargs={"scene": scene},
            )


__all__ = [
    "ACTION_MODES",
    "ENV_IDS",
    "OBSERVATION_KEYS",
    "IPECeilingAvoidEnv",
    "IPECeilingEnv",
    "IPECeilingSimEnv",
    "IPECourseEnv",
    "IPEEnv",
    "IPEGroundAvoidEnv",
    "IPEGroundEnv",
    "IPEMazeEnv",
    "IPEProceduralEnv",
    "IPEVectorEnv",
    "IPEWallAvoidEnv",
    "IPEWallEnv",
    "LAYOUT_TASKS",
    "TASK_IDS",
    "register_envs",
    "task_of_env",
]
