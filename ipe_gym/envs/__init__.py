"""Gymnasium envs of ipe-gym; ``import ipe_gym`` registers their ids."""

from ipe_gym.envs.base import ACTION_MODES, OBSERVATION_KEYS, IPEEnv
from ipe_gym.envs.ceiling import IPECeilingEnv
from ipe_gym.envs.ceiling_sim import IPECeilingSimEnv
from ipe_gym.envs.course import IPECourseEnv
from ipe_gym.envs.ground import IPEGroundEnv
from ipe_gym.envs.maze import IPEMazeEnv
from ipe_gym.envs.vector import IPEVectorEnv
from ipe_gym.envs.wall import IPEWallEnv

# id -> (entry point, scene, episode length in control steps at 20 Hz)
ENV_IDS: dict[str, tuple[str, str, int]] = {
    "IPEGround-v0": ("ipe_gym.envs.ground:IPEGroundEnv", "ground", 1200),
    "IPECeiling-v0": ("ipe_gym.envs.ceiling:IPECeilingEnv", "ceiling", 1200),
    "IPEWall-v0": ("ipe_gym.envs.wall:IPEWallEnv", "wall", 1200),
    "IPECeilingSim-v0": ("ipe_gym.envs.ceiling_sim:IPECeilingSimEnv", "ceiling_sim", 6000),
    "IPECourse-v0": ("ipe_gym.envs.course:IPECourseEnv", "course", 2400),
    "IPEMaze-v0": ("ipe_gym.envs.maze:IPEMazeEnv", "maze", 2400),
}


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent); each has a native vector entry point."""
    import gymnasium as gym

    for env_id, (entry_point, scene, steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps,
                         vector_entry_point="ipe_gym.envs.vector:IPEVectorEnv", kwargs={"scene": scene})


__all__ = [
    "ACTION_MODES",
    "ENV_IDS",
    "OBSERVATION_KEYS",
    "IPECeilingEnv",
    "IPECeilingSimEnv",
    "IPECourseEnv",
    "IPEEnv",
    "IPEGroundEnv",
    "IPEMazeEnv",
    "IPEVectorEnv",
    "IPEWallEnv",
    "register_envs",
]
