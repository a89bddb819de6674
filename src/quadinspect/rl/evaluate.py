"""Evaluation of a primitive: every clip tracked from its first frame to its end (paper Sec. IV.A).

Each clip is played ``episodes_per_clip`` times from frame 0, each episode at its own foot friction
(evenly spread over the training range, offset from any grid a training run would use) and its own
small initial joint perturbation (seeded, not a training seed). Per clip (means over episodes):

* ``completion`` — fraction of the clip tracked before the episode ended (1.0 = to the last frame);
* ``success_rate`` — share of episodes that reached the clip's end without a termination;
* ``fall_rate`` — share ended by a fall (tilt beyond the task's limit) or a simulator divergence;
* ``joint_error_rad`` — mean |q* − q| over joints and tracked steps;
* ``root_pos_error_m`` / ``root_vel_error_mps`` — mean ‖p* − p‖ / ‖v* − v‖ (world frame);
* ``toe_error_m`` — mean over feet of ‖x*_e − x_e‖, toes relative to the root in the heading frame;
* ``yaw_rate_radps`` / ``ref_yaw_rate_radps`` and ``speed_mps`` / ``ref_speed_mps`` — achieved vs
  reference (heading-frame forward speed), which tell a standing robot from a spinning one;
* ``flight_fraction`` — share of tracked steps with all four feet off the ground (the jump's flight).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import load_clip
from quadinspect.tasks import quat as Q
from quadinspect.tasks.imitation import ImitationConfig, ImitationEnv, load_clips

# policy(obs) -> (PD targets [N, 12], code indices [N] or None, penultimate features [N, F] or None)
Policy = Callable[[ImitationEnv, object], tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]]


@dataclass(kw_only=True)
class EvalConfig:
    """``quadinspect eval primitive`` settings."""

    episodes_per_clip: int = 6
    """Episodes per clip, each at its own friction."""
    friction_range: tuple[float, float] = (0.42, 0.98)
    """Frictions spread evenly over this range (training samples U(0.4, 1.0))."""
    joint_noise_rad: float = 0.02
    """Std of the initial joint-angle perturbation (rad)."""
    seed: int = 12345
    """Evaluation seed (differs from any training seed)."""
    feature_samples: int = 3000
    """Penultimate-layer samples kept for the t-SNE figure."""
    tsne: bool = True
    """Draw the t-SNE figure (scikit-learn; ~10–30 s)."""
    max_seconds: float = 0.0
    """Track only the first this many seconds of each clip (0 = the whole clip): a quick check."""
    incline_share: float = 0.0
    """Share of the episodes tracked on inclined planes (the clips tilted onto them,
    :mod:`quadinspect.tasks.inclines`); 0 = level ground, whatever the primitive was trained on."""
    incline_deg_range: tuple[float, float] = (10.0, 10.0)
    """Incline of the evaluation's planes, U(lo, hi) degrees, each toward its own downhill azimuth."""
    incline_planes: int = 8
    """Number of inclined planes, drawn from ``seed``."""


@dataclass
class _Acc:
    """Per-env sums of per-step metrics over the steps that count (masked)."""

    sums: dict[str, np.ndarray] = field(default_factory=dict)

    def add(self, key: str, value: torch.Tensor, mask: torch.Tensor) -> None:
        v = torch.where(mask, value, torch.zeros_like(value)).numpy().astype(np.float64)
        self.sums.setdefault(key, np.zeros(len(v)))
        self.sums[key] += v


def vqvae_policy(net) -> Policy:
    """Policy of a VQ-VAE primitive: target = q + action_scale · decoder(z_q, s^p)."""

    def act(env: ImitationEnv, obs) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        proprio, reference = obs["proprio"], obs["reference"]
        z_e = net.encode(proprio, reference)
        z_q, idx = net.quantize(z_e)
        feats = net.penultimate(z_q, proprio)
        action = net.decoder[-1](feats)
        return env.joint_pos + env.cfg.action_scale * action, idx, feats

    return act


