"""Leg inverse kinematics by damped Newton steps, the same for every robot's joint conventions.

:func:`solve_leg_ik` is pure given a forward-kinematics function; :class:`LegKinematics` is that
function for a MuJoCo model, evaluated in a scratch ``MjData`` whose base sits at the origin, so the
foot positions and Jacobians are in the base frame and no per-robot joint convention (folded knees,
mirrored axes) is written anywhere.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from quadinspect.robots.spec import JointMap

MAX_STEP = 0.3
"""Largest joint change (rad) of one Newton step."""

LegFK = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Joint angles ``[4, 3]`` → (foot positions ``[4, 3]``, per-leg Jacobians ``[4, 3, 3]``)."""


def solve_leg_ik(
    fk: LegFK,
    q0: np.ndarray,
    targets: np.ndarray,
    *,
    iterations: int,
    damping: float,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``iterations`` damped Newton steps from ``q0`` ``[4, 3]`` toward foot ``targets`` ``[4, 3]``,
    each step clipped to :data:`MAX_STEP` and the result to ``[lower, upper]``.

    Returns the joint angles and the foot positions and Jacobians evaluated there (the last forward
    pass only refreshes them at the solution). ``damping`` (m²) is the Levenberg term.
    """
    q = q0
    lam = damping * np.eye(3)
    for it in range(iterations + 1):
        pos, jac = fk(q)
        if it == iterations:
            return q, pos, jac
        err = targets - pos
        jt = np.transpose(jac, (0, 2, 1))
        dq = np.linalg.solve(jt @ jac + lam, (jt @ err[..., None]))[..., 0]
        q = np.clip(q + np.clip(dq, -MAX_STEP, MAX_STEP), lower, upper)
    raise AssertionError("unreachable")


class LegKinematics:
    """Base-frame foot positions and leg Jacobians of a MuJoCo model (a :data:`LegFK`)."""

    def __init__(self, model: mujoco.MjModel, jmap: JointMap, foot_offset: np.ndarray):
        self.model, self.jm = model, jmap
        self.data = mujoco.MjData(model)  # scratch: base at the origin, legs at the IK guess
        self.data.qpos[jmap.root_qpos : jmap.root_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        self._offset = foot_offset
        self._vadr = jmap.qvel.reshape(4, 3)
        self._jacp = np.zeros((3, model.nv))
        self.pos = np.zeros((4, 3))
        """Foot positions (base frame) of the last evaluation."""
        self.jac = np.zeros((4, 3, 3))
        """Base-frame leg Jacobians of the last evaluation."""

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, ik, jm = self.model, self.data, self.jm
        ik.qpos[jm.qpos] = q.ravel()
        mujoco.mj_kinematics(m, ik)
        mujoco.mj_comPos(m, ik)
        fb = jm.foot_body
        self.pos[:] = ik.xpos[fb] + ik.xmat[fb].reshape(4, 3, 3) @ self._offset
        for leg in range(4):
            mujoco.mj_jac(m, ik, self._jacp, None, self.pos[leg], int(fb[leg]))
            self.jac[leg] = self._jacp[:, self._vadr[leg]]
        return self.pos, self.jac
