"""Stage 2 of skill training: recurrent PPO over the codebook (rsl-rl), starting from the prior.

rsl-rl's PPO runs the skill network as actor (the categorical over codes is ours,
:class:`~quadinspect.policies.skill.CategoricalDistribution`) and critic; a cross-entropy pull toward the
teacher's code that decays to zero (:class:`PriorPull`) lets the reward take over from the teacher.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.skill import CategoricalDistribution, SkillModel, sharpen_
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.codebook_env import ACTOR_GROUPS, CRITIC_GROUPS, CodebookEnv, TeacherLabels, teacher_for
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
from quadinspect.rl.skill_config import SkillPPOConfig, SkillTrainConfig
from quadinspect.tasks.navigation import NavigationEnv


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


def prior_coef_at(iteration: int, cfg: SkillPPOConfig) -> float:
    """Weight of the pull toward the teacher: ``prior_coef`` falling linearly to 0 over ``prior_decay_iterations``."""
    return cfg.prior_coef * max(0.0, 1.0 - iteration / max(cfg.prior_decay_iterations, 1))


def _start(cfg: SkillTrainConfig, out: Path, prior: Path | None, resume: bool):
    """Env (with teacher labels while the pull is on), PPO, and the iteration/wall/step offsets of a resume;
    a fresh run starts its actor from the prior when one is given."""
    pc = cfg.ppo
    torch.manual_seed(cfg.seed + 11)
    base = CodebookEnv(
        NavigationEnv(dataclasses.replace(cfg.task, seed=cfg.seed + 11)), load_primitive(cfg.primitive or None)
    )
    try:
        env = (
            TeacherLabels(base, teacher_for(base.env, cfg.primitive or None, cfg.prior.teacher))
            if pc.prior_coef > 0
            else base
        )
        alg = make_skill_ppo(env, pc)
    except BaseException:
        base.close()
        raise
    pull = PriorPull(pc.prior_coef)
    if pc.prior_coef > 0:
        alg.symmetry = pull
    ckpt = newest_checkpoint(out / "checkpoints") if resume else None
    if ckpt is None:
        fresh_stage(out)
        if prior is not None:
            alg.get_policy().load_state_dict(load_checkpoint(prior, ("student_state_dict",))["student_state_dict"])
            sharpen_(alg.get_policy(), pc.init_temperature)
        return base, env, alg, pull, (0, 0.0, 0)
    d = load_checkpoint(ckpt, ("actor_state_dict", "iter"))
    alg.load(d, None, strict=True)
    return base, env, alg, pull, (d["iter"], d["wall_s"], d["env_steps"])


def _rollout(env, alg, obs, steps: int) -> tuple[object, dict]:
    """Collect one PPO rollout and compute returns; returns the last observations and episode stats."""
    torch.set_num_threads(ROLLOUT_THREADS)
    st = {"done": 0, "success": 0, "fell": 0, "v_err": 0.0, "reward": 0.0}
    with torch.inference_mode():
        for _ in range(steps):
            obs, rew, done, ex = env.step(alg.act(obs))
            alg.process_env_step(obs, rew, done, ex)
            st["reward"] += float(rew.mean()) / steps
            if "done_ids" in ex:
                st["done"] += len(ex["done_ids"])
                st["success"] += int(ex["done_success"].sum())
                st["fell"] += int(ex["done_fell"].sum())
                ok = ex["done_success"]
                st["v_err"] += float((ex["done_v_bar"] - ex["done_v_cmd"]).abs()[ok].sum())
        alg.compute_returns(obs)
    return obs, st


def _row(it: int, env_steps: int, wall_s: float, st: dict, losses: dict, coef: float, frozen: bool) -> dict:
    """The progress row of one PPO iteration."""
    return {
        "iter": it,
        "env_steps": env_steps,
        "wall_s": wall_s,
        "reward_per_step": st["reward"],
        "actor_frozen": frozen,
        "episodes": st["done"],
        "success_rate": st["success"] / max(st["done"], 1),
        "fall_rate": st["fell"] / max(st["done"], 1),
        "speed_error_mps": st["v_err"] / max(st["success"], 1),
        "prior_coef": coef,
        "loss_value": losses["value"],
        "loss_surrogate": losses["surrogate"],
        "code_entropy": losses["entropy"],
        "prior_ce": losses.get("symmetry", 0.0),
    }


def train_skill_ppo(cfg: SkillTrainConfig, prior: Path | None, resume: bool = False) -> Path | None:
    """Stage 2 (see :class:`SkillPPOConfig`); returns the final checkpoint, None when stopped early."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}") / "ppo"
    final = out / "skill.pt"
    if resume and final.is_file():
        return final
    pc = cfg.ppo
    base, env, alg, pull, (start, t_offset, steps_offset) = _start(cfg, out, prior, resume)
    stop = StopFlag()
    try:
        writer = tensorboard_writer(out / "tb")
        obs, n = env.get_observations(), env.num_envs
        t0 = time.time() - t_offset
        bar = progress_bar(pc.iterations, start, f"skill {cfg.task.scenario}")
        it = start
        while it < pc.iterations:
            pull.mirror_loss_coeff = prior_coef_at(it, pc)
            obs, st = _rollout(env, alg, obs, pc.num_steps_per_env)
            torch.set_num_threads(UPDATE_THREADS)
            warmup = prior is not None and it < pc.critic_warmup_iterations
            alg.get_policy().requires_grad_(not warmup)
            losses = alg.update()
            it += 1
            bar.update(1)
            env_steps = steps_offset + (it - start) * pc.num_steps_per_env * n
            row = _row(it, env_steps, time.time() - t0, st, losses, pull.mirror_loss_coeff, warmup)
            log_iteration(out, writer, "skill", row)
            bar.set_postfix(succ=f"{row['success_rate']:.2f}", fell=f"{row['fall_rate']:.2f}")
            if checkpoint_due(it, pc.iterations, cfg.save_every):
                payload = {**alg.save(), "iter": it, "wall_s": row["wall_s"], "env_steps": env_steps}
                save_periodic(
                    out, it, cfg.keep, payload | {"config": config_to_dict(cfg), "obs_layout": base.env.layout}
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
