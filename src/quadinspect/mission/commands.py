"""``quadinspect inspect``: site + route + controller → mission.json, trajectory.npz and figures.

Files written into ``--out``:

* ``mission.json`` — ``metrics`` (``path_length_m``, ``total_time_s``, ``avg_speed_mps``,
  ``coverage_rate`` %, ``area_coverage`` %, ``hazard_detection_rate`` %, ``resets``, ``skipped``,
  ``wall_time_s``, ``real_time_factor``), their definitions, the rules and resolved config,
  per-waypoint outcomes, events with simulated times, counts, and where the wall time went.
* ``trajectory.npz`` — base samples at ``log_hz`` (20 Hz): ``t`` [T] (s), ``pos`` [T, 3] (m),
  ``quat`` [T, 4] wxyz, ``lin_vel`` [T, 3] (m/s, world), ``target`` [T] (index of the current
  target), ``segment`` [T] (respawns so far), ``joint_pos`` [T, 12]
  (canonical order, rad), plus ``waypoints`` [N, 2] and ``critical`` [K].
* ``path.png``, ``position_time.png``, ``speed.png``, ``coverage.png`` (paper Fig. 15 and more);
  ``mission.mp4`` with ``--video``.
* ``site/`` and ``route/`` when they were built here (no ``--site`` / ``--route``).

Both data files are written atomically: a killed mission leaves no half-written file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import staged_dir
from quadinspect.mission.controllers import CONTROLLERS, TAKES_MODEL, make_controller
from quadinspect.mission.io import read_json, save_npz, write_json
from quadinspect.mission.runner import MissionConfig, run_mission
from quadinspect.terrain.highway import SITE_SIZE_M
from quadinspect.validate import count, non_negative, positive

MISSION_FILE = "mission.json"
TRAJECTORY_FILE = "trajectory.npz"


def _route_waypoints(route: Path) -> np.ndarray:
    data = read_json(route, "route file")
    try:
        wp = np.asarray(data["waypoints"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise QuadinspectError(f"{route}: route file needs 'waypoints' [[x, y], …] in metres ({e})") from None
    if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) == 0 or not np.all(np.isfinite(wp)):
        raise QuadinspectError(f"{route}: 'waypoints' must be a non-empty list of finite [x, y], got shape {wp.shape}")
    return wp


def inspect_command(
    out: Path,
    controller: str = "go2-expert",
    site: Path | None = None,
    seed: int = 0,
    size: float = SITE_SIZE_M,
    route: Path | None = None,
    model: Path | None = None,
    speed: float = 2.0,
    max_waypoints: int | None = None,
    max_time: float | None = None,
    video: float = 0.0,
    progress: bool = True,
) -> int:
    """Run an inspection mission (paper Sec. IV.C, Table IV) and write its report files.

    Args:
        out: output directory (mission.json, trajectory.npz, figures; site/ and route/ if built).
        controller: registered controller name (a1, laikago, spirit40, go2-expert, max, …).
        site: site directory from 'quadinspect site build'; without it a site is built from --seed/--size.
        seed: seed of the built site and of the critical-point draw.
        size: side of the built site (m); ignored with --site.
        route: route.json from 'quadinspect plan'; without it the site's route is planned here.
        model: model file for controllers that need one (max: path to max.urdf; go2-skill: a skill
            checkpoint, default the shipped flat skill).
        speed: speed command (m/s). Paper: 2.
        max_waypoints: use only the first N route points (quick runs).
        max_time: stop after this much simulated time (s).
        video: render the first VIDEO seconds plus 2 s around each of the first 10 resets to mission.mp4 (0: none).
        progress: show a progress bar.
    """
    out = Path(out)
    _check_args(out, controller, model, speed, video, max_time, max_waypoints)
    site_dir = _site_dir(out, site, seed, size)
    route = _route_file(out, site_dir, route)
    waypoints = _route_waypoints(route)
    from quadinspect.terrain.site import load_site

    world = load_site(site_dir).world
    ctrl = make_controller(controller, model)
    cfg = MissionConfig(seed=seed, speed_mps=speed, max_waypoints=max_waypoints, max_sim_time_s=max_time)
    result = run_mission(world, waypoints, ctrl, cfg, controller_name=controller, progress=progress)
    rec = result.record
    rec |= {
        "site": str(site_dir),
        "route": str(route),
        "command": "quadinspect inspect " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["inspect"] else None,
        "trajectory_file": TRAJECTORY_FILE,
    }
    _write_outputs(out, result.trajectory, rec, video)
    _print_summary(controller, rec, out)
    return 0


def _check_args(
    out: Path,
    controller: str,
    model: Path | None,
    speed: float,
    video: float,
    max_time: float | None,
    max_waypoints: int | None,
) -> None:
    """Refuse bad flags before anything is built."""
    if controller not in CONTROLLERS:
        raise QuadinspectError(
            f"--controller: unknown controller {controller!r}; choose one of {', '.join(CONTROLLERS)}"
        )
    if model is not None and controller not in TAKES_MODEL:
        raise QuadinspectError(
            f"--model {model}: controller {controller!r} takes no model file"
            f" (these do: {', '.join(sorted(TAKES_MODEL))})"
        )
    positive(speed, "--speed", "m/s")
    non_negative(video, "--video", "s")
    if max_time is not None:
        positive(max_time, "--max-time", "s")
    if max_waypoints is not None:
        count(max_waypoints, "--max-waypoints", 1)
    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")


def _site_dir(out: Path, site: Path | None, seed: int, size: float) -> Path:
    """The site directory: ``site`` (a directory or its site.json), or one built into ``out/site``."""
    if site is None:
        from quadinspect.terrain.commands import min_procedural_size
        from quadinspect.terrain.highway import SiteConfig, build_site
        from quadinspect.terrain.site import save_site

        smallest = min_procedural_size(SiteConfig().resolution_m)
        if not size >= smallest:
            raise QuadinspectError(f"--size must be ≥ {smallest:g} m for the procedural highway site, got {size:g}")
        built = build_site(SiteConfig(size_m=size, seed=seed))
        site = out / "site"
        with staged_dir(site, None) as stage:
            save_site(built, stage)
    if site.is_file() and site.suffix != ".json":
        raise QuadinspectError(f"--site {site}: expected a site directory or its site.json, got a file")
    return site.parent if site.suffix == ".json" else site


def _route_file(out: Path, site_dir: Path, route: Path | None) -> Path:
    """The route.json: ``route``, or one planned for the site into ``out/route``."""
    if route is not None:
        return route
    from quadinspect.plan_command import plan_command

    route_dir = out / "route"
    if plan_command(site=site_dir, out=route_dir) != 0:
        raise QuadinspectError(f"planning the route of {site_dir} failed")
    return route_dir / "route.json"


def _write_outputs(out: Path, trajectory: dict[str, np.ndarray], rec: dict, video: float) -> None:
    """trajectory.npz, mission.json, the figures and, with ``video`` > 0, mission.mp4."""
    save_npz(out / TRAJECTORY_FILE, **trajectory)
    from quadinspect.report.mission import FIGURES, plot_mission

    rec["figures"] = list(FIGURES.values())
    write_json(out / MISSION_FILE, rec)
    plot_mission(out)
    if video > 0:
        from quadinspect.report.mission_video import VideoConfig, render_video

        render_video(out, VideoConfig(seconds=video))


def _print_summary(controller: str, rec: dict, out: Path) -> None:
    m = rec["metrics"]
    c = rec["counts"]
    print(
        f"{controller}: {c['reached']}/{c['waypoints']} points reached ({m['coverage_rate']:.1f}%), "
        f"{m['resets']} resets, {m['skipped']} skipped; path {m['path_length_m']:.1f} m in {m['total_time_s']:.1f} s "
        f"({m['avg_speed_mps']:.2f} m/s); area {m['area_coverage']:.1f}%, hazards {m['hazard_detection_rate']:.0f}%; "
        f"wall {m['wall_time_s']:.1f} s (RTF {m['real_time_factor']:.2f}). Wrote {out / MISSION_FILE}."
    )
