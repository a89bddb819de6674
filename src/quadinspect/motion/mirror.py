"""Left–right mirror of a clip: the same motion reflected through the robot's sagittal plane.

A counter-clockwise spin becomes a clockwise one, a left turn a right turn, a step to the left a step to
the right. Reflection y → −y: root position (x, −y, z); orientation (w, −x, y, −z) (the rotation
R' = S R S with S = diag(1, −1, 1)); legs swap sides (FL ↔ FR, RL ↔ RR) and each hip abduction angle
changes sign (thigh and knee axes lie along y and keep their angles). Valid for robots whose two sides
are mirror images with abduction axes along x — Go2 and every shipped expert.
"""

from __future__ import annotations

import numpy as np

from quadinspect.motion.clip import Clip
from quadinspect.robots.spec import LEGS, SEGMENTS

_SWAP = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}


def mirror_joint_pos(joint_pos: np.ndarray, joint_names: tuple[str, ...]) -> np.ndarray:
    """[T, 12] joint angles of the mirrored motion (names ``<leg>_<segment>…``, any order)."""
    index = {n: i for i, n in enumerate(joint_names)}
    out = np.empty_like(joint_pos)
    for name, i in index.items():
        leg, seg = name.split("_")[0], name.split("_")[1]
        if leg not in LEGS or seg not in SEGMENTS:
            raise ValueError(f"cannot mirror joint {name!r}: expected <leg>_<segment>… with leg in {LEGS}")
        src = index[name.replace(leg, _SWAP[leg], 1)]
        out[:, i] = -joint_pos[:, src] if seg == "hip" else joint_pos[:, src]
    return out


def mirror_clip(clip: Clip, suffix: str = "_mirrored") -> Clip:
    """The mirrored clip (keypoints dropped: recompute them by forward kinematics if needed)."""
    pos = clip.root_pos * np.array([1.0, -1.0, 1.0])
    quat = clip.root_quat * np.array([1.0, -1.0, 1.0, -1.0])
    return Clip(
        fps=clip.fps,
        root_pos=pos,
        root_quat=quat,
        joint_pos=mirror_joint_pos(clip.joint_pos, clip.joint_names),
        joint_names=clip.joint_names,
        robot=clip.robot,
        gait=clip.gait + suffix,
        source=f"mirror:{clip.source}",
    )
