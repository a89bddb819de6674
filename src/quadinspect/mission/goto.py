"""The mission baselines' waypoint driver: a waypoint → a velocity command for the model-based
expert (:class:`~quadinspect.motion.controller.LocomotionController`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadinspect.motion.controller_config import GaitCommand


@dataclass(kw_only=True)
class GoToConfig:
    """Turning a waypoint into a velocity command (the mission baselines' expert driver)."""

    max_speed_mps: float = 0.5
    """Forward speed far from the target (m/s)."""
    max_yaw_rate_radps: float = 1.0
    """Yaw-rate limit (rad/s)."""
    yaw_gain_per_s: float = 2.0
    """Yaw rate per radian of heading error (1/s)."""
    turn_in_place_rad: float = 0.9
    """Heading error (rad) above which the robot turns on the spot instead of walking."""
    slow_radius_m: float = 0.6
    """Distance (m) inside which the speed ramps down linearly toward the target."""
    reached_radius_m: float = 0.5
    """Distance (m) at which the target counts as reached (paper: 0.5 m) and the command is zero."""


def go_to(
    position: np.ndarray, yaw: float, target: np.ndarray, config: GoToConfig | None = None
) -> tuple[GaitCommand, bool]:
    """Velocity command steering a robot at ``position`` (x, y, world m) with heading ``yaw`` (rad)
    toward ``target`` (x, y); returns the command and whether the target is reached."""
    cfg = config or GoToConfig()
    delta = np.asarray(target[:2], dtype=np.float64) - np.asarray(position[:2], dtype=np.float64)
    dist = float(np.hypot(delta[0], delta[1]))
    if dist < cfg.reached_radius_m:
        return GaitCommand(gait="walk", vx=0.0, vy=0.0, wz=0.0), True
    err = math.remainder(math.atan2(delta[1], delta[0]) - yaw, math.tau)
    wz = max(-cfg.max_yaw_rate_radps, min(cfg.max_yaw_rate_radps, cfg.yaw_gain_per_s * err))
    if abs(err) > cfg.turn_in_place_rad:
        return GaitCommand(gait="spin", vx=0.0, wz=wz), False
    speed = cfg.max_speed_mps * min(1.0, dist / cfg.slow_radius_m) * math.cos(err)
    return GaitCommand(gait="walk", vx=speed, wz=wz), False
