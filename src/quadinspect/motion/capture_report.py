"""The report of an expert capture (:mod:`quadinspect.motion.capture`): speed in the yaw frame against
the command, heights, airborne time, and whether the gait met its command (``within_tolerance``)."""

from __future__ import annotations

from dataclasses import asdict
from typing import TYPE_CHECKING

import numpy as np

from quadinspect.motion.controller_config import HOP_GAITS, LEAP_GAITS, GaitCommand
from quadinspect.robots.spec import RobotSpec

if TYPE_CHECKING:
    from quadinspect.motion.capture import CaptureConfig

SPEED_TOLERANCE = 0.15
"""Measured speed (or yaw rate) must be within this fraction of the command (issue 3)."""

START_TRANSIENT_LIMIT = 1.8
"""A clip whose first second turns the body faster than this many times its steady peak (see
:func:`start_transient_ratio`) still carries the start of the gait. Measured on the 47 library clips
captured after 1 s of settling: 0.8–1.6 for every steady gait; the fast runs 2.5–2.8 (A1's body yawed
±2 rad/s and rode 6 cm high in its first 0.75 s, and no policy tracked the clip from its first frame
while a specialist tracked it from 1.5 s on), Laikago's fast crawl 2.2, Spirit40's leap 2.1; with 3 s of
settling the fast runs read 0.97–0.98."""


def start_transient_ratio(ang_vel: np.ndarray, dt: float, head_s: float = 1.0, window_s: float = 0.25) -> float:
    """Peak body angular rate of the first ``head_s`` over the 95th percentile of the later peaks, each
    peak over a ``window_s`` window: ≈ 1 for a gait recorded in its steady cycle, well above 1 when the
    recording starts in the controller's transient (``settle_s`` too short for the gait). NaN when the
    clip is shorter than twice ``head_s``."""
    w = np.linalg.norm(np.asarray(ang_vel, dtype=np.float64), axis=-1)
    n = max(1, int(round(window_s / dt)))
    head = int(round(head_s / window_s))
    peaks = np.array([w[i : i + n].max() for i in range(0, len(w) - n + 1, n)])
    if len(peaks) < 2 * head:
        return float("nan")
    steady = float(np.percentile(peaks[head:], 95))
    return float(peaks[:head].max() / max(steady, 1e-6))


def capture_report(
    robot: RobotSpec,
    gait: str,
    cmd: GaitCommand,
    qpos_log: np.ndarray,
    vel_log: np.ndarray,
    contact_log: np.ndarray,
    dt: float,
    fell_at: float | None,
    cfg: CaptureConfig,
) -> dict:
    """Summary of a recorded capture: speed (yaw frame) vs command, heights, airborne time."""
    vx, vy, yaw_rate = _yaw_frame_motion(qpos_log, vel_log, dt)
    mean_vx, mean_vy = float(vx.mean()), float(vy.mean())
    cmd_xy = np.array([cmd.vx, cmd.vy])
    speed_cmd = float(np.linalg.norm(cmd_xy))
    along = float((mean_vx * cmd.vx + mean_vy * cmd.vy) / speed_cmd) if speed_cmd > 0 else 0.0
    cross = float((mean_vy * cmd.vx - mean_vx * cmd.vy) / speed_cmd) if speed_cmd > 0 else 0.0
    airborne = float((~contact_log.any(axis=1)).mean())
    grounded = contact_log.any(axis=1)
    takeoffs = int((grounded[:-1] & ~grounded[1:]).sum())
    # A leap's speed in the air, where nothing brakes it: the take-off speed (a bounce on landing is a
    # few steps of the flights)
    flight_vx = float(vx[~grounded].mean()) if (~grounded).any() else 0.0
    if gait in LEAP_GAITS:
        primary, commanded, measured, ratio, ok = _judge_leap(cmd, flight_vx, takeoffs, cross)
    else:
        primary, commanded, measured, ratio, ok = _judge(gait, cmd, speed_cmd, along, cross, yaw_rate, airborne)
    fell = fell_at is not None
    transient: float | None = start_transient_ratio(vel_log[:, 3:6], dt)
    transient = transient if np.isfinite(transient) else None  # too short to tell (JSON has no NaN)
    return {
        "robot": robot.name,
        "gait": gait,
        "command": asdict(cmd),
        "duration_s": float(dt * (len(qpos_log) - 1)),
        "requested_duration_s": cfg.duration_s,
        "fps": cfg.fps,
        "seed": cfg.seed,
        "fell": fell,
        "fall_time_s": fell_at,
        "primary": primary,
        "commanded": commanded,
        "measured": measured,
        "ratio": ratio,
        "within_tolerance": bool(ok and not fell),
        "speed_along_command_mps": along,
        "speed_across_command_mps": cross,
        "mean_vx_mps": mean_vx,
        "mean_vy_mps": mean_vy,
        "yaw_rate_rps": yaw_rate,
        "yaw_ratio": yaw_rate / cmd.wz if cmd.wz and gait not in HOP_GAITS else None,
        "height_ratio": float(qpos_log[:, 2].mean() / robot.stand_height),
        "root_height_min_m": float(qpos_log[:, 2].min()),
        "root_height_max_m": float(qpos_log[:, 2].max()),
        "airborne_fraction": airborne,
        "takeoffs": takeoffs,
        "flight_speed_mps": flight_vx,
        "start_transient_ratio": transient,
        "steady_start": transient is None or transient <= START_TRANSIENT_LIMIT,
    }


