"""The route of ``quadinspect plan``: site.json → grid → Algorithm 1 → the route.json record (pure: the
command that also draws route.png is :mod:`quadinspect.plan_command`).

``route.json`` (all lengths in metres, cells written ``(x, y)``, see :mod:`quadinspect.planning.coverage`):

* ``waypoints`` [[x, y], …] cell centres in visiting order; ``cells`` [[ix, iy], …] the same as indices;
  ``num_waypoints``; ``planned_length_m`` (sum of segment lengths); ``speed_mps`` commanded speed.
* ``cell_m``, ``margin_m``, ``grid_shape`` [H, W] (cells along y, along x — the shape of ``M``),
  ``start_cell`` [x, y], ``x_centres_m`` [W], ``y_centres_m`` [H], ``cell_bounds_m`` and ``bounds_m``
  (xmin, ymin, xmax, ymax), ``blocked_cells`` [[x, y], …], ``free_cells``, ``visited_free_fraction``.
* ``planned_coverage``: area fraction of the site within ``planned_coverage_radius_m`` (= cell/2) of
  the planned polyline; ``site`` the site directory; ``site_json``; ``figure`` ("route.png").
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import dumps_json
from quadinspect.planning.coverage import boustrophedon, path_length
from quadinspect.planning.geometry import coverage_fraction
from quadinspect.planning.grid import Bounds, Grid, site_grid
from quadinspect.site_file import SITE_FILE, read_site_json

ROUTE_FILE = "route.json"
FIGURE_FILE = "route.png"


def _site_json_path(site: Path) -> Path:
    """``site`` may be the site directory (the usual case) or its site.json itself."""
    site = Path(site)
    if site.is_file() and site.suffix != ".json":
        raise QuadinspectError(f"--site {site}: expected a site directory or its site.json, got a file")
    return site if site.suffix == ".json" else site / SITE_FILE


def load_site_bounds(site_json: Path) -> Bounds:
    """Site rectangle from site.json: ``bounds_m`` if present, else ``size_m`` from (0, 0).

    ``size_m`` may be one number (a square site) or ``[size_x, size_y]``.
    """
    meta = read_site_json(site_json)
    if "bounds_m" in meta:
        b = meta["bounds_m"]
        if not (isinstance(b, list) and len(b) == 4 and all(_is_number(v) for v in b)):
            raise QuadinspectError(f"{site_json}: bounds_m must be [xmin, ymin, xmax, ymax] in metres, got {b!r}")
        bounds = tuple(float(v) for v in b)
    elif "size_m" in meta:
        s = meta["size_m"]
        if _is_number(s):
            sx = sy = float(s)
        elif isinstance(s, list) and len(s) == 2 and all(_is_number(v) for v in s):
            sx, sy = (float(v) for v in s)
        else:
            raise QuadinspectError(f"{site_json}: size_m must be a number or [size_x, size_y] in metres, got {s!r}")
        bounds = (0.0, 0.0, sx, sy)
    else:
        raise QuadinspectError(f"{site_json}: needs 'bounds_m' [xmin, ymin, xmax, ymax] or 'size_m'")
    if not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise QuadinspectError(f"{site_json}: site has no extent, bounds {list(bounds)}")
    return bounds  # type: ignore[return-value]


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def route_record(grid: Grid, cells: list[tuple[int, int]], speed_mps: float) -> dict[str, Any]:
    """The route.json content for a planned path over ``grid`` (without the file fields)."""
    wp = grid.waypoints(cells)
    free = int((~grid.blocked).sum())
    radius = grid.cell_m / 2
    return {
        "algorithm": "boustrophedon (paper Algorithm 1, literal)",
        "cell_m": grid.cell_m,
        "margin_m": grid.margin_m,
        "speed_mps": speed_mps,
        "num_waypoints": len(cells),
        "planned_length_m": round(path_length(wp), 6),
        "grid_shape": list(grid.shape),
        "start_cell": list(grid.start),
        "bounds_m": list(grid.bounds_m),
        "cell_bounds_m": list(grid.cell_bounds),
        "x_centres_m": [round(float(v), 6) for v in grid.x_centres],
        "y_centres_m": [round(float(v), 6) for v in grid.y_centres],
        "blocked_cells": [[int(x), int(y)] for y, x in zip(*grid.blocked.nonzero(), strict=True)],
        "free_cells": free,
        "visited_free_fraction": len(cells) / free,
        "planned_coverage_radius_m": radius,
        "planned_coverage": round(coverage_fraction(wp, radius, grid.bounds_m), 6),
        "cells": [[int(x), int(y)] for x, y in cells],
        "waypoints": [[round(float(x), 6), round(float(y), 6)] for x, y in wp],
    }


@dataclass(kw_only=True)
class PlannedRoute:
    """A planned route: the grid it was planned on and the route.json record."""

    site_json: Path
    bounds: Bounds
    grid: Grid
    record: dict[str, Any]


def plan_route(site: Path, cell: float = 5.0, margin: float = 0.25, speed: float = 2.0) -> PlannedRoute:
    """Grid the site of ``site`` (its directory or site.json) and run Algorithm 1 from the lower-left cell."""
    if not (_is_number(speed) and speed > 0):
        raise QuadinspectError(f"--speed must be a positive number of m/s, got {speed!r}")
    site_json = _site_json_path(site)
    bounds = load_site_bounds(site_json)
    grid = site_grid(bounds, cell_m=cell, margin_m=margin)
    cells = boustrophedon(grid.blocked, grid.start)
    record = route_record(grid, cells, float(speed))
    record["site"] = str(site_json.parent)
    record["site_json"] = str(site_json)
    record["figure"] = FIGURE_FILE
    return PlannedRoute(site_json=site_json, bounds=bounds, grid=grid, record=record)


def route_json_text(record: dict[str, Any], path: Path) -> str:
    """route.json's text: one key per line, values compact (readable in a terminal, still plain JSON)."""
    lines = [f" {json.dumps(k)}: {dumps_json(v, path, indent=None)}" for k, v in record.items()]
    return "{\n" + ",\n".join(lines) + "\n}\n"


def route_summary(route: PlannedRoute, out: Path) -> str:
    """The line ``quadinspect plan`` prints."""
    record, grid, bounds = route.record, route.grid, route.bounds
    speed = record["speed_mps"]
    h, w = grid.shape
    x0, y0 = record["waypoints"][0]
    x1, y1 = record["waypoints"][-1]
    hours = record["planned_length_m"] / speed / 3600
    return (
        f"Planned a boustrophedon coverage route over {route.site_json} "
        f"({bounds[2] - bounds[0]:g} m × {bounds[3] - bounds[1]:g} m): {w} × {h} cells (x × y) of "
        f"{grid.cell_m:g} m inside a {grid.margin_m:g} m margin, {record['num_waypoints']} waypoints "
        f"from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g}), planned length {record['planned_length_m']:.1f} m "
        f"(≈ {hours:.2f} h at {speed:g} m/s), {100 * record['planned_coverage']:.1f}% of the site within "
        f"{record['planned_coverage_radius_m']:g} m of the path. Wrote {out / ROUTE_FILE} and {out / FIGURE_FILE}."
    )
