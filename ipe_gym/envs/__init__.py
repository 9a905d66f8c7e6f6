"""Gymnasium envs of ipe-gym; ``import ipe_gym`` registers their ids."""

from ipe_gym.envs.base import ACTION_MODES, OBSERVATION_KEYS, IPEEnv
from ipe_gym.envs.ceiling import IPECeilingEnv
from ipe_gym.envs.ceiling_sim import IPECeilingSimEnv
from ipe_gym.envs.course import IPECourseEnv
from ipe_gym.envs.ground import IPEGroundEnv
from ipe_gym.envs.maze import IPEMazeEnv
from ipe_gym.envs.wall import IPEWallEnv

# id -> (entry point, episode length in control steps at 20 Hz)
ENV_IDS: dict[str, tuple[str, int]] = {
    "IPEGround-v0": ("ipe_gym.envs.ground:IPEGroundEnv", 1200),
    "IPECeiling-v0": ("ipe_gym.envs.ceiling:IPECeilingEnv", 1200),
    "IPEWall-v0": ("ipe_gym.envs.wall:IPEWallEnv", 1200),
    "IPECeilingSim-v0": ("ipe_gym.envs.ceiling_sim:IPECeilingSimEnv", 6000),
    "IPECourse-v0": ("ipe_gym.envs.course:IPECourseEnv", 2400),
    "IPEMaze-v0": ("ipe_gym.envs.maze:IPEMazeEnv", 2400),
}


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium as gym

    for env_id, (entry_point, steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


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
    "IPEWallEnv",
    "register_envs",
]
