"""Keypoint retargeting of a clip from a source robot onto Go2 (paper Sec. II.A.1, Eq. 1).

    argmin_{q_0:T}  Σ_t Σ_i ‖x*_i(t) − x_i(q_t)‖²

over the 8 keypoints (4 feet, 4 hips), solved frame by frame with differential IK (``mink``): one
position-only ``FrameTask`` per keypoint, an orientation-only ``FrameTask`` that takes the root
orientation from the source, a small ``PostureTask`` toward the stand pose (resolves the redundancy
in the hip/knee direction without biasing a reachable target much), and ``ConfigurationLimit`` (joint
limits as QP inequalities, so every IK step stays inside them). Each frame starts from the previous
solution moved by the source root's displacement and iterates until the keypoint error stops
improving (capped), so hard frames (jump landings) get more iterations than easy ones.

Scaling (exact): with ``s = L_target / L_source`` (mean thigh + calf length, see
:meth:`RobotKinematics.leg_length`), ``o`` the ground point below the source root in the first frame,
and ``r_s``/``r_t`` the foot radii, every source keypoint x maps to

    x*_xy = o_xy + s (x_xy − o_xy),        x*_z = r_t + s (x_z − r_s).

That is the offsets of the keypoints from the root scaled by s, about the root, with the root path
itself scaled the same way (a shorter leg takes proportionally shorter steps), and a foot that touches
the ground in the source (centre at r_s) touching it in the target (centre at r_t). Foot targets are
clamped at ``z ≥ r_t``.

After the solve, a light Gaussian filter over time removes solver jitter (joints clipped back into
their limits afterwards, which only matters at the clip ends), and the root is lifted wherever a foot
would still sink below the ground.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip
from quadinspect.motion.kinematics import RobotKinematics, clip_keypoints, motion_summary
from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import LEGS, RobotSpec
from quadinspect.rotations import canonicalize_quat


@dataclass(kw_only=True)
class RetargetConfig:
    """Weights and limits of the retargeting IK. Costs are mink task costs (weights on residuals)."""

    foot_cost: float = 1.0
    """Weight of each foot-position residual (1/m)."""
    hip_cost: float = 1.0
    """Weight of each hip-position residual (1/m)."""
    root_orientation_cost: float = 0.5
    """Weight of the root-orientation residual toward the source orientation (1/rad)."""
    posture_cost: float = 1e-3
    """Weight of the joint residual toward the stand pose (1/rad); small: a tie-breaker only."""
    damping: float = 1e-4
    """Levenberg–Marquardt damping of each IK step (dimensionless, added to the QP Hessian)."""
    max_iterations: int = 12
    """Cap on IK iterations per frame (the first frame gets 10× this)."""
    tolerance_m: float = 2e-5
    """Stop iterating a frame when the mean keypoint error improves by less than this (m)."""
    scale: float | None = None
    """Keypoint scale factor s; None: target leg length / source leg length."""
    smoothing_sigma_s: float = 0.006
    """Standard deviation (s) of the Gaussian temporal post-filter; 0 disables it."""
    contact_height_m: float = 0.012
    """A foot is in stance when its centre is below foot radius + this (m); for the skating metric."""
    solver: str = "daqp"
    """QP solver (qpsolvers name)."""


def check_config(cfg: RetargetConfig, prefix: str = "--ik.") -> None:
    """QuadinspectError naming the field (as the ``--ik.*`` flag) of an IK setting that makes no sense."""
    from quadinspect.validate import count, in_range, non_negative, positive

    def flag(name: str) -> str:
        return prefix + name.replace("_", "-")

    for name in ("foot_cost", "hip_cost", "root_orientation_cost", "posture_cost", "damping", "tolerance_m",
                 "smoothing_sigma_s", "contact_height_m"):  # fmt: skip
        non_negative(getattr(cfg, name), flag(name))
    if cfg.foot_cost + cfg.hip_cost <= 0:
        raise QuadinspectError(f"{flag('foot_cost')} and {flag('hip_cost')} are both 0: nothing to fit")
    count(cfg.max_iterations, flag("max_iterations"), 1, 100_000)
    if cfg.scale is not None:
        positive(cfg.scale, flag("scale"))
        in_range(cfg.scale, flag("scale"), 0.05, 20.0)
    in_range(cfg.smoothing_sigma_s, flag("smoothing_sigma_s"), 0.0, 1.0, "s")
    import qpsolvers

    if cfg.solver not in qpsolvers.available_solvers:
        raise QuadinspectError(
            f"{flag('solver')} {cfg.solver!r} is not an installed QP solver (available: "
            f"{', '.join(sorted(qpsolvers.available_solvers))})"
        )


# ---------------------------------------------------------------- geometry of the targets


def scale_keypoints(
    keypoints: np.ndarray, root_xy0: np.ndarray, scale: float, source_foot_radius: float, target_foot_radius: float
) -> np.ndarray:
    """[T, 8, 3] target keypoints x* from source keypoints (module docstring, "Scaling")."""
    out = np.empty_like(keypoints)
    out[..., :2] = root_xy0 + scale * (keypoints[..., :2] - root_xy0)
    out[..., 2] = target_foot_radius + scale * (keypoints[..., 2] - source_foot_radius)
    return out


def gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Zero-phase Gaussian smoothing along axis 0 (positive, normalised kernel). The ends are padded
    by point reflection, which keeps a linear trend (a root moving at constant speed) unbiased."""
    radius = max(1, int(np.ceil(3 * sigma_frames)))
    if sigma_frames <= 0 or len(x) <= radius:
        return x.copy()
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_frames) ** 2)
    k /= k.sum()
    head = 2.0 * x[:1] - x[radius:0:-1]
    tail = 2.0 * x[-1:] - x[-2 : -radius - 2 : -1]
    pad = np.concatenate([head, x, tail], axis=0)
    out = np.zeros_like(x)
    for j, w in enumerate(k):
        out += w * pad[j : j + len(x)]
    return out


