"""The event-driven jump of :mod:`quadinspect.motion.controller`: LAND → PUSH → FLIGHT → LAND.

A phase-timed pronk fell on every robot; events (time crouched, settled stance, take-off height,
feet leaving or touching) drive the modes instead: LAND (crouch to 0.88 h0, at least 0.25 s, until
all feet are down and the trunk is level) → PUSH (feed-forward thrust ``m (g + a)`` with ``a`` sized
for a take-off speed √(2 g · 0.12 h0) over the crouch stroke, joint targets following the body, total
angular momentum damped) until the base is back at h0 or the feet leave → FLIGHT (legs held, eased
back to the nominal footprint plus a Raibert term) until two feet touch → LAND. What made Laikago
fall in the first sketch was not the push size alone: pushing to full leg extension spun its knees
up, and that leg angular momentum pitched the trunk at lift-off. Pure functions over the hop state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadinspect.motion.controller_config import ControllerConfig


@dataclass
class HopState:
    mode: str = "land"
    """'land', 'push' or 'flight'."""
    since: float = 0.0
    """Time the mode was entered (s)."""
    hops: int = 0
    """Completed take-offs."""


def advance_hop(
    hop: HopState, t: float, cfg: ControllerConfig, height: float, contact: np.ndarray, settled: Callable[[], bool]
) -> bool:
    """Switch ``hop`` to its next mode when its event happened; returns True at take-off.

    ``height`` is the base height above the ground estimate (m); ``settled`` says whether all feet
    are down and the trunk is level and still (asked only once the crouch has lasted long enough).
    """
    age = t - hop.since
    if hop.mode == "land" and age >= cfg.hop_land_time_s and settled():
        hop.mode, hop.since = "push", t
    elif hop.mode == "push" and (
        age >= cfg.hop_push_time_s
        or height >= cfg.hop_takeoff * cfg.stand_height_m
        or (age > 0.02 and not contact.any())
    ):
        # Stop pushing at the take-off height or when the feet leave: legs extending in the air
        # spin the body.
        hop.mode, hop.since = "flight", t
        hop.hops += 1
        return True
    elif hop.mode == "flight" and age > 0.05 and contact.sum() >= 2:
        hop.mode, hop.since = "land", t
    return False


def hop_support(mode: str, cfg: ControllerConfig, height: float) -> tuple[np.ndarray, float, float]:
    """Stance flags, target base height above the ground (m) and extra push acceleration (m/s²)."""
    if mode == "land":
        return np.ones(4, dtype=bool), cfg.hop_crouch * cfg.stand_height_m, 0.0
    if mode == "push":
        # The thrust alone lifts the body: the joint targets follow it (no spring adding to it).
        # Constant extra acceleration reaching the take-off speed over the push stroke.
        stroke = max((cfg.hop_takeoff - cfg.hop_crouch) * cfg.stand_height_m, 1e-3)
        return np.ones(4, dtype=bool), height, cfg.hop_takeoff_speed_mps**2 / (2.0 * stroke)
    return np.zeros(4, dtype=bool), cfg.stand_height_m, 0.0
