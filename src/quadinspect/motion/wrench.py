"""Stance-force distribution: the body wrench the stance feet must apply, split over those feet.

Pure functions over numpy arrays (world frame, SI units); the locomotion controller turns the foot
forces into joint torques with ``τ = −Jᵀ F``.
"""

from __future__ import annotations

import numpy as np

MOMENT_WEIGHT = 10.0
"""Weight of the moment rows against the force rows in the least squares (1 N m counts like 10 N)."""
REGULARISATION = 1e-3
"""Tikhonov damping of the least squares (N⁻²-scaled), keeps a line or point support solvable."""


def distribute_wrench(
    feet: np.ndarray,
    com: np.ndarray,
    force: np.ndarray,
    torque: np.ndarray,
    *,
    max_normal: float,
    friction: float,
) -> np.ndarray:
    """Foot forces ``[k, 3]`` (world, N) whose sum is ``force`` and whose moment about ``com`` is
    ``torque``, in damped least squares, then clipped to unilateral friction cones: normal force in
    ``[0, max_normal]``, tangential force at most ``friction`` × normal.

    ``feet`` ``[k, 3]`` are the stance foot positions (m), ``com`` the centre of mass (m).
    """
    k = len(feet)
    A = np.zeros((6, 3 * k))
    for i in range(k):
        r = feet[i] - com
        A[:3, 3 * i : 3 * i + 3] = np.eye(3)
        A[3:, 3 * i : 3 * i + 3] = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    b = np.concatenate([force, torque])
    W = np.diag([1.0, 1.0, 1.0, MOMENT_WEIGHT, MOMENT_WEIGHT, MOMENT_WEIGHT])
    Aw = W @ A
    f = np.linalg.solve(Aw.T @ Aw + REGULARISATION * np.eye(3 * k), Aw.T @ (W @ b)).reshape(k, 3)
    f[:, 2] = np.clip(f[:, 2], 0.0, max_normal)
    fxy = np.hypot(f[:, 0], f[:, 1])
    lim = friction * f[:, 2]
    scale = np.where(fxy > lim, lim / np.maximum(fxy, 1e-9), 1.0)
    f[:, :2] *= scale[:, None]
    return f


def rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Orientation error of ``R`` against ``R_des`` as a rotation vector (world frame, rad), small-angle form."""
    e = R_des @ R.T
    return 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