def teacher_policy(path: Path, ppo) -> Policy:
    """Policy of a PPO imitation teacher (``teacher.pt``): target = reference's next frame + action_scale ·
    actor mean, as it acts in training and as DAgger labels with it. The actor is built on the
    evaluation's own env at the first step (rsl-rl sizes it from the observations)."""
    from quadinspect.rl.teacher import load_teacher_actor

    actor: list[torch.nn.Module] = []

    def act(env: ImitationEnv, obs) -> tuple[torch.Tensor, None, None]:
        if not actor:
            actor.append(load_teacher_actor(path, env, ppo))
        return env.base_pose("reference") + env.cfg.action_scale * actor[0](obs), None, None

    return act


def evaluate(
    policy: Policy,
    task: ImitationConfig,
    cfg: EvalConfig,
    clip_files: tuple[str, ...] = (),
    num_codes: int = 256,
) -> tuple[dict, dict]:
    """Run the evaluation; returns (``eval.json`` document, raw arrays for the figures)."""
    if cfg.episodes_per_clip < 1:
        raise QuadinspectError(f"episodes_per_clip must be >= 1, got {cfg.episodes_per_clip}")
    base = ImitationConfig(**{**task.__dict__})
    if clip_files:
        base.clips, base.clip_files = ("none",), tuple(clip_files)
        for f in clip_files:
            load_clip(f)  # a bad file fails here, named
    clips = load_clips(base)
    e = cfg.episodes_per_clip
    n = len(clips) * e
    base.num_envs, base.start_uniform, base.seed = n, False, cfg.seed
    base.incline_share, base.incline_deg_range, base.incline_planes = (
        cfg.incline_share,
        cfg.incline_deg_range,
        cfg.incline_planes,
    )
    base.max_episode_s = max(c.duration for _, c in clips) + 1.0
    env = ImitationEnv(base, clips)
    try:
        return _run(env, policy, cfg, clips, e, num_codes)
    finally:
        env.close()


def _run(env: ImitationEnv, policy: Policy, cfg: EvalConfig, clips: list, e: int, num_codes: int) -> tuple[dict, dict]:
    """Track every clip once per env from frame 0 until each env's first episode ends."""
    n = env.num_envs
    _start_episodes(env, cfg, len(clips), e)
    length = env.ref.length[env.forced_clip]
    if cfg.max_seconds > 0:
        length = torch.clamp(length, max=int(round(cfg.max_seconds / env.dt)) + 1)
    track = _Tracking(env)
    obs = env.get_observations()
    gaits = np.array([env.ref.gaits[c] for c in env.forced_clip.tolist()])
    t0 = time.time()
    torch.set_num_threads(1)
    with torch.inference_mode():
        for _ in range(int(length.max())):
            targets, idx, feat = policy(env, obs)
            if idx is not None:
                track.codes.append(idx[track.active])
            if feat is not None and len(track.feats) * n < cfg.feature_samples * 4:
                track.feats.append(feat[track.active])
                track.feat_gait.append(gaits[track.active.numpy()])
            obs, _, done, ex = env.step_targets(targets)
            track.step(env, done, ex)
            if not track.active.any():
                break
    # envs still tracking at a truncated clip's end count as completed
    track.ended_ok |= track.active
    tracked = torch.where(track.active, env.frame.float(), track.tracked)
    wall = time.time() - t0
    completion = (tracked / (length - 1).float()).clamp(max=1.0)
    completion = torch.where(track.ended_ok, torch.ones_like(completion), completion)
    clips_doc = _clips_doc(env, track, completion, clips, e)
    all_codes = torch.cat(track.codes) if track.codes else torch.zeros(0, dtype=torch.long)
    counts = torch.bincount(all_codes, minlength=num_codes) if len(all_codes) else torch.zeros(num_codes)
    doc = {
        "clips": clips_doc,
        "codes_in_use": int((counts > 0).sum()),
        "episodes": int(n),
        "episodes_per_clip": e,
        "summary": _summary(clips_doc),
        "wall_s": wall,
    }
    return doc, _raw(env, track, counts)


