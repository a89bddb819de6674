"""Stage 1 of skill training: DAgger of the motion-matching teacher into the skill network.

The skill network runs in the scenario and learns by cross-entropy to pick the teacher's code (soft
labels over neighbouring codes, :meth:`~quadinspect.rl.motion_matching.MotionMatchingTeacher.act_soft`);
the teacher drives a share β of the envs (:func:`dagger_beta`), so the student learns on the states its
own choices lead to while teacher-driven envs keep walking states in every batch. The last rollouts are
kept (:class:`~quadinspect.rl.sequence_replay.SequenceReplay`) and every update mixes them.

Why DAgger is ours: rsl-rl's ``Distillation`` regresses continuous actions (MSE/Huber) from a
policy-shaped teacher; here the label is a code index from a scripted, stateful teacher and the loss
is a cross-entropy through a recurrent student.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.skill import TARGET_FEATURE_KEY, SkillModel
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.codebook_env import (
    AVERAGE_KEY,
    PRIMITIVE_KEY,
    CodebookEnv,
    apply_skill_weights,
    make_skill_model,
    read_skill_weights,
    teacher_for,
)
from quadinspect.rl.motion_matching import MotionMatchingTeacher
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
from quadinspect.rl.sequence_replay import SequenceReplay
from quadinspect.rl.skill_config import SkillPriorConfig, SkillTrainConfig
from quadinspect.rl.stage import stage_finished
from quadinspect.rl.stall import StallWatch
from quadinspect.tasks.navigation import NavigationEnv


def dagger_beta(iteration: int, cfg: SkillPriorConfig) -> float:
    """Share of envs the teacher drives at ``iteration``: 1 → ``beta_min`` linearly over ``beta_iterations``
    (0: ``beta_min`` from the start, for a student that already walks)."""
    if cfg.beta_iterations <= 0:
        return cfg.beta_min
    return max(cfg.beta_min, 1.0 - iteration / cfg.beta_iterations)


@dataclass
class _Prior:
    """Everything one prior stage holds while it runs."""

    env: CodebookEnv
    teacher: MotionMatchingTeacher
    student: SkillModel
    opt: torch.optim.Optimizer
    gen: torch.Generator
    replay: SequenceReplay
    cfg: SkillPriorConfig
    driven: torch.Tensor | None = None
    """[N] bool: the envs the teacher drives (:attr:`SkillPriorConfig.driver_switch` says when it is drawn)."""
    average: SkillModel | None = None
    """Polyak average of ``student`` (``cfg.ema_decay`` > 0), checkpointed as ``average_state_dict``."""
    stall: StallWatch | None = None
    """Watches student-driven envs for stalls (``cfg.stall_handover_s`` > 0)."""
    handover: torch.Tensor | None = None
    """[N] policy steps the teacher still drives an env that stalled."""
    stint_left: torch.Tensor | None = None
    """[N] policy steps left in each env's turn with the driver it has (``driver_switch="stint"``)."""


def polyak_update(average: torch.nn.Module, model: torch.nn.Module, decay: float) -> None:
    """``average ← decay·average + (1 − decay)·model`` on the parameters; buffers (the observation
    normaliser's statistics) are copied, since they are estimates of the data, not learnt weights."""
    with torch.no_grad():
        for a, m in zip(average.parameters(), model.parameters(), strict=True):
            a.lerp_(m, 1.0 - decay)
        for a, m in zip(average.buffers(), model.buffers(), strict=True):
            a.copy_(m)


