"""Training the primitive level: a staged recipe that learns fast on 2 CPU cores.

1. **Teacher** — an MLP tracking policy trained by PPO (rsl-rl-lib's ``PPO``, ``MLPModel`` and
   ``RolloutStorage``) whose action is a residual on the *reference* pose and whose critic sees
   privileged state (friction, phase, tracking errors). Residual-on-reference makes standing easy from
   the first iteration, so it learns the 15 clips in minutes (``../shared/facts.md``).
2. **Student** — the paper's VQ-VAE (:mod:`quadinspect.policies.vqvae`), reference-free in its action
   (PD target = current joint position + 0.25·a), distilled from the teacher by DAgger on its own
   rollouts: the teacher's PD targets are converted into the student's parameterisation and regressed,
   with the commitment loss and an EMA codebook. The teacher acts in the first episodes (β: 1 → 0).

Why the loop is ours and not ``OnPolicyRunner``: the runner has no hook to switch torch threads
between rollout (1 thread, the simulator workers own the other core) and update (2 threads), no
atomic/periodic checkpoint with environment and RNG state for an exact resume, and no DAgger stage.
PPO itself, its storage, GAE, clipping and normalisation are rsl-rl's.

Exact resume: at every checkpoint the environments are snapshotted and restored through the same path
(``ImitationEnv.load_state_dict``) whether or not the run continues in the same process, so a resumed
run equals an uninterrupted one of the same seed.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch
import torch.nn.functional as F

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import ensure_dir, write_json
from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy, code_usage
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.runlog import (
    ROLLOUT_THREADS,
    UPDATE_THREADS,
    StopFlag,
    checkpoint_due,
    config_to_dict,
    fresh_stage,
    log_iteration,
    progress_bar,
    save_periodic,
    tensorboard_writer,
    write_config,
)
from quadinspect.tasks.imitation import ImitationConfig, ImitationEnv, load_clips


@dataclass(kw_only=True)
class PPOConfig:
    """rsl-rl PPO settings of the teacher."""

    num_steps_per_env: int = 24
    learning_rate: float = 3e-4
    """Fixed rate: rsl-rl's adaptive schedule drove it to its 1e-5 floor within ~6 iterations here."""
    schedule: Literal["fixed", "adaptive"] = "fixed"
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.0
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    desired_kl: float = 0.01
    actor_hidden: tuple[int, ...] = (256, 256, 256)
    critic_hidden: tuple[int, ...] = (256, 256, 256)
    init_std: float = 0.5
    """Initial action noise (in units of the action; × action_scale = rad)."""


@dataclass(kw_only=True)
class DAggerConfig:
    """Distillation of the teacher into the VQ-VAE student."""

    num_steps_per_env: int = 24
    buffer_size: int = 400_000
    """Samples kept (a ring; oldest overwritten)."""
    batch_size: int = 2048
    updates_per_iteration: int = 16
    learning_rate: float = 1e-3
    beta_iterations: int = 150
    """Iterations over which β (the share of envs driven by the teacher) falls from 1 to 0."""


@dataclass(kw_only=True)
class PrimitiveTrainConfig:
    """``quadinspect train primitive``: every field overridable from the command line."""

    out: str = "runs/primitive/default"
    """Run directory (config.yaml, teacher/ and student/ checkpoints, TensorBoard events)."""
    teacher_iterations: int = 900
    """PPO iterations of the teacher (256 envs × 24 steps ≈ 6k samples each)."""
    student_iterations: int = 400
    """DAgger iterations of the VQ-VAE student."""
    save_every: int = 50
    """Checkpoint period (iterations); a SIGINT/SIGTERM stops at the next checkpoint."""
    keep: int = 2
    """Checkpoints kept per stage."""
    teacher_init: str = ""
    """Warm start: a teacher checkpoint (``model_<iter>.pt`` or ``teacher.pt``) whose actor, critic and
    normaliser initialise a fresh teacher run — e.g. to grow the clip set without starting over.
    Only the network weights are taken (no optimiser, environment or RNG state)."""
    seed: int = 0
    task: ImitationConfig = field(default_factory=ImitationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dagger: DAggerConfig = field(default_factory=DAggerConfig)
    vqvae: VQVAEConfig = field(default_factory=VQVAEConfig)


# --- the teacher ---------------------------------------------------------------------------------------
def make_teacher(env: ImitationEnv, ppo: PPOConfig) -> Any:
    """rsl-rl PPO with MLP actor (proprio + reference) and critic (+ privileged)."""
    from rsl_rl.algorithms import PPO

    cfg = {
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "clip_param": ppo.clip_param,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
            "value_loss_coef": ppo.value_loss_coef,
            "entropy_coef": ppo.entropy_coef,
            "learning_rate": ppo.learning_rate,
            "max_grad_norm": ppo.max_grad_norm,
            "schedule": ppo.schedule,
            "desired_kl": ppo.desired_kl,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.actor_hidden),
            "activation": "elu",
            "obs_normalization": True,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": ppo.init_std},
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.critic_hidden),
            "activation": "elu",
            "obs_normalization": True,
        },
        "obs_groups": {"actor": ["proprio", "reference"], "critic": ["proprio", "reference", "privileged"]},
        "num_steps_per_env": ppo.num_steps_per_env,
        "multi_gpu": None,
    }
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the model architecture
        return PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu")


