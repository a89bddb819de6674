"""Importers for kinematic clips people already have → :class:`~quadinspect.motion.clip.Clip`.

Two text formats, both JSON with ``FrameDuration`` (s) and ``Frames`` (N × 19 = root position xyz,
root quaternion **xyzw**, 12 joint angles leg by leg, hip/abduction, thigh, knee inside each leg):

- motion_imitation (Peng et al., ``motion_imitation/data/motions/*.txt``): legs in FR, FL, RR, RL
  order, ``LoopMode`` "Wrap" or "Clamp", root orientation in Laikago's y-up URDF frame. The root
  position is PyBullet's base position, i.e. the chassis centre of mass, which is the origin of the
  z-up chassis link. ``q_zup = q_clip ⊗ q0⁻¹`` with ``q0 = (0.5, 0.5, 0.5, 0.5)`` (xyzw) turns the
  orientation into the z-up model's root frame (tests check the toes of both models agree).
- Tencent ``*_ret.txt`` (MAX): legs in the order named by ``LegOrder`` (["FR", "FL", "HR", "HL"];
  H = hind = R), root frame z-up.

Joints are reordered by leg name into the canonical FL, FR, RL, RR order and stored under the robot's
own joint names. Quaternions become wxyz here and nowhere else.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import write_json
from quadinspect.motion.clip import Clip
from quadinspect.robots.spec import LEGS, RobotSpec
from quadinspect.rotations import quat_conj, quat_mul

MOTION_IMITATION_LEG_ORDER: tuple[str, ...] = ("FR", "FL", "RR", "RL")
"""Leg order of the 12 joint columns in motion_imitation files."""
LAIKAGO_YUP_QUAT_XYZW: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5)
"""Orientation q0 (xyzw) of Laikago's y-up URDF root frame in the z-up frame (motion_imitation's
``INIT_ORIENTATION``)."""
LEG_ALIASES: dict[str, str] = {"HR": "RR", "HL": "RL"}
"""Leg names used by some formats for the canonical ones (hind = rear)."""
GAIT_KEYWORDS: tuple[tuple[str, str], ...] = (
    ("leap", "leap"),
    ("jump", "jump"),
    ("hop", "jump"),
    ("back", "backward"),
    ("spin", "spin"),
    ("turn", "spin"),
    ("run", "run"),
    ("trot", "run"),
    ("walk", "walk"),
    ("pace", "walk"),
)
"""Filename keyword → gait, first match wins (so ``dog_backwards_trot`` is backward)."""


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder quaternions from PyBullet's xyzw to MuJoCo's wxyz (last axis)."""
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder quaternions from wxyz to xyzw (for exporting back to the text formats)."""
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def guess_gait(path: str | Path) -> str:
    """Gait named by keywords in a file name (``dog_pace`` → walk); ``other`` when none matches."""
    stem = Path(path).name.lower()
    for word, gait in GAIT_KEYWORDS:
        if word in stem:
            return gait
    return "other"


def leg_permutation(leg_order: list[str] | tuple[str, ...], where: str) -> np.ndarray:
    """[12] column index in the file of each canonical joint (FL, FR, RL, RR × hip, thigh, calf)."""
    names = [LEG_ALIASES.get(str(leg).upper(), str(leg).upper()) for leg in leg_order]
    if sorted(names) != sorted(LEGS):
        raise QuadinspectError(f"{where}: LegOrder {list(leg_order)} does not name the legs {list(LEGS)}")
    return np.array([3 * names.index(leg) + k for leg in LEGS for k in range(3)], dtype=np.int64)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise QuadinspectError(f"{path}: no such clip file")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise QuadinspectError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(data, dict):
        raise QuadinspectError(f"{path}: expected a JSON object with FrameDuration and Frames")
    return data


def _frames(data: dict[str, Any], path: Path, required: tuple[str, ...]) -> tuple[np.ndarray, float]:
    """Validated [N, 19] frame array and frame duration (s) of a parsed text clip."""
    missing = [k for k in required if k not in data]
    if missing:
        raise QuadinspectError(f"{path}: missing key(s) {missing}")
    dt = data["FrameDuration"]
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not math.isfinite(dt) or dt <= 0:
        raise QuadinspectError(f"{path}: FrameDuration must be a positive number of seconds, got {dt!r}")
    rows = data["Frames"]
    if not isinstance(rows, list) or len(rows) == 0:
        raise QuadinspectError(f"{path}: Frames is empty (zero frames)")
    bad = next((i for i, r in enumerate(rows) if not isinstance(r, list) or len(r) != 19), None)
    if bad is not None:
        got = len(rows[bad]) if isinstance(rows[bad], list) else type(rows[bad]).__name__
        raise QuadinspectError(f"{path}: frame {bad} has {got} values, expected 19 (pos 3, quat 4, joints 12)")
    try:
        frames = np.asarray(rows, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise QuadinspectError(f"{path}: Frames holds non-numeric values ({e})") from e
    if not np.all(np.isfinite(frames)):
        t = int(np.argwhere(~np.isfinite(frames))[0, 0])
        raise QuadinspectError(f"{path}: frame {t} contains NaN or Inf")
    if len(frames) < 2:
        raise QuadinspectError(f"{path}: needs at least 2 frames, has {len(frames)}")
    norms = np.linalg.norm(frames[:, 3:7], axis=1)
    if np.any(norms < 1e-6):
        raise QuadinspectError(f"{path}: frame {int(np.argmin(norms))} has a zero root quaternion")
    return frames, float(dt)


def _to_clip(
    frames: np.ndarray,
    dt: float,
    perm: np.ndarray,
    robot: RobotSpec,
    gait: str,
    source: str,
    root_correction_wxyz: np.ndarray | None,
    extra: dict[str, np.ndarray],
    where: str = "clip",
) -> Clip:
    quat = xyzw_to_wxyz(frames[:, 3:7])
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    if root_correction_wxyz is not None:
        quat = quat_mul(quat, quat_conj(root_correction_wxyz))
    try:
        return _clip(frames, dt, perm, robot, gait, source, quat, extra)
    except QuadinspectError as e:  # the envelope check of the clip: name the file it came from
        raise QuadinspectError(f"{where}: {str(e).removeprefix('clip: ')}") from None


def _clip(frames, dt, perm, robot, gait, source, quat, extra) -> Clip:
    return Clip(
        fps=1.0 / dt,
        root_pos=frames[:, 0:3],
        root_quat=quat,
        joint_pos=frames[:, 7:19][:, perm],
        joint_names=robot.joint_names,
        robot=robot.name,
        gait=gait,
        source=source,
        extra=extra,
    )


def load_motion_imitation(
    path: str | Path, robot: RobotSpec, *, gait: str | None = None, y_up_root: bool = True
) -> Clip:
    """Import a motion_imitation text clip for ``robot`` (normally Laikago, whose URDF angles it holds).

    ``y_up_root`` applies Laikago's y-up → z-up root frame correction (module docstring); set it False
    for files whose root orientation is already in the z-up model frame.
    """
    path = Path(path)
    data = _read_json(path)
    frames, dt = _frames(data, path, ("LoopMode", "FrameDuration", "Frames"))
    loop = data["LoopMode"]
    if loop not in ("Wrap", "Clamp"):
        raise QuadinspectError(f"{path}: LoopMode must be 'Wrap' or 'Clamp', got {loop!r}")
    q0 = xyzw_to_wxyz(np.asarray(LAIKAGO_YUP_QUAT_XYZW)) if y_up_root else None
    return _to_clip(
        frames,
        dt,
        leg_permutation(MOTION_IMITATION_LEG_ORDER, str(path)),
        robot,
        gait or guess_gait(path),
        f"motion_imitation:{path.name}",
        q0,
        {"loop_mode": np.array(loop), "y_up_root": np.array(y_up_root)},
        where=str(path),
    )


def load_tencent(path: str | Path, robot: RobotSpec, *, gait: str | None = None) -> Clip:
    """Import a Tencent ``*_ret.txt`` clip (MAX robot, 120 fps, z-up root, legs per ``LegOrder``)."""
    path = Path(path)
    data = _read_json(path)
    frames, dt = _frames(data, path, ("FrameDuration", "LegOrder", "Frames"))
    order = data["LegOrder"]
    if not isinstance(order, list) or len(order) != 4:
        raise QuadinspectError(f"{path}: LegOrder must list 4 legs, got {order!r}")
    return _to_clip(
        frames,
        dt,
        leg_permutation(order, str(path)),
        robot,
        gait or guess_gait(path),
        f"tencent:{path.name}",
        None,
        {"leg_order": np.array([str(x) for x in order])},
        where=str(path),
    )


IMPORTERS = {"motion_imitation": load_motion_imitation, "tencent": load_tencent}
"""Format name (as on the command line) → importer."""


def export_motion_imitation(clip: Clip, path: str | Path, *, y_up_root: bool = True, loop_mode: str = "Wrap") -> Path:
    """Write ``clip`` in the motion_imitation text format (inverse of :func:`load_motion_imitation`)."""
    quat = clip.root_quat
    if y_up_root:
        quat = quat_mul(quat, xyzw_to_wxyz(np.asarray(LAIKAGO_YUP_QUAT_XYZW)))
    perm = leg_permutation(MOTION_IMITATION_LEG_ORDER, "export")
    joints = np.empty_like(clip.joint_pos)
    joints[:, perm] = clip.joint_pos
    frames = np.concatenate([clip.root_pos, wxyz_to_xyzw(quat), joints], axis=1)
    path = Path(path)
    doc = {"LoopMode": loop_mode, "FrameDuration": clip.dt, "EnableCycleOffsetPosition": True,
           "EnableCycleOffsetRotation": True, "Frames": frames.tolist()}  # fmt: skip
    return write_json(path, doc, indent=None)


def export_tencent(clip: Clip, path: str | Path, *, leg_order: tuple[str, ...] = ("FR", "FL", "HR", "HL")) -> Path:
    """Write ``clip`` in the Tencent ``_ret.txt`` format (inverse of :func:`load_tencent`)."""
    perm = leg_permutation(leg_order, "export")
    joints = np.empty_like(clip.joint_pos)
    joints[:, perm] = clip.joint_pos
    frames = np.concatenate([clip.root_pos, wxyz_to_xyzw(clip.root_quat), joints], axis=1)
    doc = {"FrameDuration": clip.dt, "LegOrder": list(leg_order), "Frames": frames.tolist()}
    return write_json(path, doc, indent=None)
