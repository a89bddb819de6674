"""Proprioceptive state s_t^p, shared by every level (imitation, navigation, inspection).

One frame = ``[root height above the ground under the robot (1), projected gravity (3), joint pos (12),
root lin vel in the body frame (3), root ang vel body (3), joint vel (12), last PD targets − stand
pose (12)]`` = 46 values; s_t^p stacks the last ``history`` frames, newest first. The frozen
primitive's decoder reads exactly this, so every level must build it with these functions.
"""

from __future__ import annotations

import torch

from quadinspect.tasks import quat as Q

PROPRIO_FRAME: tuple[tuple[str, int], ...] = (
    ("root_height", 1),
    ("projected_gravity", 3),
    ("joint_pos", 12),
    ("root_lin_vel_body", 3),
    ("root_ang_vel_body", 3),
    ("joint_vel", 12),
    ("last_target_minus_stand", 12),
)
PROPRIO_FRAME_DIM = sum(n for _, n in PROPRIO_FRAME)


def proprio_frame(
    root_height: torch.Tensor,
    root_quat: torch.Tensor,
    joint_pos: torch.Tensor,
    lin_vel_world: torch.Tensor,
    ang_vel_body: torch.Tensor,
    joint_vel: torch.Tensor,
    last_targets: torch.Tensor,
    stand: torch.Tensor,
) -> torch.Tensor:
    """One ``[N, 46]`` frame (layout :data:`PROPRIO_FRAME`); ``root_height`` is ``[N]``."""
    return torch.cat(
        (
            root_height[:, None],
            Q.projected_gravity(root_quat),
            joint_pos,
            Q.quat_rotate_inv(root_quat, lin_vel_world),
            ang_vel_body,
            joint_vel,
            last_targets - stand,
        ),
        dim=-1,
    )


class ProprioHistory:
    """The last ``history`` frames per env ``[N, H, 46]``, newest first."""

    def __init__(self, num_envs: int, history: int):
        self.buf = torch.zeros(num_envs, history, PROPRIO_FRAME_DIM)

    def push(self, frame: torch.Tensor) -> None:
        self.buf = torch.roll(self.buf, 1, dims=1)
        self.buf[:, 0] = frame

    def fill(self, ids: torch.Tensor, frame: torch.Tensor) -> None:
        """Start envs ``ids`` with every history slot equal to ``frame [len(ids), 46]``."""
        self.buf[ids] = frame[:, None, :].expand(-1, self.buf.shape[1], -1)

    def flat(self) -> torch.Tensor:
        return self.buf.flatten(1)


def proprio_layout(history: int) -> list[list]:
    """``[[name, start, stop], …]`` of s_t^p."""
    rows, i = [], 0
    for k in range(history):
        for name, n in PROPRIO_FRAME:
            rows.append([f"{name}[t-{k}]", i, i + n])
            i += n
    return rows


def read_robot_state(sim) -> dict[str, torch.Tensor]:
    """float32 torch copies of a :class:`~quadinspect.sim.batch.BatchedSim`'s robot state (one small copy
    per step): ``root_pos``, ``root_quat``, ``joint_pos``, ``lin_vel_world``, ``ang_vel_body``, ``joint_vel``."""
    qpos = torch.from_numpy(sim.qpos).float()
    qvel = torch.from_numpy(sim.qvel).float()
    r, rv = sim.jmap.root_qpos, sim.jmap.root_qvel
    return {
        "root_pos": qpos[:, r : r + 3],
        "root_quat": qpos[:, r + 3 : r + 7],
        "joint_pos": qpos[:, sim.jmap.qpos],
        "lin_vel_world": qvel[:, rv : rv + 3],
        "ang_vel_body": qvel[:, rv + 3 : rv + 6],
        "joint_vel": qvel[:, sim.jmap.qvel],
    }
