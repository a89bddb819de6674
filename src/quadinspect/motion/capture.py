"""Expert motion capture (paper Sec. II.A.1, Fig. 3): an expert robot performs a gait on flat ground
under :class:`~quadinspect.motion.controller.LocomotionController` and is recorded at 120 fps.

The simulation runs at the physics rate (500 Hz); the root pose and joint angles are logged every
physics step and resampled onto the clip's frame times (linear for positions and angles, normalised
lerp for the quaternion — consecutive physics steps are 2 ms apart), so frame spacing is exact and
derived velocities are not aliased. Keypoints (4 feet + 4 hips, world frame) are recomputed from the
resampled poses by forward kinematics, so they agree with the clip's joint angles exactly.

The capture starts with ``settle_s`` of the commanded gait that is not recorded: clips show the
steady gait, not the start from a stand.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Annotated

import mujoco
import numpy as np
import tyro
from tqdm import tqdm

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import ensure_dir, write_json
from quadinspect.motion.capture_report import SPEED_TOLERANCE as SPEED_TOLERANCE  # re-exported
from quadinspect.motion.capture_report import capture_report, capture_summary_line
from quadinspect.motion.clip import GAITS, Clip, GaitName
from quadinspect.motion.controller import LocomotionController, release_ctrl_limits
from quadinspect.motion.controller_config import (
    HOP_GAITS,
    LEAP_GAITS,
    ControllerConfig,
    GaitCommand,
    GaitTiming,
    controller_config,
    default_command,
)
from quadinspect.robots.experts import check_model_flag, get_robot
from quadinspect.robots.spec import JointMap, RobotSpec, joint_map, keypoint_positions
from quadinspect.sim.scene import build_model
from quadinspect.sim.world import World


@dataclass(kw_only=True)
class CaptureConfig:
    """How a capture is run and judged; ``motions capture`` takes every field as a flag and the report
    records them (``config``)."""

    duration_s: Annotated[float, tyro.conf.arg(aliases=("--duration",))] = 10.0
    """Recorded duration (s), after the unrecorded settling."""
    fps: float = 120.0
    """Clip frame rate (Hz), as in the paper."""
    settle_s: float = 1.0
    """Time the gait runs before recording starts (s): the start from a stand is not part of the clip.
    1 s suits the walks, trots and turns; the fast runs, the fast crawl and the leaps need about 3 s to
    reach their steady cycle (the report's ``steady_start`` says when a clip still holds the start)."""
    seed: int = 0
    """Seed of the small random perturbation of the initial joint angles."""
    init_noise_rad: float = 0.02
    """Standard deviation of that perturbation (rad)."""
    fall_height: float = 0.45
    """A fall: root lower than this fraction of the stand height…"""
    fall_tilt: float = 0.5
    """…or the trunk's up axis z-component below this (tilt beyond 60°)."""


@dataclass(kw_only=True)
class GaitParams:
    """Command-line overrides of a gait's command and timing (``--params.speed-mps 3.0``; the old flags
    ``--params.speed``, ``--params.lateral-speed`` and ``--params.yaw-rate`` stay as aliases); a field left
    at None keeps the gait's default (:func:`~quadinspect.motion.controller_config.default_command` and
    :func:`~quadinspect.motion.controller_config.controller_config`). Relative fields (body height, period,
    swing height) are fractions of the robot's own stand height and trot period, so one set of
    parameters means the same gait on every robot."""

    speed_mps: Annotated[float | None, tyro.conf.arg(aliases=("--params.speed",))] = None
    """Forward velocity in the yaw frame (m/s), negative backward; a leap's take-off speed."""
    lateral_speed_mps: Annotated[float | None, tyro.conf.arg(aliases=("--params.lateral-speed",))] = None
    """Lateral velocity, left positive (m/s)."""
    yaw_rate_radps: Annotated[float | None, tyro.conf.arg(aliases=("--params.yaw-rate",))] = None
    """Yaw rate, counter-clockwise positive (rad/s)."""
    body_height: float | None = None
    """Base height above the ground as a fraction of the stand height h0 (-); trot gaits only."""
    period: float | None = None
    """Gait cycle as a fraction of the robot's trot period 0.30 s · √(h0 / 0.3) (-)."""
    duty: float | None = None
    """Fraction of the cycle each foot is on the ground (-)."""
    swing_height: float | None = None
    """Swing-foot apex above the ground as a fraction of h0 (-)."""
    jump_height: float | None = None
    """Leap: apex above take-off as a fraction of h0 (-; default 0.3)."""
    crouch: float | None = None
    """Leap: base height while landing and before the push, as a fraction of h0 (-; default 0.8)."""


def resolve_gait(gait: str, params: GaitParams, ctrl: ControllerConfig) -> tuple[GaitCommand, GaitTiming]:
    """The command and timing ``gait`` runs with on the robot of ``ctrl`` once ``params`` are applied."""
    if gait not in GAITS:
        raise QuadinspectError(f"unknown gait {gait!r}; choose one of {', '.join(GAITS)}")
    cmd = default_command(gait)
    timing = replace(ctrl.timings[gait])
    h0 = ctrl.stand_height_m
    for value, name, lo, hi in (
        (params.body_height, "body_height", 0.2, 1.2),
        (params.period, "period", 0.2, 5.0),
        (params.duty, "duty", 0.05, 0.95),
        (params.swing_height, "swing_height", 0.0, 1.0),
        (params.jump_height, "jump_height", 0.02, 1.0),
        (params.crouch, "crouch", 0.5, 1.0),
    ):
        if value is not None and not lo <= value <= hi:
            raise QuadinspectError(f"--params.{name.replace('_', '-')} must be in [{lo}, {hi}], got {value}")
    if gait == "jump" and any(v is not None for v in asdict(params).values()):
        raise QuadinspectError("jump hops in place on its own event-driven timing: it takes no --params")
    hop_only = ("jump_height", "crouch")
    if gait not in LEAP_GAITS and any(getattr(params, k) is not None for k in hop_only):
        raise QuadinspectError("--params.jump-height and --params.crouch shape a leap only")
    leap_keys = ("speed_mps", *hop_only)
    if gait in LEAP_GAITS and any(v is not None for k, v in asdict(params).items() if k not in leap_keys):
        raise QuadinspectError(
            "leap runs on the jump's event-driven timing: of the --params it takes --params.speed, "
            "--params.jump-height and --params.crouch"
        )
    if gait in LEAP_GAITS and params.speed_mps is not None and not 0.0 < params.speed_mps <= 3.0:
        raise QuadinspectError(
            f"--params.speed of a leap (its take-off speed) must be in (0, 3] m/s, got {params.speed_mps}"
        )
    cmd = replace(
        cmd,
        vx=cmd.vx if params.speed_mps is None else params.speed_mps,
        vy=cmd.vy if params.lateral_speed_mps is None else params.lateral_speed_mps,
        wz=cmd.wz if params.yaw_rate_radps is None else params.yaw_rate_radps,
        height=cmd.height if params.body_height is None else params.body_height,
    )
    trot = 0.30 * math.sqrt(h0 / 0.3)
    if params.period is not None:
        timing.period_s = params.period * trot
    if params.duty is not None:
        timing.duty = params.duty
    if params.swing_height is not None:
        timing.swing_height_m = params.swing_height * h0
    if params.jump_height is not None:
        timing.hop_apex = params.jump_height
    if params.crouch is not None:
        timing.hop_crouch = params.crouch
    return cmd, timing


@dataclass
class CaptureResult:
    """A capture's clip and its report (the JSON written next to the clip)."""

    clip: Clip
    report: dict


def _fell(data: mujoco.MjData, robot: RobotSpec, root_body: int, cfg: CaptureConfig, height: float = 1.0) -> bool:
    """Root below ``fall_height`` of the commanded height (``height`` × h0) or trunk tilted too far."""
    z = data.xpos[root_body, 2]
    up_z = data.xmat[root_body, 8]
    return bool(z < cfg.fall_height * height * robot.stand_height or up_z < cfg.fall_tilt)


def _resample(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of [N, D] samples at times ``t_src`` onto ``t_dst``."""
    idx = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    w = ((t_dst - t_src[idx]) / (t_src[idx + 1] - t_src[idx]))[:, None]
    return values[idx] * (1.0 - w) + values[idx + 1] * w


def run_capture(
    robot: RobotSpec,
    gait: str,
    config: CaptureConfig | None = None,
    command: GaitCommand | None = None,
    *,
    timing: GaitTiming | None = None,
    label: str | None = None,
    progress: bool = True,
) -> CaptureResult:
    """Simulate ``robot`` performing ``gait`` and record it; a fall ends the recording early and is
    reported (``report["fell"]``), never raised. ``timing`` replaces the gait's default step timing;
    ``label`` names the gait in the clip and report (default: ``gait``)."""
    cfg = config or CaptureConfig()
    if gait not in GAITS:
        raise QuadinspectError(f"unknown gait {gait!r}; choose one of {', '.join(GAITS)}")
    if not (cfg.duration_s > 0 and cfg.fps > 0):
        raise QuadinspectError(f"capture duration and fps must be > 0, got {cfg.duration_s} s, {cfg.fps} fps")
    cmd = command or default_command(gait)
    label = label or gait
    model = build_model(World(), robot=robot)
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    rng = np.random.default_rng(cfg.seed)
    data.qpos[jm.root_qpos : jm.root_qpos + 7] = [0.0, 0.0, robot.stand_height, 1.0, 0.0, 0.0, 0.0]
    data.qpos[jm.qpos] = np.asarray(robot.stand_pose) + rng.normal(0.0, cfg.init_noise_rad, 12)
    ctrl_cfg = controller_config(robot, model)
    if timing is not None:
        ctrl_cfg.timings[gait] = replace(timing)
    release_ctrl_limits(model, jm)
    controller = LocomotionController(model, data, robot, ctrl_cfg, jmap=jm)
    controller.set_command(replace(cmd, gait=gait))

    rec = _record(controller, cfg, cmd, f"capture {robot.name} {label}", progress)
    clip = _recording_clip(model, robot, jm, rec, cfg, label)
    report = capture_report(robot, gait, cmd, rec.qpos, rec.vel, rec.contact, rec.dt, rec.fell_at, cfg)
    report["gait"], report["schedule"] = label, gait
    report["timing"] = asdict(ctrl_cfg.timings[gait])
    report["hops"] = controller.state.hop.hops if gait in HOP_GAITS else 0
    report["config"] = asdict(cfg)
    return CaptureResult(clip=clip, report=report)


@dataclass
class _Recording:
    """What a capture logged at every physics step of the recorded part (period ``dt``)."""

    qpos: np.ndarray  # [n, 7 + 12] root pose and joint angles
    vel: np.ndarray  # [n, 6] root linear velocity (world) and angular velocity (body)
    contact: np.ndarray  # [n, 4] the controller's foot contacts
    dt: float
    fell_at: float | None


def _record(
    controller: LocomotionController, cfg: CaptureConfig, cmd: GaitCommand, desc: str, progress: bool
) -> _Recording:
    """Run the settling, then log every physics step of the recorded part (until a fall)."""
    model, data, robot, jm = controller.model, controller.data, controller.robot, controller.jm
    dt = model.opt.timestep
    n_settle = int(round(cfg.settle_s / dt))
    n_rec = int(math.ceil(cfg.duration_s / dt))
    root_q = jm.root_qpos
    qpos_log = np.zeros((n_rec + 1, 7 + 12))
    vel_log = np.zeros((n_rec + 1, 6))  # root linear velocity (world) and angular velocity (body)
    contact_log = np.zeros((n_rec + 1, 4), dtype=bool)
    fell_at: float | None = None
    bar = tqdm(
        total=round(cfg.settle_s + cfg.duration_s, 1),
        unit="sim s",
        desc=desc,
        disable=not progress or None,
        leave=False,
    )
    steps_per_tick = max(1, int(round(0.1 / dt)))
    n_done = 0
    for i in range(n_settle + n_rec + 1):
        k = i - n_settle
        if k >= 0:
            qpos_log[k, :7] = data.qpos[root_q : root_q + 7]
            qpos_log[k, 7:] = data.qpos[jm.qpos]
            vel_log[k] = data.qvel[jm.root_qvel : jm.root_qvel + 6]
            contact_log[k] = controller.state.contact
            n_done = k + 1
        if i == n_settle + n_rec:
            break
        controller.update()
        mujoco.mj_step(model, data)
        if _fell(data, robot, jm.root_body, cfg, cmd.height):
            fell_at = float(data.time)
            break
        if i % steps_per_tick == 0:
            bar.update(round(steps_per_tick * dt, 3))
    bar.close()
    n = max(n_done, 2)
    if n_done < 2:  # fell during the settling phase: keep the last two states so a clip exists
        qpos_log[0, :7] = qpos_log[1, :7] = data.qpos[root_q : root_q + 7]
        qpos_log[0, 7:] = qpos_log[1, 7:] = data.qpos[jm.qpos]
    return _Recording(qpos=qpos_log[:n], vel=vel_log[:n], contact=contact_log[:n], dt=dt, fell_at=fell_at)


def _recording_clip(
    model: mujoco.MjModel, robot: RobotSpec, jm: JointMap, rec: _Recording, cfg: CaptureConfig, label: str
) -> Clip:
    """The recording resampled onto the clip's frame times, keypoints by forward kinematics."""
    n, dt, root_q = len(rec.qpos), rec.dt, jm.root_qpos
    t_src = np.arange(n) * dt
    t_frames = np.arange(0.0, t_src[-1] + 1e-9, 1.0 / cfg.fps)
    if len(t_frames) < 2:
        t_frames = t_src[[0, -1]]
    res = _resample(t_src, rec.qpos, t_frames)
    quat = res[:, 3:7] / np.linalg.norm(res[:, 3:7], axis=1, keepdims=True)
    frame_idx = np.clip(np.round(t_frames / dt).astype(np.int64), 0, n - 1)

    # Keypoints by forward kinematics of the resampled poses.
    fk = mujoco.MjData(model)
    keypoints = np.zeros((len(t_frames), 8, 3))
    for f in range(len(t_frames)):
        fk.qpos[root_q : root_q + 3] = res[f, :3]
        fk.qpos[root_q + 3 : root_q + 7] = quat[f]
        fk.qpos[jm.qpos] = res[f, 7:]
        mujoco.mj_kinematics(model, fk)
        keypoints[f] = keypoint_positions(model, fk, robot, jm)

    return Clip(
        fps=cfg.fps,
        root_pos=res[:, :3],
        root_quat=quat,
        joint_pos=res[:, 7:],
        joint_names=robot.joint_names,
        robot=robot.name,
        gait=label,
        source=f"capture:{robot.name}:{label}",
        keypoints=keypoints,
        extra={"contact": rec.contact[frame_idx]},
    )


def capture_command(
    robot: str,
    gait: GaitName,
    out: Path,
    capture: Annotated[CaptureConfig, tyro.conf.arg(name="")] = CaptureConfig(),  # noqa: B008 - tyro reads it
    model: Path | None = None,
    params: GaitParams = GaitParams(),  # noqa: B008 - read-only default, tyro turns it into --params.* flags
    label: str | None = None,
) -> int:
    """Capture an expert robot performing a gait on flat ground (120 fps clip + report).

    Writes ``OUT/<robot>_<label>.npz`` (clip) and ``OUT/<robot>_<label>.json`` (report, with the
    resolved command, timing and capture config); exits non-zero when the robot fell. A new gait needs
    no code: take the closest gait's schedule and set its parameters, e.g.
    ``--gait walk --label trot_fast --params.speed-mps 1.0 --params.duty 0.5``.

    Args:
        robot: Expert robot: a1, laikago, spirit40, go2, or max (needs --model).
        gait: Gait to perform (its schedule and default parameters).
        out: Output folder.
        capture: How the capture runs: --duration (s, after --settle-s of unrecorded gait), --fps, --seed …
        model: URDF of a user-supplied robot (max.urdf).
        params: Overrides of the gait's speed, lateral speed, yaw rate, body height and timing.
        label: Gait name written into the clip and file names (default: GAIT).
    """
    check_model_flag(robot, model)
    spec = get_robot(robot, model)
    if capture.duration_s <= 0:
        raise QuadinspectError(f"--duration must be > 0, got {capture.duration_s}")
    label = gait if label is None else label  # an empty --label is an error, not the default
    if not label.replace("_", "").isalnum():
        raise QuadinspectError(f"--label must be letters, digits and underscores, got {label!r}")
    cmd, timing = resolve_gait(gait, params, controller_config(spec))
    result = run_capture(spec, gait, capture, cmd, timing=timing, label=label)
    out = ensure_dir(out, "--out")
    stem = f"{spec.name}_{label}"
    result.clip.save(out / f"{stem}.npz")
    report = dict(result.report, clip=str(out / f"{stem}.npz"))
    write_json(out / f"{stem}.json", report, indent=2)
    print(capture_summary_line(report))
    return 1 if report["fell"] else 0