def foot_skating(feet: np.ndarray, fps: float, ground_z: float, contact_height: float) -> float:
    """Mean horizontal foot speed (m/s) over the frames where the foot is in stance (centre below
    ``ground_z + contact_height``); 0 when no foot is ever in stance."""
    vel = np.gradient(feet[..., :2], 1.0 / fps, axis=0)
    speed = np.linalg.norm(vel, axis=-1)
    stance = feet[..., 2] < ground_z + contact_height
    return float(speed[stance].mean()) if stance.any() else 0.0


def limit_violations(joint_pos: np.ndarray, kin: RobotKinematics, tol: float = 1e-6) -> tuple[int, float]:
    """(count of frame × joint values outside the joint limits, largest excess in rad)."""
    lo, hi = kin.joint_range[:, 0], kin.joint_range[:, 1]
    excess = np.maximum(lo - joint_pos, joint_pos - hi) * kin.joint_limited
    bad = excess > tol
    return int(bad.sum()), float(max(0.0, excess.max()))


# ---------------------------------------------------------------- the IK problem


class _KeypointIK:
    """mink problem for one target robot: keypoint sites, tasks and limits, built once per clip."""

    def __init__(self, target: RobotSpec, cfg: RetargetConfig):
        spec = target.load_spec()
        self.sites = [f"retarget_foot_{leg}" for leg in LEGS] + [f"retarget_hip_{leg}" for leg in LEGS]
        for name, body, off in zip(
            self.sites,
            list(target.foot_bodies) + list(target.hip_bodies),
            [target.foot_offset] * 4 + [(0.0, 0.0, 0.0)] * 4,
            strict=True,
        ):
            spec.body(body).add_site(name=name, pos=list(off))
        self.model = spec.compile()
        self.kin = RobotKinematics(target, self.model)
        self.config = mink.Configuration(self.model)
        self.site_ids = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in self.sites])
        self.point_tasks = [
            mink.FrameTask(n, "site", position_cost=cfg.foot_cost if i < 4 else cfg.hip_cost, orientation_cost=0.0)
            for i, n in enumerate(self.sites)
        ]
        self.root_task = mink.FrameTask(
            target.root_body, "body", position_cost=0.0, orientation_cost=cfg.root_orientation_cost
        )
        self.posture = mink.PostureTask(self.model, cost=cfg.posture_cost)
        self.posture.set_target(self.kin.qpos(np.zeros(3), np.array([1.0, 0, 0, 0]), np.asarray(target.stand_pose)))
        self.tasks = [*self.point_tasks, self.root_task, self.posture]
        self.limits = [mink.ConfigurationLimit(self.model, gain=0.95)]
        self.cfg = cfg

    def error(self, targets: np.ndarray) -> float:
        """Mean keypoint error (m) of the current configuration."""
        return float(np.linalg.norm(self.config.data.site_xpos[self.site_ids] - targets, axis=1).mean())

    def solve_frame(
        self, q0: np.ndarray, targets: np.ndarray, root_quat: np.ndarray, max_iter: int
    ) -> tuple[np.ndarray, int]:
        """IK for one frame from ``q0``: returns (qpos, iterations used)."""
        self.config.update(q0)
        for task, x in zip(self.point_tasks, targets, strict=True):
            task.set_target(mink.SE3.from_translation(x))
        self.root_task.set_target(mink.SE3.from_rotation(mink.SO3(wxyz=root_quat)))
        err = self.error(targets)
        it = 0
        while it < max_iter:
            v = mink.solve_ik(
                self.config, self.tasks, 1.0, self.cfg.solver, damping=self.cfg.damping, limits=self.limits
            )
            self.config.integrate_inplace(v, 1.0)
            it += 1
            new = self.error(targets)
            if err - new < self.cfg.tolerance_m:
                break
            err = new
        return self.config.q.copy(), it


