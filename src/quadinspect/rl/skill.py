"""Training a skill: the skill network picks codes, the frozen primitive turns them into joint targets.

Stage 1, **prior** (this module): DAgger from the motion-matching teacher
(:mod:`quadinspect.rl.motion_matching`). The skill network — perception, FC 256, LSTM 32, logits over
the 256 codes (:mod:`quadinspect.policies.skill`) — runs in the scenario and learns by cross-entropy to
pick the teacher's code; the teacher drives a share β of the envs that falls from 1 to 0, so the
student learns on the states its own choices lead to. This gives a policy that already walks toward the
target at the commanded speed before any reward is seen (a categorical from scratch only jitters in
place for millions of steps, ``../shared/facts.md``).

Stage 2, **PPO** in the scenario (rsl-rl's recurrent PPO; the categorical over codes is ours), starting
from the prior, with a cross-entropy pull toward the teacher's code that decays to zero
(:class:`PriorPull`), so the reward takes over from the teacher.

Why DAgger is ours: rsl-rl's ``Distillation`` regresses continuous actions (MSE/Huber) from a
policy-shaped teacher; here the label is a code index from a scripted, stateful teacher and the loss
is a cross-entropy through a recurrent student.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import torch
import torch.nn.functional as F
from tensordict import TensorDict

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import FrozenPrimitive, load_primitive, load_vqvae, shipped_primitive_path
from quadinspect.policies.skill import CategoricalDistribution, SkillModel
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.motion_matching import (
    MotionMatchingConfig,
    MotionMatchingTeacher,
    build_clip_bank,
    untracked_clips,
)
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
from quadinspect.tasks.imitation import ImitationConfig, load_clips
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

ACTOR_GROUPS = ["proprio", "command", "height_map", "depth", "rays"]
CRITIC_GROUPS = [*ACTOR_GROUPS, "privileged"]


class CodebookEnv:
    """rsl-rl VecEnv over a :class:`NavigationEnv` whose action is one code index per env ``[N, 1]``."""

    def __init__(self, env: NavigationEnv, primitive: FrozenPrimitive):
        if primitive.proprio_dim != env.history.buf.shape[1] * env.history.buf.shape[2]:
            raise QuadinspectError(
                f"the primitive reads {primitive.proprio_dim} proprioceptive values; the task builds"
                f" {env.history.buf.shape[1] * env.history.buf.shape[2]} (history {env.cfg.history})"
            )
        self.env, self.primitive = env, primitive
        self.num_envs, self.num_actions, self.device = env.num_envs, 1, "cpu"
        self.cfg = env.cfg
        self.max_episode_length = env.max_episode_length

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def get_observations(self) -> TensorDict:
        return self.env.get_observations()

    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """PD targets of code indices ``[N]`` in the current state."""
        return self.primitive.joint_targets(codes, self.env.history.flat(), self.env.joint_pos)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        codes = actions.reshape(-1).round().long().clamp(0, self.primitive.num_codes - 1)
        obs, rew, done, extras = self.env.step_targets(self.decode(codes))
        extras["codes"] = codes
        return obs, rew, done, extras

    def close(self) -> None:
        self.env.close()


@dataclass(kw_only=True)
class SkillPriorConfig:
    """DAgger of the motion-matching teacher into the skill network."""

    iterations: int = 300
    num_steps_per_env: int = 24
    learning_rate: float = 1e-3
    epochs: int = 4
    num_mini_batches: int = 4
    beta_iterations: int = 100
    """β (share of envs the teacher drives) falls linearly from 1 to 0 over these iterations."""
    label_temperature: float = 0.1
    """Soft labels: q_k ∝ exp(−‖z_e − e_k‖²/τ), τ = this × mean nearest-code distance; 0 = the teacher's
    code as a hard label. Measured on flat ground (256 envs): hard labels reached agreement 0.12 after 30
    iterations; factor 1.0 made the labels nearly uniform (≈ 5.4 nats) and reached 0.16 after 75; 0.1
    reached 0.29 after 250 — but that prior still does not walk to the target (0 of 30 held-out trials,
    argmax uses 15 codes and stands; sampled, it drifts at −0.2 m/s)."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)


