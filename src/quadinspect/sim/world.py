"""The description of a world a robot walks in: terrain heights plus static obstacles.

Terrain generators (``quadinspect.terrain``) produce a :class:`World`; :mod:`quadinspect.sim.scene`
turns it into a MuJoCo model and the sensors read its height grid directly (ray-marching the array is
~40× cheaper than casting MuJoCo rays into a heightfield).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from quadinspect.errors import QuadinspectError

MAX_FRICTION = 10.0
"""Largest sliding friction a World accepts (rubber on concrete is about 1)."""
SITE_FRICTION = 0.7
"""Sliding friction of the highway site, its ground and the feet on it (paper Sec. III.A): the one
definition of the paper's 0.7 (re-exported by :mod:`quadinspect.sim.config`)."""

ObstacleKind = Literal["box", "capsule", "cylinder"]


class HeightfieldError(QuadinspectError, ValueError):
    """An impossible height grid (a user's map, usually): a QuadinspectError the CLI prints as one
    line, and a ValueError for the callers that catch those to name the file."""


@dataclass(kw_only=True)
class Heightfield:
    """A regular grid of ground heights.

    ``heights[i, j]`` is the ground height (m) at world ``x = origin[0] + j * resolution``,
    ``y = origin[1] + i * resolution`` (grid vertices; rows run along +y, columns along +x).
    """

    heights: np.ndarray
    """[ny, nx] float heights in metres."""
    resolution: float
    """Grid spacing (m)."""
    origin: tuple[float, float] = (0.0, 0.0)
    """World (x, y) of ``heights[0, 0]`` (m)."""

    def __post_init__(self) -> None:
        h = np.asarray(self.heights, dtype=np.float64)
        if h.ndim != 2 or min(h.shape) < 2:
            raise HeightfieldError(f"heightfield must be a 2D array of at least 2x2, got shape {h.shape}")
        if not np.all(np.isfinite(h)):
            raise HeightfieldError(
                f"heightfield contains {int(np.sum(~np.isfinite(h)))} NaN/Inf value(s) (heights beyond float32 "
                "range, ±3.4e38 m, become Inf)"
            )
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise HeightfieldError(f"heightfield resolution must be a finite number > 0, got {self.resolution}")
        self.heights = h

    @property
    def size(self) -> tuple[float, float]:
        """Extent (x, y) in metres."""
        ny, nx = self.heights.shape
        return ((nx - 1) * self.resolution, (ny - 1) * self.resolution)

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear ground height at world points (clamped to the grid edge outside it)."""
        h = self.heights
        ny, nx = h.shape
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return np.float64(self._height_at_point(float(x), float(y)))
        fx = np.clip((np.asarray(x) - self.origin[0]) / self.resolution, 0.0, nx - 1.000001)
        fy = np.clip((np.asarray(y) - self.origin[1]) / self.resolution, 0.0, ny - 1.000001)
        j = fx.astype(np.int64)
        i = fy.astype(np.int64)
        tx = fx - j
        ty = fy - i
        h00 = h[i, j]
        h01 = h[i, j + 1]
        h10 = h[i + 1, j]
        h11 = h[i + 1, j + 1]
        return (h00 * (1 - tx) + h01 * tx) * (1 - ty) + (h10 * (1 - tx) + h11 * tx) * ty

    def _height_at_point(self, x: float, y: float) -> float:
        """:meth:`height_at` of one point in Python floats, the same operations in the same order: the
        mission runner asks twice per 10 ms step, where numpy's per-call overhead (~20 µs) is the cost."""
        h = self.heights
        ny, nx = h.shape
        fx = min(max((x - self.origin[0]) / self.resolution, 0.0), nx - 1.000001)
        fy = min(max((y - self.origin[1]) / self.resolution, 0.0), ny - 1.000001)
        j, i = int(fx), int(fy)
        tx, ty = fx - j, fy - i
        row0, row1 = h[i], h[i + 1]
        return (float(row0[j]) * (1 - tx) + float(row0[j + 1]) * tx) * (1 - ty) + (
            float(row1[j]) * (1 - tx) + float(row1[j + 1]) * tx
        ) * ty


@dataclass(kw_only=True)
class Obstacle:
    """A static solid: box, capsule or cylinder (MuJoCo geom semantics)."""

    kind: ObstacleKind
    pos: tuple[float, float, float]
    """Centre in world frame (m)."""
    size: tuple[float, ...]
    """MuJoCo geom size: box half-extents (3); capsule/cylinder (radius, half-length)."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Orientation, wxyz. A capsule/cylinder's axis is its local z."""
    component: str = "obstacle"
    """What it represents (``guardrail``, ``rock``, ``hurdle`` …), reported in metadata."""
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)


@dataclass(kw_only=True)
class World:
    """Terrain + obstacles + ground friction: everything static in a scene."""

    heightfield: Heightfield | None = None
    """Ground heights; None means a flat plane at z = 0."""
    obstacles: list[Obstacle] = field(default_factory=list)
    friction: float = SITE_FRICTION
    """Sliding friction of the ground and obstacles. It governs the robot's body (trunk, legs) touching
    them; foot contacts take the foot friction (feet carry contact priority, :mod:`quadinspect.sim.scene`)."""
    bounds: tuple[float, float, float, float] = (-50.0, -50.0, 50.0, 50.0)
    """Walkable area (xmin, ymin, xmax, ymax) in metres; the plane/heightfield covers at least this."""

    def __post_init__(self) -> None:
        from quadinspect.validate import in_range

        # MuJoCo takes any number and simulates nonsense (NaN friction: NaN contact forces, a silent
        # divergence); a physical sliding friction is positive and finite.
        mu = in_range(self.friction, "friction", 0.0, MAX_FRICTION)
        if mu <= 0:
            raise QuadinspectError(f"friction must be > 0 (a frictionless ground cannot be walked on), got {mu}")
        b = np.asarray(self.bounds, dtype=np.float64)
        if b.shape != (4,) or not np.all(np.isfinite(b)) or not (b[2] > b[0] and b[3] > b[1]):
            raise QuadinspectError(
                f"world bounds must be finite (xmin, ymin, xmax, ymax) with max > min, got {self.bounds}"
            )

    def ground_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (without obstacles) at world points."""
        if self.heightfield is None:
            return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)
        return self.heightfield.height_at(x, y)
