"""The motion clip: one robot performing one gait, sampled at a fixed rate.

File format (``.npz``, see ../shared/design.md): ``fps``, ``root_pos [T,3]``, ``root_quat [T,4]`` (wxyz),
``joint_pos [T,12]`` (canonical order FL, FR, RL, RR × hip, thigh, calf), ``joint_names``, ``robot``,
``gait``, ``source``, and optionally ``keypoints [T,8,3]`` (world frame: feet FL, FR, RL, RR then hips
FL, FR, RL, RR). Velocities are derived on load, never stored. Float arrays are stored as float32
(:data:`STORAGE_DTYPE`) and read back as float64.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.rotations import canonicalize_quat, quat_conj, quat_mul, quat_to_rotvec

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
    "spin_cw",
    "high_step",
    "flying_trot",
    "fast_crawl",
    "leap",
    "high_leap",
]
"""A gait name, spelled out for type checkers and the command line."""
GAITS: tuple[str, ...] = get_args(GaitName)
"""Every gait the expert controller performs and the library holds (the one definition in the package;
``motion.controller`` gives each its command and timing)."""
KEYPOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{kind}" for kind in ("foot", "hip") for leg in ("FL", "FR", "RL", "RR"))

# The physical envelope a clip must stay inside (checked on construction, so on every load and import).
FPS_RANGE: tuple[float, float] = (2.0, 2000.0)
"""Frame rate (Hz) bounds: a frame lasts 0.5 ms to 0.5 s (files store it as fps or FrameDuration)."""
ROOT_XY_MAX_M = 1000.0
"""Largest horizontal distance (m) of the root from the world origin."""
ROOT_Z_RANGE_M: tuple[float, float] = (-1.0, 10.0)
"""Root height bounds (m, world z): below -1 m or above 10 m is not a quadruped on the ground."""
ROOT_SPEED_MAX_MPS = 30.0
"""Largest root speed between consecutive frames (m/s): faster is a teleport or a unit mix-up."""
JOINT_ABS_MAX_RAD = 2 * np.pi
"""Largest joint angle magnitude (rad); beyond a full turn the angles are not radians."""
KEYPOINT_ABS_MAX_M = ROOT_XY_MAX_M + 10.0
"""Largest keypoint coordinate magnitude (m)."""
STORAGE_DTYPE = np.float32
"""Precision of a clip file's float arrays. float32 keeps 7 significant digits (≤ 4 µm at 30 m from the
origin, ≤ 1e-6 rad), three orders below the retargeting error (mm), in half the bytes of float64: the
shipped library must stay under 15 MB (issue 10). In memory every array is float64."""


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
        quat = np.asarray(self.root_quat, dtype=np.float64)
        if quat.ndim == 2 and quat.shape[1] == 4 and np.all(np.isfinite(quat)):
            norm = np.linalg.norm(quat, axis=-1)
            if np.any(norm < 1e-6):
                raise QuadinspectError(
                    f"clip: root_quat frame {int(np.argmax(norm < 1e-6))} is a zero quaternion (not a rotation)"
                )
            quat = canonicalize_quat(quat)
        self.root_quat = quat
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

    def save(self, path: str | Path, keypoints: bool = True) -> Path:
        """Write the clip atomically to ``path`` (.npz, float arrays at :data:`STORAGE_DTYPE`).

        ``keypoints=False`` leaves the keypoints out of the file (a library clip's are forward kinematics
        of its own pose, recomputed on load by :func:`quadinspect.motion.library.load_entry`)."""
        from quadinspect.fileio import save_npz

        def stored(a: np.ndarray) -> np.ndarray:
            a = np.asarray(a)
            return a.astype(STORAGE_DTYPE) if np.issubdtype(a.dtype, np.floating) else a

        path = Path(path)
        arrays: dict[str, np.ndarray] = dict(
            fps=np.array(self.fps),  # the one float64: frame timing must not drift
            root_pos=stored(self.root_pos),
            root_quat=stored(self.root_quat),
            joint_pos=stored(self.joint_pos),
            joint_names=np.array(self.joint_names),
            robot=np.array(self.robot),
            gait=np.array(self.gait),
            source=np.array(self.source),
        )
        if keypoints and self.keypoints is not None:
            arrays["keypoints"] = stored(self.keypoints)
        for k, v in self.extra.items():
            arrays[f"extra_{k}"] = stored(v)
        return save_npz(path, compressed=True, **arrays)


def validate(clip: Clip, where: str = "clip") -> None:
    """Raise QuadinspectError naming ``where`` if shapes or values are inconsistent."""
    t = len(clip.root_pos)
    problems = []
    if not (np.isfinite(clip.fps) and FPS_RANGE[0] <= clip.fps <= FPS_RANGE[1]):
        problems.append(
            f"fps must be in [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}] (frame duration {1 / FPS_RANGE[1]:g} s to "
            f"{1 / FPS_RANGE[0]:g} s), got {clip.fps}"
        )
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
        problems += _physical_problems(clip)
    if problems:
        raise QuadinspectError(f"{where}: " + "; ".join(problems))


def _physical_problems(clip: Clip) -> list[str]:
    """Non-finite values and values outside the physical envelope, each naming its field."""
    arrays = {"root_pos": clip.root_pos, "root_quat": clip.root_quat, "joint_pos": clip.joint_pos}
    if clip.keypoints is not None:
        arrays["keypoints"] = clip.keypoints
    for k, v in clip.extra.items():
        if np.issubdtype(np.asarray(v).dtype, np.floating):
            arrays[f"extra_{k}"] = np.asarray(v)
    out = []
    for name, a in arrays.items():
        bad = ~np.isfinite(a)
        if bad.any():
            out.append(
                f"{name} contains {int(bad.sum())} NaN/Inf value(s) (first in frame {int(np.argwhere(bad)[0][0])})"
            )
    if out:
        return out

    def first(mask: np.ndarray) -> int:
        return int(np.argwhere(mask)[0][0])

    xy = np.linalg.norm(clip.root_pos[:, :2], axis=-1)
    if np.any(xy > ROOT_XY_MAX_M):
        out.append(f"root_pos is {xy.max():.4g} m from the origin at frame {first(xy > ROOT_XY_MAX_M)} "
                   f"(limit {ROOT_XY_MAX_M:g} m)")  # fmt: skip
    z = clip.root_pos[:, 2]
    lo, hi = ROOT_Z_RANGE_M
    if np.any((z < lo) | (z > hi)):
        out.append(f"root_pos height {z[first((z < lo) | (z > hi))]:.4g} m at frame {first((z < lo) | (z > hi))} is "
                   f"outside [{lo:g}, {hi:g}] m")  # fmt: skip
    if len(z) > 1:
        speed = np.linalg.norm(np.diff(clip.root_pos, axis=0), axis=-1) * clip.fps
        if np.any(speed > ROOT_SPEED_MAX_MPS):
            t = first(speed > ROOT_SPEED_MAX_MPS)
            out.append(f"root_pos jumps at {speed[t]:.4g} m/s between frames {t} and {t + 1} "
                       f"(limit {ROOT_SPEED_MAX_MPS:g} m/s: wrong units or fps?)")  # fmt: skip
    big = np.abs(clip.joint_pos) > JOINT_ABS_MAX_RAD
    if big.any():
        t, j = (int(i) for i in np.argwhere(big)[0])
        out.append(f"joint_pos {clip.joint_pos[t, j]:.4g} rad at frame {t} (joint {j}) beyond ±2π: not radians?")
    if clip.keypoints is not None:
        far = np.abs(clip.keypoints).reshape(len(clip.keypoints), -1).max(axis=1) > KEYPOINT_ABS_MAX_M
        if far.any():
            out.append(f"keypoints beyond ±{KEYPOINT_ABS_MAX_M:g} m from the origin at frame {first(far)}")
    return out


def load_clip(path: str | Path) -> Clip:
    """Load a ``.npz`` clip; a missing, truncated or malformed file raises QuadinspectError naming it."""
    path = Path(path)
    if not path.is_file():
        raise QuadinspectError(f"{path}: no such clip file")
    try:
        loaded = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise QuadinspectError(f"{path}: not a readable .npz clip ({e})") from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        kind = "an .npy array" if isinstance(loaded, np.ndarray) else type(loaded).__name__
        raise QuadinspectError(f"{path}: holds {kind}, not an .npz clip (fields fps, root_pos, root_quat, …)")
    try:
        with loaded as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise QuadinspectError(f"{path}: not a readable .npz clip ({e})") from None
    required = ("fps", "root_pos", "root_quat", "joint_pos", "joint_names", "robot", "gait")
    missing = [k for k in required if k not in data]
    if missing:
        raise QuadinspectError(f"{path}: clip is missing fields {missing}")
    try:
        return Clip(
            fps=_scalar(data["fps"], path, "fps"),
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
        raise QuadinspectError(f"{path}: {str(e).removeprefix('clip: ')}") from None
    except (TypeError, ValueError) as e:
        raise QuadinspectError(f"{path}: malformed clip field ({e})") from None


def _scalar(a: np.ndarray, path: Path, name: str) -> float:
    try:
        return float(np.asarray(a).reshape(()))
    except (TypeError, ValueError):
        raise QuadinspectError(f"{path}: {name} must be one number, got shape {np.shape(a)}") from None
