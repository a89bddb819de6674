"""What :class:`~quadinspect.motion.controller.LocomotionController` measures on the robot: base pose
and velocity, foot positions, foot contacts and the feet's world-frame Jacobians, read from MjData.

Reads only; the model and data are never changed (``mj_jac`` writes into the readout's own buffer).
"""

from __future__ import annotations

import mujoco
import numpy as np

from quadinspect.motion.controller_state import BodyState
from quadinspect.robots.spec import JointMap
from quadinspect.rotations import yaw_of_quat


class RobotReadout:
    """Measurements of one robot (joint map ``jm``) in ``data``; ``foot_offset`` is the contact point in
    each foot body's frame."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, jm: JointMap, foot_offset: np.ndarray) -> None:
        self.model, self.data, self.jm = model, data, jm
        self.foot_offset = foot_offset
        self._vadr = jm.qvel.reshape(4, 3)
        self._jacp = np.zeros((3, model.nv))
        self.leg_jacobians = np.zeros((4, 3, 3))
        """World-frame foot Jacobians of each leg's joints, filled by :meth:`update_leg_jacobians`."""

    def yaw(self) -> float:
        """Heading of the base (rad)."""
        return yaw_of_quat(self.data.qpos[self.jm.root_quat_index])

    def body(self) -> BodyState:
        """Base position, orientation, world linear and angular velocity, heading."""
        d, jm = self.data, self.jm
        R = d.xmat[jm.root_body].reshape(3, 3)
        w_b = d.qvel[jm.root_ang_vel_index]  # body frame angular velocity
        return BodyState(
            p=d.qpos[jm.root_pos_index],
            R=R,
            v=d.qvel[jm.root_lin_vel_index],  # world frame linear velocity of the free joint
            w=R @ w_b,
            yaw=self.yaw(),
        )

    def feet_world(self) -> np.ndarray:
        """[4, 3] foot contact points, world frame."""
        d, fb = self.data, self.jm.foot_body
        return d.xpos[fb] + d.xmat[fb].reshape(4, 3, 3) @ self.foot_offset

    def contacts(self) -> np.ndarray:
        """[4] whether each foot body is in any contact."""
        d = self.data
        n = d.ncon
        if n == 0:
            return np.zeros(4, dtype=bool)
        bodies = self.model.geom_bodyid[d.contact.geom[:n]]
        return np.isin(self.jm.foot_body, bodies)

    def update_leg_jacobians(self, legs: np.ndarray) -> np.ndarray:
        """Refresh :attr:`leg_jacobians` of the ``legs`` [4] bool at their feet; returns the array."""
        d, jm = self.data, self.jm
        feet = self.feet_world()
        for leg in np.flatnonzero(legs):
            mujoco.mj_jac(self.model, d, self._jacp, None, feet[leg], int(jm.foot_body[leg]))
            self.leg_jacobians[leg] = self._jacp[:, self._vadr[leg]]
        return self.leg_jacobians