class EpisodeStats:
    """Per-iteration episode statistics from the env's ``extras``."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.done = 0
        self.terminated = 0
        self.score = 0.0
        self.reward = 0.0
        self.steps = 0

    def add(self, reward: torch.Tensor, extras: dict) -> None:
        self.reward += float(reward.sum())
        self.steps += reward.numel()
        if "done_clip" in extras:
            self.done += len(extras["done_clip"])
            self.terminated += int(extras["done_terminated"].sum())
            self.score += float(extras["done_score"].sum())

    def summary(self) -> dict[str, float]:
        return {
            "reward_per_step": self.reward / max(self.steps, 1),
            "episode_score": self.score / max(self.done, 1),
            "early_termination_rate": self.terminated / max(self.done, 1),
        }


def train_teacher(cfg: PrimitiveTrainConfig, resume: bool, stop: StopFlag) -> Path:
    """PPO of the reference-residual teacher; returns its final checkpoint path."""
    out = Path(cfg.out) / "teacher"
    final = out / "teacher.pt"
    if resume and _finished(final, cfg.teacher_iterations):
        return final
    task = dataclasses.replace(cfg.task, action_base="reference", seed=cfg.seed)
    torch.manual_seed(cfg.seed)
    env = ImitationEnv(task)
    try:
        alg = make_teacher(env, cfg.ppo)
        start = 0
        ckpt = newest_checkpoint(out / "checkpoints") if resume else None
        t_offset, steps_offset = 0.0, 0
        if ckpt is None:
            fresh_stage(out)
        if ckpt is None and cfg.teacher_init:
            init = load_checkpoint(cfg.teacher_init, ("actor_state_dict",))
            alg.get_policy().load_state_dict(init["actor_state_dict"])
            if "critic_state_dict" in init:
                alg.critic.load_state_dict(init["critic_state_dict"])
        if ckpt is not None:
            d = load_checkpoint(ckpt, ("actor_state_dict", "env_state", "iter"))
            alg.load(d, None, strict=True)
            env.load_state_dict(d["env_state"])
            torch.set_rng_state(d["rng"])
            start, t_offset, steps_offset = d["iter"], d["wall_s"], d["env_steps"]
        writer = tensorboard_writer(out / "tb")
        obs = env.get_observations()
        stats = EpisodeStats()
        n_steps = cfg.ppo.num_steps_per_env
        t0 = time.time() - t_offset
        bar = progress_bar(cfg.teacher_iterations, start, "teacher")
        timing = {"collect": 0.0, "update": 0.0}
        it = start
        while it < cfg.teacher_iterations:
            torch.set_num_threads(ROLLOUT_THREADS)
            tc = time.time()
            with torch.inference_mode():
                for _ in range(n_steps):
                    actions = alg.act(obs)
                    obs, rew, done, extras = env.step(actions)
                    alg.process_env_step(obs, rew, done, extras)
                    stats.add(rew, extras)
                alg.compute_returns(obs)
            torch.set_num_threads(UPDATE_THREADS)
            tu = time.time()
            losses = alg.update()
            timing["collect"], timing["update"] = tu - tc, time.time() - tu
            it += 1
            bar.update(1)
            summ = stats.summary()
            stats.reset()
            env_steps = steps_offset + (it - start) * n_steps * env.num_envs
            row = {
                "iter": it,
                "env_steps": env_steps,
                "wall_s": time.time() - t0,
                **summ,
                **{f"loss_{k}": v for k, v in losses.items()},
                "action_std": float(alg.get_policy().output_std.detach().mean()),
                "collect_s": timing["collect"],
                "update_s": timing["update"],
            }
            log_iteration(out, writer, "teacher", row)
            bar.set_postfix(score=f"{summ['episode_score']:.3f}", term=f"{summ['early_termination_rate']:.2f}")

            if checkpoint_due(it, cfg.teacher_iterations, cfg.save_every):
                snapshot = env.state_dict()
                env.load_state_dict(snapshot)  # the same restore path as a resumed run: exact resume
                save_periodic(
                    out,
                    it,
                    cfg.keep,
                    {
                        **alg.save(),
                        "iter": it,
                        "env_state": snapshot,
                        "rng": torch.get_rng_state(),
                        "wall_s": row["wall_s"],
                        "env_steps": env_steps,
                        "config": config_to_dict(cfg),
                        "obs_layout": env.layout,
                        "sampler_weights": env.sampler.weights.tolist(),
                        "clip_names": env.ref.names,
                    },
                )
                obs = env.get_observations()
                if stop.requested:
                    break
        bar.close()
        writer.close()
        if it >= cfg.teacher_iterations:
            save_checkpoint(
                final,
                {
                    "actor_state_dict": alg.get_policy().state_dict(),
                    "config": config_to_dict(cfg),
                    "obs_layout": env.layout,
                    "iter": it,
                    "wall_s": time.time() - t0,
                    "env_steps": steps_offset + (it - start) * n_steps * env.num_envs,
                },
            )
        return final
    finally:
        env.close()


def _finished(final: Path, iterations: int) -> bool:
    """A stage's final checkpoint exists and covers ``iterations`` (asking for more continues the run
    from its newest periodic checkpoint)."""
    if not final.is_file():
        return False
    return int(load_checkpoint(final).get("iter", iterations)) >= iterations


def load_teacher_actor(path: Path, env: ImitationEnv, ppo: PPOConfig) -> torch.nn.Module:
    """The teacher's actor (rsl-rl MLPModel) from its final checkpoint."""
    d = load_checkpoint(path, ("actor_state_dict",))
    alg = make_teacher(env, ppo)
    alg.get_policy().load_state_dict(d["actor_state_dict"])
    actor = alg.get_policy()
    actor.eval()
    return actor


