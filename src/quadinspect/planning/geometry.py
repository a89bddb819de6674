"""Coverage geometry: how much of an area a walked trajectory has seen, and which cells it reached.

Two measures, both pure shapely/numpy so the mission runner and the report can share them:

* :func:`coverage_fraction` — area fraction: the trajectory polyline swept by a disc of the sensing
  radius (``LineString.buffer``), intersected with the area, over the area.
* :func:`cell_coverage` — per cell: a cell counts as visited when the trajectory polyline passes within
  ``radius_m`` of its centre (with 0.5 m that is the paper's "target reached" test, Sec. II.C.2).

Trajectories are [N, 2] world (x, y) in metres (extra columns such as z are ignored), consecutive
samples joined by straight segments.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import shapely

from quadinspect.errors import QuadinspectError
from quadinspect.planning.grid import Grid

DEFAULT_QUAD_SEGS = 16
"""Segments per quarter circle of the buffer disc: area error of a lone disc ≈ 0.16%."""


def _trajectory(trajectory_xy: np.ndarray) -> shapely.Geometry | None:
    """The trajectory as a LineString (a Point for one distinct sample), None when empty."""
    p = np.asarray(trajectory_xy, dtype=np.float64)
    if p.size == 0:
        return None
    if p.ndim != 2 or p.shape[1] < 2:
        raise QuadinspectError(f"trajectory must be an [N, 2] array of x, y (m), got shape {p.shape}")
    p = p[:, :2]
    if not np.all(np.isfinite(p)):
        raise QuadinspectError("trajectory contains NaN or Inf positions")
    # Repeated samples (robot standing still) add nothing and would make a degenerate LineString.
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.any(np.diff(p, axis=0) != 0, axis=1)
    p = p[keep]
    return shapely.Point(p[0]) if len(p) == 1 else shapely.LineString(p)


def _area(area: shapely.Geometry | Iterable[float]) -> shapely.Geometry:
    if isinstance(area, shapely.Geometry):
        geom = area
    else:
        b = tuple(float(v) for v in area)
        if len(b) != 4:
            raise QuadinspectError(f"area must be a polygon or bounds (xmin, ymin, xmax, ymax), got {b!r}")
        geom = shapely.box(*b)
    if geom.area <= 0:
        raise QuadinspectError(f"coverage area has no extent: {geom.wkt[:80]}")
    return geom


def _radius(radius_m: float, name: str) -> float:
    r = float(radius_m)
    if not (math.isfinite(r) and r >= 0):
        raise QuadinspectError(f"{name} must be a non-negative number of metres, got {radius_m!r}")
    return r


def coverage_fraction(
    trajectory_xy: np.ndarray,
    sensing_radius_m: float,
    area: shapely.Geometry | Iterable[float],
    *,
    quad_segs: int = DEFAULT_QUAD_SEGS,
) -> float:
    """Fraction (0…1) of ``area`` within ``sensing_radius_m`` of the trajectory polyline.

    Args:
        trajectory_xy: [N, 2] world positions (m), in time order.
        sensing_radius_m: radius (m) the robot sees around itself.
        area: the area to cover, a shapely polygon or bounds ``(xmin, ymin, xmax, ymax)`` (m).
        quad_segs: buffer resolution (segments per quarter circle).
    """
    r = _radius(sensing_radius_m, "sensing_radius_m")
    geom = _area(area)
    traj = _trajectory(trajectory_xy)
    if traj is None or r == 0:
        return 0.0
    seen = traj.buffer(r, quad_segs=quad_segs)
    return float(min(1.0, seen.intersection(geom).area / geom.area))


def cell_coverage(trajectory_xy: np.ndarray, grid: Grid, radius_m: float) -> np.ndarray:
    """[H, W] bool (indexed ``[y, x]``): cells whose centre is within ``radius_m`` of the trajectory.

    Distances are to the polyline, not only to the samples, so a fast pass between two samples counts.
    """
    r = _radius(radius_m, "radius_m")
    traj = _trajectory(trajectory_xy)
    if traj is None:
        return np.zeros(grid.shape, dtype=bool)
    c = grid.centres().reshape(-1, 2)
    dist = shapely.distance(shapely.points(c), traj)
    return (dist <= r).reshape(grid.shape)
