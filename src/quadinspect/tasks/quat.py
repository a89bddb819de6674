"""Quaternion and frame helpers on batched torch tensors (wxyz, MuJoCo's convention).

The numpy and scalar versions live in :mod:`quadinspect.rotations`; these are their
torch twins the tasks use, so that task terms run unchanged on a GPU backend.
"""

from __future__ import annotations

import torch


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product of wxyz quaternions ``[..., 4]``."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """Conjugate = inverse of a unit quaternion."""
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v [..., 3]`` by unit quaternions ``q [..., 4]`` (body → world for a root quat)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quat_rotate_inv(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate ``v`` by the inverse of ``q`` (world → body for a root quat)."""
    return quat_rotate(quat_conj(q), v)


def yaw_of(q: torch.Tensor) -> torch.Tensor:
    """Heading angle (rad) of wxyz orientations."""
    w, x, y, z = q.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion of a rotation by ``yaw`` about world z."""
    h = 0.5 * yaw
    z = torch.zeros_like(h)
    return torch.stack((torch.cos(h), z, z, torch.sin(h)), dim=-1)


def heading_quat(q: torch.Tensor) -> torch.Tensor:
    """The yaw-only part of ``q``: the robot's heading frame (x forward on the ground, z up)."""
    return yaw_quat(yaw_of(q))


def quat_angle(q: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad, in [0, π]) of unit quaternions."""
    return 2.0 * torch.atan2(q[..., 1:].norm(dim=-1), q[..., 0].abs())


def projected_gravity(q: torch.Tensor) -> torch.Tensor:
    """Unit gravity direction (0, 0, −1) seen in the body frame: roll and pitch without yaw."""
    g = torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype, device=q.device)
    g[..., 2] = -1.0
    return quat_rotate_inv(q, g)


def tilt_angle(q: torch.Tensor) -> torch.Tensor:
    """Angle (rad) between the body z axis and world up."""
    return torch.acos(torch.clamp(-projected_gravity(q)[..., 2], -1.0, 1.0))


def rot6d(q: torch.Tensor) -> torch.Tensor:
    """First two columns of the rotation matrix of ``q`` ``[..., 6]``: a continuous orientation code."""
    x = torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype, device=q.device)
    y = torch.zeros_like(x)
    x[..., 0] = 1.0
    y[..., 1] = 1.0
    return torch.cat((quat_rotate(q, x), quat_rotate(q, y)), dim=-1)
