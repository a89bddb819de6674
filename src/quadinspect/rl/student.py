"""Stage 2 of the primitive recipe: the VQ-VAE student, distilled from the teacher by DAgger.

The student (:mod:`quadinspect.policies.vqvae`) acts reference-free (PD target = current joint position
+ 0.25·a). On its own rollouts the teacher's PD targets are converted into the student's
parameterisation and regressed, with the commitment loss and an EMA codebook; the teacher drives a
share β of the envs, falling from 1 to 0 over ``DAggerConfig.beta_iterations``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import CODE_LINEAGE_KEY, code_fingerprints, load_vqvae
from quadinspect.policies.vqvae import VQVAEPolicy, code_usage
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.decoder_anchor import load_anchor
from quadinspect.rl.encoder_anchor import load_encoder_anchor
from quadinspect.rl.primitive_config import DAggerConfig, PrimitiveTrainConfig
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
)
from quadinspect.rl.stage import EpisodeStats, stage_finished
from quadinspect.rl.teacher import load_teacher_actor
from quadinspect.tasks.imitation import ImitationEnv


class DaggerBuffer:
    """Ring of DAgger samples ``[proprio | reference | label]`` (oldest overwritten when full)."""

    def __init__(self, size: int, width: int) -> None:
        self.size, self.width = size, width
        self.buf = torch.zeros(size, width)
        self.filled, self.head = 0, 0

    def add(self, rows: torch.Tensor) -> None:
        """Write ``rows`` [k, width] at the head of the ring."""
        k = len(rows)
        pos = (self.head + torch.arange(k)) % self.size
        self.buf[pos] = rows
        self.head = (self.head + k) % self.size
        self.filled = min(self.filled + k, self.size)

    def sample(self, batch_size: int, gen: torch.Generator) -> torch.Tensor:
        """``batch_size`` rows drawn uniformly (with replacement) from the filled part."""
        pick = torch.randint(self.filled, (batch_size,), generator=gen)
        return self.buf[pick]

    def checkpoint(self) -> dict[str, Any]:
        """The buffer as a checkpoint holds it (only the filled rows while it is not full)."""
        buf = self.buf[: max(self.filled, 1)].clone() if self.filled < self.size else self.buf
        return {"buffer": buf, "filled": self.filled, "head": self.head}

    def restore(self, d: dict) -> None:
        """Back to the state saved by :meth:`checkpoint` (``d`` a checkpoint holding it)."""
        self.buf = _buffer_fix(d["buffer"], self.size, self.width)
        self.filled, self.head = d["filled"], d["head"]


def make_student(cfg: PrimitiveTrainConfig, env: ImitationEnv) -> VQVAEPolicy:
    """A fresh VQ-VAE sized for ``env``'s observations and actions."""
    obs = env.get_observations()
    return VQVAEPolicy(cfg.vqvae, obs["proprio"].shape[1], obs["reference"].shape[1], env.num_actions)


def train_student(cfg: PrimitiveTrainConfig, teacher_path: Path, resume: bool, stop: StopFlag) -> Path | None:
    """DAgger of the teacher into the VQ-VAE student; returns the final checkpoint (None if stopped)."""
    out = Path(cfg.out) / "student"
    final = out / "student.pt"
    if resume and stage_finished(final, cfg.student_iterations):
        return final
    task = dataclasses.replace(cfg.task, action_base="current", seed=cfg.seed + 1)
    torch.manual_seed(cfg.seed + 1)
    env = ImitationEnv(task)
    try:
        teacher, student, opt = _setup(cfg, teacher_path, env)
        dc = cfg.dagger
        buffer = DaggerBuffer(dc.buffer_size, student.proprio_dim + student.reference_dim + 12)
        gen = torch.Generator().manual_seed(cfg.seed + 2)
        anchor = _anchor(cfg, student)  # a bad file fails before the run folder is touched
        enc_anchor = _encoder_anchor(cfg, student)
        start, t_offset, steps_offset = _start_student(student, opt, env, buffer, gen, out, resume, cfg.student_init)
        writer = tensorboard_writer(out / "tb")
        obs = env.get_observations()
        stats = EpisodeStats()
        t0 = time.time() - t_offset
        bar = progress_bar(cfg.student_iterations, start, "student")
        it = start
        while it < cfg.student_iterations:
            beta = max(0.0, 1.0 - it / max(dc.beta_iterations, 1))
            obs, codes = _collect(student, teacher, env, obs, buffer, gen, beta, stats, dc.num_steps_per_env)
            losses, z_e = _distill(student, opt, buffer, gen, dc, anchor, enc_anchor)
            reseeded = 0 if dc.freeze_codebook else student.reseed_dead_codes(z_e.detach(), gen)
            it += 1
            bar.update(1)
            used, perplexity = code_usage(torch.cat(codes), cfg.vqvae.num_codes)
            summ = stats.summary()
            stats.reset()
            env_steps = steps_offset + (it - start) * dc.num_steps_per_env * env.num_envs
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
                _save_student_periodic(cfg, student, opt, env, buffer, gen, out, it, row)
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


