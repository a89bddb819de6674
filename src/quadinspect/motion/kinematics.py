"""Forward kinematics of a clip on its robot: poses → the 8 keypoints (4 feet, 4 hips) in the world.

A clip stores the robot's own joint angles under the robot's joint names; this module maps them by
name onto the compiled model, sets ``qpos`` and runs ``mj_kinematics`` frame by frame.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip
from quadinspect.robots.spec import JointMap, RobotSpec, joint_map, keypoint_positions


class RobotKinematics:
    """One compiled robot with scratch data, for repeated forward kinematics (no per-frame allocation
    beyond the returned arrays)."""

    def __init__(self, robot: RobotSpec, model: mujoco.MjModel | None = None):
        self.robot = robot
        self.model = model if model is not None else robot.compile()
        self.data = mujoco.MjData(self.model)
        self.jmap: JointMap = joint_map(self.model, robot)
        jid = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
        self.joint_range = self.model.jnt_range[jid].copy()
        """[12, 2] joint limits (rad), canonical order; rows with lo == hi == 0 are unlimited."""
        self.joint_limited = self.model.jnt_limited[jid].astype(bool)

    def qpos(self, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray) -> np.ndarray:
        """Full ``qpos`` vector of one pose (canonical joint order in, model order out)."""
        q = self.model.qpos0.copy()
        a = self.jmap.root_qpos
        q[a : a + 3] = root_pos
        q[a + 3 : a + 7] = root_quat
        q[self.jmap.qpos] = joint_pos
        return q

    def set_pose(self, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray) -> None:
        """Write one pose into the scratch data and run forward kinematics."""
        a = self.jmap.root_qpos
        self.data.qpos[a : a + 3] = root_pos
        self.data.qpos[a + 3 : a + 7] = root_quat
        self.data.qpos[self.jmap.qpos] = joint_pos
        mujoco.mj_kinematics(self.model, self.data)

    def keypoints(self, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray) -> np.ndarray:
        """[T, 8, 3] world keypoints (feet FL, FR, RL, RR then hips) of a pose sequence."""
        t = len(root_pos)
        out = np.empty((t, 8, 3))
        for i in range(t):
            self.set_pose(root_pos[i], root_quat[i], joint_pos[i])
            out[i] = keypoint_positions(self.model, self.data, self.robot, self.jmap)
        return out

    def collision_top(self, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray) -> np.ndarray:
        """[T] highest point (world z, m) of the model's collision geometry in each pose: the top of
        every box, sphere and capsule/cylinder, colliding or not (the envelope ``terrain.base.GO2``
        is measured on the same set); planes and meshes are skipped."""
        m = self.model
        box, sphere = int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_SPHERE)
        kinds = (box, sphere, int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))
        geoms = np.flatnonzero(np.isin(m.geom_type, kinds))
        kind = m.geom_type[geoms]
        size = m.geom_size[geoms]
        out = np.empty(len(root_pos))
        for i in range(len(root_pos)):
            self.set_pose(root_pos[i], root_quat[i], joint_pos[i])
            R = self.data.geom_xmat[geoms].reshape(-1, 3, 3)
            z = self.data.geom_xpos[geoms, 2]
            ext = np.where(
                kind == box,
                (np.abs(R[:, 2, :]) * size).sum(axis=1),
                np.where(kind == sphere, size[:, 0], np.abs(R[:, 2, 2]) * size[:, 1] + size[:, 0]),
            )
            out[i] = float((z + ext).max())
        return out

    def leg_length(self) -> float:
        """Mean thigh + calf length (m) over the 4 legs: |thigh joint → knee joint| + |knee → foot
        keypoint|. Both distances are rigid within one link, so any pose gives the same value."""
        self.set_pose(np.zeros(3), np.array([1.0, 0, 0, 0]), np.asarray(self.robot.stand_pose))
        jid = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.robot.joint_names]
        anchor = self.data.xanchor[jid].reshape(4, 3, 3)  # legs × (hip, thigh, calf) × xyz
        feet = keypoint_positions(self.model, self.data, self.robot, self.jmap)[:4]
        thigh = np.linalg.norm(anchor[:, 2] - anchor[:, 1], axis=-1)
        calf = np.linalg.norm(feet - anchor[:, 2], axis=-1)
        return float(np.mean(thigh + calf))


def canonical_joint_pos(clip: Clip, robot: RobotSpec, where: str = "clip") -> np.ndarray:
    """[T, 12] joint angles of ``clip`` in ``robot``'s canonical joint order, mapped by name."""
    if tuple(clip.joint_names) == tuple(robot.joint_names):
        return clip.joint_pos
    missing = [n for n in robot.joint_names if n not in clip.joint_names]
    if missing:
        raise QuadinspectError(
            f"{where}: joint names do not match robot {robot.name!r} (missing {missing[:3]}"
            f"{'…' if len(missing) > 3 else ''}); is the clip's robot field right?"
        )
    idx = [clip.joint_names.index(n) for n in robot.joint_names]
    return clip.joint_pos[:, idx]


def clip_keypoints(clip: Clip, robot: RobotSpec, kin: RobotKinematics | None = None) -> np.ndarray:
    """[T, 8, 3] keypoints of ``clip`` posed on ``robot`` (recomputed, ignoring stored keypoints)."""
    kin = kin or RobotKinematics(robot)
    return kin.keypoints(clip.root_pos, clip.root_quat, canonical_joint_pos(clip, robot))


def with_keypoints(clip: Clip, robot: RobotSpec, kin: RobotKinematics | None = None) -> Clip:
    """``clip`` with ``keypoints`` filled by forward kinematics when absent (same clip otherwise)."""
    if clip.keypoints is not None:
        return clip
    return replace(clip, keypoints=clip_keypoints(clip, robot, kin), extra=dict(clip.extra))


def heading(root_quat: np.ndarray) -> np.ndarray:
    """[T] yaw angle (rad) of wxyz root orientations."""
    w, x, y, z = np.moveaxis(root_quat, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def motion_summary(clip: Clip) -> dict[str, float]:
    """Root motion of a clip: mean forward speed in the heading frame (m/s, negative = backward),
    mean lateral speed (m/s, left positive), mean yaw rate (rad/s) and the highest root height (m)."""
    yaw = heading(clip.root_quat)
    v = clip.root_lin_vel
    forward = v[:, 0] * np.cos(yaw) + v[:, 1] * np.sin(yaw)
    lateral = -v[:, 0] * np.sin(yaw) + v[:, 1] * np.cos(yaw)
    return {
        "mean_speed_mps": float(forward.mean()),
        "mean_lateral_speed_mps": float(lateral.mean()),
        "mean_yaw_rate_radps": float(clip.root_ang_vel[:, 2].mean()),
        "max_root_height_m": float(clip.root_pos[:, 2].max()),
    }
