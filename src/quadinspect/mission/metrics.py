"""Mission metrics (paper Table IV plus the issue's area and hazard measures), as pure functions.

Definitions (the README and ``mission.json`` repeat them):

* **path length** (m): horizontal (x, y) length of the logged trajectory, summed per *segment*; a
  segment is the stretch between two respawns, so the jump of a reset is not walked distance.
* **total time** (s): simulated time of the whole mission (resets take no simulated time).
* **average speed** (m/s): path length / total time.
* **coverage rate** (%): share of route points reached within the reach radius, in route order; a
  skipped point is not covered (the paper's "coverage rate").
* **area coverage** (%): share of the site's area within the sensing radius of the walked path
  (union of every segment's buffer, shapely), the footprint the robot's sensors swept.
* **hazard detection rate** (%): share of critical points that came within the sensing radius of
  the robot's eye with a clear line of sight over the surface (terrain and obstacle tops).
"""

from __future__ import annotations

import numpy as np
import shapely

from quadinspect.errors import QuadinspectError


def split_segments(xy: np.ndarray, segment: np.ndarray) -> list[np.ndarray]:
    """The [N, 2] trajectory cut where ``segment`` (the respawn counter per sample) changes."""
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    segment = np.asarray(segment)
    if len(xy) != len(segment):
        raise QuadinspectError(f"trajectory has {len(xy)} samples but {len(segment)} segment ids")
    if len(xy) == 0:
        return []
    cuts = np.flatnonzero(np.diff(segment) != 0) + 1
    return [p for p in np.split(xy, cuts) if len(p)]


def path_length(xy: np.ndarray, segment: np.ndarray | None = None) -> float:
    """Horizontal length (m) of the trajectory, not counting the jumps between segments."""
    xy = np.asarray(xy, dtype=np.float64)
    seg = np.zeros(len(xy), dtype=np.int64) if segment is None else segment
    total = 0.0
    for p in split_segments(xy, seg):
        if len(p) > 1:
            total += float(np.hypot(*np.diff(p, axis=0).T).sum())
    return total


def swept_area(xy: np.ndarray, segment: np.ndarray, radius_m: float) -> shapely.Geometry:
    """Union of the ``radius_m`` buffers of every segment's polyline (a Point for a lone sample)."""
    parts = []
    for p in split_segments(xy, segment):
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.any(np.diff(p, axis=0) != 0, axis=1)
        p = p[keep]
        geom = shapely.Point(p[0]) if len(p) == 1 else shapely.LineString(p)
        parts.append(geom.buffer(radius_m, quad_segs=16))
    return shapely.union_all(parts) if parts else shapely.Polygon()


def area_coverage(xy: np.ndarray, segment: np.ndarray, radius_m: float, bounds: tuple[float, ...]) -> float:
    """Fraction (0…1) of the site rectangle ``bounds`` within ``radius_m`` of the walked path."""
    site = shapely.box(*bounds)
    if site.area <= 0:
        raise QuadinspectError(f"site bounds {bounds} have no area")
    return float(min(1.0, swept_area(xy, segment, radius_m).intersection(site).area / site.area))


def coverage_rate(outcomes: list[str]) -> float:
    """Fraction (0…1) of route points whose outcome is ``reached``."""
    return sum(o == "reached" for o in outcomes) / len(outcomes) if outcomes else 0.0


def surface_at(
    surface: np.ndarray, origin: tuple[float, float], res: float, x: np.ndarray, y: np.ndarray
) -> np.ndarray:
    """Bilinear lookup of a [ny, nx] surface grid (row i at y = origin_y + i·res), clamped at its edge."""
    ny, nx = surface.shape
    fx = np.clip((np.asarray(x) - origin[0]) / res, 0.0, nx - 1.000001)
    fy = np.clip((np.asarray(y) - origin[1]) / res, 0.0, ny - 1.000001)
    j, i = fx.astype(np.int64), fy.astype(np.int64)
    tx, ty = fx - j, fy - i
    return (surface[i, j] * (1 - tx) + surface[i, j + 1] * tx) * (1 - ty) + (
        surface[i + 1, j] * (1 - tx) + surface[i + 1, j + 1] * tx
    ) * ty


def line_of_sight(
    surface: np.ndarray, origin: tuple[float, float], res: float, eyes: np.ndarray, target: np.ndarray
) -> np.ndarray:
    """[N] bool: the straight line from each eye [N, 3] to ``target`` [3] stays above the surface.

    The line is sampled every half cell; the last half cell before the target is not tested (the
    target sits on the surface it marks).
    """
    eyes = np.atleast_2d(np.asarray(eyes, dtype=np.float64))
    target = np.asarray(target, dtype=np.float64)
    if len(eyes) == 0:
        return np.zeros(0, dtype=bool)
    dist = np.hypot(*(eyes[:, :2] - target[:2]).T)
    n = max(2, int(np.ceil(dist.max() / (0.5 * res))) + 1)
    s = np.linspace(0.0, 1.0, n)[None, :]  # [1, n] fraction from eye to target
    px = eyes[:, 0:1] + (target[0] - eyes[:, 0:1]) * s
    py = eyes[:, 1:2] + (target[1] - eyes[:, 1:2]) * s
    pz = eyes[:, 2:3] + (target[2] - eyes[:, 2:3]) * s
    ground = surface_at(surface, origin, res, px, py)
    # Ignore samples within half a cell of the target (horizontal), where the target's own surface is.
    near = (1.0 - s) * dist[:, None] < 0.5 * res
    return np.all((pz > ground) | near, axis=1)


def hazards_detected(
    eyes: np.ndarray,
    hazards: np.ndarray,
    radius_m: float,
    surface: np.ndarray,
    origin: tuple[float, float],
    res: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per hazard [M, 3]: whether any eye sample [N, 3] saw it (within ``radius_m`` horizontally,
    clear line of sight) and the index of the first sample that did (-1 if none)."""
    eyes = np.asarray(eyes, dtype=np.float64)
    hazards = np.asarray(hazards, dtype=np.float64).reshape(-1, 3)
    seen = np.zeros(len(hazards), dtype=bool)
    first = np.full(len(hazards), -1, dtype=np.int64)
    for k, h in enumerate(hazards):
        if len(eyes) == 0:
            break
        cand = np.flatnonzero(np.hypot(*(eyes[:, :2] - h[:2]).T) <= radius_m)
        for start in range(0, len(cand), 256):  # chunks: the first visible sample usually comes early
            chunk = cand[start : start + 256]
            ok = line_of_sight(surface, origin, res, eyes[chunk], h)
            if ok.any():
                seen[k], first[k] = True, int(chunk[np.argmax(ok)])
                break
    return seen, first
