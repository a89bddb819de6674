"""Where to walk to get around what the robot sees: the skill teacher's gap cue, from the ray ring alone.

The world detour (:mod:`quadinspect.rl.detour`) plans over the world's obstacles, which the student
never sees: DAgger then asks the skill network to imitate steering that is not a function of its
observation (obstacles behind others, a global shortest path), and on cubes the student plateaued at
≈ 20% under a teacher at 84%. This cue reads only the ray ring the student gets (``obs["rays"]``:
distances in the heading frame, counter-clockwise from straight ahead), so a student with the same
rays can in principle make the same choice.

Per robot and step: the hit points of the rays (``r < max_range``) are placed in the heading frame; a
direction is *open* when no hit point lies in the corridor ``half_width_m`` to either side of it, from
the robot to ``length_m`` ahead (or to the target, if nearer). If the straight line to the target is
open, the command is left alone; otherwise the teacher steers toward the point ``lookahead_m`` along
the open ray direction nearest the target's bearing. Where nothing is open it heads for the target.
"""

from __future__ import annotations

import math

import torch


class RayGapCue:
    """The gap cue of a ring of ``num_rays`` rays (see the module docstring)."""

    def __init__(
        self,
        num_rays: int,
        max_range_m: float,
        half_width_m: float = 0.3,
        length_m: float = 2.0,
        lookahead_m: float = 1.0,
    ):
        if num_rays < 4:
            raise ValueError(f"the gap cue needs a ray ring of at least 4 rays, got {num_rays}")
        self.max_range_m, self.half_width_m = float(max_range_m), float(half_width_m)
        self.length_m, self.lookahead_m = float(length_m), float(lookahead_m)
        self.theta = torch.arange(num_rays, dtype=torch.float32) * (2.0 * math.pi / num_rays)
        self.dirs = torch.stack((torch.cos(self.theta), torch.sin(self.theta)), dim=-1)  # [K, 2]
        self.blocked = torch.zeros(0, dtype=torch.bool)
        """[N] after a call: whether the straight line to the target was blocked (the cue steered)."""

    def open_directions(self, rays: torch.Tensor, dirs: torch.Tensor, reach: torch.Tensor) -> torch.Tensor:
        """[N, C] whether each of the directions ``dirs`` [N, C, 2] (unit, heading frame) is open up to
        ``reach`` [N] metres, given ``rays`` [N, K] (m)."""
        hit = rays < self.max_range_m - 1e-3
        pts = rays[..., None] * self.dirs  # [N, K, 2] hit points
        along = torch.einsum("nkd,ncd->nck", pts, dirs)  # [N, C, K]
        lat = pts[:, None, :, 1] * dirs[..., 0:1] - pts[:, None, :, 0] * dirs[..., 1:2]
        inside = hit[:, None, :] & (along > 0.0) & (along < reach[:, None, None]) & (lat.abs() < self.half_width_m)
        return ~inside.any(-1)

    def __call__(self, rays: torch.Tensor, command: torch.Tensor) -> torch.Tensor:
        """``command`` [N, 3] (target x, y in the heading frame, speed) with the target replaced by the
        gap's sub-goal where the straight line to it is blocked."""
        if self.lookahead_m <= 0:
            return command
        goal = command[:, :2]
        dist = goal.norm(dim=-1)
        reach = torch.clamp(dist, max=self.length_m)
        bearing = torch.atan2(goal[:, 1], goal[:, 0])
        straight = torch.stack((torch.cos(bearing), torch.sin(bearing)), dim=-1)[:, None]  # [N, 1, 2]
        blocked = ~self.open_directions(rays, straight, reach)[:, 0]
        self.blocked = blocked
        if not bool(blocked.any()):
            return command
        ids = blocked.nonzero().flatten()
        cand = self.dirs.expand(len(ids), -1, -1)
        free = self.open_directions(rays[ids], cand, reach[ids])  # [M, K]
        off = torch.remainder(self.theta[None] - bearing[ids, None] + math.pi, 2.0 * math.pi) - math.pi
        cost = torch.where(free, off.abs(), torch.full_like(off, math.inf))
        best = cost.argmin(-1)
        found = torch.isfinite(cost.gather(1, best[:, None]))[:, 0]
        out = command.clone()
        step = min(self.lookahead_m, self.length_m)
        sub = self.dirs[best] * step
        keep = ids[found]
        out[keep, 0:2] = sub[found]
        return out
