"""The mission's rules as settings: :class:`MissionConfig`, the kinds of failed attempt, the draw of
the critical points and the checks of a config and a route (see :mod:`quadinspect.mission.runner`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.mission.respawn import RespawnConfig
from quadinspect.sim.world import SITE_FRICTION

FAILURES: tuple[str, ...] = ("fall", "timeout", "out_of_site", "nan_action", "controller_error", "diverged")
"""Kinds of failed attempt; each one is a reset."""


@dataclass(kw_only=True)
class MissionConfig:
    """Rules and measurement settings of a mission (see :mod:`quadinspect.mission.runner`)."""

    reach_radius_m: float = 0.5
    """A target is reached within this horizontal distance of the base (m). Paper: 0.5."""
    critical_fraction: float = 0.1
    """Share of route points drawn as critical points (hazards). Paper: 10 %. At least one is drawn."""
    seed: int = 0
    """Seed of the critical-point draw."""
    max_steps_between_points: int = 1000
    """Policy steps allowed for one attempt at a target before it fails (timeout). Paper: 1000."""
    max_consecutive_failures: int = 5
    """Failed attempts in a row after which the target is skipped. Paper: 5."""
    carry_past_skipped: bool = True
    """After a skip the robot respawns at the skipped point (its nearest safe spot), as an operator would
    carry it past the hazard, instead of where it last stood. The paper is silent; staying put trapped
    every full 120 m baseline in the drainage ditch: the blind experts fell in at x ≈ 12.5 m, could not
    climb its 26° banks, and failed the remaining ≈ 527 points five times each (8.5–8.9 % coverage,
    ≈ 2680 resets). Carried respawns are events (``carried``) and add nothing to path or coverage."""
    speed_mps: float = 2.0
    """Desired speed sent with every command (m/s). Paper: 2."""
    friction: float = SITE_FRICTION
    """Sliding friction of the robot's feet, which carry contact priority over the ground (-). Paper: 0.7."""
    policy_dt_s: float = 0.01
    """One policy step (s): the controller is called at 100 Hz, the PD runs every 2 ms physics step."""
    fall_tilt_deg: float = 60.0
    """A fall: the base's up axis tilted more than this from vertical (deg)."""
    fall_height_fraction: float = 0.5
    """A fall: the base lower than this fraction of the stand height above the terrain under it."""
    max_speed_mps: float = 50.0
    """Divergence: base speed above this (m/s); no legged gait gets near it."""
    sensing_radius_m: float = 2.5
    """Radius of the sensor footprint (m): half the 5 m grid cell the paper sized by perception range."""
    eye_height_m: float = 0.1
    """Height of the line-of-sight origin above the base (m)."""
    hazard_height_m: float = 0.05
    """Height of a hazard above the surface at its critical point (m)."""
    log_hz: float = 20.0
    """Trajectory sample rate (Hz); path length and detection are measured on these samples."""
    max_waypoints: int | None = None
    """Use only the first N route points (quick runs, tests); None: the whole route."""
    max_sim_time_s: float | None = None
    """Stop after this much simulated time, leaving the rest 'not_attempted'; None: no limit."""
    respawn: RespawnConfig = field(default_factory=RespawnConfig)
    """Where resets put the robot."""


def validate(cfg: MissionConfig, waypoints: np.ndarray) -> None:
    """Raise a clear :class:`QuadinspectError` for a config or route no mission can run on."""
    checks = [
        (cfg.reach_radius_m > 0, "reach_radius_m must be > 0"),
        (0 <= cfg.critical_fraction <= 1, "critical_fraction must be in [0, 1]"),
        (cfg.max_steps_between_points >= 1, "max_steps_between_points must be >= 1"),
        (cfg.max_consecutive_failures >= 1, "max_consecutive_failures must be >= 1"),
        (cfg.speed_mps > 0, "speed_mps must be > 0"),
        (cfg.policy_dt_s > 0, "policy_dt_s must be > 0"),
        (cfg.log_hz > 0, "log_hz must be > 0"),
        (cfg.max_waypoints is None or cfg.max_waypoints >= 1, "max_waypoints must be >= 1"),
    ]
    for ok, msg in checks:
        if not ok:
            raise QuadinspectError(f"mission config: {msg}")
    if waypoints.ndim != 2 or waypoints.shape[1] != 2 or len(waypoints) == 0:
        raise QuadinspectError(f"route: waypoints must be a non-empty [N, 2] array, got shape {waypoints.shape}")
    if not np.all(np.isfinite(waypoints)):
        raise QuadinspectError("route: waypoints contain NaN or Inf")


def critical_points(n: int, fraction: float, seed: int) -> np.ndarray:
    """Sorted indices of the critical points among ``n`` route points (at least one when fraction > 0)."""
    k = 0 if fraction <= 0 else min(n, max(1, int(round(fraction * n))))
    rng = np.random.default_rng([seed, 0xC817])
    return np.sort(rng.choice(n, size=k, replace=False)) if k else np.zeros(0, dtype=np.int64)