def _rollout(p: _Prior, obs, beta: float) -> tuple[object, dict]:
    """One rollout of ``num_steps_per_env`` steps into the replay; returns the last observations and stats."""
    pc, env, n = p.cfg, p.env, p.env.num_envs
    torch.set_num_threads(ROLLOUT_THREADS)
    h0 = p.student.get_hidden_state()
    h0 = tuple(h.clone() for h in h0) if h0 is not None else None
    seq_obs, seq_label, seq_done = [], [], []
    st = {"success": 0, "fell": 0, "done": 0, "agree": 0.0, "agree_t": 0.0, "agree_s": 0.0, "v_err": 0.0}
    st["handovers"] = 0
    with torch.inference_mode():
        if p.driven is None or pc.driver_switch == "rollout":
            p.driven = torch.rand(n, generator=p.gen) < beta
        if pc.driver_switch == "stint" and p.stint_left is None:  # staggered, so turns end a few at a time
            p.stint_left = torch.randint(1, _stint_steps(p) + 1, (n,), generator=p.gen)
        for _ in range(pc.num_steps_per_env):
            driven = p.driven if p.handover is None else p.driven | (p.handover > 0)
            label, soft = p.teacher.act_soft(obs, env.env, max(pc.label_temperature, 1e-6), pc.label_scale)
            if pc.spin_label_weight != 1.0:
                soft = spin_weighted(soft, p.teacher.spinning, pc.spin_label_weight)
            s_code = p.student(obs, stochastic_output=False).reshape(-1).long()
            hit = (s_code == label).float()
            st["agree"] += float(hit.mean())
            st["agree_t"] += float(hit[driven].sum()) / max(int(driven.sum()), 1)
            st["agree_s"] += float(hit[~driven].sum()) / max(int((~driven).sum()), 1)
            # The normaliser learns here, as PPO's does later (it stayed at identity once, so PPO's first
            # updates moved every input the prior had been fit on).
            p.student.update_normalization(obs)
            seq_obs.append(obs.clone())
            seq_label.append(soft if pc.label_temperature > 0 else label)
            obs, _, done, ex = env.step(torch.where(driven, label, s_code)[:, None].float())
            seq_done.append(done.clone())
            p.student.reset(done)
            if pc.teacher_resync:
                p.teacher.resync(~driven)
            if p.stall is not None:
                stalled = p.stall.update(env.env.dist_hist[:, 0], env.env.episode_length_buf) & ~driven
                st["handovers"] += int(stalled.sum())
                p.handover = torch.where(
                    stalled, int(round(pc.stall_recover_s / env.env.dt)), (p.handover - 1).clamp(min=0)
                )
            if p.stint_left is not None:
                p.stint_left -= 1
                _end_turns(p, (p.stint_left <= 0).nonzero().flatten(), beta)
            if "done_ids" in ex:
                _count_student_episodes(st, ex, ~driven[ex["done_ids"]])
                p.teacher.reset(ex["done_ids"])
                _end_turns(p, ex["done_ids"], beta)
                if p.handover is not None:
                    p.handover[ex["done_ids"]] = 0
    rnn = p.student.rnn.rnn
    p.replay.add(seq_obs, seq_label, seq_done, h0, (rnn.num_layers, rnn.hidden_size))
    return obs, {k: v / pc.num_steps_per_env if k.startswith("agree") else v for k, v in st.items()}


def spin_weighted(soft: torch.Tensor, spinning: torch.Tensor, weight: float) -> torch.Tensor:
    """Soft labels [N, K] scaled by ``weight`` where ``spinning`` [N] (the others by 1), the weights
    rescaled to mean 1 over the batch. The weight rides on the label: cross-entropy to w·q is w times the
    cross-entropy to q (:attr:`SkillPriorConfig.spin_label_weight`)."""
    w = torch.where(spinning, weight, 1.0)
    return soft * (w / w.mean())[:, None]