class ClipRoutedTeacher(torch.nn.Module):
    """Two frozen imitation teachers, each labelling the envs that play its clips: ``second`` those of
    ``clips`` (by library name), ``main`` every other one (:attr:`DAggerConfig.second_teacher`); a third
    specialist routes on top of such a pair, with the pair as its ``main``."""

    def __init__(
        self,
        main: torch.nn.Module,
        second: torch.nn.Module,
        env: ImitationEnv,
        clips: tuple[str, ...],
        flag: str = "--dagger.second-teacher-clips",
    ):
        super().__init__()
        names = env.ref.names
        unknown = sorted(set(clips) - set(names))
        if not clips or unknown:
            raise QuadinspectError(f"{flag} must name clips of the run's set; not in it: {unknown or 'none given'}")
        self.main, self.second, self.env = main, second, env
        self.register_buffer("routed", torch.tensor([n in clips for n in names]))
        """[C] bool: clip c is labelled by ``second``."""

    def forward(self, obs) -> torch.Tensor:
        """[N, 12] each env's action from the teacher of the clip it plays."""
        action = self.main(obs)
        second = self.routed[self.env.clip]
        if bool(second.any()):
            action = torch.where(second[:, None], self.second(obs), action)
        return action


def _setup(
    cfg: PrimitiveTrainConfig, teacher_path: Path, env: ImitationEnv
) -> tuple[torch.nn.Module, VQVAEPolicy, torch.optim.Optimizer]:
    """The frozen teacher actor (routed with ``--dagger.second-teacher`` / ``--dagger.third-teacher``), a
    fresh student with the teacher's normaliser, the student's optimiser."""
    teacher = load_teacher_actor(teacher_path, env, cfg.ppo)
    student = make_student(cfg, env)
    # The student reads the same observations as the teacher's actor: reuse its normaliser.
    norm = teacher.obs_normalizer
    student.obs_mean.copy_(norm.mean)
    student.obs_std.copy_(norm.std + norm.eps)
    if cfg.dagger.freeze_encoder and not cfg.student_init:
        raise QuadinspectError("--dagger.freeze-encoder keeps the encoder of --student-init: it needs --student-init")
    trained = [student.decoder] if cfg.dagger.freeze_encoder else [student.encoder, student.decoder]
    student.encoder.requires_grad_(not cfg.dagger.freeze_encoder)
    opt = torch.optim.Adam([p for m in trained for p in m.parameters()], lr=cfg.dagger.learning_rate)
    dc = cfg.dagger
    if both := sorted(set(dc.second_teacher_clips) & set(dc.third_teacher_clips)):
        raise QuadinspectError(f"--dagger.third-teacher-clips: {both} are the second teacher's already")
    # each specialist routed on top of the teachers before it: its clips go to it, every other env as before
    for which, path, clips in (
        ("second", dc.second_teacher, dc.second_teacher_clips),
        ("third", dc.third_teacher, dc.third_teacher_clips),
    ):
        if not (path or clips):
            continue
        if not path:
            raise QuadinspectError(f"--dagger.{which}-teacher-clips needs --dagger.{which}-teacher")
        specialist = load_teacher_actor(Path(path), env, cfg.ppo)
        teacher = ClipRoutedTeacher(teacher, specialist, env, tuple(clips), f"--dagger.{which}-teacher-clips")
    return teacher, student, opt


