"""Data files of ipe-gym: vehicle MJCF and YAML, scene YAML. Installed as ``ipe_gym.assets``."""