# ---------------------------------------------------------------- entry point


def retarget(
    clip: Clip,
    source: RobotSpec,
    target: RobotSpec | None = None,
    cfg: RetargetConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[Clip, dict]:
    """Retarget ``clip`` (performed by ``source``) onto ``target`` (default Go2) by Eq. (1).

    Returns the target clip (same fps and gait, keypoints filled, per-frame keypoint error in
    ``extra["keypoint_error_m"]`` [T, 8], the scaled source feet in ``extra["source_feet"]``
    [T, 4, 3] and the highest point of the target's collision geometry per frame in
    ``extra["collision_top_m"]`` [T]) and the error report (keys documented in :func:`report_fields`).
    ``progress(n)`` is called every few frames with the number of frames done since the last call.
    """
    target = target or go2_robot()
    cfg = cfg or RetargetConfig()
    check_config(cfg)
    if clip.robot != source.name:
        raise QuadinspectError(f"clip is performed by {clip.robot!r} but the source robot given is {source.name!r}")
    ik = _KeypointIK(target, cfg)
    scale, targets, root_target = _keypoint_targets(clip, source, target, cfg, ik)

    start = time.perf_counter()
    qs, iters = _solve_frames(ik, clip, targets, root_target, target, cfg, progress)
    solve_s = time.perf_counter() - start

    root_pos, root_quat, joint_pos = _postprocess(qs, ik, clip.fps, cfg, target)
    kp = ik.kin.keypoints(root_pos, root_quat, joint_pos)
    err = np.linalg.norm(kp - targets, axis=-1)  # [T, 8]
    top = ik.kin.collision_top(root_pos, root_quat, joint_pos)  # [T] highest collision point (m)
    out = Clip(
        fps=clip.fps,
        root_pos=root_pos,
        root_quat=root_quat,
        joint_pos=joint_pos,
        joint_names=target.joint_names,
        robot=target.name,
        gait=clip.gait,
        source=f"retarget:{source.name}:{clip.source}",
        # Derived arrays at float32 precision (µm at 10 m): they compress to half, keeping the library small.
        keypoints=kp.astype(np.float32).astype(np.float64),
        extra=_float32_extras(err, targets, top),
    )
    report = {
        "source_robot": source.name,
        "target_robot": target.name,
        "source": clip.source,
        "gait": clip.gait,
        "fps": clip.fps,
        "frames": clip.num_frames,
        "duration_s": clip.duration,
        "scale": scale,
        **_quality(ik, kp, targets, err, joint_pos, top, clip.fps, cfg, target),
        "solver_frames_per_s": clip.num_frames / max(solve_s, 1e-9),
        "iterations": {"mean": float(iters.mean()), "max": int(iters.max())},
        "collision_top_m": {"mean": float(top.mean()), "p95": float(np.percentile(top, 95)), "max": float(top.max())},
        **motion_summary(out),
    }
    return out, report


def _keypoint_targets(
    clip: Clip, source: RobotSpec, target: RobotSpec, cfg: RetargetConfig, ik: _KeypointIK
) -> tuple[float, np.ndarray, np.ndarray]:
    """The source keypoints scaled to the target's size: (scale, keypoint targets [T, 8, 3] with no foot
    below the ground, root targets [T, 3])."""
    src_kin = RobotKinematics(source)
    src_kp = clip.keypoints if clip.keypoints is not None else clip_keypoints(clip, source, src_kin)
    scale = cfg.scale if cfg.scale is not None else ik.kin.leg_length() / src_kin.leg_length()
    root_xy0 = clip.root_pos[0, :2].copy()
    targets = scale_keypoints(src_kp, root_xy0, scale, source.foot_radius, target.foot_radius)
    targets[:, :4, 2] = np.maximum(targets[:, :4, 2], target.foot_radius)  # no foot target below ground
    root_target = scale_keypoints(clip.root_pos[:, None], root_xy0, scale, source.foot_radius, target.foot_radius)[:, 0]
    return scale, targets, root_target


def _float32_extras(err: np.ndarray, targets: np.ndarray, top: np.ndarray) -> dict[str, np.ndarray]:
    """The per-frame diagnostics a retargeted clip carries (float32)."""
    return {
        "keypoint_error_m": err.astype(np.float32),
        "source_feet": targets[:, :4].astype(np.float32),
        "collision_top_m": top.astype(np.float32),
    }


def _solve_frames(
    ik: _KeypointIK,
    clip: Clip,
    targets: np.ndarray,
    root_target: np.ndarray,
    target: RobotSpec,
    cfg: RetargetConfig,
    progress: Callable[[int], None] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (1) frame by frame, each warm-started from the previous solution; returns qpos [T, nq] and
    the solver iterations [T]."""
    t_frames = clip.num_frames
    qs = np.empty((t_frames, ik.model.nq))
    iters = np.empty(t_frames, dtype=np.int64)
    a = ik.kin.jmap.root_qpos
    q = ik.kin.qpos(root_target[0], clip.root_quat[0], np.asarray(target.stand_pose))
    for t in range(t_frames):
        if t > 0:  # warm start: previous solution, moved with the source root, source orientation
            q = qs[t - 1].copy()
            q[a : a + 3] += root_target[t] - root_target[t - 1]
            q[a + 3 : a + 7] = clip.root_quat[t]
        cap = cfg.max_iterations * (10 if t == 0 else 1)
        qs[t], iters[t] = ik.solve_frame(q, targets[t], clip.root_quat[t], cap)
        if progress is not None and (t % 50 == 49 or t == t_frames - 1):
            progress(50 if t % 50 == 49 else t % 50 + 1)
    return qs, iters


def _quality(
    ik: _KeypointIK,
    kp: np.ndarray,
    targets: np.ndarray,
    err: np.ndarray,
    joint_pos: np.ndarray,
    top: np.ndarray,
    fps: float,
    cfg: RetargetConfig,
    target: RobotSpec,
) -> dict:
    """Keypoint errors, joint-limit violations, foot penetration and skating of a retargeted clip."""
    count, worst = limit_violations(joint_pos, ik.kin)
    feet_z = kp[:, :4, 2]
    return {
        "keypoint_error_mm": _stats_mm(err),
        "foot_error_mm": _stats_mm(err[:, :4]),
        "hip_error_mm": _stats_mm(err[:, 4:]),
        "joint_limit_violations": {"count": count, "max_rad": worst},
        "foot_penetration_mm": float(max(0.0, (target.foot_radius - feet_z.min()) * 1000.0)),
        "foot_skating_mm_s": 1000.0 * foot_skating(kp[:, :4], fps, target.foot_radius, cfg.contact_height_m),
        "source_foot_skating_mm_s": 1000.0
        * foot_skating(targets[:, :4], fps, target.foot_radius, cfg.contact_height_m),
    }


def _stats_mm(err_m: np.ndarray) -> dict[str, float]:
    e = np.asarray(err_m).ravel() * 1000.0
    return {"mean": float(e.mean()), "p95": float(np.percentile(e, 95)), "max": float(e.max())}


def _postprocess(
    qs: np.ndarray, ik: _KeypointIK, fps: float, cfg: RetargetConfig, target: RobotSpec
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Temporal filter (keeps limits), then lift the root where a foot is below the ground."""
    a = ik.kin.jmap.root_qpos
    sigma = cfg.smoothing_sigma_s * fps
    root_pos = gaussian_smooth(qs[:, a : a + 3], sigma)
    root_quat = canonicalize_quat(gaussian_smooth(canonicalize_quat(qs[:, a + 3 : a + 7]), sigma))
    joint_pos = gaussian_smooth(qs[:, ik.kin.jmap.qpos], sigma)
    lim = ik.kin.joint_limited
    joint_pos[:, lim] = np.clip(joint_pos[:, lim], ik.kin.joint_range[lim, 0], ik.kin.joint_range[lim, 1])
    feet_z = ik.kin.keypoints(root_pos, root_quat, joint_pos)[:, :4, 2]
    root_pos[:, 2] += np.maximum(0.0, target.foot_radius - feet_z.min(axis=1))
    return root_pos, root_quat, joint_pos


def report_fields() -> tuple[str, ...]:
    """Keys of the per-clip retargeting report (units in the names: mm, mm/s, rad, s, m/s)."""
    return (
        "source_robot", "target_robot", "source", "gait", "fps", "frames", "duration_s", "scale",
        "keypoint_error_mm", "foot_error_mm", "hip_error_mm", "joint_limit_violations",
        "foot_penetration_mm", "foot_skating_mm_s", "source_foot_skating_mm_s", "solver_frames_per_s",
        "iterations", "collision_top_m", "mean_speed_mps", "mean_lateral_speed_mps", "mean_yaw_rate_radps",
        "max_root_height_m",
    )  # fmt: skip


__all__ = ["RetargetConfig", "retarget", "scale_keypoints", "gaussian_smooth", "foot_skating"]
