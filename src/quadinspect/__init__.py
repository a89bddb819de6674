"""quadinspect: multi-level locomotion learning for highway inspection with a Unitree Go2 in MuJoCo."""

__version__ = "0.1.0"
