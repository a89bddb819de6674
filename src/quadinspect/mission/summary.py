"""The content of mission.json from what a mission recorded: Table IV metrics and their definitions,
per-waypoint outcomes, counts, the rules in words, and where the wall time went."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from quadinspect.mission import metrics as M
from quadinspect.mission.log import PhaseTimer, WaypointTally
from quadinspect.mission.rules import FAILURES, MissionConfig
from quadinspect.sim.sensors import SurfaceRaster
from quadinspect.sim.world import World

METRIC_DEFINITIONS: dict[str, str] = {
    "path_length_m": "horizontal length of the logged base trajectory, per segment between resets (m)",
    "total_time_s": "simulated mission time (s); resets take none",
    "avg_speed_mps": "path_length_m / total_time_s",
    "coverage_rate": "route points reached within reach_radius_m, % of all points (skipped = not covered)",
    "area_coverage": "site area within sensing_radius_m of the walked path, % (shapely buffer union)",
    "hazard_detection_rate": "critical points seen within sensing_radius_m with line of sight over the "
    "surface (terrain + obstacle tops) from eye_height_m above the base, %",
    "resets": "failed attempts (fall, timeout, out_of_site, nan_action, controller_error, diverged)",
    "skipped": "targets abandoned after {max_consecutive_failures} consecutive failures",
    "wall_time_s": "wall-clock time of the mission, including setup (s)",
    "real_time_factor": "total_time_s / wall_time_s",
}
"""What each metric measures; ``{max_consecutive_failures}`` is filled in from the config."""


def _hazards(
    cfg: MissionConfig, wp: np.ndarray, crit: np.ndarray, traj: dict[str, np.ndarray], raster: SurfaceRaster
) -> tuple[np.ndarray, np.ndarray]:
    """Per critical point: seen from the logged eye positions, and the first sample that saw it (-1: none)."""
    eyes = traj["pos"] + np.array([0.0, 0.0, cfg.eye_height_m])
    hz = np.zeros((len(crit), 3))
    if len(crit):
        hz[:, :2] = wp[crit]
        hz[:, 2] = (
            M.surface_at(raster.heights, raster.origin, raster.resolution, hz[:, 0], hz[:, 1]) + cfg.hazard_height_m
        )
    return M.hazards_detected(eyes, hz, cfg.sensing_radius_m, raster.heights, raster.origin, raster.resolution)


def _metrics(
    cfg: MissionConfig,
    world: World,
    traj: dict[str, np.ndarray],
    outcome: list[str],
    seen: np.ndarray,
    resets: int,
    sim_t: float,
    wall: float,
) -> dict[str, Any]:
    """The Table IV metrics (rounded as written)."""
    xy, seg = traj["pos"][:, :2], traj["segment"]
    length = M.path_length(xy, seg)
    return {
        "path_length_m": round(length, 3),
        "total_time_s": round(sim_t, 3),
        "avg_speed_mps": round(length / sim_t, 4) if sim_t > 0 else 0.0,
        "coverage_rate": round(100.0 * M.coverage_rate(outcome), 3),
        "area_coverage": round(100.0 * M.area_coverage(xy, seg, cfg.sensing_radius_m, world.bounds), 3),
        "hazard_detection_rate": round(100.0 * float(seen.mean()), 3) if len(seen) else 100.0,
        "resets": resets,
        "skipped": outcome.count("skipped"),
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(sim_t / wall, 3) if wall > 0 else 0.0,
    }


def _waypoint_records(
    wp: np.ndarray, crit: np.ndarray, tally: WaypointTally, seen: np.ndarray, first: np.ndarray, t: np.ndarray
) -> list[dict[str, Any]]:
    """One record per route point: outcome, attempts, failures and, for critical points, detection."""
    crit_set = {int(i): k for k, i in enumerate(crit)}
    out = []
    for i in range(len(wp)):
        k = crit_set.get(i)
        out.append(
            {
                "index": i,
                "xy": [round(float(wp[i, 0]), 3), round(float(wp[i, 1]), 3)],
                "critical": k is not None,
                "outcome": tally.outcome[i],
                "attempts": tally.attempts[i],
                "failures": tally.fail_kinds[i],
                "t_reached": None if tally.t_reached[i] is None else round(tally.t_reached[i], 3),
                "hazard_detected": None if k is None else bool(seen[k]),
                "t_detected": None if k is None or first[k] < 0 else round(float(t[first[k]]), 3),
            }
        )
    return out


def _timing(timer: PhaseTimer, sim_t: float, policy_dt_s: float) -> dict[str, Any]:
    """Wall time per phase of the stepping loop (setup apart), its real-time factor and per-step cost."""
    steps_total = sim_t / policy_dt_s
    timing: dict[str, Any] = {k: round(v, 3) for k, v in timer.s.items() if k != "setup_s"}
    loop = sum(v for k, v in timer.s.items() if k != "setup_s")
    timing["loop_real_time_factor"] = round(sim_t / loop, 3) if loop > 0 else 0.0
    timing["per_policy_step_ms"] = {
        k.removesuffix("_s"): round(1000 * v / max(steps_total, 1), 4) for k, v in timer.s.items() if k != "setup_s"
    }
    return timing


def _rules(cfg: MissionConfig) -> dict[str, str]:
    """The mission's rules in words, with this config's values."""
    return {
        "start": "spawn standing on the first route point (nearest safe spot), facing the second",
        "reached": f"base within {cfg.reach_radius_m} m horizontally of the current target",
        "failure": "fall (tilt > fall_tilt_deg or base below fall_height_fraction × stand height above the "
        "terrain), > max_steps_between_points policy steps, leaving the site, non-finite action, controller "
        "exception, divergence",
        "reset": "every failure; respawn standing at the last position or the nearest safe spot "
        "(respawn config), facing the target; the step count restarts",
        "skip": f"after {cfg.max_consecutive_failures} consecutive failures on one target (that failure also resets)"
        + ("; the robot respawns at the skipped point (nearest safe spot)" if cfg.carry_past_skipped else ""),
        "critical_points": f"{cfg.critical_fraction:.0%} of route points drawn with seed {cfg.seed}",
    }


def _counts(wp: np.ndarray, crit: np.ndarray, outcome: list[str], seen: np.ndarray, kinds: list[str]) -> dict:
    """How many points were reached, skipped or left, hazards seen, and events of each failure kind."""
    return {
        "waypoints": len(wp),
        "reached": outcome.count("reached"),
        "skipped": outcome.count("skipped"),
        "not_attempted": outcome.count("not_attempted"),
        "critical_points": len(crit),
        "hazards_detected": int(seen.sum()),
        **{k: kinds.count(k) for k in FAILURES},
        "respawn_moved": kinds.count("respawn_moved"),
    }


def summarise(
    cfg: MissionConfig,
    world: World,
    wp: np.ndarray,
    crit: np.ndarray,
    traj: dict[str, np.ndarray],
    raster: SurfaceRaster,
    tally: WaypointTally,
    events: list[dict[str, Any]],
    clock: tuple[float, float, PhaseTimer],
    truncated: bool,
) -> dict[str, Any]:
    """The mission.json record (less the controller fields) of a finished mission; ``clock`` is the
    simulated time (s), the wall time (s) and the phase timer."""
    sim_t, wall, timer = clock
    seen, first = _hazards(cfg, wp, crit, traj, raster)
    kinds = [e["kind"] for e in events]
    definitions = dict(METRIC_DEFINITIONS)
    definitions["skipped"] = definitions["skipped"].format(max_consecutive_failures=cfg.max_consecutive_failures)
    return {
        "format": "quadinspect-mission/1",
        "metrics": _metrics(cfg, world, traj, tally.outcome, seen, kinds.count("reset"), sim_t, wall),
        "metric_definitions": definitions,
        "counts": _counts(wp, crit, tally.outcome, seen, kinds),
        "planned_length_m": round(M.path_length(wp), 3),
        "site_bounds_m": [float(v) for v in world.bounds],
        "truncated": truncated,
        "config": asdict(cfg),
        "rules": _rules(cfg),
        "waypoints": _waypoint_records(wp, crit, tally, seen, first, traj["t"]),
        "events": events,
        "timing": _timing(timer, sim_t, cfg.policy_dt_s),
        "num_samples": int(len(traj["t"])),
    }
