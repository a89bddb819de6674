"""What the locomotion controller remembers between updates and what one update measures and decides."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadinspect.motion.controller_config import GaitTiming
from quadinspect.motion.hop import HopState


@dataclass
class ControllerState:
    """What the controller remembers between updates (exposed for logging and tests)."""

    t: float = 0.0
    """Controller time since reset (s)."""
    stance: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    """[4] scheduled stance flags, canonical leg order."""
    contact: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    """[4] measured foot contacts."""
    hop: HopState = field(default_factory=HopState)


@dataclass
class BodyState:
    """The measured base state of one control update (views into MjData where possible)."""

    p: np.ndarray
    """[3] base position, world (m)."""
    R: np.ndarray
    """[3, 3] base orientation."""
    v: np.ndarray
    """[3] linear velocity, world (m/s)."""
    w: np.ndarray
    """[3] angular velocity, world (rad/s)."""
    yaw: float
    """Heading (rad)."""


@dataclass
class ControlPlan:
    """What one update decided: schedule (step 1), reference (step 2) and desired base pose."""

    stance: np.ndarray
    swing_s: np.ndarray
    """[4] swing progress 0…1 of each swing leg."""
    timing: GaitTiming | None
    """The trot timing; None while jumping."""
    thrust: float
    """Hop push: extra vertical acceleration (m/s²), 0 otherwise."""
    lead: np.ndarray
    """[2] reference lead over the body (m)."""
    Rz_ref: np.ndarray
    v_ref: np.ndarray
    """[3] reference velocity, world (m/s)."""
    wz_cmd: float
    p_des: np.ndarray
    """[3] desired base position, world (m)."""
