"""The planning grid over a site: cell count, cell-centre world coordinates, free/blocked map.

Paper (Sec. IV.C): the 120 m × 120 m site is divided into 5 m × 5 m cells with a 0.25 m safety
boundary; targets are 5 m apart, starting from the lower-left corner. Where the paper is silent we
choose, and say so here:

* **Margin.** The usable area is the site bounds shrunk by ``margin_m`` on every side. It decides how
  many cells there are and guarantees that every waypoint (cell centre) lies strictly inside it, i.e.
  more than ``margin_m`` from the site edge.
* **Cell count.** Per axis, ``n = ceil(usable / cell)``: the fewest cells that cover the whole usable
  width (coverage is the point; rounding down would leave an uncovered strip along one edge).
  A relative tolerance of 1e-9 keeps exact multiples (120 / 5) from rounding up on float noise.
* **Placement.** The ``n`` cells are centred on the usable area, so the overhang ``n·cell − usable``
  (always < one cell) is split equally between both sides; the cells may therefore reach past the
  usable area, and past the site edge when the overhang exceeds ``2·margin``.
* **Default case.** 120 m, 5 m, 0.25 m: usable 119.5 m → ceil(23.9) = 24 cells per axis, overhang
  0.5 m → the cells tile exactly [0, 120] and the centres are 2.5, 7.5, …, 117.5. With margin 0 it is
  120 / 5 = 24 cells and the same centres, so for this site the margin changes neither count nor
  position: it only certifies that the nearest waypoint (2.5 m from the edge) is clear of the boundary.
* **Map.** All cells free unless an occupancy map is given (the paper assumes no prior knowledge of
  obstacles). Start cell = (0, 0), the lower-left corner.

Indexing follows :mod:`quadinspect.planning.coverage`: ``blocked[y, x]``, cells written ``(x, y)``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from quadinspect.errors import QuadinspectError

MAX_CELLS = 250_000
"""Largest grid the planner builds (500 × 500 cells, a few seconds and a ~20 MB route.json); a finer
cell or a larger site is refused with the smallest cell that fits, instead of running for minutes or
running out of memory."""

Bounds = tuple[float, float, float, float]
"""Axis-aligned rectangle ``(xmin, ymin, xmax, ymax)`` in metres (world frame)."""


@dataclass(kw_only=True, frozen=True)
class Grid:
    """A rectangular grid of square cells over a site. Cells are ``(x, y)``; arrays are ``[y, x]``."""

    bounds_m: Bounds
    """Site bounds ``(xmin, ymin, xmax, ymax)`` (m)."""
    cell_m: float
    """Cell edge length (m); also the spacing of neighbouring waypoints."""
    margin_m: float
    """Safety boundary (m): every cell centre lies more than this inside the site bounds."""
    x_centres: np.ndarray
    """[W] world x of the cell centres (m), increasing."""
    y_centres: np.ndarray
    """[H] world y of the cell centres (m), increasing."""
    blocked: np.ndarray
    """[H, W] bool, True where a cell is known to be blocked (the map ``M`` of Algorithm 1)."""
    start: tuple[int, int] = (0, 0)
    """Start cell ``(x, y)``: the lower-left corner."""

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` = (cells along y, cells along x), the shape of ``M``."""
        return (len(self.y_centres), len(self.x_centres))

    @property
    def cell_bounds(self) -> Bounds:
        """Rectangle covered by all cells together ``(xmin, ymin, xmax, ymax)`` (m)."""
        h = self.cell_m / 2
        return (
            float(self.x_centres[0] - h),
            float(self.y_centres[0] - h),
            float(self.x_centres[-1] + h),
            float(self.y_centres[-1] + h),
        )

    def centres(self) -> np.ndarray:
        """[H, W, 2] world (x, y) of every cell centre (m)."""
        xx, yy = np.meshgrid(self.x_centres, self.y_centres)
        return np.stack([xx, yy], axis=-1)

    def waypoints(self, cells: Sequence[tuple[int, int]]) -> np.ndarray:
        """[N, 2] world (x, y) of the centres of ``cells`` given as ``(x, y)`` indices (m)."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        return np.stack([self.x_centres[c[:, 0]], self.y_centres[c[:, 1]]], axis=-1)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """[N, 2] integer ``(x, y)`` cell of world points [N, 2], −1 where outside all cells."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, y0, _, _ = self.cell_bounds
        ij = np.floor((p - (x0, y0)) / self.cell_m).astype(np.int64)
        h, w = self.shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < w) & (ij[:, 1] >= 0) & (ij[:, 1] < h)
        return np.where(inside[:, None], ij, -1)