# --- the student ---------------------------------------------------------------------------------------
def make_student(cfg: PrimitiveTrainConfig, env: ImitationEnv) -> VQVAEPolicy:
    obs = env.get_observations()
    return VQVAEPolicy(cfg.vqvae, obs["proprio"].shape[1], obs["reference"].shape[1], env.num_actions)


def train_student(cfg: PrimitiveTrainConfig, teacher_path: Path, resume: bool, stop: StopFlag) -> Path | None:
    """DAgger of the teacher into the VQ-VAE student; returns the final checkpoint (None if stopped)."""
    out = Path(cfg.out) / "student"
    final = out / "student.pt"
    if resume and _finished(final, cfg.student_iterations):
        return final
    task = dataclasses.replace(cfg.task, action_base="current", seed=cfg.seed + 1)
    torch.manual_seed(cfg.seed + 1)
    env = ImitationEnv(task)
    try:
        teacher = load_teacher_actor(teacher_path, env, cfg.ppo)
        student = make_student(cfg, env)
        # The student reads the same observations as the teacher's actor: reuse its normaliser.
        norm = teacher.obs_normalizer
        student.obs_mean.copy_(norm.mean)
        student.obs_std.copy_(norm.std + norm.eps)
        opt = torch.optim.Adam(
            list(student.encoder.parameters()) + list(student.decoder.parameters()), lr=cfg.dagger.learning_rate
        )
        dc = cfg.dagger
        P, R = student.proprio_dim, student.reference_dim
        buf = torch.zeros(dc.buffer_size, P + R + 12)
        filled, head = 0, 0
        gen = torch.Generator().manual_seed(cfg.seed + 2)
        start, t_offset, steps_offset = 0, 0.0, 0
        ckpt = newest_checkpoint(out / "checkpoints") if resume else None
        if ckpt is None:
            fresh_stage(out)
        if ckpt is not None:
            d = load_checkpoint(ckpt, ("student_state_dict", "env_state", "iter"))
            student.load_state_dict(d["student_state_dict"])
            opt.load_state_dict(d["optimizer_state_dict"])
            env.load_state_dict(d["env_state"])
            torch.set_rng_state(d["rng"])
            gen.set_state(d["gen"])
            buf, filled, head = _buffer_fix(d["buffer"], dc.buffer_size, P + R + 12), d["filled"], d["head"]
            start, t_offset, steps_offset = d["iter"], d["wall_s"], d["env_steps"]
        writer = tensorboard_writer(out / "tb")
        obs = env.get_observations()
        n = env.num_envs
        teacher_driven = torch.zeros(n, dtype=torch.bool)
        stats = EpisodeStats()
        t0 = time.time() - t_offset
        bar = progress_bar(cfg.student_iterations, start, "student")
        it = start
        while it < cfg.student_iterations:
            beta = max(0.0, 1.0 - it / max(dc.beta_iterations, 1))
            torch.set_num_threads(ROLLOUT_THREADS)
            codes = []
            with torch.inference_mode():
                teacher_driven = torch.rand(n, generator=gen) < beta
                for _ in range(dc.num_steps_per_env):
                    t_mean = teacher(obs)  # deterministic teacher action (residual on the reference)
                    ref_next = env.ref.joint_pos[env._row(env.frame + 1)]
                    t_targets = ref_next + env.cfg.action_scale * t_mean
                    label = env.targets_to_actions(t_targets, "current")
                    s_action, idx, _ = student(obs["proprio"], obs["reference"])
                    codes.append(idx)
                    rows = torch.cat((obs["proprio"], obs["reference"], label), dim=-1)
                    k = len(rows)
                    pos = (head + torch.arange(k)) % dc.buffer_size
                    buf[pos] = rows
                    head = (head + k) % dc.buffer_size
                    filled = min(filled + k, dc.buffer_size)
                    s_targets = env.joint_pos + env.cfg.action_scale * s_action
                    targets = torch.where(teacher_driven[:, None], t_targets, s_targets)
                    obs, rew, done, extras = env.step_targets(targets)
                    if "done_clip" in extras:  # re-draw who drives the envs that start a new episode
                        ids = done.nonzero().flatten()
                        teacher_driven[ids] = torch.rand(len(ids), generator=gen) < beta
                    student_rew = torch.where(teacher_driven, torch.zeros_like(rew), rew)
                    stats.add(student_rew, extras)
            torch.set_num_threads(UPDATE_THREADS)
            losses = {"action": 0.0, "commit": 0.0}
            for _ in range(dc.updates_per_iteration):
                pick = torch.randint(filled, (dc.batch_size,), generator=gen)
                b = buf[pick]
                proprio, reference, label = b[:, :P], b[:, P : P + R], b[:, P + R :]
                z_e = student.encode(proprio, reference)
                z_q, idx = student.quantize(z_e)
                pred = student.decode(z_q, proprio)
                la = F.mse_loss(pred, label)
                lc = student.commitment_loss(z_e, idx)
                opt.zero_grad()
                (la + lc).backward()
                torch.nn.utils.clip_grad_norm_(student.parameters(), 1.0)
                opt.step()
                student.ema_update(z_e.detach(), idx)
                losses["action"] += la.item() / dc.updates_per_iteration
                losses["commit"] += lc.item() / dc.updates_per_iteration
            reseeded = student.reseed_dead_codes(z_e.detach(), gen)
            it += 1
            bar.update(1)
            used, perplexity = code_usage(torch.cat(codes), cfg.vqvae.num_codes)
            summ = stats.summary()
            stats.reset()
            env_steps = steps_offset + (it - start) * dc.num_steps_per_env * n
            row = {
                "iter": it,
                "env_steps": env_steps,
                "wall_s": time.time() - t0,
                "beta": beta,
                **summ,
                **{f"loss_{k}": v for k, v in losses.items()},
                "codes_in_use": used,
                "perplexity": perplexity,
                "reseeded": reseeded,
            }
            log_iteration(out, writer, "student", row)
            bar.set_postfix(
                act=f"{losses['action']:.3f}", codes=used, beta=f"{beta:.2f}", score=f"{summ['episode_score']:.3f}"
            )

            if checkpoint_due(it, cfg.student_iterations, cfg.save_every):
                snapshot = env.state_dict()
                env.load_state_dict(snapshot)
                save_periodic(
                    out,
                    it,
                    cfg.keep,
                    {
                        "student_state_dict": student.state_dict(),
                        "optimizer_state_dict": opt.state_dict(),
                        "iter": it,
                        "env_state": snapshot,
                        "rng": torch.get_rng_state(),
                        "gen": gen.get_state(),
                        "buffer": buf[: max(filled, 1)].clone() if filled < dc.buffer_size else buf,
                        "filled": filled,
                        "head": head,
                        "wall_s": row["wall_s"],
                        "env_steps": env_steps,
                        "config": config_to_dict(cfg),
                        "obs_layout": env.layout,
                        "sampler_weights": env.sampler.weights.tolist(),
                        "clip_names": env.ref.names,
                    },
                )
                obs = env.get_observations()
                if stop.requested:
                    break
        bar.close()
        writer.close()
        if it < cfg.student_iterations:
            return None
        save_checkpoint(final, primitive_payload(cfg, student, env, time.time() - t0, env_steps))
        return final
    finally:
        env.close()