def _start_student(
    student: VQVAEPolicy,
    opt: torch.optim.Optimizer,
    env: ImitationEnv,
    buffer: DaggerBuffer,
    gen: torch.Generator,
    out: Path,
    resume: bool,
    init: str = "",
) -> tuple[int, float, int]:
    """Fresh stage (its VQ-VAE optionally from the primitive ``init``) or the newest periodic checkpoint
    (weights, optimiser, environments, RNGs, buffer); returns the (iteration, wall seconds, env steps) the
    run continues from."""
    ckpt = newest_checkpoint(out / "checkpoints") if resume else None
    if ckpt is None:
        fresh_stage(out)
        if init:
            state = load_checkpoint(init, ("student_state_dict",))["student_state_dict"]
            try:
                student.load_state_dict(state)
            except RuntimeError as e:
                first = str(e).strip().splitlines()[0]
                raise QuadinspectError(f"{init}: its VQ-VAE does not fit this student ({first[:200]})") from e
        return 0, 0.0, 0
    d = load_checkpoint(ckpt, ("student_state_dict", "env_state", "iter"))
    student.load_state_dict(d["student_state_dict"])
    opt.load_state_dict(d["optimizer_state_dict"])
    env.load_state_dict(d["env_state"])
    torch.set_rng_state(d["rng"])
    gen.set_state(d["gen"])
    buffer.restore(d)
    return d["iter"], d["wall_s"], d["env_steps"]


def _collect(
    student: VQVAEPolicy,
    teacher: torch.nn.Module,
    env: ImitationEnv,
    obs: Any,
    buffer: DaggerBuffer,
    gen: torch.Generator,
    beta: float,
    stats: EpisodeStats,
    n_steps: int,
) -> tuple[Any, list[torch.Tensor]]:
    """``n_steps`` rollout steps per env, a share ``beta`` of the envs driven by the teacher (re-drawn
    per episode), every step labelled with the teacher's action into ``buffer``. Returns the next
    observation and the student's code indices."""
    torch.set_num_threads(ROLLOUT_THREADS)
    codes = []
    n = env.num_envs
    with torch.inference_mode():
        teacher_driven = torch.rand(n, generator=gen) < beta
        for _ in range(n_steps):
            t_mean = teacher(obs)  # deterministic teacher action (residual on the reference)
            t_targets = env.base_pose("reference") + env.cfg.action_scale * t_mean
            label = env.targets_to_actions(t_targets, "current")
            s_action, idx, _ = student(obs["proprio"], obs["reference"])
            codes.append(idx)
            buffer.add(torch.cat((obs["proprio"], obs["reference"], label), dim=-1))
            s_targets = env.joint_pos + env.cfg.action_scale * s_action
            targets = torch.where(teacher_driven[:, None], t_targets, s_targets)
            obs, rew, done, extras = env.step_targets(targets)
            if "done_clip" in extras:  # re-draw who drives the envs that start a new episode
                ids = done.nonzero().flatten()
                teacher_driven[ids] = torch.rand(len(ids), generator=gen) < beta
            student_rew = torch.where(teacher_driven, torch.zeros_like(rew), rew)
            stats.add(student_rew, extras)
    return obs, codes


def _anchor(cfg: PrimitiveTrainConfig, student: VQVAEPolicy) -> dict | None:
    """The ``--dagger.anchor`` data, checked: it needs a frozen codebook, and it must have been decoded
    by the ``--student-init`` primitive (the meaning it keeps)."""
    dc = cfg.dagger
    if not dc.anchor:
        return None
    _needs_frozen_init(cfg, "--dagger.anchor")
    anchor = load_anchor(dc.anchor, student.proprio_dim, cfg.vqvae.num_codes)
    init_fp = code_fingerprints(*load_vqvae(cfg.student_init))[0]
    if anchor["fingerprint"] != init_fp:
        raise QuadinspectError(
            f"--dagger.anchor {dc.anchor}: decoded by the primitive {anchor['fingerprint']}, but --student-init "
            f"{cfg.student_init} is {init_fp}"
        )
    return anchor


def _needs_frozen_init(cfg: PrimitiveTrainConfig, flag: str) -> None:
    """An anchor keeps the codes of ``--student-init``: refuse ``flag`` without it or with the codebook free."""
    if not cfg.dagger.freeze_codebook or not cfg.student_init:
        raise QuadinspectError(
            f"{flag} keeps the codes of --student-init: it needs --student-init and --dagger.freeze-codebook"
        )


def _encoder_anchor(cfg: PrimitiveTrainConfig, student: VQVAEPolicy) -> dict | None:
    """The ``--dagger.encoder-anchor`` data, checked: it needs a frozen codebook (the latents are read
    against it) and must come from a primitive whose codes ``--student-init`` keeps."""
    dc = cfg.dagger
    if not dc.encoder_anchor:
        return None
    _needs_frozen_init(cfg, "--dagger.encoder-anchor")
    if dc.freeze_encoder:
        raise QuadinspectError(
            "--dagger.encoder-anchor and --dagger.freeze-encoder: a frozen encoder has nothing to anchor"
        )
    anchor = load_encoder_anchor(dc.encoder_anchor, student.proprio_dim, student.reference_dim, cfg.vqvae.code_dim)
    kept = code_fingerprints(*load_vqvae(cfg.student_init))
    if anchor["fingerprint"] not in kept:
        raise QuadinspectError(
            f"--dagger.encoder-anchor {dc.encoder_anchor}: encoded by the primitive {anchor['fingerprint']}, whose "
            f"codes --student-init {cfg.student_init} does not keep (it keeps {list(kept)})"
        )
    return anchor


