"""The motion clip: one robot performing one gait, sampled at a fixed rate.

File format (``.npz``, see ../shared/design.md): ``fps``, ``root_pos [T,3]``, ``root_quat [T,4]`` (wxyz),
``joint_pos [T,12]`` (canonical order FL, FR, RL, RR × hip, thigh, calf), ``joint_names``, ``robot``,
``gait``, ``source``, and optionally ``keypoints [T,8,3]`` (world frame: feet FL, FR, RL, RR then hips
FL, FR, RL, RR). Velocities are derived on load, never stored.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from quadinspect.errors import QuadinspectError

GaitName = Literal[
    "walk",
    "run",
    "backward",
    "spin",
    "jump",
    "crawl",
    "fast_run",
    "turn_left",
    "turn_right",
    "side_left",
    "side_right",
]
"""A gait name, spelled out for type checkers and the command line."""
GAITS: tuple[str, ...] = get_args(GaitName)
"""Every gait the expert controller performs and the library holds (the one definition in the package;
``motion.controller`` gives each its command and timing)."""
KEYPOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{kind}" for kind in ("foot", "hip") for leg in ("FL", "FR", "RL", "RR"))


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


@dataclass(kw_only=True)
class Clip:
    """A motion clip in memory (arrays as in the file, velocities derived)."""

    fps: float
    root_pos: np.ndarray
    root_quat: np.ndarray
    joint_pos: np.ndarray
    joint_names: tuple[str, ...]
    robot: str
    gait: str
    source: str = ""
    keypoints: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    """Further arrays saved alongside (e.g. retargeting error per frame)."""

    def __post_init__(self) -> None:
        self.root_pos = np.asarray(self.root_pos, dtype=np.float64)
        self.root_quat = canonicalize_quat(np.asarray(self.root_quat, dtype=np.float64))
        self.joint_pos = np.asarray(self.joint_pos, dtype=np.float64)
        self.joint_names = tuple(str(n) for n in self.joint_names)
        if self.keypoints is not None:
            self.keypoints = np.asarray(self.keypoints, dtype=np.float64)
        validate(self)

    @property
    def num_frames(self) -> int:
        return len(self.root_pos)

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """Duration (s) from first to last frame."""
        return (self.num_frames - 1) / self.fps

    @property
    def root_lin_vel(self) -> np.ndarray:
        """[T,3] root linear velocity, world frame (m/s), central differences."""
        return np.gradient(self.root_pos, self.dt, axis=0)

    @property
    def root_ang_vel(self) -> np.ndarray:
        """[T,3] root angular velocity, world frame (rad/s), from consecutive orientations."""
        q = self.root_quat
        w = np.zeros((len(q), 3))
        if len(q) > 1:
            # Forward difference between frames, attributed to midpoints, then averaged to frames.
            d = quat_to_rotvec(quat_mul(q[1:], quat_conj(q[:-1]))) * self.fps
            w[0], w[-1] = d[0], d[-1]
            w[1:-1] = 0.5 * (d[1:] + d[:-1])
        return w

    @property
    def joint_vel(self) -> np.ndarray:
        """[T,12] joint velocities (rad/s), central differences."""
        return np.gradient(self.joint_pos, self.dt, axis=0)

    def save(self, path: str | Path) -> Path:
        """Write the clip atomically to ``path`` (.npz)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = dict(
            fps=np.array(self.fps),
            root_pos=self.root_pos,
            root_quat=self.root_quat,
            joint_pos=self.joint_pos,
            joint_names=np.array(self.joint_names),
            robot=np.array(self.robot),
            gait=np.array(self.gait),
            source=np.array(self.source),
        )
        if self.keypoints is not None:
            arrays["keypoints"] = self.keypoints
        for k, v in self.extra.items():
            arrays[f"extra_{k}"] = np.asarray(v)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
        return path


def validate(clip: Clip, where: str = "clip") -> None:
    """Raise QuadinspectError naming ``where`` if shapes or values are inconsistent."""
    t = len(clip.root_pos)
    problems = []
    if not (np.isfinite(clip.fps) and clip.fps > 0):
        problems.append(f"fps must be > 0, got {clip.fps}")
    if t < 2:
        problems.append(f"needs at least 2 frames, has {t}")
    if clip.root_pos.shape != (t, 3):
        problems.append(f"root_pos shape {clip.root_pos.shape}, expected ({t}, 3)")
    if clip.root_quat.shape != (t, 4):
        problems.append(f"root_quat shape {clip.root_quat.shape}, expected ({t}, 4)")
    if clip.joint_pos.shape != (t, 12):
        problems.append(f"joint_pos shape {clip.joint_pos.shape}, expected ({t}, 12)")
    if len(clip.joint_names) != 12:
        problems.append(f"joint_names has {len(clip.joint_names)} names, expected 12")
    if clip.keypoints is not None and clip.keypoints.shape != (t, 8, 3):
        problems.append(f"keypoints shape {clip.keypoints.shape}, expected ({t}, 8, 3)")
    if not problems:
        for name in ("root_pos", "root_quat", "joint_pos"):
            if not np.all(np.isfinite(getattr(clip, name))):
                problems.append(f"{name} contains NaN or Inf")
    if problems:
        raise QuadinspectError(f"{where}: " + "; ".join(problems))


def load_clip(path: str | Path) -> Clip:
    """Load a ``.npz`` clip; a missing, truncated or malformed file raises QuadinspectError naming it."""
    path = Path(path)
    if not path.is_file():
        raise QuadinspectError(f"{path}: no such clip file")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise QuadinspectError(f"{path}: not a readable .npz clip ({e})") from e
    required = ("fps", "root_pos", "root_quat", "joint_pos", "joint_names", "robot", "gait")
    missing = [k for k in required if k not in data]
    if missing:
        raise QuadinspectError(f"{path}: clip is missing fields {missing}")
    try:
        return Clip(
            fps=float(data["fps"]),
            root_pos=data["root_pos"],
            root_quat=data["root_quat"],
            joint_pos=data["joint_pos"],
            joint_names=tuple(data["joint_names"].tolist()),
            robot=str(data["robot"]),
            gait=str(data["gait"]),
            source=str(data.get("source", "")),
            keypoints=data.get("keypoints"),
            extra={k[6:]: v for k, v in data.items() if k.startswith("extra_")},
        )
    except QuadinspectError as e:
        raise QuadinspectError(f"{path}: {e}") from e