def primitive_payload(
    cfg: PrimitiveTrainConfig, student: VQVAEPolicy, env: ImitationEnv, wall_s: float, env_steps: int
) -> dict:
    """The shipped primitive checkpoint: weights + everything needed to use them without this run."""
    return {
        "kind": "quadinspect.primitive",
        "student_state_dict": student.state_dict(),
        "vqvae": config_to_dict(cfg.vqvae),
        "task": config_to_dict(cfg.task) | {"action_base": "current"},
        "config": config_to_dict(cfg),
        "obs_layout": env.layout,
        "proprio_dim": student.proprio_dim,
        "reference_dim": student.reference_dim,
        "joint_names": list(env.sim.robot.joint_names),
        "stand_pose": list(env.sim.robot.stand_pose),
        "clip_names": env.ref.names,
        "sampler_weights": env.sampler.weights.tolist(),
        "wall_s": wall_s,
        "env_steps": env_steps,
        "iter": cfg.student_iterations,
    }


def _buffer_fix(buf: torch.Tensor, size: int, width: int) -> torch.Tensor:
    if len(buf) == size:
        return buf
    out = torch.zeros(size, width)
    out[: len(buf)] = buf
    return out


def train_primitive(cfg: PrimitiveTrainConfig, resume: bool = False) -> dict:
    """Run (or resume) the whole recipe; returns a summary dict (also written as ``train.json``)."""
    if cfg.teacher_iterations < 1 or cfg.student_iterations < 1:
        raise QuadinspectError("teacher_iterations and student_iterations must be >= 1")
    if cfg.save_every < 1:
        raise QuadinspectError(f"save_every must be >= 1, got {cfg.save_every}")
    load_clips(cfg.task)  # fail early, naming the clip, before any process is forked
    out = ensure_dir(cfg.out, "--out")
    write_config(out / "config.yaml", cfg)
    stop = StopFlag()
    try:
        teacher_done = resume and _finished(out / "teacher" / "teacher.pt", cfg.teacher_iterations)
        teacher = train_teacher(cfg, resume, stop)
        if not _finished(teacher, cfg.teacher_iterations):
            return {"stopped": True, "stage": "teacher", "out": str(out)}
        # a student distilled from an earlier teacher is stale: it restarts when the teacher trained on
        student = train_student(cfg, teacher, resume and teacher_done, stop)
        if student is None:
            return {"stopped": True, "stage": "student", "out": str(out)}
    finally:
        stop.restore()
    summary = {"stopped": False, "teacher": str(teacher), "primitive": str(student), "out": str(out)}
    write_json(out / "train.json", summary)
    return summary