def _stagger(p: _Prior, obs, beta: float) -> object:
    """Cut the first episodes at random ages up to ``stagger_s`` and roll out that long into the replay
    without updating (:attr:`SkillPriorConfig.stagger_s`); returns the last observations."""
    e, pc = p.env.env, p.cfg
    steps = max(1, int(round(pc.stagger_s / e.dt)))
    e.cut_episodes(torch.randint(1, steps + 1, (e.num_envs,), generator=p.gen))
    for _ in range(-(-steps // pc.num_steps_per_env)):
        obs, _ = _rollout(p, obs, beta)
    return obs


def _stint_steps(p: _Prior) -> int:
    """``stint_s`` in policy steps (at least one)."""
    return max(1, int(round(p.cfg.stint_s / p.env.env.dt)))


def _end_turns(p: _Prior, ids: torch.Tensor, beta: float) -> None:
    """Draw a new driver (the teacher with probability β) for the envs ``ids``, and start a full turn for
    them where turns have a length."""
    p.driven[ids] = torch.rand(len(ids), generator=p.gen) < beta
    if p.stint_left is not None:
        p.stint_left[ids] = _stint_steps(p)


def _count_student_episodes(st: dict, ex: dict, own: torch.Tensor) -> None:
    """Tally the episodes that just ended in student-driven envs."""
    st["done"] += int(own.sum())
    st["success"] += int((ex["done_success"] & own).sum())
    st["fell"] += int((ex["done_fell"] & own).sum())
    st["v_err"] += float(((ex["done_v_bar"] - ex["done_v_cmd"]).abs() * own).sum())


def _update(p: _Prior) -> float:
    """``epochs`` passes of cross-entropy over windows drawn from the replay; returns the mean loss."""
    torch.set_num_threads(UPDATE_THREADS)
    pc, total = p.cfg, 0.0
    for _ in range(pc.epochs):
        for chunk in p.replay.sample(p.env.num_envs, p.gen).chunk(pc.num_mini_batches):
            loss = _sequence_loss(p.student, *p.replay.batch(chunk))
            p.opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(p.student.parameters(), 1.0)
            p.opt.step()
            total += loss.item() / (pc.epochs * pc.num_mini_batches)
    return total


def _sequence_loss(
    student: SkillModel,
    obs: dict[str, torch.Tensor],
    label: torch.Tensor,
    done: torch.Tensor,
    h0: tuple[torch.Tensor, ...],
) -> torch.Tensor:
    """Cross-entropy over a batch of windows (``[T, B, …]``), replaying the LSTM from each window's stored
    initial state and zeroing it where an episode ended (truncated BPTT over the window). Perception and
    the FC layer see all T·B steps in one call; only the LSTM steps through time."""
    steps, batch = done.shape
    feats = student._features({k: v.flatten(0, 1) for k, v in obs.items()}).reshape(steps, batch, -1)
    h = tuple(x.clone() for x in h0)
    keep = (~done).float()[:, None, :, None]
    outs = []
    for t in range(steps):
        out, h = student.rnn.rnn(feats[t : t + 1], h)
        outs.append(out[0])
        h = tuple(x * keep[t] for x in h)
    logits = student.head(torch.cat(outs))
    return F.cross_entropy(logits, label.flatten(0, 1))  # hard indices or soft label distributions


def _row(it: int, env_steps: int, wall_s: float, beta: float, loss: float, st: dict, times: dict) -> dict:
    """The progress row of one iteration."""
    done = max(st["done"], 1)
    return {
        "iter": it,
        "env_steps": env_steps,
        "wall_s": wall_s,
        "beta": beta,
        "loss": loss,
        "agreement": st["agree"],
        "agreement_teacher_driven": st["agree_t"],
        "agreement_student_driven": st["agree_s"],
        "student_episodes": st["done"],
        "student_success_rate": st["success"] / done,
        "student_fall_rate": st["fell"] / done,
        "student_speed_error_mps": st["v_err"] / done,
        "stall_handovers": st["handovers"],
        **times,
    }


def _start(cfg: SkillTrainConfig, out: Path, resume: bool) -> tuple[_Prior, int, float, int]:
    """Build the env, teacher and student; resume networks and optimiser from the newest checkpoint
    (episodes and the replay restart). Returns (state, start iteration, wall offset, env-step offset)."""
    pc = cfg.prior
    if pc.spin_label_weight != 1.0 and (pc.label_temperature <= 0 or pc.spin_label_weight <= 0):
        raise QuadinspectError(
            f"prior.spin_label_weight {pc.spin_label_weight} needs soft labels (label_temperature > 0) and a "
            "positive weight"
        )
    torch.manual_seed(cfg.seed)
    env = CodebookEnv(
        NavigationEnv(dataclasses.replace(cfg.task, seed=cfg.seed)), load_primitive(cfg.primitive or None)
    )
    ckpt = newest_checkpoint(out / "checkpoints") if resume else None
    try:
        d = load_checkpoint(ckpt, ("student_state_dict", "iter")) if ckpt is not None else None
        if d is not None:
            start = d["student_state_dict"]
        else:  # read once, before the network is built: its columns follow the weights it starts from
            start = read_skill_weights(Path(pc.init_checkpoint)) if pc.init_checkpoint else None
        teacher = teacher_for(env.env, cfg.primitive or None, pc.teacher)
        # the target-feature columns are built with the network (not added by the load) wherever the
        # weights it starts from have them, so the optimiser's parameter order is the same on every resume
        features = pc.target_features or (start is not None and TARGET_FEATURE_KEY in start)
        student = make_skill_model(env.get_observations(), target_features=features)
        if d is None and start is not None:
            # no primitive check: DAgger relabels every step, so a network trained on another primitive
            # (a retrained vocabulary) is a fair start for its perception and memory
            apply_skill_weights(student, start, Path(pc.init_checkpoint))
    except BaseException:
        env.close()
        raise
    opt = torch.optim.Adam(_param_groups(student, pc))
    p = _Prior(
        env, teacher, student, opt, torch.Generator().manual_seed(cfg.seed + 7), SequenceReplay(pc.replay_rollouts), pc
    )
    if d is None:
        fresh_stage(out)
        p.average = copy.deepcopy(student) if pc.ema_decay > 0 else None
        _watch_stalls(p)
        return p, 0, 0.0, 0
    student.load_state_dict(d["student_state_dict"])
    env.env.restore_curriculum(d)
    if pc.ema_decay > 0:  # the average continues (or starts from the student where none was kept)
        p.average = copy.deepcopy(student)
        p.average.load_state_dict(d.get(AVERAGE_KEY, d["student_state_dict"]))
    opt.load_state_dict(d["optimizer_state_dict"])
    for g, want in zip(opt.param_groups, _param_groups(student, pc), strict=True):
        g["lr"] = want["lr"]  # a resumed run may change the learning rates from the command line
    _watch_stalls(p)
    return p, d["iter"], d["wall_s"], d["env_steps"]


def _param_groups(student: SkillModel, pc: SkillPriorConfig) -> list[dict]:
    """Adam's parameter groups: the network at ``learning_rate``, and its target-feature columns (where it
    has them) in a group of their own at ``target_features_lr``."""
    extra = list(student.target_fc.parameters()) if student.target_fc is not None else []
    rest = [q for q in student.parameters() if all(q is not e for e in extra)]
    groups = [{"params": rest, "lr": pc.learning_rate}]
    if extra:
        groups.append({"params": extra, "lr": pc.target_features_lr or pc.learning_rate})
    return groups


def _watch_stalls(p: _Prior) -> None:
    """Set up the stall hand-over where the config asks for one (episodes restart on resume, so it does)."""
    pc, e = p.cfg, p.env.env
    if pc.stall_handover_s > 0:
        p.stall = StallWatch(e.num_envs, int(round(pc.stall_handover_s / e.dt)), pc.stall_progress_m)
        p.handover = torch.zeros(e.num_envs, dtype=torch.long)


def train_skill_prior(cfg: SkillTrainConfig, resume: bool = False) -> Path | None:
    """Stage 1 (see the module docstring); returns the final prior checkpoint, None when stopped early."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}") / "prior"
    final = out / "prior.pt"
    if resume and stage_finished(final, cfg.prior.iterations):
        return final  # asking for more iterations continues from the newest periodic checkpoint
    pc = cfg.prior
    p, start, t_offset, steps_offset = _start(cfg, out, resume)
    stop = StopFlag()
    try:
        writer = tensorboard_writer(out / "tb")
        obs, n = p.env.get_observations(), p.env.num_envs
        t0 = time.time() - t_offset
        if pc.stagger_s > 0 and start < pc.iterations:
            obs = _stagger(p, obs, dagger_beta(start, pc))
        bar = progress_bar(pc.iterations, start, "skill prior")
        it = start
        while it < pc.iterations:
            beta = dagger_beta(it, pc)
            t_roll = time.time()
            obs, st = _rollout(p, obs, beta)
            t_upd = time.time()
            loss = _update(p)
            if p.average is not None:
                polyak_update(p.average, p.student, pc.ema_decay)
            times = {"rollout_s": t_upd - t_roll, "update_s": time.time() - t_upd}
            it += 1
            bar.update(1)
            env_steps = steps_offset + (it - start) * pc.num_steps_per_env * n
            row = _row(it, env_steps, time.time() - t0, beta, loss, st, times)
            log_iteration(out, writer, "prior", row)
            bar.set_postfix(loss=f"{loss:.3f}", agree=f"{st['agree']:.2f}", beta=f"{beta:.2f}")
            if checkpoint_due(it, pc.iterations, cfg.save_every):
                save_periodic(out, it, cfg.keep, _payload(p, cfg, it, row["wall_s"], env_steps))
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
                "student_state_dict": p.student.state_dict(),
                **_average(p),
                "config": config_to_dict(cfg),
                "obs_layout": p.env.env.layout,
                PRIMITIVE_KEY: p.env.primitive.fingerprint(),
                "iter": it,
            },
        )
        return final
    finally:
        stop.restore()
        p.env.close()


def _average(p: _Prior) -> dict:
    """The checkpoint entry of the Polyak average, where one is kept."""
    return {AVERAGE_KEY: p.average.state_dict()} if p.average is not None else {}


def _payload(p: _Prior, cfg: SkillTrainConfig, it: int, wall_s: float, env_steps: int) -> dict:
    """A periodic checkpoint's contents."""
    return {
        "student_state_dict": p.student.state_dict(),
        **_average(p),
        "optimizer_state_dict": p.opt.state_dict(),
        "iter": it,
        "wall_s": wall_s,
        "env_steps": env_steps,
        "config": config_to_dict(cfg),
        "obs_layout": p.env.env.layout,
        PRIMITIVE_KEY: p.env.primitive.fingerprint(),
        **p.env.env.curriculum_state(),
    }
