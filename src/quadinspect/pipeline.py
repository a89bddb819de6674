"""The main job on the built-in defaults: every stage that has shipped artefacts, in order.

Today: build the default highway site (Sec. III.A), plan its coverage route (Algorithm 1) and run an
inspection mission over it with the best controller the package ships (``go2-expert`` until the
learned inspection policy lands; the first ``mission_time`` simulated seconds by default, the whole
route with ``--mission-time 0``). Each stage is the same function its own ``quadinspect``
subcommand runs, reading and writing files only.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from quadinspect.fileio import ensure_dir, write_json
from quadinspect.plan_command import plan_command
from quadinspect.terrain.commands import site_build_command
from quadinspect.terrain.highway import SITE_SIZE_M, SiteConfig


def pipeline_command(
    out: Path = Path("runs/pipeline"),
    seed: int = 0,
    size: float = SITE_SIZE_M,
    controller: str = "go2-expert",
    mission_time: float = 600.0,
) -> int:
    """Run the shipped pipeline: highway site → coverage route → inspection mission. Writes
    ``OUT/pipeline.json``.

    Args:
        out: Output folder (``site/``, ``route/`` and ``mission/`` are written inside).
        seed: Site seed.
        size: Site side length (m).
        controller: Controller of the mission (see 'quadinspect inspect --help').
        mission_time: Simulated seconds of the mission (0 = the whole route; ≈ 1/7 of it in wall time here).
    """
    from quadinspect.errors import QuadinspectError
    from quadinspect.mission.controllers import CONTROLLERS
    from quadinspect.terrain.commands import min_procedural_size
    from quadinspect.validate import non_negative

    non_negative(mission_time, "--mission-time", "s")
    if controller not in CONTROLLERS:  # fail before the stages run, not after the site and route
        known = ", ".join(CONTROLLERS)
        raise QuadinspectError(f"--controller: unknown controller {controller!r}; choose one of {known}")
    if not size >= min_procedural_size(0.1):
        raise QuadinspectError(f"--size must be ≥ {min_procedural_size(0.1):g} m for the procedural site, got {size:g}")
    ensure_dir(out, "--out")
    stages = []
    t0 = time.perf_counter()
    site_dir, route_dir = out / "site", out / "route"
    rc = site_build_command(out=site_dir, site=SiteConfig(seed=seed, size_m=size))
    stages.append({"stage": "site", "dir": str(site_dir), "rc": rc, "elapsed_s": round(time.perf_counter() - t0, 2)})
    if rc == 0:
        t1 = time.perf_counter()
        rc = plan_command(site=site_dir, out=route_dir)
        stages.append(
            {"stage": "plan", "dir": str(route_dir), "rc": rc, "elapsed_s": round(time.perf_counter() - t1, 2)}
        )
    if rc == 0:
        from quadinspect.mission.commands import inspect_command

        t2 = time.perf_counter()
        mission_dir = out / "mission"
        rc = inspect_command(
            out=mission_dir,
            controller=controller,
            site=site_dir,
            route=route_dir / "route.json",
            seed=seed,
            max_time=mission_time if mission_time > 0 else None,
            progress=False,
        )
        stages.append(
            {"stage": "mission", "dir": str(mission_dir), "rc": rc, "elapsed_s": round(time.perf_counter() - t2, 2)}
        )
    summary = {"seed": seed, "size_m": size, "stages": stages, "ok": rc == 0}
    if rc == 0:
        site = json.loads((site_dir / "site.json").read_text())
        route = json.loads((route_dir / "route.json").read_text())
        summary |= {
            "area_m2": site["area_m2"],
            "elevation_range_m": [site["elevation_min_m"], site["elevation_max_m"]],
            "num_waypoints": route["num_waypoints"],
            "planned_length_m": route["planned_length_m"],
            "figures": [str(site_dir / "site.png"), str(route_dir / "route.png")],
        }
        mission = json.loads((out / "mission" / "mission.json").read_text())
        summary["mission"] = {"controller": controller, **mission["metrics"]}
    write_json(out / "pipeline.json", summary, indent=2)
    print(f"pipeline {'done' if rc == 0 else 'FAILED'} in {time.perf_counter() - t0:.1f} s → {out / 'pipeline.json'}")
    return rc