@dataclass(kw_only=True)
class SkillPPOConfig:
    """Stage 2: recurrent PPO over the codebook (rsl-rl), starting from the prior."""

    iterations: int = 2000
    num_steps_per_env: int = 24
    learning_rate: float = 3e-4
    """Fixed: rsl-rl's adaptive schedule collapsed to its floor in the primitive spike."""
    num_learning_epochs: int = 4
    num_mini_batches: int = 4
    entropy_coef: float = 0.003
    gamma: float = 0.99
    lam: float = 0.95
    prior_coef: float = 0.5
    """Initial weight of the cross-entropy pull toward the teacher's code."""
    prior_decay_iterations: int = 500
    """The pull falls linearly to zero over these iterations."""


@dataclass(kw_only=True)
class SkillTrainConfig:
    """``quadinspect train skill NAME``."""

    out: str = ""
    """Run directory; empty = runs/skill/<scenario>."""
    primitive: str = ""
    """Frozen primitive checkpoint; empty = the shipped one."""
    save_every: int = 25
    keep: int = 2
    seed: int = 0
    task: NavigationConfig = field(default_factory=NavigationConfig)
    prior: SkillPriorConfig = field(default_factory=SkillPriorConfig)
    ppo: SkillPPOConfig = field(default_factory=SkillPPOConfig)
    stage: Literal["prior", "ppo", "all"] = "all"
    """Which stages to run: the DAgger prior, PPO (from the prior when one exists), or both."""


def make_skill_model(obs: TensorDict, critic: bool = False) -> SkillModel:
    groups = {"actor": ACTOR_GROUPS, "critic": CRITIC_GROUPS}
    if critic:
        return SkillModel(obs, groups, "critic", 1)
    return SkillModel(
        obs, groups, "actor", 1, distribution_cfg={"class_name": CategoricalDistribution, "num_codes": 256}
    )


def _teacher_for(
    env: NavigationEnv, primitive_path: str | None, cfg: MotionMatchingConfig | None = None
) -> MotionMatchingTeacher:
    """The motion-matching teacher over the library clips the primitive tracks (see
    :func:`~quadinspect.rl.motion_matching.untracked_clips`)."""
    cfg = cfg or MotionMatchingConfig()
    net, meta = load_vqvae(primitive_path)
    offsets = [max(1, round(o / env.dt)) for o in meta["task"]["ref_offsets_s"]]
    path = Path(primitive_path) if primitive_path else shipped_primitive_path()
    skip = untracked_clips(path.parent / "eval.json", cfg.min_primitive_success) | set(cfg.exclude_clips)
    bank = build_clip_bank(load_clips(ImitationConfig()), env.sim.robot, env.dt, exclude=skip)
    return MotionMatchingTeacher(net, bank, env.num_envs, offsets, env.dt, cfg)


