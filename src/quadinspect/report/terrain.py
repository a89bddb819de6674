"""Figures of scenarios (top view + side profile) and of the highway site (height map like Fig. 6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from quadinspect.fileio import save_figure  # noqa: E402
from quadinspect.sim.world import Obstacle, World  # noqa: E402
from quadinspect.terrain.base import GO2, Scenario  # noqa: E402
from quadinspect.terrain.site import Site  # noqa: E402

_COMPONENT_COLOURS = {
    "guardrail_rail": "#4a6fa5",
    "guardrail_post": "#2e4a75",
    "hurdle_bar": "#d9822b",
    "cube": "#8c6d4f",
    "rock": "#5f5a55",
    "vegetation": "#2f7d32",
}


def _yaw(o: Obstacle) -> float:
    w, _, _, z = o.quat
    return 2.0 * float(np.arctan2(z, w))


def _footprint(o: Obstacle) -> np.ndarray:
    """[4, 2] corners of a box's horizontal footprint (yaw only)."""
    c, s = np.cos(_yaw(o)), np.sin(_yaw(o))
    hx, hy = o.size[0], o.size[1]
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array(o.pos[:2])


def _draw_obstacles(ax, world: World, *, size: float = 1.0) -> None:
    for o in world.obstacles:
        colour = _COMPONENT_COLOURS.get(o.component, "#777777")
        if o.kind == "box":
            ax.add_patch(Polygon(_footprint(o), closed=True, fc=colour, ec="k", lw=0.3 * size, alpha=0.9))
        else:
            ax.add_patch(Circle(o.pos[:2], o.size[0], fc=colour, ec="k", lw=0.3 * size, alpha=0.9))


def _heights_image(world: World, max_pixels: int = 700) -> tuple[np.ndarray, list[float]] | None:
    hf = world.heightfield
    if hf is None:
        return None
    step = max(1, int(np.ceil(max(hf.heights.shape) / max_pixels)))
    sx, sy = hf.size
    x0, y0 = hf.origin
    return hf.heights[::step, ::step], [x0, x0 + sx, y0, y0 + sy]


def _profile_obstacles(world: World, xs: np.ndarray, y: float) -> list[tuple[np.ndarray, float, float]]:
    """For each obstacle cut by the line at ``y``: (mask over xs, z bottom, z top)."""
    out = []
    for o in world.obstacles:
        dx, dy = xs - o.pos[0], y - o.pos[1]
        if o.kind == "box":
            c, s = np.cos(_yaw(o)), np.sin(_yaw(o))
            u, v = c * dx + s * dy, -s * dx + c * dy
            mask = (np.abs(u) <= o.size[0]) & (np.abs(v) <= o.size[1])
            half = o.size[2]
        else:
            mask = np.hypot(dx, dy) <= o.size[0]
            half = o.size[1] + (o.size[0] if o.kind == "capsule" else 0.0)
        if mask.any():
            out.append((mask, o.pos[2] - half, o.pos[2] + half))
    return out


def scenario_figure(sc: Scenario, path: Path) -> Path:
    """Top view (heights, obstacles, start → target) and side profile along the start–target line."""
    b = sc.world.bounds
    fig, (top, side) = plt.subplots(
        2, 1, figsize=(11, 6.5), gridspec_kw={"height_ratios": [max(b[3] - b[1], 2.0), 3.0]}, constrained_layout=True
    )
    _scenario_top(fig, top, sc)
    _scenario_side(side, sc)
    try:
        return save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


def _scenario_top(fig, top, sc: Scenario) -> None:
    """Heights, obstacles, ditches, the course area and the start → target arrow seen from above."""
    w = sc.world
    b = w.bounds
    img = _heights_image(w)
    if img is not None:
        im = top.imshow(img[0], origin="lower", extent=img[1], cmap="terrain", interpolation="nearest")
        fig.colorbar(im, ax=top, label="ground height (m)", shrink=0.9)
    else:
        top.set_facecolor("#e9e6df")
    _draw_obstacles(top, w)
    for rec in sc.obstacles:
        if rec["kind"] == "ditch":
            (x, y, _), (hx, hy, _) = rec["position"], rec["size"]
            top.add_patch(Rectangle((x - hx, y - hy), 2 * hx, 2 * hy, fc="none", ec="w", lw=0.8, hatch="///"))
    top.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], fc="none", ec="k", ls="--", lw=0.8))
    sx, sy, _ = sc.start_pos
    tx, ty = sc.target
    top.annotate("", xy=(tx, ty), xytext=(sx, sy), arrowprops={"arrowstyle": "->", "color": "crimson", "lw": 1.2})
    top.plot([sx], [sy], "o", color="crimson", ms=7, label="start")
    top.plot([tx], [ty], "*", color="gold", mec="k", ms=14, label="target")
    if sc.kind == "cubes":
        xs = np.linspace(0, sc.params["distance_m"], 200)
        amp, waves = sc.params["lane_amplitude_m"], sc.params["lane_waves"]
        top.plot(xs, amp * np.sin(np.pi * waves * xs / sc.params["distance_m"]), ":", c="k", lw=1, label="free lane")
    top.set_xlim(b[0] - 0.5, b[2] + 0.5)
    top.set_ylim(b[1] - 0.7, b[3] + 0.7)
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(
        f"{sc.kind} scenario, seed {sc.seed}: {sc.distance:.1f} m to target, {len(w.obstacles)} obstacle geoms"
    )


