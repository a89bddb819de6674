"""The motion-matching teacher's clip bank: the library clips it may play, at the policy rate.

Each usable clip (walk, run, fast run, spin and its mirror, turns) is sampled at the policy step,
concatenated into flat torch arrays, and tagged with its category and mean forward speed; clips the
primitive does not track (:func:`untracked_clips`) are left out.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip
from quadinspect.motion.kinematics import RobotKinematics, motion_summary
from quadinspect.motion.mirror import mirror_clip
from quadinspect.motion.reference import ClipSampler
from quadinspect.robots.spec import RobotSpec
from quadinspect.tasks import quat as Q

CATEGORIES: tuple[str, ...] = ("spin_ccw", "spin_cw", "turn_left", "turn_right", "forward")
"""Kinds the teacher needs (``spin_cw``: the library's clockwise spin or, without one, a mirrored spin);
``crawl`` and ``high_step`` are used where the library has them."""
MIRRORED = "_mirrored"
"""Name suffix of a spin mirrored into a clockwise one (a motion the primitive never learned)."""


@dataclass
class ClipBank:
    """Library clips at the policy rate, concatenated (torch float32), with what each one does."""

    names: list[str]
    category: list[str]
    speed: torch.Tensor  # [C] mean forward speed (m/s)
    start: torch.Tensor  # [C]
    length: torch.Tensor  # [C]
    pos: torch.Tensor
    quat: torch.Tensor
    yaw: torch.Tensor
    joint_pos: torch.Tensor
    joint_vel: torch.Tensor
    lin_vel: torch.Tensor  # world
    ang_vel_body: torch.Tensor
    feet: torch.Tensor
    """[rows, 4, 3] foot keypoints (FL, FR, RL, RR) in the clip's own world frame (where its footholds fall)."""
    foot_radius: float = 0.0
    """The robot's foot radius (m): a foot keypoint is the foot's centre."""


def _category(gait: str) -> str | None:
    return {
        "spin": "spin_ccw",
        "spin_mirrored": "spin_cw",
        "spin_cw": "spin_cw",
        "turn_left": "turn_left",
        "turn_right": "turn_right",
        "walk": "forward",
        "run": "forward",
        "fast_run": "forward",
        "flying_trot": "forward",
        "crawl": "crawl",
        "fast_crawl": "crawl",
        "high_step": "high_step",
        "leap": "leap",
        "high_leap": "leap",
    }.get(gait)


def untracked_clips(eval_json: Path, min_success: float, names: Iterable[str] = ()) -> set[str]:
    """Names of the clips a primitive's ``eval.json`` reports completed in fewer than ``min_success`` of
    their episodes, plus those of ``names`` it does not evaluate at all (clips added to the library after
    the primitive was trained); empty when the file does not exist."""
    if not eval_json.is_file():
        return set()
    try:
        clips = json.loads(eval_json.read_text())["clips"]
        weak = {name for name, c in clips.items() if float(c["success_rate"]) < min_success}
    except (ValueError, KeyError, TypeError) as e:
        raise QuadinspectError(f"{eval_json}: not a primitive evaluation ({e})") from e
    return weak | (set(names) - set(clips))


def build_clip_bank(
    clips: list[tuple[str, Clip]], robot: RobotSpec, dt: float, exclude: set[str] | frozenset[str] = frozenset()
) -> ClipBank:
    """Resample the clips the teacher uses, except ``exclude``; without a clockwise spin among them the
    spins are mirrored into one."""
    kin = RobotKinematics(robot)
    chosen = [(n, c) for n, c in clips if n not in exclude and _category(c.gait) is not None]
    if not any(c.gait == "spin_cw" for _, c in chosen):
        chosen += [(n + MIRRORED, mirror_clip(c)) for n, c in chosen if c.gait == "spin"]
    cats = {_category(c.gait) for _, c in chosen}
    missing = [c for c in CATEGORIES if c not in cats]
    if missing:
        raise QuadinspectError(f"the motion-matching teacher needs clips of every kind; the library lacks {missing}")
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("pos", "quat", "jp", "jv", "v", "w", "feet")}
    start, length, speed, total = [], [], [], 0
    for _, clip in chosen:
        s = ClipSampler(clip, robot, kin)
        n = int(math.floor(s.duration / dt + 1e-9)) + 1
        st = s.sample(np.arange(n) * dt)
        rows["pos"].append(st.root_pos)
        rows["quat"].append(st.root_quat)
        rows["jp"].append(st.joint_pos)
        rows["jv"].append(st.joint_vel)
        rows["v"].append(st.root_lin_vel)
        rows["w"].append(st.root_ang_vel)
        rows["feet"].append(st.foot_pos)
        start.append(total)
        length.append(n)
        speed.append(motion_summary(clip)["mean_speed_mps"])
        total += n

    def t(x: list[np.ndarray]) -> torch.Tensor:
        return torch.as_tensor(np.concatenate(x), dtype=torch.float32)

    quat = t(rows["quat"])
    return ClipBank(
        names=[n for n, _ in chosen],
        category=[_category(c.gait) or "" for _, c in chosen],
        speed=torch.tensor(speed, dtype=torch.float32),
        start=torch.tensor(start),
        length=torch.tensor(length),
        pos=t(rows["pos"]),
        quat=quat,
        yaw=Q.yaw_of(quat),
        joint_pos=t(rows["jp"]),
        joint_vel=t(rows["jv"]),
        lin_vel=t(rows["v"]),
        ang_vel_body=t(rows["w"]),
        feet=t(rows["feet"]),
        foot_radius=robot.foot_radius,
    )
