"""Figures of one mission (paper Fig. 15 and more), from ``mission.json`` + ``trajectory.npz`` only.

* ``path.png`` — planned route vs walked path, critical points (detected or missed), resets, skips.
* ``position_time.png`` — x and y of the base over time (Fig. 15b), resets marked.
* ``speed.png`` — horizontal base speed over time with the speed command.
* ``coverage.png`` — site area inside the sensor footprint of the walked path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

from quadinspect.errors import QuadinspectError  # noqa: E402
from quadinspect.fileio import save_figure  # noqa: E402
from quadinspect.mission.io import read_json  # noqa: E402
from quadinspect.mission.metrics import split_segments, swept_area  # noqa: E402

FIGURES: dict[str, str] = {
    "path": "path.png",
    "position_time": "position_time.png",
    "speed": "speed.png",
    "coverage": "coverage.png",
}


def load_mission(run: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """mission.json and the trajectory arrays of a mission directory."""
    run = Path(run)
    rec = read_json(run / "mission.json", "mission file")
    path = run / rec.get("trajectory_file", "trajectory.npz")
    try:
        with np.load(path, allow_pickle=False) as z:
            traj = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: trajectory file not found") from None
    except (OSError, ValueError) as e:
        raise QuadinspectError(f"{path}: not a readable .npz ({e})") from None
    return rec, traj


def _save(fig, path: Path) -> None:
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


def _events(rec: dict, kind: str) -> list[dict]:
    return [e for e in rec.get("events", []) if e["kind"] == kind]


def plot_mission(run: Path) -> list[Path]:
    """Write the four figures into ``run``; returns their paths."""
    run = Path(run)
    rec, traj = load_mission(run)
    bounds = _bounds(rec, traj["waypoints"], traj["pos"])
    draw = {
        "path": lambda: _path_figure(rec, traj, bounds),
        "position_time": lambda: _position_time_figure(rec, traj),
        "speed": lambda: _speed_figure(rec, traj),
        "coverage": lambda: _coverage_figure(rec, traj, bounds),
    }
    out = []
    for key, figure in draw.items():  # one open figure at a time
        out.append(run / FIGURES[key])
        _save(figure(), out[-1])
    return out


def _title(rec: dict) -> str:
    m = rec["metrics"]
    title = f"{rec.get('controller') or rec.get('robot')}: "
    title += f"coverage {m['coverage_rate']:.1f}%, {m['resets']} resets, "
    return title + f"{m['path_length_m']:.0f} m in {m['total_time_s']:.0f} s"


def _path_figure(rec: dict, traj: dict[str, np.ndarray], bounds: tuple[float, ...]):
    """Planned route vs walked path, reached/skipped points, critical points and resets (Fig. 15a)."""
    wp, pos, seg = traj["waypoints"], traj["pos"], traj["segment"]
    wps = rec.get("waypoints", [])
    fig, ax = plt.subplots(figsize=(7.5, 7))
    ax.plot(wp[:, 0], wp[:, 1], "--", color="0.6", lw=1, label="planned route")
    for k, p in enumerate(split_segments(pos[:, :2], seg)):
        ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.9, label="walked path" if k == 0 else None)
    reached = np.array([w["outcome"] == "reached" for w in wps]) if wps else np.zeros(len(wp), bool)
    skipped = np.array([w["outcome"] == "skipped" for w in wps]) if wps else np.zeros(len(wp), bool)
    ax.scatter(*wp[reached].T, s=8, color="tab:green", zorder=3, label="reached")
    if skipped.any():
        ax.scatter(*wp[skipped].T, s=40, marker="x", color="tab:red", zorder=4, label="skipped")
    crit = traj["critical"].astype(int)
    if len(crit):
        _draw_critical(ax, wp, crit, wps)
    resets = _events(rec, "reset")
    if resets:
        xy = np.array([e["xy"] for e in resets]).T
        ax.scatter(*xy, s=25, marker="v", color="tab:orange", zorder=4, label=f"reset ({len(resets)})")
    _site_axes(ax, bounds)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(_title(rec), fontsize=9)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.8)
    return fig


def _draw_critical(ax, wp: np.ndarray, crit: np.ndarray, wps: list[dict]) -> None:
    """Critical points: detected (gold), missed (red edge), never got to (grey)."""
    det = np.array([bool(wps[i].get("hazard_detected")) for i in crit]) if wps else np.zeros(len(crit), bool)
    # Points a truncated mission never got to are not "missed": drawn apart, in grey.
    todo = np.array([wps[i].get("outcome") == "not_attempted" for i in crit]) if wps else np.zeros(len(crit), bool)
    star = {"marker": "*", "zorder": 5}
    if (todo & ~det).any():
        ax.scatter(
            *wp[crit[todo & ~det]].T, s=60, color="white", edgecolor="0.6", label="critical, not attempted", **star
        )
    det_or_todo = det | todo
    ax.scatter(*wp[crit[det]].T, s=90, color="gold", edgecolor="k", label="critical, detected", **star)
    if (~det_or_todo).any():
        ax.scatter(*wp[crit[~det_or_todo]].T, s=90, color="white", edgecolor="r", label="critical, missed", **star)


def _site_axes(ax, bounds: tuple[float, ...]) -> None:
    ax.set_xlim(bounds[0], bounds[2])
    ax.set_ylim(bounds[1], bounds[3])
    ax.set_aspect("equal")


def _position_time_figure(rec: dict, traj: dict[str, np.ndarray]):
    """x and y of the base over time, reset times marked (Fig. 15b)."""
    t, pos = traj["t"], traj["pos"]
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, pos[:, 0], label="x")
    ax.plot(t, pos[:, 1], label="y")
    for e in _events(rec, "reset"):
        ax.axvline(e["t"], color="tab:red", lw=0.5, alpha=0.35)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("base position over time (reset times in red)", fontsize=9)
    ax.legend()
    return fig


def _speed_figure(rec: dict, traj: dict[str, np.ndarray]):
    """Horizontal base speed over time with the speed command and the mission average."""
    m = rec["metrics"]
    fig, ax = plt.subplots(figsize=(9, 3.5))
    v = np.hypot(traj["lin_vel"][:, 0], traj["lin_vel"][:, 1])
    ax.plot(traj["t"], v, lw=0.6, label="horizontal speed")
    ax.axhline(rec.get("config", {}).get("speed_mps", 2.0), color="k", ls="--", lw=0.8, label="command")
    ax.axhline(m["avg_speed_mps"], color="tab:green", ls=":", lw=1.0, label=f"mission average {m['avg_speed_mps']:.2f}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.legend(fontsize=8)
    return fig


def _coverage_figure(rec: dict, traj: dict[str, np.ndarray], bounds: tuple[float, ...]):
    """Site area inside the sensor footprint of the walked path."""
    wp, pos = traj["waypoints"], traj["pos"]
    fig, ax = plt.subplots(figsize=(7.5, 7))
    r = rec.get("config", {}).get("sensing_radius_m", 2.5)
    area = swept_area(pos[:, :2], traj["segment"], r).intersection(shapely.box(*bounds))
    polys = [area] if isinstance(area, shapely.Polygon) else list(getattr(area, "geoms", []))
    for poly in polys:
        if isinstance(poly, shapely.Polygon) and not poly.is_empty:
            ax.fill(*poly.exterior.xy, color="tab:green", alpha=0.35, lw=0)
            for hole in poly.interiors:
                ax.fill(*hole.xy, color="white", lw=0)
    ax.plot(wp[:, 0], wp[:, 1], "--", color="0.5", lw=0.8)
    _site_axes(ax, bounds)
    ax.set_title(f"area within {r:g} m of the walked path: {rec['metrics']['area_coverage']:.1f}%", fontsize=9)
    return fig


def _bounds(rec: dict, wp: np.ndarray, pos: np.ndarray) -> tuple[float, float, float, float]:
    b = rec.get("site_bounds_m")
    if b:
        return tuple(b)
    pts = np.concatenate([wp, pos[:, :2]])
    lo, hi = pts.min(axis=0) - 2.5, pts.max(axis=0) + 2.5
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
