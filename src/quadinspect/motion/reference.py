"""Sampling a clip at any time: the reference state an imitation task tracks.

Clips are stored at their capture rate (120 fps); the policy runs at 100 Hz. :func:`sample_clip`
interpolates a clip at arbitrary times (linear for positions and velocities, slerp for the root
orientation) and returns the state in the frames :meth:`quadinspect.sim.batch.BatchedSim.reset`
expects: root linear velocity in the world frame, root angular velocity in the body frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadinspect.motion.clip import Clip
from quadinspect.motion.kinematics import RobotKinematics, canonical_joint_pos
from quadinspect.robots.spec import RobotSpec
from quadinspect.rotations import quat_conj, quat_mul


@dataclass(kw_only=True)
class ClipState:
    """A batch of reference states, arrays ``[N, ...]``, joints in canonical order."""

    root_pos: np.ndarray
    """[N, 3] world frame (m)."""
    root_quat: np.ndarray
    """[N, 4] wxyz."""
    joint_pos: np.ndarray
    """[N, 12] rad."""
    root_lin_vel: np.ndarray
    """[N, 3] world frame (m/s)."""
    root_ang_vel: np.ndarray
    """[N, 3] body frame (rad/s), as MuJoCo's free-joint qvel."""
    joint_vel: np.ndarray
    """[N, 12] rad/s."""
    foot_pos: np.ndarray
    """[N, 4, 3] foot keypoints (FL, FR, RL, RR), world frame (m)."""

    def qpos(self, nq: int, qpos_adr: np.ndarray, root_adr: int = 0) -> np.ndarray:
        """``[N, nq]`` generalized positions (joints written at ``qpos_adr``)."""
        q = np.zeros((len(self.root_pos), nq))
        q[:, root_adr : root_adr + 3] = self.root_pos
        q[:, root_adr + 3 : root_adr + 7] = self.root_quat
        q[:, qpos_adr] = self.joint_pos
        return q

    def qvel(self, nv: int, qvel_adr: np.ndarray, root_adr: int = 0) -> np.ndarray:
        """``[N, nv]`` generalized velocities in MuJoCo's frames (linear world, angular body)."""
        v = np.zeros((len(self.root_pos), nv))
        v[:, root_adr : root_adr + 3] = self.root_lin_vel
        v[:, root_adr + 3 : root_adr + 6] = self.root_ang_vel
        v[:, qvel_adr] = self.joint_vel
        return v


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation of wxyz unit quaternions ``[N, 4]`` at fractions ``t [N]``."""
    dot = np.einsum("ij,ij->i", q0, q1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    s = np.sin(theta)
    small = s < 1e-6
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, s))
    w1 = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, s))
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def quat_rotate_inv_np(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``[N, 3]`` by the inverse of wxyz quaternions ``[N, 4]``."""
    qv = np.concatenate([np.zeros((len(v), 1)), v], axis=1)
    return quat_mul(quat_mul(quat_conj(q), qv), q)[:, 1:]


class ClipSampler:
    """A clip prepared for sampling: velocities and foot keypoints derived once (forward kinematics on
    ``robot``, so feet are the points the simulator's foot sensors report)."""

    def __init__(self, clip: Clip, robot: RobotSpec, kin: RobotKinematics | None = None):
        self.clip = clip
        kin = kin or RobotKinematics(robot)
        self.joint_pos = canonical_joint_pos(clip, robot)
        self.feet = kin.keypoints(clip.root_pos, clip.root_quat, self.joint_pos)[:, :4]
        self.lin_vel = clip.root_lin_vel
        self.ang_vel_world = clip.root_ang_vel
        self.joint_vel = np.gradient(self.joint_pos, clip.dt, axis=0)

    @property
    def duration(self) -> float:
        return self.clip.duration

    def sample(self, times: np.ndarray) -> ClipState:
        """The clip's state at ``times`` (s, clamped to ``[0, duration]``)."""
        c = self.clip
        f = np.clip(np.asarray(times, dtype=np.float64), 0.0, c.duration) * c.fps
        i0 = np.minimum(f.astype(np.int64), c.num_frames - 2)
        t = f - i0
        i1 = i0 + 1

        def lerp(a: np.ndarray) -> np.ndarray:
            w = t.reshape((-1,) + (1,) * (a.ndim - 1))
            return a[i0] * (1.0 - w) + a[i1] * w

        quat = slerp(c.root_quat[i0], c.root_quat[i1], t)
        return ClipState(
            root_pos=lerp(c.root_pos),
            root_quat=quat,
            joint_pos=lerp(self.joint_pos),
            root_lin_vel=lerp(self.lin_vel),
            root_ang_vel=quat_rotate_inv_np(quat, lerp(self.ang_vel_world)),
            joint_vel=lerp(self.joint_vel),
            foot_pos=lerp(self.feet),
        )


def sample_clip(clip: Clip, robot: RobotSpec, times: np.ndarray) -> ClipState:
    """One-off convenience: :class:`ClipSampler` ``(clip, robot).sample(times)``."""
    return ClipSampler(clip, robot).sample(times)
