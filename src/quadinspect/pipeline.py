"""The main job on the built-in defaults: every stage that has shipped artefacts, in order.

Today: build the default highway site (Sec. III.A), plan its coverage route (Algorithm 1), run an
inspection mission over it with the best controller the package ships (``go2-expert`` until the
learned inspection policy lands; the whole route by default, the first ``mission_time`` simulated
seconds with ``--mission-time``) and write the Table IV-style report of that mission beside the
paper's rows. ``--quick`` does the same on a small site for a first look and the tests. Each stage is
the same function its own ``quadinspect`` subcommand runs, reading and writing files only.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from quadinspect.fileio import ensure_dir, write_json
from quadinspect.plan_command import plan_command
from quadinspect.terrain.commands import site_build_command
from quadinspect.terrain.highway import SITE_SIZE_M, SiteConfig

QUICK_SIZE_M = 30.0
"""Site side of ``--quick`` (m)."""
QUICK_MISSION_S = 60.0
"""Simulated mission seconds of ``--quick``."""


def pipeline_command(
    out: Path = Path("runs/pipeline"),
    seed: int = 0,
    size: float | None = None,
    controller: str = "go2-expert",
    mission_time: float | None = None,
    quick: bool = False,
) -> int:
    """Run the shipped pipeline: highway site → coverage route → inspection mission → report. Writes
    ``OUT/pipeline.json``.

    Args:
        out: Output folder (``site/``, ``route/`` and ``mission/`` are written inside).
        seed: Site seed.
        size: Site side length (m); default 120 (30 with --quick).
        controller: Controller of the mission (see 'quadinspect inspect --help').
        mission_time: Simulated seconds of the mission; default the whole route (≈ 4300 s for
            go2-expert, ≈ 14 min wall here), 60 s with --quick; 0 = the whole route.
        quick: A 30 m site and a 60 s mission (unless --size / --mission-time say otherwise).
    """
    if size is None:
        size = QUICK_SIZE_M if quick else SITE_SIZE_M
    if mission_time is None:
        mission_time = QUICK_MISSION_S if quick else 0.0
    _check_args(size, controller, mission_time)
    ensure_dir(out, "--out")
    t0 = time.perf_counter()
    site_dir, route_dir, mission_dir = out / "site", out / "route", out / "mission"
    rc, stages = _run_stages(site_dir, route_dir, mission_dir, seed, size, controller, mission_time)
    summary = {"seed": seed, "size_m": size, "mission_time_s": mission_time, "stages": stages, "ok": rc == 0}
    if rc == 0:
        summary |= _results(site_dir, route_dir, mission_dir, controller)
    write_json(out / "pipeline.json", summary, indent=2)
    print(f"pipeline {'done' if rc == 0 else 'FAILED'} in {time.perf_counter() - t0:.1f} s → {out / 'pipeline.json'}")
    return rc


def _check_args(size: float, controller: str, mission_time: float) -> None:
    """Fail on bad flags before the stages run, not after the site and route."""
    from quadinspect.errors import QuadinspectError
    from quadinspect.mission.controllers import CONTROLLERS
    from quadinspect.terrain.commands import min_procedural_size
    from quadinspect.validate import non_negative

    non_negative(mission_time, "--mission-time", "s")
    if controller not in CONTROLLERS:
        known = ", ".join(CONTROLLERS)
        raise QuadinspectError(f"--controller: unknown controller {controller!r}; choose one of {known}")
    if not size >= min_procedural_size(0.1):
        raise QuadinspectError(f"--size must be ≥ {min_procedural_size(0.1):g} m for the procedural site, got {size:g}")


def _timed(stage: str, where: Path, run: Callable[[], int]) -> tuple[int, dict[str, Any]]:
    """Run one stage; its return code and its pipeline.json entry."""
    t = time.perf_counter()
    rc = run()
    return rc, {"stage": stage, "dir": str(where), "rc": rc, "elapsed_s": round(time.perf_counter() - t, 2)}


def _run_stages(
    site_dir: Path, route_dir: Path, mission_dir: Path, seed: int, size: float, controller: str, mission_time: float
) -> tuple[int, list[dict[str, Any]]]:
    """Site, route and mission in order, each only when the one before succeeded; the last return code."""

    def mission() -> int:
        from quadinspect.mission.commands import inspect_command

        return inspect_command(
            out=mission_dir,
            controller=controller,
            site=site_dir,
            route=route_dir / "route.json",
            seed=seed,
            max_time=mission_time if mission_time > 0 else None,
            progress=False,
        )

    def report() -> int:
        from quadinspect.report.table import report_command

        return report_command([mission_dir], out=mission_dir.parent / "report")

    runs = [
        ("site", site_dir, lambda: site_build_command(out=site_dir, site=SiteConfig(seed=seed, size_m=size))),
        ("plan", route_dir, lambda: plan_command(site=site_dir, out=route_dir)),
        ("mission", mission_dir, mission),
        ("report", mission_dir.parent / "report", report),
    ]
    rc, stages = 0, []
    for stage, where, run in runs:
        rc, entry = _timed(stage, where, run)
        stages.append(entry)
        if rc != 0:
            break
    return rc, stages


def _results(site_dir: Path, route_dir: Path, mission_dir: Path, controller: str) -> dict[str, Any]:
    """The headline numbers of the stages' files for pipeline.json."""
    site = json.loads((site_dir / "site.json").read_text())
    route = json.loads((route_dir / "route.json").read_text())
    mission = json.loads((mission_dir / "mission.json").read_text())
    return {
        "area_m2": site["area_m2"],
        "elevation_range_m": [site["elevation_min_m"], site["elevation_max_m"]],
        "num_waypoints": route["num_waypoints"],
        "planned_length_m": route["planned_length_m"],
        "figures": [str(site_dir / "site.png"), str(route_dir / "route.png")],
        "report": str(mission_dir.parent / "report" / "table.md"),
        "mission": {"controller": controller, **mission["metrics"]},
    }
