"""The reference clips of the imitation task: which clips (:func:`load_clips`) and all of them resampled
at the policy rate into one torch table (:class:`ReferenceTable`, :func:`build_reference_table`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip, load_clip
from quadinspect.motion.kinematics import RobotKinematics
from quadinspect.motion.library import library_dir, load_entry, load_manifest
from quadinspect.motion.reference import ClipSampler as _ClipReference
from quadinspect.sim.batch import BatchedSim
from quadinspect.tasks import quat as Q

if TYPE_CHECKING:
    from quadinspect.tasks.imitation import ImitationConfig


@dataclass
class ReferenceTable:
    """All clips resampled at the policy rate, concatenated (torch, float32). Frame ``k`` of clip ``c``
    is row ``start[c] + k``; rows past a clip's end repeat its last frame for look-ahead."""

    names: list[str]
    gaits: list[str]
    start: torch.Tensor  # [C] long
    length: torch.Tensor  # [C] long, frames at the policy rate
    root_pos: torch.Tensor
    root_quat: torch.Tensor
    joint_pos: torch.Tensor
    root_lin_vel: torch.Tensor  # world
    root_ang_vel_body: torch.Tensor
    root_ang_vel_world: torch.Tensor
    joint_vel: torch.Tensor
    foot_rel_heading: torch.Tensor  # [F, 4, 3] feet − root in the reference heading frame
    foot_pos: torch.Tensor  # [F, 4, 3] feet, world frame
    qpos0: np.ndarray  # float64 copies for resets
    qvel0: np.ndarray

    @property
    def num_clips(self) -> int:
        return len(self.names)


def build_reference_table(clips: list[tuple[str, Clip]], dt: float, pad: int, sim: BatchedSim) -> ReferenceTable:
    """Resample ``clips`` (name, clip) at the policy period ``dt`` with ``pad`` look-ahead rows each."""
    robot = sim.robot
    kin = RobotKinematics(robot)
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("pos", "quat", "jp", "v", "wb", "jv", "feet", "qpos", "qvel")}
    start, length = [], []
    total = 0
    for name, clip in clips:
        ref = _ClipReference(clip, robot, kin)
        n = int(math.floor(ref.duration / dt + 1e-9)) + 1
        if n < 3:
            raise QuadinspectError(f"clip {name}: {ref.duration:.3f} s is too short to imitate (needs ≥ {2 * dt} s)")
        times = np.minimum(np.arange(n + pad) * dt, ref.duration)
        s = ref.sample(times)
        rows["pos"].append(s.root_pos)
        rows["quat"].append(s.root_quat)
        rows["jp"].append(s.joint_pos)
        rows["v"].append(s.root_lin_vel)
        rows["wb"].append(s.root_ang_vel)
        rows["jv"].append(s.joint_vel)
        rows["feet"].append(s.foot_pos)
        rows["qpos"].append(s.qpos(sim.nq, sim.jmap.qpos, sim.jmap.root_qpos))
        rows["qvel"].append(s.qvel(sim.nv, sim.jmap.qvel, sim.jmap.root_qvel))
        start.append(total)
        length.append(n)
        total += n + pad
    cat = {k: np.concatenate(v) for k, v in rows.items()}

    def t(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, dtype=torch.float32)

    quat = t(cat["quat"])
    pos = t(cat["pos"])
    hq = Q.heading_quat(quat)
    feet_rel = Q.quat_rotate_inv(hq[:, None, :].expand(-1, 4, -1), t(cat["feet"]) - pos[:, None, :])
    wb = t(cat["wb"])
    return ReferenceTable(
        names=[n for n, _ in clips],
        gaits=[c.gait for _, c in clips],
        start=torch.tensor(start, dtype=torch.long),
        length=torch.tensor(length, dtype=torch.long),
        root_pos=pos,
        root_quat=quat,
        joint_pos=t(cat["jp"]),
        root_lin_vel=t(cat["v"]),
        root_ang_vel_body=wb,
        root_ang_vel_world=Q.quat_rotate(quat, wb),
        joint_vel=t(cat["jv"]),
        foot_rel_heading=feet_rel,
        foot_pos=t(cat["feet"]),
        qpos0=cat["qpos"],
        qvel0=cat["qvel"],
    )


def load_clips(cfg: ImitationConfig) -> list[tuple[str, Clip]]:
    """The (name, clip) pairs ``cfg`` asks for: library clips by name plus extra files."""
    out: list[tuple[str, Clip]] = []
    if cfg.clips != ("none",):
        directory = Path(cfg.library) if cfg.library else library_dir()
        entries = {e["name"]: e for e in load_manifest(directory)}
        names = list(cfg.clips) or sorted(entries)
        unknown = [n for n in names if n not in entries]
        if unknown:
            raise QuadinspectError(f"clips {unknown} are not in the library at {directory} (has: {sorted(entries)})")
        out += [(n, load_entry(directory, entries[n])) for n in names]
    for f in cfg.clip_files:
        out.append((Path(f).stem, load_clip(f)))
    if not out:
        raise QuadinspectError("no clips to imitate: the library is empty and no --clip-files were given")
    for name, clip in out:
        if clip.robot != "go2":
            raise QuadinspectError(f"clip {name}: robot is {clip.robot!r}; imitation needs Go2 clips (retarget first)")
    return out
