"""Where swing and flight feet go (steps 4 of :mod:`quadinspect.motion.controller`): pure functions
over numpy arrays, world frame unless named ``_b`` (base frame), SI units."""

from __future__ import annotations

import math

import numpy as np


def rotz(yaw: float) -> np.ndarray:
    """[3, 3] rotation by ``yaw`` (rad) about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def smoothstep(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smoothstep 3s² − 2s³ and its derivative."""
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


def landing_points(
    nominal_b: np.ndarray,
    t_rem: np.ndarray,
    t_stance: float,
    p: np.ndarray,
    v: np.ndarray,
    v_ref: np.ndarray,
    yaw: float,
    wz: float,
    raibert_gain: float,
    foot_z: float,
) -> np.ndarray:
    """Raibert landing points ``[k, 3]``: the hip's place at mid-stance (base moved on with ``v_ref``
    for the remaining swing ``t_rem`` plus half a stance) plus ``raibert_gain · (v − v_ref)``."""
    out = np.empty((len(nominal_b), 3))
    for k in range(len(nominal_b)):
        # Base pose at touchdown, then the hip's place at mid-stance (Raibert).
        yaw_mid = yaw + wz * (t_rem[k] + 0.5 * t_stance)
        base_xy = p[:2] + v_ref[:2] * (t_rem[k] + 0.5 * t_stance)
        nom = rotz(yaw_mid) @ nominal_b[k]
        out[k, :2] = base_xy + nom[:2] + raibert_gain * (v[:2] - v_ref[:2])
    out[:, 2] = foot_z
    return out


def swing_path(
    liftoff: np.ndarray, landing: np.ndarray, s: np.ndarray, t_swing: float, height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity ``[k, 3]`` along a smoothstep path from ``liftoff`` to ``landing`` with a
    sine bell of apex ``height`` (m), at swing progress ``s`` of a swing lasting ``t_swing`` (s)."""
    a, da = smoothstep(s)
    pos = liftoff + (landing - liftoff) * a[:, None]
    bell = np.sin(np.pi * s)
    pos[:, 2] += height * bell
    vel = (landing - liftoff) * (da / t_swing)[:, None]
    vel[:, 2] += height * np.pi * np.cos(np.pi * s) / t_swing
    return pos, vel


def flight_feet(
    takeoff_b: np.ndarray,
    nominal_b: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    yaw: float,
    ramp: float,
    raibert_gain: float,
    retract: float,
) -> np.ndarray:
    """Feet in flight ``[k, 3]``: eased (``ramp`` 0 → 1) from their take-off place under the body to
    the nominal footprint plus a Raibert term, tucked to ``retract`` of their take-off depth.

    Swinging legs in the air spins the trunk (angular momentum is conserved; every knee bends the same
    way), so the motion is small and smooth; without the re-centring the footprint drifts hop after hop.
    """
    Rl = rotz(yaw)
    goal = nominal_b.copy()
    goal[:, :2] += raibert_gain * (v[:2] @ Rl[:2, :2])
    goal[:, 2] = takeoff_b[:, 2] * retract
    tuck = takeoff_b + (goal - takeoff_b) * ramp
    return p + tuck @ Rl.T