def _yaw_frame_motion(qpos_log: np.ndarray, vel_log: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-step forward and lateral speed in the yaw frame [n] and the mean yaw rate (rad/s)."""
    w, x, y, z = qpos_log[:, 3:7].T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = np.cos(yaw), np.sin(yaw)
    v = vel_log[:, :3]
    vx = c * v[:, 0] + s * v[:, 1]  # world velocity in the yaw frame
    vy = -s * v[:, 0] + c * v[:, 1]
    # Yaw rate from the unwrapped heading (robust to roll/pitch coupling of body rates).
    yaw_rate = float((np.unwrap(yaw)[-1] - yaw[0]) / max(dt * (len(yaw) - 1), dt))
    return vx, vy, yaw_rate


def _judge(
    gait: str, cmd: GaitCommand, speed_cmd: float, along: float, cross: float, yaw_rate: float, airborne: float
) -> tuple[str, float | None, float, float | None, bool]:
    """The quantity a gait is judged by and the verdict: (primary, commanded, measured, ratio, ok)."""
    if gait == "jump":
        return "airborne_fraction", None, airborne, None, airborne > 0.0
    if speed_cmd > 0:
        ratio = along / speed_cmd
        ok = abs(ratio - 1.0) <= SPEED_TOLERANCE
        # No sideways drift across the command either (a crouched trot can slide off at 0.5 m/s
        # while keeping its forward speed), and a turning walk must reach its yaw rate too.
        ok = ok and abs(cross) <= SPEED_TOLERANCE * speed_cmd
        if cmd.wz:
            ok = ok and abs(yaw_rate / cmd.wz - 1.0) <= SPEED_TOLERANCE
        return "speed_along_command_mps", speed_cmd, along, ratio, ok
    ratio = yaw_rate / cmd.wz if cmd.wz else None
    ok = ratio is not None and abs(ratio - 1.0) <= SPEED_TOLERANCE
    return "yaw_rate_rps", cmd.wz, yaw_rate, ratio, ok


def _judge_leap(
    cmd: GaitCommand, flight_vx: float, takeoffs: int, cross: float
) -> tuple[str, float | None, float, float | None, bool]:
    """A leap is judged by its forward speed in flight (the command is the take-off speed; the mean
    speed includes the stops between leaps), at least two leaps, and no sideways drift."""
    ratio = flight_vx / cmd.vx if cmd.vx else None
    ok = ratio is not None and abs(ratio - 1.0) <= SPEED_TOLERANCE and takeoffs >= 2
    ok = ok and abs(cross) <= SPEED_TOLERANCE * abs(cmd.vx)
    return "flight_speed_mps", cmd.vx, flight_vx, ratio, ok


def capture_summary_line(report: dict) -> str:
    """One line for the terminal: the gait's measured motion against its command, heights, fall."""
    r = report
    if r.get("schedule", r["gait"]) == "jump":
        what = f"airborne {100 * r['airborne_fraction']:.0f}% of the time, {r['hops']} hops"
    elif r.get("schedule", r["gait"]) in LEAP_GAITS:
        what = (
            f"{r['hops']} leaps, {r['measured']:+.2f} m/s in flight (take-off command {r['commanded']:+.2f}), "
            f"mean vx {r['mean_vx_mps']:+.2f} m/s, airborne {100 * r['airborne_fraction']:.0f}%"
        )
    elif r["primary"] == "yaw_rate_rps":
        what = f"yaw rate {r['measured']:+.2f} rad/s (command {r['commanded']:+.2f}, ratio {r['ratio']:.2f})"
    else:
        c = r["command"]
        what = (
            f"vx {r['mean_vx_mps']:+.2f} m/s, vy {r['mean_vy_mps']:+.2f} m/s "
            f"(command {c['vx']:+.2f}, {c['vy']:+.2f}; speed ratio {r['ratio']:.2f})"
        )
        if r.get("yaw_ratio") is not None:
            what += f", yaw rate {r['yaw_rate_rps']:+.2f} rad/s (ratio {r['yaw_ratio']:.2f})"
    state = f"FELL at {r['fall_time_s']:.2f} s" if r["fell"] else "upright"
    z = f"root z {r['root_height_min_m']:.3f}..{r['root_height_max_m']:.3f} m"
    line = f"{r['robot']} {r['gait']}: {r['duration_s']:.1f} s, {what}, {z}, {state}"
    if not r.get("steady_start", True):
        line += (
            f"; UNSTEADY START (first second turns {r['start_transient_ratio']:.1f}× the steady peak: "
            "record later with a longer --settle-s)"
        )
    return line