def _distill(
    student: VQVAEPolicy,
    opt: torch.optim.Optimizer,
    buffer: DaggerBuffer,
    gen: torch.Generator,
    dc: DAggerConfig,
    anchor: dict | None = None,
    enc_anchor: dict | None = None,
) -> tuple[dict[str, float], torch.Tensor]:
    """``dc.updates_per_iteration`` regression steps on buffer batches (action MSE + commitment loss,
    EMA codebook unless frozen). Returns the mean losses and the last batch's encodings (for dead-code reseeding)."""
    torch.set_num_threads(UPDATE_THREADS)
    P, R = student.proprio_dim, student.reference_dim
    losses = {"action": 0.0, "commit": 0.0} | ({"anchor": 0.0} if anchor is not None else {})
    losses |= {"encoder_anchor": 0.0} if enc_anchor is not None else {}
    for _ in range(dc.updates_per_iteration):
        b = buffer.sample(dc.batch_size, gen)
        proprio, reference, label = b[:, :P], b[:, P : P + R], b[:, P + R :]
        z_e = student.encode(proprio, reference)
        z_q, idx = student.quantize(z_e)
        pred = student.decode(z_q, proprio)
        la = F.mse_loss(pred, label)
        lc = student.commitment_loss(z_e, idx)
        loss = la + lc
        if anchor is not None:
            pick = torch.randint(len(anchor["codes"]), (dc.batch_size,), generator=gen)
            z_a = student.codebook[anchor["codes"][pick]]
            lz = F.mse_loss(student.decode(z_a, anchor["proprio"][pick]), anchor["actions"][pick])
            loss = loss + dc.anchor_weight * lz
            losses["anchor"] += lz.item() / dc.updates_per_iteration
        if enc_anchor is not None:
            pick = torch.randint(len(enc_anchor["latents"]), (dc.batch_size,), generator=gen)
            z_t = student.encode(enc_anchor["proprio"][pick], enc_anchor["reference"][pick])
            le = F.mse_loss(z_t, enc_anchor["latents"][pick])
            loss = loss + dc.encoder_anchor_weight * le
            losses["encoder_anchor"] += le.item() / dc.updates_per_iteration
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(student.parameters(), 1.0)
        opt.step()
        if not dc.freeze_codebook:
            student.ema_update(z_e.detach(), idx)
        losses["action"] += la.item() / dc.updates_per_iteration
        losses["commit"] += lc.item() / dc.updates_per_iteration
    return losses, z_e


def _save_student_periodic(
    cfg: PrimitiveTrainConfig,
    student: VQVAEPolicy,
    opt: torch.optim.Optimizer,
    env: ImitationEnv,
    buffer: DaggerBuffer,
    gen: torch.Generator,
    out: Path,
    it: int,
    row: dict,
) -> None:
    """A periodic checkpoint with everything an exact resume needs (buffer and both RNGs included)."""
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
            **buffer.checkpoint(),
            "wall_s": row["wall_s"],
            "env_steps": row["env_steps"],
            "config": config_to_dict(cfg),
            "obs_layout": env.layout,
            "sampler_weights": env.sampler.weights.tolist(),
            "clip_names": env.ref.names,
        },
    )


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
        CODE_LINEAGE_KEY: _code_lineage(cfg),
    }


def _code_lineage(cfg: PrimitiveTrainConfig) -> list[str]:
    """The primitives whose codes this one kept: the ``--student-init`` one and its own lineage, when the
    codebook stayed frozen and the decoder was anchored to theirs (``--dagger.anchor``); none otherwise
    (a frozen codebook alone did not keep the skills working: ``docs/skill_log.md``)."""
    if not (cfg.dagger.freeze_codebook and cfg.dagger.anchor and cfg.student_init):
        return []
    net, meta = load_vqvae(cfg.student_init)
    return list(code_fingerprints(net, meta))


def _buffer_fix(buf: torch.Tensor, size: int, width: int) -> torch.Tensor:
    """A saved buffer (only its filled rows) back at full ring size."""
    if len(buf) == size:
        return buf
    out = torch.zeros(size, width)
    out[: len(buf)] = buf
    return out
