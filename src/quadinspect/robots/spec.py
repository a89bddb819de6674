"""The robot spec: facts about one quadruped that every stage reads by name, never by index."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

LEGS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
"""Canonical leg order of the whole package (Go2 MJCF tree order)."""
SEGMENTS: tuple[str, ...] = ("hip", "thigh", "calf")
"""Canonical joint order inside a leg: abduction, hip flexion, knee."""
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
"""Collision bits of robot geoms: they collide with world geoms (contype 1, conaffinity 2) only."""
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2
"""Collision bits of world geoms (terrain, obstacles): they do not collide with each other."""
ROBOT_GEOM_GROUP = 3
"""MuJoCo geom group of robot collision geoms (ray sensors exclude it)."""


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """Everything stage code needs to know about a robot.

    All per-joint tuples are in canonical order: legs FL, FR, RL, RR, each (hip, thigh, calf).
    """

    name: str
    """Short name used on the command line and in clip files (``go2``, ``a1`` …)."""
    load_spec: Callable[[], mujoco.MjSpec]
    """Returns a fresh MjSpec of the robot alone: floating base (free joint on the root body), one
    actuator per joint, visual-only geometry dropped, robot geoms not colliding with each other."""
    root_body: str
    """Name of the floating-base body."""
    joint_names: tuple[str, ...]
    """12 joint names in canonical order (map by these, never by file order)."""
    foot_bodies: tuple[str, ...]
    """4 foot (toe) body names, legs in canonical order; the foot keypoint is the body origin plus
    ``foot_offset`` expressed in that body's frame."""
    hip_bodies: tuple[str, ...]
    """4 bodies whose origin is the hip keypoint (the abduction joint axis point)."""
    stand_pose: tuple[float, ...]
    """12 joint angles (rad) of a natural stand."""
    stand_height: float
    """Root height (m) above flat ground in the stand pose."""
    foot_radius: float = 0.0
    """Radius (m) of the foot collision sphere: feet touch ground when their centre is this high."""
    foot_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Offset (m) from the foot body origin to the foot contact-sphere centre, in the body frame."""
    source: str = ""
    """Where the model file comes from (package and path, or 'user-supplied')."""

    def __post_init__(self) -> None:
        if len(self.joint_names) != 12 or len(self.stand_pose) != 12:
            raise ValueError(f"robot {self.name}: need 12 joint names and 12 stand angles")
        if len(self.foot_bodies) != 4 or len(self.hip_bodies) != 4:
            raise ValueError(f"robot {self.name}: need 4 foot and 4 hip bodies")

    def compile(self) -> mujoco.MjModel:
        """Compile the robot alone (no ground) into an MjModel."""
        return self.load_spec().compile()


@dataclass(frozen=True)
class JointMap:
    """Index maps from canonical joint order into a compiled model's arrays."""

    qpos: np.ndarray
    """[12] addresses in ``data.qpos`` of the canonical joints."""
    qvel: np.ndarray
    """[12] addresses in ``data.qvel``."""
    actuator: np.ndarray
    """[12] actuator ids driving each canonical joint (``data.ctrl`` indices)."""
    foot_body: np.ndarray
    """[4] body ids of the feet."""
    hip_body: np.ndarray
    """[4] body ids of the hips."""
    root_body: int
    """Body id of the floating base."""
    root_qpos: int
    """Address of the free joint in ``data.qpos`` (7 values: pos xyz, quat wxyz)."""
    root_qvel: int
    """Address of the free joint in ``data.qvel`` (6 values)."""

    # Slices into qpos/qvel rows (views, not copies), derived from the addresses above.
    @property
    def root_pos_index(self) -> slice:
        """Root position (xyz, world frame) in ``qpos``."""
        return slice(self.root_qpos, self.root_qpos + 3)

    @property
    def root_quat_index(self) -> slice:
        """Root orientation (wxyz) in ``qpos``."""
        return slice(self.root_qpos + 3, self.root_qpos + 7)

    @property
    def root_lin_vel_index(self) -> slice:
        """Root linear velocity (world frame) in ``qvel``."""
        return slice(self.root_qvel, self.root_qvel + 3)

    @property
    def root_ang_vel_index(self) -> slice:
        """Root angular velocity (body frame) in ``qvel``."""
        return slice(self.root_qvel + 3, self.root_qvel + 6)

    @property
    def joint_qpos_index(self) -> slice | np.ndarray:
        """The canonical joints in ``qpos``: a slice where they are contiguous (Go2), else the addresses."""
        return _as_slice(self.qpos)

    @property
    def joint_qvel_index(self) -> slice | np.ndarray:
        """The canonical joints in ``qvel``: a slice where they are contiguous (Go2), else the addresses."""
        return _as_slice(self.qvel)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    start = int(idx[0])
    return slice(start, start + len(idx)) if np.array_equal(idx, np.arange(start, start + len(idx))) else idx


def joint_map(model: mujoco.MjModel, spec: RobotSpec, prefix: str = "") -> JointMap:
    """Build the canonical-order index maps for ``spec`` inside ``model`` (names looked up, optionally
    with a name ``prefix`` when the robot was attached into a larger scene)."""

    def jid(name: str) -> int:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
        if i < 0:
            raise KeyError(f"joint {prefix + name!r} not in model of robot {spec.name}")
        return i

    def bid(name: str) -> int:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + name)
        if i < 0:
            raise KeyError(f"body {prefix + name!r} not in model of robot {spec.name}")
        return i

    joints = [jid(n) for n in spec.joint_names]
    act = np.full(12, -1, dtype=np.int64)
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] in joints:
            act[joints.index(int(model.actuator_trnid[a, 0]))] = a
    root = bid(spec.root_body)
    free = int(model.body_jntadr[root])
    if free < 0 or model.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"robot {spec.name}: root body {spec.root_body!r} has no free joint")
    return JointMap(
        qpos=np.array([model.jnt_qposadr[j] for j in joints], dtype=np.int64),
        qvel=np.array([model.jnt_dofadr[j] for j in joints], dtype=np.int64),
        actuator=act,
        foot_body=np.array([bid(n) for n in spec.foot_bodies], dtype=np.int64),
        hip_body=np.array([bid(n) for n in spec.hip_bodies], dtype=np.int64),
        root_body=root,
        root_qpos=int(model.jnt_qposadr[free]),
        root_qvel=int(model.jnt_dofadr[free]),
    )


def keypoint_positions(model: mujoco.MjModel, data: mujoco.MjData, spec: RobotSpec, jmap: JointMap) -> np.ndarray:
    """[8, 3] world positions of the 8 retargeting keypoints (feet FL, FR, RL, RR, then hips).

    Reads ``data.xpos``/``data.xmat``, so forward kinematics must be current (after ``mj_step`` or
    ``mj_kinematics``).
    """
    del model  # the maps already hold the ids; kept in the signature for symmetry with joint_map
    feet = data.xpos[jmap.foot_body] + data.xmat[jmap.foot_body].reshape(4, 3, 3) @ np.asarray(spec.foot_offset)
    return np.concatenate([feet, data.xpos[jmap.hip_body]], axis=0)