def train_skill_prior(cfg: SkillTrainConfig, resume: bool = False) -> Path | None:
    """Stage 1 (see the module docstring); returns the final prior checkpoint, None when stopped early."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}") / "prior"
    final = out / "prior.pt"
    if resume and final.is_file():
        return final
    pc = cfg.prior
    torch.manual_seed(cfg.seed)
    primitive = load_primitive(cfg.primitive or None)
    env = CodebookEnv(NavigationEnv(dataclasses.replace(cfg.task, seed=cfg.seed)), primitive)
    stop = StopFlag()
    try:
        teacher = _teacher_for(env.env, cfg.primitive or None, pc.teacher)
        obs = env.get_observations()
        student = make_skill_model(obs)
        opt = torch.optim.Adam(student.parameters(), lr=pc.learning_rate)
        gen = torch.Generator().manual_seed(cfg.seed + 7)
        start, t_offset, steps_offset = 0, 0.0, 0
        ckpt = newest_checkpoint(out / "checkpoints") if resume else None
        if ckpt is None:
            fresh_stage(out)
        if ckpt is not None:  # resumes the networks and optimiser; episodes restart
            d = load_checkpoint(ckpt, ("student_state_dict", "iter"))
            student.load_state_dict(d["student_state_dict"])
            opt.load_state_dict(d["optimizer_state_dict"])
            start, t_offset, steps_offset = d["iter"], d["wall_s"], d["env_steps"]
        writer = tensorboard_writer(out / "tb")
        n = env.num_envs
        t0 = time.time() - t_offset
        bar = progress_bar(pc.iterations, start, "skill prior")
        it = start
        teacher_driven = torch.zeros(n, dtype=torch.bool)
        while it < pc.iterations:
            beta = max(0.0, 1.0 - it / max(pc.beta_iterations, 1))
            torch.set_num_threads(ROLLOUT_THREADS)
            h0 = student.get_hidden_state()
            h0 = tuple(h.clone() for h in h0) if h0 is not None else None
            seq_obs, seq_label, seq_done = [], [], []
            stats = {"success": 0, "fell": 0, "done": 0, "agree": 0.0, "v_err": 0.0}
            with torch.inference_mode():
                teacher_driven = torch.rand(n, generator=gen) < beta
                for _ in range(pc.num_steps_per_env):
                    label, soft = teacher.act_soft(obs, env.env, max(pc.label_temperature, 1e-6))
                    s_code = student(obs, stochastic_output=False).reshape(-1).long()
                    stats["agree"] += float((s_code == label).float().mean()) / pc.num_steps_per_env
                    seq_obs.append(obs.clone())
                    seq_label.append(soft if pc.label_temperature > 0 else label)
                    code = torch.where(teacher_driven, label, s_code)
                    obs, _, done, ex = env.step(code[:, None].float())
                    seq_done.append(done.clone())
                    student.reset(done)
                    if "done_ids" in ex:
                        ids = ex["done_ids"]
                        teacher.reset(ids)
                        own = ~teacher_driven[ids]
                        stats["done"] += int(own.sum())
                        stats["success"] += int((ex["done_success"] & own).sum())
                        stats["fell"] += int((ex["done_fell"] & own).sum())
                        stats["v_err"] += float(((ex["done_v_bar"] - ex["done_v_cmd"]).abs() * own).sum())
                        teacher_driven[ids] = torch.rand(len(ids), generator=gen) < beta
            torch.set_num_threads(UPDATE_THREADS)
            loss_sum = 0.0
            for _ in range(pc.epochs):
                perm = torch.randperm(n, generator=gen)
                for chunk in perm.chunk(pc.num_mini_batches):
                    loss = _sequence_loss(student, seq_obs, seq_label, seq_done, h0, chunk)
                    opt.zero_grad()
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(student.parameters(), 1.0)
                    opt.step()
                    loss_sum += loss.item() / (pc.epochs * pc.num_mini_batches)
            it += 1
            bar.update(1)
            env_steps = steps_offset + (it - start) * pc.num_steps_per_env * n
            row = {
                "iter": it,
                "env_steps": env_steps,
                "wall_s": time.time() - t0,
                "beta": beta,
                "loss": loss_sum,
                "agreement": stats["agree"],
                "student_episodes": stats["done"],
                "student_success_rate": stats["success"] / max(stats["done"], 1),
                "student_fall_rate": stats["fell"] / max(stats["done"], 1),
                "student_speed_error_mps": stats["v_err"] / max(stats["done"], 1),
            }
            log_iteration(out, writer, "prior", row)
            bar.set_postfix(loss=f"{loss_sum:.3f}", agree=f"{stats['agree']:.2f}", beta=f"{beta:.2f}")

            if checkpoint_due(it, pc.iterations, cfg.save_every):
                save_periodic(
                    out,
                    it,
                    cfg.keep,
                    {
                        "student_state_dict": student.state_dict(),
                        "optimizer_state_dict": opt.state_dict(),
                        "iter": it,
                        "wall_s": row["wall_s"],
                        "env_steps": env_steps,
                        "config": config_to_dict(cfg),
                        "obs_layout": env.env.layout,
                    },
                )
                if stop.requested:
                    break
        bar.close()
        writer.close()
        if it < pc.iterations:
            return None
        save_checkpoint(
            final,
            {
                "kind": "quadinspect.skill_prior",
                "student_state_dict": student.state_dict(),
                "config": config_to_dict(cfg),
                "obs_layout": env.env.layout,
                "iter": it,
            },
        )
        return final
    finally:
        stop.restore()
        env.close()


def _sequence_loss(
    student: SkillModel,
    seq_obs: list[TensorDict],
    seq_label: list[torch.Tensor],
    seq_done: list[torch.Tensor],
    h0,
    envs: torch.Tensor,
) -> torch.Tensor:
    """Cross-entropy over a rollout chunk for a subset of envs, replaying the LSTM from the chunk's
    initial state and zeroing it where an episode ended (truncated BPTT over the chunk)."""
    h = None if h0 is None else tuple(x[:, envs].clone() for x in h0)
    loss = torch.zeros(())
    for t, (o, label) in enumerate(zip(seq_obs, seq_label, strict=True)):
        ob = o[envs]
        feats = student._features(ob)
        out, h = student.rnn.rnn(feats.unsqueeze(0), h)
        logits = student.head(out.squeeze(0))
        loss = loss + F.cross_entropy(logits, label[envs])  # hard indices or soft label distributions
        keep = (~seq_done[t][envs]).float()[None, :, None]
        h = tuple(x * keep for x in h)
    return loss / len(seq_obs)


# --- stage 2: PPO in the scenario, pulled toward the teacher -------------------------------------------
class PriorPull:
    """A cross-entropy pull of the policy toward the motion-matching teacher's code, ``coef · CE``.

    Plugged into rsl-rl's PPO through the auxiliary-loss slot its symmetry extension uses (``augment_batch``
    + ``compute_loss`` + ``mirror_loss_coeff``): PPO adds ``mirror_loss_coeff · compute_loss(...)`` to its
    loss after the actor's forward pass on each mini-batch, which is exactly where the policy's log-probs
    over codes for the batch are available. (rsl-rl refuses symmetry for recurrent policies at
    construction, so the object is attached afterwards.) The teacher's code of every step travels in the
    rollout storage as the observation group ``teacher_code``.
    """

    use_data_augmentation = False
    use_mirror_loss = True

    def __init__(self, coef: float):
        self.mirror_loss_coeff = coef

    def augment_batch(self, batch, original_batch_size: int) -> None:
        """No augmentation: the batch is used as it is."""

    def compute_loss(self, actor: SkillModel, batch, original_batch_size: int) -> torch.Tensor:
        from rsl_rl.utils import unpad_trajectories

        log_probs = actor.output_distribution_params[0]
        label = batch.observations["teacher_code"]
        if batch.masks is not None:
            label = unpad_trajectories(label, batch.masks)
        return F.nll_loss(log_probs.reshape(-1, log_probs.shape[-1]), label.reshape(-1).long())


class TeacherLabels:
    """Adds the teacher's code of every step to the observations (group ``teacher_code``, ``[N, 1]``)."""

    def __init__(self, env: CodebookEnv, teacher: MotionMatchingTeacher):
        self.env, self.teacher = env, teacher
        self.num_envs, self.num_actions, self.device = env.num_envs, env.num_actions, env.device
        self.cfg, self.max_episode_length = env.cfg, env.max_episode_length
        self._obs = self._label(env.get_observations())

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def _label(self, obs: TensorDict) -> TensorDict:
        e = self.env.env
        code = self.teacher.act(obs, e)
        obs["teacher_code"] = code[:, None].float()
        return obs

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor):
        obs, rew, done, extras = self.env.step(actions)
        if "done_ids" in extras:
            self.teacher.reset(extras["done_ids"])
        self._obs = self._label(obs)
        return self._obs, rew, done, extras

    def close(self) -> None:
        self.env.close()