def _start_episodes(env: ImitationEnv, cfg: EvalConfig, num_clips: int, e: int) -> None:
    """Every env at frame 0 of its clip (``e`` envs per clip) at its own friction, with the same seeded
    joint noise on the robot (through a reset) for every policy."""
    n = env.num_envs
    gen = torch.Generator().manual_seed(cfg.seed)
    env.forced_clip = torch.arange(num_clips).repeat_interleave(e)
    lo, hi = cfg.friction_range
    env.forced_friction = torch.linspace(lo, hi, e).repeat(num_clips) if e > 1 else torch.full((n,), (lo + hi) / 2)
    env._reset_envs(torch.arange(n))
    if cfg.joint_noise_rad > 0:
        qpos = env.sim.qpos.copy()
        qpos[:, env.sim.jmap.qpos] += (torch.randn(n, 12, generator=gen) * cfg.joint_noise_rad).double().numpy()
        env.sim.reset(None, qpos=qpos, qvel=env.sim.qvel.copy(), foot_friction=env.forced_friction.double().numpy())
        env._read_state()
        env.targets = env.joint_pos.clone()
        env.history.fill(torch.arange(n), env._proprio_frame())
        env._obs = env._observe()


class _Tracking:
    """Per-env tracking metrics of the evaluation, summed over the steps of each env's first episode."""

    def __init__(self, env: ImitationEnv) -> None:
        n = env.num_envs
        self.active = torch.ones(n, dtype=torch.bool)
        self.steps = np.zeros(n)
        self.acc = _Acc()
        self.fell = torch.zeros(n, dtype=torch.bool)
        self.ended_ok = torch.zeros(n, dtype=torch.bool)
        self.tracked = torch.zeros(n)
        self.codes: list[torch.Tensor] = []
        self.feats: list[torch.Tensor] = []
        self.feat_gait: list[np.ndarray] = []
        self.feet_log: list[np.ndarray] = []
        self.contact_log: list[np.ndarray] = []
        self.yaw_prev = Q.yaw_of(env.root_quat)
        self.ref_yaw_prev = Q.yaw_of(env.ref.root_quat[env._row(env.frame)])

    def step(self, env: ImitationEnv, done: torch.Tensor, ex: dict) -> None:
        """Add this step's errors (envs still in their first episode), then note the episodes that end."""
        r, acc = env.ref, self.acc
        row = r.start[env.clip] + torch.minimum(env.frame, r.length[env.clip] - 1)
        m = self.active & ~done  # an env that just ended is already back at its reset state
        hq = Q.heading_quat(env.root_quat)
        feet_rel = Q.quat_rotate_inv(hq[:, None].expand(-1, 4, -1), env.foot_pos - env.root_pos[:, None])
        acc.add("joint", (r.joint_pos[row] - env.joint_pos).abs().mean(-1), m)
        acc.add("root_pos", (r.root_pos[row] - env.root_pos).norm(dim=-1), m)
        acc.add("root_vel", (r.root_lin_vel[row] - env.lin_vel_world).norm(dim=-1), m)
        acc.add("toe", (r.foot_rel_heading[row] - feet_rel).norm(dim=-1).mean(-1), m)
        yaw = Q.yaw_of(env.root_quat)
        ref_yaw = Q.yaw_of(r.root_quat[row])
        acc.add("yaw_rate", _wrap(yaw - self.yaw_prev) / env.dt, m)
        acc.add("ref_yaw_rate", _wrap(ref_yaw - self.ref_yaw_prev) / env.dt, m)
        self.yaw_prev, self.ref_yaw_prev = yaw, ref_yaw
        fwd = torch.stack((torch.cos(yaw), torch.sin(yaw)), -1)
        ref_fwd = torch.stack((torch.cos(ref_yaw), torch.sin(ref_yaw)), -1)
        acc.add("speed", (env.lin_vel_world[:, :2] * fwd).sum(-1), m)
        acc.add("ref_speed", (r.root_lin_vel[row][:, :2] * ref_fwd).sum(-1), m)
        contact = torch.from_numpy(env.sim.foot_contact.copy()).float()
        acc.add("flight", (contact.sum(-1) == 0).float(), m)
        self.feet_log.append(torch.where(self.active[:, None, None], env.foot_pos, torch.nan).numpy())
        self.contact_log.append(torch.where(self.active[:, None], contact, torch.nan).numpy())
        self.steps += m.numpy()
        # episode ends: record the first one per env, then stop counting it
        first_end = self.active & done
        if first_end.any():  # frames tracked = the clip frame reached when the episode ended
            at_done = torch.zeros(env.num_envs)
            at_done[done.nonzero().flatten()] = ex["done_frame"].float()
            self.tracked = torch.where(first_end, at_done, self.tracked)
        self.fell |= first_end & (ex["fell"] | ex["diverged"])
        self.ended_ok |= first_end & ex["time_outs"]
        self.active &= ~done