def _cells_along(lo: float, hi: float, cell: float, margin: float, axis: str) -> np.ndarray:
    """Cell centres along one axis of ``[lo, hi]`` shrunk by ``margin`` (see module docstring)."""
    usable = (hi - lo) - 2 * margin
    if usable <= 0:
        raise QuadinspectError(
            f"--margin {margin:g} m leaves no room inside the site: its {axis} extent is {hi - lo:g} m "
            f"(need margin < {(hi - lo) / 2:g} m)"
        )
    n = max(1, math.ceil(usable / cell - 1e-9))
    mid = (lo + hi) / 2
    return mid + (np.arange(n) - (n - 1) / 2) * cell


def _number(v: object) -> float:
    """``float(v)`` for a real number (numpy scalars included), NaN otherwise so the caller's check fails."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        return math.nan
    return float(v)


def _check_bounds(bounds_m: Iterable[float]) -> Bounds:
    try:
        b = tuple(float(v) for v in bounds_m)
    except (TypeError, ValueError):
        raise QuadinspectError(f"bounds_m must be four numbers [xmin, ymin, xmax, ymax], got {bounds_m!r}") from None
    if len(b) != 4 or not all(math.isfinite(v) for v in b):
        raise QuadinspectError(f"bounds_m must be four finite numbers [xmin, ymin, xmax, ymax], got {b!r}")
    if not (b[2] > b[0] and b[3] > b[1]):
        raise QuadinspectError(f"bounds_m must have xmax > xmin and ymax > ymin, got {list(b)}")
    return b  # type: ignore[return-value]


def _check_size(b: Bounds, cell: float, margin: float) -> None:
    ux, uy = (b[2] - b[0]) - 2 * margin, (b[3] - b[1]) - 2 * margin
    if ux <= 0 or uy <= 0:
        return  # _cells_along names the margin problem
    n = math.ceil(ux / cell - 1e-9) * math.ceil(uy / cell - 1e-9)
    if n > MAX_CELLS:
        smallest = 1.01 * math.sqrt(ux * uy / MAX_CELLS)
        raise QuadinspectError(
            f"--cell {cell:g} m over a {b[2] - b[0]:g} m × {b[3] - b[1]:g} m site makes {n:.3g} cells, over the "
            f"planner's cap of {MAX_CELLS:,}; use --cell ≥ {smallest:.3g} m"
        )


def site_grid(
    bounds_m: Iterable[float],
    cell_m: float = 5.0,
    margin_m: float = 0.25,
    occupancy: np.ndarray | None = None,
) -> Grid:
    """The planning grid over a site.

    Args:
        bounds_m: site rectangle ``(xmin, ymin, xmax, ymax)`` (m).
        cell_m: cell edge (m), > 0. Paper: 5 m.
        margin_m: safety boundary (m), >= 0. Paper: 0.25 m.
        occupancy: optional [H, W] map, nonzero = blocked, indexed ``[y, x]``; its shape must match
            the grid's (call once without it to learn the shape, or use :func:`block_footprints`).

    Returns:
        The grid, all cells free unless ``occupancy`` says otherwise, start cell (0, 0).
    """
    cell = _number(cell_m)
    if not (math.isfinite(cell) and cell > 0):
        raise QuadinspectError(f"--cell must be a positive number of metres, got {cell_m!r}")
    margin = _number(margin_m)
    if not (math.isfinite(margin) and margin >= 0):
        raise QuadinspectError(f"--margin must be a non-negative number of metres, got {margin_m!r}")
    b = _check_bounds(bounds_m)
    _check_size(b, cell, margin)
    xc = _cells_along(b[0], b[2], cell, margin, "x")
    yc = _cells_along(b[1], b[3], cell, margin, "y")
    shape = (len(yc), len(xc))
    if occupancy is None:
        blocked = np.zeros(shape, dtype=bool)
    else:
        occ = np.asarray(occupancy)
        if occ.shape != shape:
            raise QuadinspectError(
                f"occupancy map has shape {occ.shape}, the grid is {shape} (H = cells along y, W = along x)"
            )
        blocked = occ != 0
    return Grid(bounds_m=b, cell_m=cell, margin_m=margin, x_centres=xc, y_centres=yc, blocked=blocked)


def block_footprints(grid: Grid, footprints: Iterable[shapely.Geometry]) -> Grid:
    """A copy of ``grid`` with every cell whose centre lies in (or on) a footprint marked blocked.

    For callers that do know obstacles (the paper's planner does not): footprints are shapely
    geometries in world metres, e.g. ``shapely.box(...)`` of an obstacle's xy extent.
    """
    geoms = [g for g in footprints if g is not None and not g.is_empty]
    blocked = grid.blocked.copy()
    if geoms:
        union = shapely.union_all(geoms)
        c = grid.centres().reshape(-1, 2)
        blocked |= shapely.intersects_xy(union, c[:, 0], c[:, 1]).reshape(grid.shape)
    return Grid(
        bounds_m=grid.bounds_m,
        cell_m=grid.cell_m,
        margin_m=grid.margin_m,
        x_centres=grid.x_centres,
        y_centres=grid.y_centres,
        blocked=blocked,
        start=grid.start,
    )
