"""Inclined ground for the primitive level: tilted planes, and the reference clips tilted onto them.

Why: the primitive imitated on flat ground climbs about 7° at walking pace
(``benchmarks/skill/ramp_climb.py``), while the rough scenario draws its incline from U(0°, 15°), and
the skill teacher's ``follow_slope`` reference (the clip pitched onto the slope) asks the primitive
for a gait it never tracked. Here one rotation R about a horizontal axis through the origin tilts a
clip and its ground plane together: every foot the clip puts on the floor lands on the tilted plane,
the trunk stays parallel to it, and only gravity acts differently — the gait as it would be walked
on that slope. Clips head every way, so a plane gives some clips an uphill, others a downhill or a
sideways slope.

Copy 0 of :func:`incline_reference_table` is always the level clip set; copy ``k`` is the set tilted
by ``rotations[k - 1]`` and row ``r`` of copy ``k`` is row ``k · rows + r`` of the stacked table.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.sim.world import Heightfield, World
from quadinspect.tasks import quat as Q
from quadinspect.tasks.reference_table import ReferenceTable

MAX_INCLINE_DEG = 30.0
"""Steepest incline accepted: beyond it the 60° fall threshold and the feet's friction (0.4–1.0,
tan 30° = 0.58) leave no gait to learn."""


def incline_rotations(count: int, deg_range: tuple[float, float], gen: torch.Generator) -> torch.Tensor:
    """``[count, 4]`` wxyz rotations, each tilting the ground by an angle U(``deg_range``) toward a
    downhill azimuth U(0, 2π): the rotation about the horizontal axis ẑ × downhill."""
    lo, hi = (float(d) for d in deg_range)
    if not (0.0 <= lo <= hi <= MAX_INCLINE_DEG):
        raise QuadinspectError(f"incline range must satisfy 0 <= lo <= hi <= {MAX_INCLINE_DEG}°, got {deg_range}")
    if count < 1:
        raise QuadinspectError(f"the number of inclined planes must be >= 1, got {count}")
    angle = torch.deg2rad(lo + (hi - lo) * torch.rand(count, generator=gen))
    azimuth = 2.0 * math.pi * torch.rand(count, generator=gen)
    half = 0.5 * angle
    # axis ẑ × (cos az, sin az, 0) = (−sin az, cos az, 0)
    return torch.stack(
        (
            torch.cos(half),
            -torch.sin(azimuth) * torch.sin(half),
            torch.cos(azimuth) * torch.sin(half),
            torch.zeros_like(half),
        ),
        dim=-1,
    )


def incline_deg(rotation: torch.Tensor) -> torch.Tensor:
    """Angle (degrees) between the tilted ground's normal ``R ẑ`` and the vertical, for ``[..., 4]``."""
    up = torch.zeros(*rotation.shape[:-1], 3)
    up[..., 2] = 1.0
    return torch.rad2deg(torch.arccos(Q.quat_rotate(rotation, up)[..., 2].clamp(-1.0, 1.0)))


def inclined_plane(rotation: torch.Tensor, half_extent_m: float, resolution_m: float = 1.0) -> World:
    """The plane through the origin with normal ``R ẑ`` as a heightfield world covering
    ``±half_extent_m``. A plane is exact at any grid spacing (its triangles are coplanar), so the grid
    is coarse."""
    up = torch.tensor([0.0, 0.0, 1.0])
    nx, ny, nz = Q.quat_rotate(rotation[None].float(), up[None])[0].double().tolist()
    cells = max(2, int(math.ceil(2.0 * half_extent_m / resolution_m)) + 1)
    axis = -half_extent_m + resolution_m * np.arange(cells)
    gx, gy = np.meshgrid(axis, axis)  # rows along +y, columns along +x (Heightfield's layout)
    heights = -(nx * gx + ny * gy) / nz
    extent = float(axis[-1])
    return World(
        heightfield=Heightfield(heights=heights, resolution=resolution_m, origin=(-half_extent_m, -half_extent_m)),
        bounds=(-half_extent_m, -half_extent_m, extent, extent),
    )