def make_skill_ppo(env, ppo: SkillPPOConfig):
    """rsl-rl PPO with the skill network as actor (categorical over codes) and critic."""
    import contextlib
    import io

    from rsl_rl.algorithms import PPO

    cfg = {
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "learning_rate": ppo.learning_rate,
            "schedule": "fixed",
            "entropy_coef": ppo.entropy_coef,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
        },
        "actor": {
            "class_name": SkillModel,
            "distribution_cfg": {"class_name": CategoricalDistribution, "num_codes": 256},
        },
        "critic": {"class_name": SkillModel},
        "obs_groups": {"actor": ACTOR_GROUPS, "critic": CRITIC_GROUPS},
        "num_steps_per_env": ppo.num_steps_per_env,
        "multi_gpu": None,
    }
    with contextlib.redirect_stdout(io.StringIO()):
        return PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu")


def train_skill_ppo(cfg: SkillTrainConfig, prior: Path | None, resume: bool = False) -> Path | None:
    """Stage 2 (see :class:`SkillPPOConfig`); returns the final checkpoint, None when stopped early."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}") / "ppo"
    final = out / "skill.pt"
    if resume and final.is_file():
        return final
    pc = cfg.ppo
    torch.manual_seed(cfg.seed + 11)
    base = CodebookEnv(
        NavigationEnv(dataclasses.replace(cfg.task, seed=cfg.seed + 11)), load_primitive(cfg.primitive or None)
    )
    teacher = _teacher_for(base.env, cfg.primitive or None, cfg.prior.teacher)
    env = TeacherLabels(base, teacher) if pc.prior_coef > 0 else base
    stop = StopFlag()
    try:
        alg = make_skill_ppo(env, pc)
        pull = PriorPull(pc.prior_coef)
        if pc.prior_coef > 0:
            alg.symmetry = pull
        start, t_offset, steps_offset = 0, 0.0, 0
        ckpt = newest_checkpoint(out / "checkpoints") if resume else None
        if ckpt is None:
            fresh_stage(out)
        if ckpt is not None:
            d = load_checkpoint(ckpt, ("actor_state_dict", "iter"))
            alg.load(d, None, strict=True)
            start, t_offset, steps_offset = d["iter"], d["wall_s"], d["env_steps"]
        elif prior is not None:
            alg.get_policy().load_state_dict(load_checkpoint(prior, ("student_state_dict",))["student_state_dict"])
        writer = tensorboard_writer(out / "tb")
        obs = env.get_observations()
        n = env.num_envs
        t0 = time.time() - t_offset
        bar = progress_bar(pc.iterations, start, f"skill {cfg.task.scenario}")
        it = start
        while it < pc.iterations:
            pull.mirror_loss_coeff = pc.prior_coef * max(0.0, 1.0 - it / max(pc.prior_decay_iterations, 1))
            torch.set_num_threads(ROLLOUT_THREADS)
            st = {"done": 0, "success": 0, "fell": 0, "v_err": 0.0, "reward": 0.0}
            with torch.inference_mode():
                for _ in range(pc.num_steps_per_env):
                    actions = alg.act(obs)
                    obs, rew, done, ex = env.step(actions)
                    alg.process_env_step(obs, rew, done, ex)
                    st["reward"] += float(rew.mean()) / pc.num_steps_per_env
                    if "done_ids" in ex:
                        st["done"] += len(ex["done_ids"])
                        st["success"] += int(ex["done_success"].sum())
                        st["fell"] += int(ex["done_fell"].sum())
                        ok = ex["done_success"]
                        st["v_err"] += float((ex["done_v_bar"] - ex["done_v_cmd"]).abs()[ok].sum())
                alg.compute_returns(obs)
            torch.set_num_threads(UPDATE_THREADS)
            losses = alg.update()
            it += 1
            bar.update(1)
            env_steps = steps_offset + (it - start) * pc.num_steps_per_env * n
            row = {
                "iter": it,
                "env_steps": env_steps,
                "wall_s": time.time() - t0,
                "reward_per_step": st["reward"],
                "episodes": st["done"],
                "success_rate": st["success"] / max(st["done"], 1),
                "fall_rate": st["fell"] / max(st["done"], 1),
                "speed_error_mps": st["v_err"] / max(st["success"], 1),
                "prior_coef": pull.mirror_loss_coeff,
                "loss_value": losses["value"],
                "loss_surrogate": losses["surrogate"],
                "code_entropy": losses["entropy"],
                "prior_ce": losses.get("symmetry", 0.0),
            }
            log_iteration(out, writer, "skill", row)
            bar.set_postfix(succ=f"{row['success_rate']:.2f}", fell=f"{row['fall_rate']:.2f}")

            if checkpoint_due(it, pc.iterations, cfg.save_every):
                save_periodic(
                    out,
                    it,
                    cfg.keep,
                    {
                        **alg.save(),
                        "iter": it,
                        "wall_s": row["wall_s"],
                        "env_steps": env_steps,
                        "config": config_to_dict(cfg),
                        "obs_layout": base.env.layout,
                    },
                )
                if stop.requested:
                    break
        bar.close()
        writer.close()
        if it < pc.iterations:
            return None
        save_checkpoint(
            final,
            {
                "kind": "quadinspect.skill",
                "actor_state_dict": alg.get_policy().state_dict(),
                "config": config_to_dict(cfg),
                "obs_layout": base.env.layout,
                "scenario": cfg.task.scenario,
                "primitive": cfg.primitive or "shipped",
                "iter": it,
            },
        )
        return final
    finally:
        stop.restore()
        env.close()


def train_skill(cfg: SkillTrainConfig, resume: bool = False) -> dict:
    """Run the stages ``cfg.stage`` asks for; returns their checkpoint paths."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}")
    out.mkdir(parents=True, exist_ok=True)
    write_config(out / "config.yaml", cfg)
    prior = out / "prior" / "prior.pt"
    result: dict = {"out": str(out)}
    if cfg.stage in ("prior", "all"):
        p = train_skill_prior(cfg, resume=resume)
        result["prior"] = str(p) if p else None
        if p is None:
            return result | {"stopped": True}
    if cfg.stage in ("ppo", "all"):
        s = train_skill_ppo(cfg, prior if prior.is_file() else None, resume=resume)
        result["skill"] = str(s) if s else None
        if s is None:
            return result | {"stopped": True}
    return result | {"stopped": False}