def _clips_doc(env: ImitationEnv, track: _Tracking, completion: torch.Tensor, clips: list, e: int) -> dict:
    """Per clip: the means over its ``e`` episodes (``eval.json`` ``clips``)."""
    denom = np.maximum(track.steps, 1.0)
    per_env = {k: v / denom for k, v in track.acc.sums.items()}
    clips_doc = {}
    for c, (name, clip) in enumerate(clips):
        sl = slice(c * e, (c + 1) * e)
        clips_doc[name] = {
            "gait": clip.gait,
            "completion": float(completion[sl].mean()),
            "success_rate": float(track.ended_ok[sl].float().mean()),
            "fall_rate": float(track.fell[sl].float().mean()),
            "joint_error_rad": float(per_env["joint"][sl].mean()),
            "root_pos_error_m": float(per_env["root_pos"][sl].mean()),
            "root_vel_error_mps": float(per_env["root_vel"][sl].mean()),
            "toe_error_m": float(per_env["toe"][sl].mean()),
            "yaw_rate_radps": float(per_env["yaw_rate"][sl].mean()),
            "ref_yaw_rate_radps": float(per_env["ref_yaw_rate"][sl].mean()),
            "speed_mps": float(per_env["speed"][sl].mean()),
            "ref_speed_mps": float(per_env["ref_speed"][sl].mean()),
            "flight_fraction": float(per_env["flight"][sl].mean()),
            "frictions": [round(float(x), 3) for x in env.forced_friction[sl]],
        }
    return clips_doc


def _raw(env: ImitationEnv, track: _Tracking, counts: torch.Tensor) -> dict:
    """The arrays the figures are drawn from (``eval_raw.npz``)."""
    return {
        "code_counts": counts.numpy(),
        "features": torch.cat(track.feats).numpy() if track.feats else np.zeros((0, 1)),
        "feature_gaits": np.concatenate(track.feat_gait) if track.feat_gait else np.zeros(0, dtype=str),
        "feet": np.stack(track.feet_log, 1),  # [N, T, 4, 3]
        "contact": np.stack(track.contact_log, 1),  # [N, T, 4]
        "clip_of_env": env.forced_clip.numpy(),
        "ref_feet": _reference_feet(env),
        "foot_radius": env.sim.robot.foot_radius,
        "dt": env.dt,
    }


def _reference_feet(env: ImitationEnv) -> np.ndarray:
    """[C, T_max, 4, 3] reference feet (world) of every clip at the policy rate, NaN-padded."""
    r = env.ref
    t_max = int(r.length.max())
    out = np.full((r.num_clips, t_max, 4, 3), np.nan)
    for c in range(r.num_clips):
        s, k = int(r.start[c]), int(r.length[c])
        out[c, :k] = r.foot_pos[s : s + k].numpy()
    return out


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(a), torch.cos(a))


def _summary(clips: dict) -> dict:
    """Worst case over clips of each target quantity (the issue's targets read from this)."""
    v = list(clips.values())
    core = [c for c in v if c["gait"] in ("walk", "run", "backward", "spin")]
    return {
        "min_success_rate": min(c["success_rate"] for c in v),
        "max_fall_rate": max(c["fall_rate"] for c in v),
        "mean_completion": float(np.mean([c["completion"] for c in v])),
        "max_joint_error_rad_walk_run_backward_spin": max((c["joint_error_rad"] for c in core), default=None),
        "mean_joint_error_rad": float(np.mean([c["joint_error_rad"] for c in v])),
    }


def write_json(path: Path, doc: dict) -> Path:
    """Atomic JSON write (NaN rejected, naming the field): :func:`quadinspect.fileio.write_json`."""
    from quadinspect.fileio import write_json as _write_json

    return _write_json(path, doc)
