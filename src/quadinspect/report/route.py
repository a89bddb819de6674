"""Figure of a planned inspection route (paper Fig. 13), from files only.

Reads ``route.json`` (written by ``quadinspect plan``) and, when the route names its site, the site's
``site.json`` and height map (``heightmap_file``, default ``heightmap.npy``: ``[ny, nx]`` heights in
metres, rows along +y, columns along +x, spanning ``bounds_m``). Draws the height map (or a plain
background when there is none), the cell grid, the path with its waypoints, start and end, a few
waypoint numbers, and the site edge and safety margin.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from quadinspect.errors import QuadinspectError  # noqa: E402
from quadinspect.fileio import check_sha256, save_figure  # noqa: E402
from quadinspect.site_file import heightmap_path, read_site_json  # noqa: E402

MAX_PIXELS = 1200
"""Height maps larger than this along an axis are subsampled for drawing (the figure is ~1000 px)."""


def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise QuadinspectError(f"{path}: cannot read {what} ({e.__class__.__name__}: {e})") from None
    if not isinstance(data, dict):
        raise QuadinspectError(f"{path}: {what} must be a JSON object")
    return data


def load_heightmap(site_json: Path) -> tuple[np.ndarray, dict[str, Any]] | None:
    """The site's height map and its site.json, or None when the site or its height map is absent."""
    site_json = Path(site_json)
    if not site_json.is_file():
        return None
    meta = read_site_json(site_json)
    hm_path = heightmap_path(site_json, meta)
    if not hm_path.is_file():
        return None
    check_sha256(hm_path, meta.get("heightmap_sha256"), site_json)  # heights that belong to this site.json
    try:
        h = np.load(hm_path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise QuadinspectError(f"{hm_path}: cannot read height map ({e})") from None
    if h.ndim != 2 or min(h.shape) < 2 or not np.issubdtype(h.dtype, np.number):
        raise QuadinspectError(f"{hm_path}: height map must be a 2D numeric array, got {h.dtype} {h.shape}")
    return h.astype(np.float64, copy=False), meta


def _label_indices(n: int, count: int) -> list[int]:
    """About ``count`` waypoints to number, evenly spread along the path, always the first and last.

    Even spacing by index (not a fixed stride) keeps the labels off a single row of turning points.
    """
    if n == 0:
        return []
    return sorted({int(round(v)) for v in np.linspace(0, n - 1, max(2, min(count, n)))})


def _heightmap_extent(shape: tuple[int, ...], meta: dict[str, Any], bounds: list[float]) -> tuple[float, ...]:
    """imshow extent (left, right, bottom, top) of a height map whose samples span the site bounds.

    With ``resolution_m`` and samples on the grid vertices (``(n − 1)·res`` = extent, as in
    :class:`quadinspect.sim.world.Heightfield`) each pixel is centred on its vertex: pad half a pixel.
    """
    b = [float(v) for v in meta.get("bounds_m", bounds)]
    res = meta.get("resolution_m")
    if isinstance(res, int | float) and res > 0:
        ny, nx = shape
        if abs((nx - 1) * res - (b[2] - b[0])) < 0.5 * res and abs((ny - 1) * res - (b[3] - b[1])) < 0.5 * res:
            p = res / 2
            return (b[0] - p, b[2] + p, b[1] - p, b[3] + p)
    return (b[0], b[2], b[1], b[3])


@dataclass(frozen=True)
class _RouteGeometry:
    """What the figure needs from route.json (metres)."""

    wp: np.ndarray
    bounds: list[float]
    cell_bounds: list[float]
    xs: np.ndarray
    ys: np.ndarray
    cell: float
    margin: float
    blocked: list[tuple]


def _route_geometry(route: dict[str, Any], route_json: Path) -> _RouteGeometry:
    try:
        return _RouteGeometry(
            wp=np.asarray(route["waypoints"], dtype=np.float64).reshape(-1, 2),
            bounds=[float(v) for v in route["bounds_m"]],
            cell_bounds=[float(v) for v in route["cell_bounds_m"]],
            xs=np.asarray(route["x_centres_m"], dtype=np.float64),
            ys=np.asarray(route["y_centres_m"], dtype=np.float64),
            cell=float(route["cell_m"]),
            margin=float(route["margin_m"]),
            blocked=[tuple(c) for c in route.get("blocked_cells", [])],
        )
    except (KeyError, TypeError, ValueError) as e:
        raise QuadinspectError(f"{route_json}: malformed route file ({e.__class__.__name__}: {e})") from None


def plot_route(route_json: Path, out_png: Path, *, site_json: Path | None = None, label_count: int = 14) -> Path:
    """Draw ``route_json`` over its site's height map into ``out_png``; returns ``out_png``.

    ``site_json`` overrides the route's own ``site_json`` entry (a path relative to where ``plan`` ran).
    """
    route = _read_json(Path(route_json), "route file")
    g = _route_geometry(route, route_json)
    fig, ax = plt.subplots(figsize=(9, 8), dpi=120)
    site = site_json or route.get("site_json")
    _draw_heightmap(fig, ax, load_heightmap(Path(site)) if site else None, g.bounds)
    _draw_cells(ax, g)
    _draw_site_edge(ax, g.bounds, g.margin)
    if len(g.wp):
        _draw_path(ax, g.wp, label_count)
    pad = max(g.cell / 2, 0.02 * (g.bounds[2] - g.bounds[0]))
    b, cb = g.bounds, g.cell_bounds
    ax.set_xlim(min(b[0], cb[0]) - pad, max(b[2], cb[2]) + pad)
    ax.set_ylim(min(b[1], cb[1]) - pad, max(b[3], cb[3]) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    shape = route.get("grid_shape", [len(g.ys), len(g.xs)])
    ax.set_title(
        f"Planned inspection path: {len(g.wp)} waypoints, {float(route.get('planned_length_m', 0)):.0f} m, "
        f"{shape[1]} × {shape[0]} cells of {g.cell:g} m\n(numbers: visiting order)",
        fontsize=11,
    )
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.08), ncol=4, fontsize=8, frameon=False)
    fig.tight_layout()
    try:
        return save_figure(fig, out_png)
    finally:
        plt.close(fig)