def reference_extent_m(table: ReferenceTable) -> float:
    """Largest |x| or |y| any reference root or foot reaches (m): what an inclined plane must cover."""
    return float(max(table.root_pos[:, :2].abs().max(), table.foot_pos[..., :2].abs().max()))


def incline_reference_table(
    table: ReferenceTable, rotations: torch.Tensor, root_qpos: int = 0, root_qvel: int = 0
) -> ReferenceTable:
    """``table`` stacked with one copy per rotation, each tilted by it about the origin (copy 0 is
    ``table`` itself). Positions, orientations and world-frame velocities turn with R; body-frame
    angular velocity and joint trajectories are unchanged; feet relative to the root are re-expressed
    in the tilted clip's heading frame. ``root_qpos`` / ``root_qvel``: the free joint's addresses in
    ``qpos0`` / ``qvel0``."""
    rows = len(table.root_pos)
    parts: dict[str, list] = {k: [] for k in ("pos", "quat", "v", "ww", "feet", "qpos", "qvel")}
    for rot in torch.cat((torch.tensor([[1.0, 0.0, 0.0, 0.0]]), rotations.float())):
        r = rot.expand(rows, 4)
        pos, quat = Q.quat_rotate(r, table.root_pos), Q.quat_mul(r, table.root_quat)
        feet = Q.quat_rotate(r[:, None].expand(-1, 4, -1), table.foot_pos)
        qpos, qvel = table.qpos0.copy(), table.qvel0.copy()
        qpos[:, root_qpos : root_qpos + 3] = pos.double().numpy()
        qpos[:, root_qpos + 3 : root_qpos + 7] = quat.double().numpy()
        v = Q.quat_rotate(r, table.root_lin_vel)
        qvel[:, root_qvel : root_qvel + 3] = v.double().numpy()  # linear: world frame; angular: body frame
        for k, x in zip(
            parts, (pos, quat, v, Q.quat_rotate(r, table.root_ang_vel_world), feet, qpos, qvel), strict=True
        ):
            parts[k].append(x)
    pos, quat, feet = torch.cat(parts["pos"]), torch.cat(parts["quat"]), torch.cat(parts["feet"])
    hq = Q.heading_quat(quat)
    copies = len(parts["pos"])
    return dataclasses.replace(
        table,
        root_pos=pos,
        root_quat=quat,
        joint_pos=table.joint_pos.repeat(copies, 1),
        root_lin_vel=torch.cat(parts["v"]),
        root_ang_vel_body=table.root_ang_vel_body.repeat(copies, 1),
        root_ang_vel_world=torch.cat(parts["ww"]),
        joint_vel=table.joint_vel.repeat(copies, 1),
        foot_rel_heading=Q.quat_rotate_inv(hq[:, None, :].expand(-1, 4, -1), feet - pos[:, None, :]),
        foot_pos=feet,
        qpos0=np.concatenate(parts["qpos"]),
        qvel0=np.concatenate(parts["qvel"]),
    )


def spread_inclined(num_envs: int, share: float, planes: int) -> torch.Tensor:
    """``[num_envs]`` copy index of each env: 0 (level) or 1…``planes`` (inclined), a ``share`` of the
    envs inclined, spread evenly over the env indices (so both simulator workers get their part) and
    over the planes round-robin."""
    if not 0.0 <= share <= 1.0:
        raise QuadinspectError(f"the inclined share of envs must be in [0, 1], got {share}")
    i = torch.arange(num_envs, dtype=torch.float64)
    inclined = torch.floor((i + 1) * share) > torch.floor(i * share)
    out = torch.zeros(num_envs, dtype=torch.long)
    out[inclined] = torch.arange(int(inclined.sum())) % max(planes, 1) + 1
    return out
