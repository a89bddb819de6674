"""Quaternion and heading helpers on numpy arrays and scalars (wxyz, MuJoCo's convention).

The one place the package writes these formulas; :mod:`quadinspect.tasks.quat` holds their torch
twins (batched tensors, so task terms run unchanged on a GPU backend). Files in xyzw order (PyBullet,
motion_imitation) are converted at their loader, never here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def yaw_of_quat(q: Sequence[float] | np.ndarray) -> float:
    """Heading angle (rad) of one wxyz orientation: the z-rotation of its yaw-pitch-roll decomposition."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by ``yaw`` (rad) about +z."""
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions, broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), wxyz."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, rad) of wxyz unit quaternions, shortest rotation."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return v * scale


def canonicalize_quat(q: np.ndarray) -> np.ndarray:
    """Normalise and make consecutive quaternions sign-continuous along axis 0."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    out = q.copy()
    for t in range(1, len(out)):
        if np.dot(out[t], out[t - 1]) < 0:
            out[t] = -out[t]
    return out
