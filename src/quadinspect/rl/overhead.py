"""Where a standing robot would hit something overhead, trip over a low bar or step into a ditch: the
skill teacher's cues to crawl, to step high and to leap.

Privileged (the teacher reads the world's obstacles, not the sensors), which is fine for a teacher the
student only imitates. An obstacle counts as *overhead* when its underside is above the ground by more
than ``min_gap_m`` (it is not a post or a block standing on the ground) and below ``clearance_m`` (a
standing Go2 reaches 0.366 m); as a *bar* (:class:`StepOverCue`) when it stands on the ground and its
top is below ``max_top_m``. A robot is *under or before* one when a point of the segment from its base
to ``lookahead_m`` ahead lies inside the obstacle's footprint grown by ``margin_m``.
"""

from __future__ import annotations

import numpy as np

from quadinspect.rl.world_cache import WorldCache
from quadinspect.sim.world import Obstacle, World
from quadinspect.terrain.hurdles import GAP_PROBE_DEPTH


def _half_extents(ob: Obstacle) -> np.ndarray:
    """World-axis half-extents (x, y, z) of a box (rotated: its axis-aligned bounds); an upright
    cylinder/capsule's (radius, radius, half-length)."""
    if ob.kind != "box":
        return np.array([ob.size[0], ob.size[0], ob.size[1]], dtype=float)
    w, x, y, z = ob.quat
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return np.abs(rot) @ np.asarray(ob.size[:3], dtype=float)


def heights_above_ground(world: World, ob: Obstacle) -> tuple[float, float]:
    """(underside, top) of an obstacle, in metres above the ground beneath its centre."""
    half = _half_extents(ob)
    ground = float(world.ground_height(np.array(ob.pos[0]), np.array(ob.pos[1])))
    return ob.pos[2] - half[2] - ground, ob.pos[2] + half[2] - ground


def _footprints(world: World, keep) -> np.ndarray:
    """[M, 5] (x_min, x_max, y_min, y_max, top above the ground) of the world's boxes whose (underside,
    top) heights above the ground satisfy ``keep`` (axis-aligned bounds of rotated ones)."""
    out = []
    for ob in world.obstacles:
        if ob.kind != "box":
            continue
        half = _half_extents(ob)
        cx, cy = ob.pos[0], ob.pos[1]
        bottom, top = heights_above_ground(world, ob)
        if keep(bottom, top):
            out.append((cx - half[0], cx + half[0], cy - half[1], cy + half[1], top))
    return np.array(out, dtype=float).reshape(-1, 5)


def bar_boxes(world: World, max_top_m: float = 0.25, min_gap_m: float = 0.1) -> np.ndarray:
    """[M, 5] footprints and tops (as :func:`_footprints`) of the boxes standing on the ground (underside
    below ``min_gap_m``) with their top below ``max_top_m``: the bars :class:`StepOverCue` steps over."""
    return _footprints(world, lambda bottom, top: bottom < min_gap_m and top < max_top_m)


class OverheadCue:
    """Per env: is an overhead obstacle above the base or within ``lookahead_m`` ahead? (See module doc.)"""

    def __init__(
        self, lookahead_m: float = 0.8, clearance_m: float = 0.40, min_gap_m: float = 0.1, margin_m: float = 0.45
    ):
        self.lookahead_m, self.clearance_m, self.min_gap_m, self.margin_m = (
            lookahead_m,
            clearance_m,
            min_gap_m,
            margin_m,
        )
        self._cache: WorldCache[np.ndarray] = WorldCache()
        self._ahead = np.linspace(0.0, max(lookahead_m, 0.0), 9)

    def _boxes(self, world: World) -> np.ndarray:
        return self._cache.get(world, lambda w: _footprints(w, self._keep)[:, :4])

    def _keep(self, bottom: float, top: float) -> bool:
        """An obstacle to crawl under: its underside between ``min_gap_m`` and ``clearance_m``."""
        return self.min_gap_m < bottom < self.clearance_m

    def __call__(self, worlds: list[World], xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """[N] bool for robots at ``xy`` [N, 2] heading ``yaw`` [N] in their ``worlds``."""
        out = np.zeros(len(worlds), dtype=bool)
        if self.lookahead_m <= 0:
            return out
        for i, world in enumerate(worlds):
            boxes = self._boxes(world)
            if not len(boxes):
                continue
            px = xy[i, 0] + self._ahead * np.cos(yaw[i])
            py = xy[i, 1] + self._ahead * np.sin(yaw[i])
            m = self.margin_m
            inside = (
                (px[:, None] >= boxes[None, :, 0] - m)
                & (px[:, None] <= boxes[None, :, 1] + m)
                & (py[:, None] >= boxes[None, :, 2] - m)
                & (py[:, None] <= boxes[None, :, 3] + m)
            )
            out[i] = bool(inside.any())
        return out


class StepOverCue(OverheadCue):
    """Per env: is a low bar (standing on the ground, top below ``max_top_m``) under the base or within
    ``lookahead_m`` ahead? The teacher's cue to step high."""

    def __init__(
        self, lookahead_m: float = 0.6, max_top_m: float = 0.25, min_gap_m: float = 0.1, margin_m: float = 0.3
    ):
        super().__init__(lookahead_m, max_top_m, min_gap_m, margin_m)

    def _keep(self, bottom: float, top: float) -> bool:
        return bottom < self.min_gap_m and top < self.clearance_m


class LeapCue(StepOverCue):
    """Per env: a bar (as :class:`StepOverCue`, top below ``max_top_m``) or a ditch (ground more than
    ``ditch_depth_m`` below the highest ground along the segment) under the base or within
    ``lookahead_m`` ahead? The teacher's cue to leap (the hurdles' bars and gaps). Ditches are read
    from the world's height field along the segment from ``margin_m`` behind the base; on a sloped
    course the slope itself would count, so the cue is for flat courses with hurdles."""

    def __init__(
        self,
        lookahead_m: float = 0.6,
        max_top_m: float = 0.25,
        min_gap_m: float = 0.1,
        margin_m: float = 0.3,
        ditch_depth_m: float = GAP_PROBE_DEPTH,
    ):
        super().__init__(lookahead_m, max_top_m, min_gap_m, margin_m)
        self.ditch_depth_m = ditch_depth_m
        self._along = np.linspace(-margin_m, max(lookahead_m, 0.0), 25)

    def __call__(self, worlds: list[World], xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        out = super().__call__(worlds, xy, yaw)
        if self.lookahead_m <= 0:
            return out
        for i, world in enumerate(worlds):
            if out[i] or world.heightfield is None:
                continue
            ground = world.ground_height(
                xy[i, 0] + self._along * np.cos(yaw[i]), xy[i, 1] + self._along * np.sin(yaw[i])
            )
            out[i] = bool(ground.min() < ground.max() - self.ditch_depth_m)
        return out