def _scenario_side(side, sc: Scenario) -> None:
    """Ground and obstacle profile along the start's y, with the Go2's stand and crouch tops."""
    w = sc.world
    b = w.bounds
    sx, sy, _ = sc.start_pos
    tx, ty = sc.target
    xs = np.linspace(b[0], b[2], 2000)
    ground = w.ground_height(xs, np.full_like(xs, sy))
    floor = min(float(ground.min()), 0.0) - 0.3
    side.fill_between(xs, floor, ground, color="#b9a98a", label="ground")
    for mask, z0, z1 in _profile_obstacles(w, xs, sy):
        side.fill_between(xs, z0, z1, where=mask, color="#4a6fa5", alpha=0.85, step="mid")
    side.plot(xs, ground + GO2.stand_top_m, "--", c="crimson", lw=0.8, label=f"stand top (+{GO2.stand_top_m:.2f} m)")
    side.plot(xs, ground + GO2.crouch_top_m, ":", c="crimson", lw=0.8, label=f"crouch top (+{GO2.crouch_top_m:.2f} m)")
    side.add_patch(
        Rectangle(
            (sx - GO2.length_m / 2, sc.start_pos[2] - 0.3), GO2.length_m, GO2.stand_top_m, fc="none", ec="crimson"
        )
    )
    side.plot([tx], [float(w.ground_height(np.array([tx]), np.array([ty]))[0]) + 0.1], "*", c="gold", mec="k", ms=12)
    side.set_xlim(b[0], b[2])
    side.set_ylim(floor, max(float(ground.max()), 0.0) + 0.9)
    side.set_xlabel("x (m) along y = 0")
    side.set_ylabel("z (m)")
    side.legend(loc="upper right", fontsize=7, ncol=3)


def site_figure(site: Site, path: Path) -> Path:
    """Colour-mapped elevation with colour bar, guardrails, rocks, vegetation and strip labels (Fig. 6)."""
    w = site.world
    b = w.bounds
    fig, ax = plt.subplots(figsize=(10, 8.6), constrained_layout=True)
    img = _heights_image(w)
    assert img is not None
    im = ax.imshow(img[0], origin="lower", extent=img[1], cmap="terrain", interpolation="bilinear")
    fig.colorbar(im, ax=ax, label="elevation (m)", shrink=0.85)
    h = w.heightfield.heights
    lo, hi = float(h.min()), float(h.max())
    if hi - lo > 1e-6 * max(1.0, abs(lo), abs(hi)):  # a flat map has no contours (matplotlib refuses the levels)
        levels = np.linspace(lo, hi, 12)
        ax.contour(img[0], levels=levels, extent=img[1], colors="k", linewidths=0.25, alpha=0.5)
    scale = max(b[2] - b[0], b[3] - b[1]) / 120.0
    _draw_obstacles(ax, w, size=scale)
    label_y = b[3] - 0.02 * (b[3] - b[1])
    for c in site.components:
        x0, y0, x1, y1 = c.extent
        if c.type == "guardrail":  # the 6 cm rails vanish at site scale: draw the line, gap at the opening
            y_open = c.details.get("opening_m", [y1, y1])
            for a, b_ in ((y0, y_open[0]), (y_open[1], y1)):
                ax.plot([c.position[0]] * 2, [a, b_], c=_COMPONENT_COLOURS["guardrail_rail"], lw=1.6)
        elif c.type == "step":
            ax.axvline(c.position[0], color="k", ls="--", lw=0.7)
        elif c.type == "gutter":
            ax.axvline(c.position[0], color="#1f3b73", ls=":", lw=0.9)
        elif c.type not in ("rock", "vegetation", "guardrail", "user_terrain"):
            ax.text(
                (x0 + x1) / 2, label_y, c.name, rotation=90, ha="center", va="top", fontsize=6.5,
                bbox={"fc": "white", "alpha": 0.6, "lw": 0, "pad": 1},
            )  # fmt: skip
    ax.plot([], [], "s", c=_COMPONENT_COLOURS["rock"], label="rocks")
    ax.plot([], [], "s", c=_COMPONENT_COLOURS["vegetation"], label="vegetation")
    ax.plot([], [], "-", c=_COMPONENT_COLOURS["guardrail_rail"], lw=2, label="guardrails (creep gap beneath)")
    ax.plot([], [], "--", c="k", lw=0.7, label="abrupt steps")
    ax.plot([], [], ":", c="#1f3b73", lw=0.9, label="gutters")
    ax.legend(loc="lower right", fontsize=7, framealpha=0.8)
    ax.set_xlim(b[0], b[2])
    ax.set_ylim(b[1], b[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    sx, sy = site.size_xy
    ax.set_title(f"Terrain height map: {sx:.0f} m × {sy:.0f} m, elevation {h.min():.2f} m to {h.max():.2f} m")
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