def _draw_heightmap(fig, ax, hm: tuple[np.ndarray, dict[str, Any]] | None, bounds: list[float]) -> None:
    """The height map with its colour bar (subsampled past MAX_PIXELS), or a plain background."""
    if hm is None:
        ax.set_facecolor("#f2f2f2")
        return
    h, meta = hm
    sy = max(1, int(np.ceil(h.shape[0] / MAX_PIXELS)))
    sx = max(1, int(np.ceil(h.shape[1] / MAX_PIXELS)))
    im = ax.imshow(
        h[::sy, ::sx],
        origin="lower",  # row 0 = lowest y
        extent=_heightmap_extent(h.shape, meta, bounds),
        cmap="terrain",
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax, shrink=0.8, label="elevation (m)")


def _draw_cells(ax, g: _RouteGeometry) -> None:
    """Cell grid (thin) and known-blocked cells."""
    cell, cb = g.cell, g.cell_bounds
    grid_style = {"colors": "k", "lw": 0.3, "alpha": 0.35}
    ax.vlines(np.r_[g.xs - cell / 2, g.xs[-1] + cell / 2], cb[1], cb[3], **grid_style)
    ax.hlines(np.r_[g.ys - cell / 2, g.ys[-1] + cell / 2], cb[0], cb[2], **grid_style)
    for bx, by in g.blocked:
        ax.add_patch(Rectangle((g.xs[bx] - cell / 2, g.ys[by] - cell / 2), cell, cell, color="k", alpha=0.5))


def _draw_site_edge(ax, bounds: list[float], margin: float) -> None:
    """Site edge and safety margin."""
    b = bounds
    ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], fill=False, lw=1.2))
    if margin > 0:
        ax.add_patch(
            Rectangle(
                (b[0] + margin, b[1] + margin),
                b[2] - b[0] - 2 * margin,
                b[3] - b[1] - 2 * margin,
                fill=False,
                lw=0.8,
                ls="--",
                color="tab:orange",
                label=f"safety margin {margin:g} m",
            )
        )


def _draw_path(ax, wp: np.ndarray, label_count: int) -> None:
    """The path with its waypoints, start, end and about ``label_count`` visiting numbers."""
    ax.plot(wp[:, 0], wp[:, 1], "-", color="tab:blue", lw=1.0, zorder=3, label="planned path")
    ax.plot(wp[:, 0], wp[:, 1], "o", color="tab:blue", ms=2.5, zorder=4)
    ax.plot(*wp[0], marker="^", color="tab:green", ms=11, mec="k", zorder=5, ls="", label="start")
    ax.plot(*wp[-1], marker="s", color="tab:red", ms=10, mec="k", zorder=5, ls="", label="end")
    for i in _label_indices(len(wp), label_count):
        ax.annotate(
            str(i + 1),
            wp[i],
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=7,
            zorder=6,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
