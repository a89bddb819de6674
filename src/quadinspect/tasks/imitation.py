"""Primitive level: Go2 imitates reference clips (paper Sec. II.A.2, Table I).

Batched over :class:`~quadinspect.sim.batch.BatchedSim` on a plane, foot friction U(0.4, 1.0) per
episode; optionally a share of the envs on inclined planes, each tracking the clips tilted onto its
plane (``incline_share``, :mod:`~quadinspect.tasks.inclines`). Every episode starts at a random frame
of a clip (reference state initialisation); clips are drawn in proportion to how badly each is
tracked (:class:`ClipSampler`), so hard clips are not starved.

Observation groups (TensorDict, float32; layout in :func:`observation_layout`, saved in checkpoints):

* ``proprio`` — s_t^p, the last ``history`` policy steps, newest first, each
  ``[root height, projected gravity (3), joint pos (12), root lin vel body (3), root ang vel body (3),
  joint vel (12), last joint targets − stand pose (12)]`` = 46 values. The "action" slot is the applied
  PD target (relative to the stand pose), which means the same thing whatever the action
  parameterisation, so a teacher and a student see the same observation.
* ``reference`` — s^f, for each offset in ``ref_offsets_s``: reference root position relative to the
  robot (3), reference orientation (rot6d, 6), reference joint positions (12), reference root linear
  velocity (3) — all in the robot's current heading frame — and reference angular velocity in the
  reference body frame (3) = 27 values. No world position is needed at deployment.
* ``privileged`` — for the critic only: foot friction, clip phase, root error (m), orientation error.

Action ``a`` (12, canonical joint order) becomes PD targets ``base + action_scale · a`` where
``base`` is the current joint position (``"current"``, the paper's residual), the reference pose of the
next frame (``"reference"``, a training-time teacher) or the stand pose (``"stand"``).

The pieces live in their own modules and are importable from here too: the clip table
(:mod:`~quadinspect.tasks.reference_table`), the clip sampler (:mod:`~quadinspect.tasks.clip_sampler`)
and the Table I terms (:mod:`~quadinspect.tasks.imitation_rewards`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from tensordict import TensorDict

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig, primitive_sim_config
from quadinspect.sim.world import World
from quadinspect.tasks import quat as Q
from quadinspect.tasks.clip_sampler import ClipSampler
from quadinspect.tasks.imitation_rewards import (
    RewardWeights,
    reward_end_effector,
    reward_joint_pos,
    reward_joint_vel,
    reward_root_pose,
    reward_root_vel,
)
from quadinspect.tasks.inclines import (
    incline_reference_table,
    incline_rotations,
    inclined_plane,
    spread_inclined,
)
from quadinspect.tasks.proprio import ProprioHistory, proprio_frame, proprio_layout, read_robot_state
from quadinspect.tasks.reference_table import ReferenceTable, build_reference_table, load_clips

ActionBase = Literal["current", "reference", "stand"]
REFERENCE_FRAME: tuple[tuple[str, int], ...] = (
    ("ref_root_pos_heading", 3),
    ("ref_root_rot6d_heading", 6),
    ("ref_joint_pos", 12),
    ("ref_root_lin_vel_heading", 3),
    ("ref_root_ang_vel_body", 3),
)
PRIVILEGED: tuple[tuple[str, int], ...] = (
    ("foot_friction", 1),
    ("clip_phase", 1),
    ("root_pos_error", 1),
    ("orientation_error", 1),
)
REFERENCE_FRAME_DIM = sum(n for _, n in REFERENCE_FRAME)


@dataclass(kw_only=True)
class ImitationConfig:
    """The imitation task; defaults = the paper where it speaks, measured choices where it is silent."""

    num_envs: int = 256
    """Parallel environments."""
    library: str = ""
    """Directory of the reference library (manifest.json + clips); empty = the shipped Go2 library."""
    clips: tuple[str, ...] = ()
    """Clip names from the library to train on; empty = all of them."""
    clip_files: tuple[str, ...] = ()
    """Extra clip files (.npz) used in addition to (or, with ``clips=("none",)``, instead of) the library."""
    ref_offsets_s: tuple[float, ...] = (0.01, 0.03)
    """Times ahead (s) of the reference frames in the observation (k = 2 frames: 10 and 30 ms)."""
    history: int = 3
    """Policy steps of proprioception in s_t^p (the paper's t−2 … t)."""
    action_scale: float = 0.25
    """PD target = base + action_scale · action (rad)."""
    action_base: ActionBase = "current"
    """What the scaled action is added to: current joint pos (paper), reference pose (teacher), stand."""
    rewards: RewardWeights = field(default_factory=RewardWeights)
    max_tilt_rad: float = math.radians(60.0)
    """Episode ends (fall) when the trunk tilts further than this from upright."""
    max_root_error_m: float = 0.5
    """Episode ends when the root is further than this from the reference root."""
    max_orientation_error_rad: float = 1.0
    """Episode ends when the root orientation differs from the reference by more than this (catches a
    policy that stands still through a spin)."""
    max_episode_s: float = 20.0
    """Longest training episode (s); clips normally end it first (time-out, bootstrapped)."""
    sampler_floor: float = 0.1
    """Clip sampling weight = floor + (1 − tracking score); the floor keeps mastered clips in the mix."""
    sampler_ema: float = 0.02
    """EMA rate of each clip's tracking score, per finished episode."""
    start_uniform: bool = True
    """Episodes start at a uniformly random frame (RSI); False = always at frame 0 (evaluation)."""
    incline_share: float = 0.0
    """Share of the envs on inclined planes, tracking the clips tilted onto them
    (:mod:`quadinspect.tasks.inclines`); 0 = level ground only, as the paper."""
    incline_deg_range: tuple[float, float] = (2.0, 15.0)
    """Incline of each plane, U(lo, hi) degrees, toward a downhill azimuth U(0, 2π) (the rough scenario
    draws its incline from U(0°, 15°))."""
    incline_planes: int = 16
    """Number of inclined planes (each a compiled world with its own tilted copy of the clips); the
    inclined envs are spread over them round-robin, and the planes are drawn from ``seed``."""
    seed: int = 0
    sim: SimConfig = field(default_factory=primitive_sim_config)


def observation_layout(cfg: ImitationConfig) -> dict[str, list[list]]:
    """Names and slices of every observation group: ``{group: [[name, start, stop], …]}``."""
    out: dict[str, list[list]] = {"proprio": proprio_layout(cfg.history)}
    for group, frames, frame in (
        ("reference", [f"+{o * 1000:.0f}ms" for o in cfg.ref_offsets_s], REFERENCE_FRAME),
        ("privileged", [""], PRIVILEGED),
    ):
        rows, i = [], 0
        for tag in frames:
            for name, n in frame:
                rows.append([f"{name}[{tag}]" if tag else name, i, i + n])
                i += n
        out[group] = rows
    return out


class ImitationEnv:
    """The batched imitation task with rsl-rl's VecEnv interface (``get_observations``, ``step``)."""

    def __init__(self, cfg: ImitationConfig, clips: list[tuple[str, Clip]] | None = None):
        self.cfg = cfg
        if cfg.history < 1:
            raise QuadinspectError(f"history must be >= 1, got {cfg.history}")
        if not cfg.ref_offsets_s or any(o <= 0 for o in cfg.ref_offsets_s):
            raise QuadinspectError(f"ref_offsets_s must be positive times, got {cfg.ref_offsets_s}")
        sim_cfg = SimConfig(**{**cfg.sim.__dict__, "num_envs": cfg.num_envs, "seed": cfg.seed})
        clips = clips if clips is not None else load_clips(cfg)
        self.copy_of_env = spread_inclined(cfg.num_envs, cfg.incline_share, cfg.incline_planes)
        """[N] which copy of the clips each env tracks: 0 level, k ≥ 1 tilted onto inclined plane k."""
        rotations = torch.zeros(0, 4)
        worlds: World | list[World] = World()
        if bool((self.copy_of_env > 0).any()):
            rotations = incline_rotations(
                cfg.incline_planes, cfg.incline_deg_range, torch.Generator().manual_seed(cfg.seed + 7919)
            )
            # a plane covers every clip's reach plus the 0.5 m root-error margin and a body length
            reach = max(float(np.abs(np.asarray(c.root_pos)[:, :2]).max()) for _, c in clips) + 2.0
            planes = [World()] + [inclined_plane(r, reach) for r in rotations]
            worlds = [planes[k] for k in self.copy_of_env.tolist()]
        self.incline_rotations = rotations
        """[planes, 4] the rotation of each inclined plane (copy k is tilted by row k − 1)."""
        self.sim = BatchedSim(worlds, sim_cfg, robot=go2_robot())
        self.dt = sim_cfg.physics.timestep_s * sim_cfg.substeps
        self.offsets = torch.tensor([max(1, round(o / self.dt)) for o in cfg.ref_offsets_s], dtype=torch.long)
        level = build_reference_table(clips, self.dt, int(self.offsets.max()) + 1, self.sim)
        self.rows_per_copy = len(level.root_pos)
        self.ref: ReferenceTable = (
            incline_reference_table(level, rotations, self.sim.jmap.root_qpos, self.sim.jmap.root_qvel)
            if len(rotations)
            else level
        )
        self.row_offset = self.copy_of_env * self.rows_per_copy
        """[N] first row of each env's copy of the clips in ``ref``."""
        self.num_envs = n = cfg.num_envs
        self.num_actions = 12
        self.device = "cpu"
        self.max_episode_length = int(round(cfg.max_episode_s / self.dt))
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.sampler = ClipSampler(self.ref.num_clips, cfg.sampler_floor, cfg.sampler_ema, self.gen)
        self.stand = torch.tensor(self.sim.robot.stand_pose, dtype=torch.float32)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.clip = torch.zeros(n, dtype=torch.long)
        self.frame = torch.zeros(n, dtype=torch.long)  # frame index inside the clip (policy rate)
        self.available = torch.ones(n)  # steps this episode could last (for the sampler score)
        self.ep_reward = torch.zeros(n)
        self.targets = torch.zeros(n, 12)
        self.history = ProprioHistory(n, cfg.history)
        self.forced_clip: torch.Tensor | None = None
        """Evaluation: clip of each env (overrides the sampler) when set."""
        self.forced_friction: torch.Tensor | None = None
        """Evaluation: foot friction of each env (overrides the sampled one) when set."""
        self.layout = observation_layout(cfg)
        self.physics_s = 0.0
        """Seconds spent inside the simulator (steps and resets) since construction (for bench train)."""
        self._read_state()
        self._reset_envs(torch.arange(n))
        self._obs = self._observe()

    # --- state ------------------------------------------------------------------------------------------
    def _read_state(self) -> None:
        for k, v in read_robot_state(self.sim).items():
            setattr(self, k, v)
        self.foot_pos = torch.from_numpy(self.sim.foot_pos).float()
        self.ground_z = torch.from_numpy(self.sim.ground_z).float()

    def _proprio_frame(self) -> torch.Tensor:
        return proprio_frame(
            self.root_pos[:, 2] - self.ground_z,
            self.root_quat,
            self.joint_pos,
            self.lin_vel_world,
            self.ang_vel_body,
            self.joint_vel,
            self.targets,
            self.stand,
        )

    def _reference_obs(self) -> torch.Tensor:
        r = self.ref
        hq = Q.heading_quat(self.root_quat)
        parts = []
        for off in self.offsets.tolist():
            row = self._row(self.frame + off)
            rq = r.root_quat[row]
            parts += [
                Q.quat_rotate_inv(hq, r.root_pos[row] - self.root_pos),
                Q.rot6d(Q.quat_mul(Q.quat_conj(hq), rq)),
                r.joint_pos[row],
                Q.quat_rotate_inv(hq, r.root_lin_vel[row]),
                r.root_ang_vel_body[row],
            ]
        return torch.cat(parts, dim=-1)

    def _row(self, frame: torch.Tensor) -> torch.Tensor:
        return (
            self.row_offset
            + self.ref.start[self.clip]
            + torch.minimum(frame, self.ref.length[self.clip] - 1 + self.offsets.max())
        )

    def _privileged(self) -> torch.Tensor:
        row = self._row(self.frame)
        err = (self.ref.root_pos[row] - self.root_pos).norm(dim=-1)
        ori = Q.quat_angle(Q.quat_mul(self.ref.root_quat[row], Q.quat_conj(self.root_quat)))
        phase = self.frame.float() / self.ref.length[self.clip].float()
        fr = torch.from_numpy(self.sim.foot_friction).float()
        return torch.stack((fr, phase, err, ori), dim=-1)

    def _observe(self) -> TensorDict:
        return TensorDict(
            {
                "proprio": self.history.flat(),
                "reference": self._reference_obs(),
                "privileged": self._privileged(),
            },
            batch_size=[self.num_envs],
        )

    @property
    def hist(self) -> torch.Tensor:
        """[N, history, 46] proprioceptive history, newest first."""
        return self.history.buf

    def get_observations(self) -> TensorDict:
        return self._obs

    # --- episodes ---------------------------------------------------------------------------------------
    def _reset_envs(self, ids: torch.Tensor) -> None:
        if len(ids) == 0:
            return
        n = len(ids)
        clip = self.forced_clip[ids] if self.forced_clip is not None else self.sampler.sample(n)
        length = self.ref.length[clip]
        if self.cfg.start_uniform:
            # any frame that leaves at least 2 steps to track
            frame = (torch.rand(n, generator=self.gen) * (length - 2).float()).long()
        else:
            frame = torch.zeros(n, dtype=torch.long)
        self.clip[ids], self.frame[ids] = clip, frame
        self.available[ids] = torch.minimum(length - 1 - frame, torch.tensor(self.max_episode_length)).float()
        rows = (self.row_offset[ids] + self.ref.start[clip] + frame).numpy()
        qpos = self.ref.qpos0[rows].copy()
        friction = None if self.forced_friction is None else self.forced_friction[ids].double().numpy()
        t0 = time.perf_counter()
        self.sim.reset(ids.numpy(), qpos=qpos, qvel=self.ref.qvel0[rows], foot_friction=friction)
        self.physics_s += time.perf_counter() - t0
        self._read_state()
        self.targets[ids] = self.joint_pos[ids]
        self.episode_length_buf[ids] = 0
        self.ep_reward[ids] = 0.0
        self.history.fill(ids, self._proprio_frame()[ids])

    def action_base(self) -> torch.Tensor:
        """[N, 12] what the scaled action is added to under ``cfg.action_base``."""
        return self.base_pose(self.cfg.action_base)

    def base_pose(self, base: ActionBase) -> torch.Tensor:
        """[N, 12] the joint angles an action of parameterisation ``base`` is a residual on, now:
        the current pose, the reference's next frame, or the stand."""
        if base == "current":
            return self.joint_pos
        if base == "reference":
            return self.ref.joint_pos[self._row(self.frame + 1)]
        return self.stand.expand(self.num_envs, -1)

    def targets_to_actions(self, targets: torch.Tensor, base: ActionBase) -> torch.Tensor:
        """Express PD targets as actions of parameterisation ``base`` in the current state (DAgger labels)."""
        return (targets - self.base_pose(base)) / self.cfg.action_scale

    def step_targets(self, targets: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Advance one policy step with PD ``targets`` directly (rad); see :meth:`step`."""
        self.targets = targets.detach().float().clone()
        t0 = time.perf_counter()
        self.sim.step(self.targets.double().numpy())
        self.physics_s += time.perf_counter() - t0
        diverged = torch.from_numpy(self.sim.take_diverged())
        self._read_state()
        self.frame += 1
        self.episode_length_buf += 1
        row = self._row(self.frame)
        terms = self._reward_terms(row)
        w = self.cfg.rewards
        reward = sum(getattr(w, k) * v for k, v in terms.items())
        terminated, time_out, fell, root_err = self._terminations(row, diverged)
        reward = torch.where(terminated, torch.zeros_like(reward), reward)
        self.ep_reward += reward
        done = terminated | time_out
        # history: newest first
        self.history.push(self._proprio_frame())
        extras: dict = {
            "time_outs": time_out,
            "terminated": terminated,
            "fell": fell,
            "diverged": diverged,
            "terms": terms,
            "root_err": root_err,
        }
        self._end_episodes(done, terminated, extras)
        self._obs = self._observe()
        return self._obs, reward, done, extras

    def _reward_terms(self, row: torch.Tensor) -> dict[str, torch.Tensor]:
        """The five Table I terms at reference rows ``row`` (unweighted)."""
        r = self.ref
        hq = Q.heading_quat(self.root_quat)
        feet_rel = Q.quat_rotate_inv(hq[:, None, :].expand(-1, 4, -1), self.foot_pos - self.root_pos[:, None, :])
        return {
            "root_pose": reward_root_pose(r.root_pos[row], self.root_pos, r.root_quat[row], self.root_quat),
            "root_vel": reward_root_vel(
                r.root_lin_vel[row],
                self.lin_vel_world,
                r.root_ang_vel_world[row],
                Q.quat_rotate(self.root_quat, self.ang_vel_body),
            ),
            "end_effector": reward_end_effector(r.foot_rel_heading[row], feet_rel),
            "joint_pos": reward_joint_pos(r.joint_pos[row], self.joint_pos),
            "joint_vel": reward_joint_vel(r.joint_vel[row], self.joint_vel),
        }

    def _terminations(
        self, row: torch.Tensor, diverged: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Why each episode ends this step: ``terminated`` (fell, lost the reference, diverged) or a time
        out (clip or episode over; bootstrapped). Returns (terminated, time_out, fell, root error)."""
        r = self.ref
        root_err = (r.root_pos[row] - self.root_pos).norm(dim=-1)
        ori_err = Q.quat_angle(Q.quat_mul(r.root_quat[row], Q.quat_conj(self.root_quat)))
        fell = Q.tilt_angle(self.root_quat) > self.cfg.max_tilt_rad
        lost = (root_err > self.cfg.max_root_error_m) | (ori_err > self.cfg.max_orientation_error_rad)
        terminated = fell | lost | diverged
        time_out = (self.frame >= r.length[self.clip] - 1) | (self.episode_length_buf >= self.max_episode_length)
        time_out &= ~terminated
        return terminated, time_out, fell, root_err

    def _end_episodes(self, done: torch.Tensor, terminated: torch.Tensor, extras: dict) -> None:
        """Score the finished episodes into the sampler, note them in ``extras`` and reset their envs."""
        ids = done.nonzero().flatten()
        if len(ids):
            score = self.ep_reward[ids] / self.available[ids].clamp(min=1.0)
            self.sampler.update(self.clip[ids], score)
            extras["done_clip"] = self.clip[ids].clone()
            extras["done_frame"] = self.frame[ids].clone()
            extras["done_terminated"] = terminated[ids].clone()
            extras["done_score"] = score
            self._reset_envs(ids)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply actions (``[N, 12]``, the configured parameterisation); returns obs, reward, done, extras
        (``time_outs`` = truncations to bootstrap)."""
        return self.step_targets(self.action_base() + self.cfg.action_scale * actions)

    # --- exact resume -------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything the task needs to continue bit-identically after :meth:`load_state_dict`."""
        return {
            "qpos": self.sim.qpos.copy(),
            "qvel": self.sim.qvel.copy(),
            "foot_friction": self.sim.foot_friction.copy(),
            "sim_rng": self.sim.rng.bit_generator.state,
            "gen": self.gen.get_state(),
            "sampler": self.sampler.state_dict(),
            "hist": self.history.buf.clone(),
            **{
                k: getattr(self, k).clone()
                for k in ("clip", "frame", "available", "ep_reward", "targets", "episode_length_buf")
            },
        }

    def load_state_dict(self, d: dict) -> None:
        """Put every env back into a saved state (a fresh MjData state; see ``sim.reset``)."""
        self.sim.reset(None, qpos=d["qpos"], qvel=d["qvel"], foot_friction=d["foot_friction"])
        self.sim.rng.bit_generator.state = d["sim_rng"]
        self.gen.set_state(d["gen"])
        self.sampler.load_state_dict(d["sampler"])
        for k in ("clip", "frame", "available", "ep_reward", "targets", "episode_length_buf"):
            setattr(self, k, d[k].clone())
        self.history.buf = d["hist"].clone()
        self._read_state()
        self._obs = self._observe()

    def close(self) -> None:
        self.sim.close()
