"""When to take off: the skill teacher's timing of a leap over the hurdle ahead.

A leap clip is a fixed sequence of hops, so where its feet land is set the moment it starts: entered at
frame f with the robot at the origin of its heading, every foot of every later frame sits at the clip's
own foot position relative to its root at f. The trots cannot be timed this way (their four feet
interleave footholds every few centimetres, ``benchmarks/motion/hurdle_windows.py``); a leap's pairs land
together, and its footholds shift along the course with the moment it is entered. So while a hurdle is
ahead, the teacher keeps walking and at each step asks whether entering the leap now would keep every
foot out of the hurdle over the next ``horizon_s``: no foot on the ground inside a ditch, none lower
than a bar's top above it (:class:`LeapTiming`). The first step where the answer is yes, it takes off.

Privileged (the world's bars and height field along the heading), as the other teacher cues.
"""

from __future__ import annotations

import numpy as np
import torch

from quadinspect.rl.clip_bank import ClipBank
from quadinspect.rl.overhead import bar_boxes
from quadinspect.rl.world_cache import WorldCache
from quadinspect.sim.world import World
from quadinspect.terrain.hurdles import GAP_PROBE_DEPTH

PROFILE_STEP_M = 0.01
"""Spacing of the hurdle profile along the heading (m)."""


def hurdle_profile(
    world: World, xy: np.ndarray, yaw: float, along: np.ndarray, bars: np.ndarray | None = None, max_top_m: float = 0.25
) -> np.ndarray:
    """Heights (m) at the points ``along`` (m, ahead of ``xy`` on heading ``yaw``): a bar's top where one of
    ``bars`` (:func:`~quadinspect.rl.overhead.bar_boxes` of the world, computed when not given) covers the
    point, the ground's height where it lies more than :data:`GAP_PROBE_DEPTH` below 0 (a ditch,
    negative), else 0."""
    px, py = xy[0] + along * np.cos(yaw), xy[1] + along * np.sin(yaw)
    out = np.zeros(len(along))
    if world.heightfield is not None:
        ground = world.ground_height(px, py)
        out = np.where(ground < -GAP_PROBE_DEPTH, ground, 0.0)
    for x0, x1, y0, y1, top in bar_boxes(world, max_top_m) if bars is None else bars:
        inside = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        out = np.where(inside, np.maximum(out, top), out)
    return out


class LeapTiming:
    """Would a leap clip entered now keep every foot out of the hurdles ahead? (See the module doc.)

    ``margin_m`` widens each hurdle on both sides (the primitive does not put a foot exactly where the
    clip does); ``horizon_s`` is how far ahead the clip's feet are checked (long enough for the hind feet
    to pass the widest hurdle: two or three hops).
    """

    def __init__(
        self,
        bank: ClipBank,
        dt: float,
        horizon_s: float = 2.0,
        margin_m: float = 0.03,
        reach_m: float = 3.0,
        max_top_m: float = 0.25,
    ):
        self.bank, self.foot_radius, self.margin_m, self.max_top_m = bank, bank.foot_radius, margin_m, max_top_m
        self.frames = torch.arange(max(1, round(horizon_s / dt)))
        self.along = np.arange(-1.0, reach_m, PROFILE_STEP_M)
        self._bars: WorldCache[np.ndarray] = WorldCache()

    def foot_paths(self, clip: torch.Tensor, frame: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(along [M, H, 4], height [M, H, 4]) of the feet of clips ``clip`` [M] from frame ``frame`` [M] on:
        positions ahead of the root at that frame along its heading (m), heights above the ground (m)."""
        b = self.bank
        now = b.start[clip] + frame
        rows = b.start[clip][:, None] + torch.minimum(frame[:, None] + self.frames, b.length[clip][:, None] - 1)
        rel = b.feet[rows] - b.pos[now][:, None, None, :]  # [M, H, 4, 3]
        yaw = b.yaw[now][:, None, None]
        ahead = torch.cos(yaw) * rel[..., 0] + torch.sin(yaw) * rel[..., 1]
        return ahead, b.feet[rows][..., 2]

    def clear(
        self, worlds: list[World], xy: np.ndarray, yaw: np.ndarray, clip: torch.Tensor, frame: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """For robots at ``xy`` [M, 2] heading ``yaw`` [M] in ``worlds``: ([M] bool, entering clip ``clip``
        [M] at frame ``frame`` [M] keeps every foot out of every ditch and above every bar ahead; [M] the
        distance (m) from the root to the nearest hurdle edge ahead, inf without one)."""
        ahead, height = self.foot_paths(clip, frame)
        out = torch.zeros(len(worlds), dtype=torch.bool)
        first = torch.full((len(worlds),), float("inf"))
        grow = int(round((self.margin_m + self.foot_radius) / PROFILE_STEP_M))
        for i, world in enumerate(worlds):
            bars = self._bars.get(world, lambda w: bar_boxes(w, self.max_top_m))
            prof = hurdle_profile(world, xy[i], float(yaw[i]), self.along, bars)
            front = np.flatnonzero((prof != 0.0) & (self.along >= 0.0))
            if len(front):
                first[i] = float(self.along[front[0]])
            # each hurdle widened by the margin and a foot's radius on both sides
            ditch = _dilate(prof < 0.0, grow)
            bar = _running_max(np.where(prof > 0.0, prof, 0.0), grow)
            idx = np.clip(
                np.round((ahead[i].numpy() - self.along[0]) / PROFILE_STEP_M).astype(np.int64), 0, len(prof) - 1
            )
            z = height[i].numpy()
            grounded = z < self.foot_radius + 0.01
            top = bar[idx]
            hit = (ditch[idx] & grounded) | ((top > 0.0) & (z < top + self.foot_radius))
            out[i] = not bool(hit.any())
        return out, first


def _dilate(mask: np.ndarray, k: int) -> np.ndarray:
    """``mask`` grown by ``k`` samples on each side."""
    if k <= 0 or not mask.any():
        return mask
    c = np.concatenate(([0], np.cumsum(mask.astype(np.int64))))
    n = len(mask)
    lo, hi = np.clip(np.arange(n) - k, 0, n), np.clip(np.arange(n) + k + 1, 0, n)
    return (c[hi] - c[lo]) > 0


def _running_max(values: np.ndarray, k: int) -> np.ndarray:
    """Maximum of ``values`` over a window of ``k`` samples on each side."""
    if k <= 0 or not values.any():
        return values
    padded = np.pad(values, k)
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * k + 1)
    return windows.max(axis=1)
