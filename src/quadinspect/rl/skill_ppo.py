"""Stage 2 of skill training: recurrent PPO over the codebook (rsl-rl), starting from the prior.

rsl-rl's PPO runs the skill network as actor (the categorical over codes is ours,
:class:`~quadinspect.policies.skill.CategoricalDistribution`) and critic; a cross-entropy pull toward the
teacher's code and a KL term to the frozen prior network, each decaying (:class:`PriorPull`), let the
reward take over from the teacher.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.skill import TARGET_FEATURE_KEY, CategoricalDistribution, SkillModel
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.codebook_env import (
    ACTOR_GROUPS,
    CRITIC_GROUPS,
    PRIMITIVE_KEY,
    CodebookEnv,
    PriorLogits,
    TeacherLabels,
    check_primitive,
    make_skill_model,
    teacher_for,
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
)
from quadinspect.rl.skill_config import SkillPPOConfig, SkillTrainConfig
from quadinspect.rl.stage import stage_finished
from quadinspect.tasks.navigation import NavigationEnv


class PriorPull:
    """PPO's pull toward the prior: ``ce_coef · CE(teacher code) + kl_coef · KL(π ‖ π_prior)``.

    Plugged into rsl-rl's PPO through the auxiliary-loss slot its symmetry extension uses (``augment_batch``
    + ``compute_loss`` + ``mirror_loss_coeff``): PPO adds ``mirror_loss_coeff · compute_loss(...)`` to its
    loss after the actor's forward pass on each mini-batch, which is exactly where the policy's log-probs
    over codes for the batch are available. (rsl-rl refuses symmetry for recurrent policies at
    construction, so the object is attached afterwards.) The teacher's code of every step travels in the
    rollout storage as the observation group ``teacher_code`` (:class:`TeacherLabels`), the frozen prior's
    log-probabilities as ``prior_logp`` (:class:`PriorLogits`). The weights are set per iteration; a term
    at 0 is not computed. ``means()`` returns each term's mean over the mini-batches since the last call.
    """

    use_data_augmentation = False
    use_mirror_loss = True
    mirror_loss_coeff = 1.0

    def __init__(self, ce_coef: float, kl_coef: float = 0.0):
        self.ce_coef, self.kl_coef = ce_coef, kl_coef
        self._sums, self._n = {"prior_ce": 0.0, "prior_kl": 0.0}, 0

    def augment_batch(self, batch, original_batch_size: int) -> None:
        """No augmentation: the batch is used as it is."""

    def compute_loss(self, actor: SkillModel, batch, original_batch_size: int) -> torch.Tensor:
        from rsl_rl.utils import unpad_trajectories

        log_probs = actor.output_distribution_params[0]
        log_probs = log_probs.reshape(-1, log_probs.shape[-1])

        def group(name: str) -> torch.Tensor:
            x = batch.observations[name]
            return unpad_trajectories(x, batch.masks) if batch.masks is not None else x

        loss = log_probs.new_zeros(())
        self._n += 1
        if self.ce_coef > 0:
            ce = F.nll_loss(log_probs, group("teacher_code").reshape(-1).long())
            self._sums["prior_ce"] += ce.item()
            loss = loss + self.ce_coef * ce
        if self.kl_coef > 0:
            prior = group("prior_logp").reshape(log_probs.shape)
            kl = (log_probs.exp() * (log_probs - prior)).sum(-1).mean()
            self._sums["prior_kl"] += kl.item()
            loss = loss + self.kl_coef * kl
        return loss

    def means(self) -> dict[str, float]:
        """Mean of each term over the mini-batches since the last call (then reset)."""
        out = {k: v / max(self._n, 1) for k, v in self._sums.items()}
        self._sums, self._n = dict.fromkeys(self._sums, 0.0), 0
        return out


def make_skill_ppo(env, ppo: SkillPPOConfig, target_features: bool = False):
    """rsl-rl PPO with the skill network as actor (categorical over codes; ``target_features``: with the
    target-feature columns, as the actor it starts from) and critic."""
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
            "target_features": target_features,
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


def kl_coef_at(iteration: int, cfg: SkillPPOConfig) -> float:
    """Weight of KL(π ‖ π_prior): ``kl_coef`` falling linearly to ``kl_coef_min`` over ``kl_decay_iterations``
    (constant when that is 0)."""
    if cfg.kl_decay_iterations <= 0:
        return cfg.kl_coef
    f = min(1.0, iteration / cfg.kl_decay_iterations)
    return cfg.kl_coef + f * (cfg.kl_coef_min - cfg.kl_coef)


def _initial_actor(prior: Path | None, pc: SkillPPOConfig, fingerprints: tuple[str, ...]) -> dict | None:
    """The actor weights a fresh run starts from — ``init_checkpoint``, else the prior — with a prior's
    logits divided by ``init_temperature`` (a PPO checkpoint's are used as they are); None without either."""
    path = Path(pc.init_checkpoint) if pc.init_checkpoint else prior
    if path is None:
        return None
    d = load_checkpoint(path)
    check_primitive(d, fingerprints, path)
    if "actor_state_dict" in d:
        return d["actor_state_dict"]
    if "head.weight" not in d.get("student_state_dict", {}):
        raise QuadinspectError(f"{path}: not a skill checkpoint (no skill network weights)")
    if not pc.init_temperature > 0:
        raise QuadinspectError(f"--ppo.init-temperature must be > 0, got {pc.init_temperature}")
    state = dict(d["student_state_dict"])
    for k in ("head.weight", "head.bias"):  # as sharpen_: the logits divided by the temperature
        state[k] = state[k] / pc.init_temperature
    return state


def _frozen_reference(obs, state: dict) -> SkillModel:
    """The starting policy as PPO's fixed reference, so KL(π ‖ π_prior) is 0 at the first update."""
    model = make_skill_model(obs)
    model.load_state_dict(state)
    return model


def _start(cfg: SkillTrainConfig, out: Path, prior: Path | None, resume: bool):
    """Env (with teacher labels / prior log-probabilities while those terms are on), PPO, the iteration/
    wall/step offsets of a resume, and whether the actor started from a policy (then the critic warms up
    first); a fresh run starts its actor from ``init_checkpoint`` or the prior."""
    pc = cfg.ppo
    if pc.kl_coef <= 0 < pc.kl_coef_min:
        raise QuadinspectError("--ppo.kl-coef-min needs --ppo.kl-coef > 0 (the KL term is built only then)")
    torch.manual_seed(cfg.seed + 11)
    base = CodebookEnv(
        NavigationEnv(dataclasses.replace(cfg.task, seed=cfg.seed + 11)), load_primitive(cfg.primitive or None)
    )
    try:
        initial = _initial_actor(prior, pc, base.primitive.code_fingerprints())
        env = base
        if pc.prior_coef > 0:
            env = TeacherLabels(env, teacher_for(base.env, cfg.primitive or None, cfg.prior.teacher))
        if pc.kl_coef > 0:
            if initial is None:
                raise QuadinspectError(
                    "--ppo.kl-coef needs the prior (run --stage prior first) or --ppo.init-checkpoint"
                )
            env = PriorLogits(env, _frozen_reference(base.get_observations(), initial))
        alg = make_skill_ppo(env, pc, target_features=initial is not None and TARGET_FEATURE_KEY in initial)
    except BaseException:
        base.close()
        raise
    pull = PriorPull(pc.prior_coef, pc.kl_coef)
    if pc.prior_coef > 0 or pc.kl_coef > 0:
        alg.symmetry = pull
    ckpt = newest_checkpoint(out / "checkpoints") if resume else None
    if ckpt is None:
        fresh_stage(out)
        if initial is not None:
            alg.get_policy().load_state_dict(initial)
        return base, env, alg, pull, (0, 0.0, 0), initial is not None
    d = load_checkpoint(ckpt, ("actor_state_dict", "iter"))
    alg.load(d, None, strict=True)
    base.env.restore_curriculum(d)  # a curriculum's levels go on where they were
    return base, env, alg, pull, (d["iter"], d["wall_s"], d["env_steps"]), initial is not None


def _rollout(env, alg, obs, steps: int) -> tuple[object, dict]:
    """Collect one PPO rollout and compute returns; returns the last observations and episode stats."""
    torch.set_num_threads(ROLLOUT_THREADS)
    st = {"done": 0, "success": 0, "fell": 0, "v_err": 0.0, "reward": 0.0, "level": None}
    with torch.inference_mode():
        for _ in range(steps):
            obs, rew, done, ex = env.step(alg.act(obs))
            alg.process_env_step(obs, rew, done, ex)
            st["reward"] += float(rew.mean()) / steps
            st["level"] = ex.get("curriculum_level", st["level"])
            if "done_ids" in ex:
                st["done"] += len(ex["done_ids"])
                st["success"] += int(ex["done_success"].sum())
                st["fell"] += int(ex["done_fell"].sum())
                ok = ex["done_success"]
                st["v_err"] += float((ex["done_v_bar"] - ex["done_v_cmd"]).abs()[ok].sum())
        alg.compute_returns(obs)
    return obs, st


def _row(it: int, env_steps: int, wall_s: float, st: dict, losses: dict, pull: PriorPull, frozen: bool) -> dict:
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
        "prior_coef": pull.ce_coef,
        "kl_coef": pull.kl_coef,
        "loss_value": losses["value"],
        "loss_surrogate": losses["surrogate"],
        "code_entropy": losses["entropy"],
        **pull.means(),
        **({"curriculum_level": st["level"]} if st["level"] is not None else {}),
    }


def train_skill_ppo(cfg: SkillTrainConfig, prior: Path | None, resume: bool = False) -> Path | None:
    """Stage 2 (see :class:`SkillPPOConfig`); returns the final checkpoint, None when stopped early."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}") / "ppo"
    final = out / "skill.pt"
    if resume and stage_finished(final, cfg.ppo.iterations):
        return final  # asking for more iterations continues from the newest periodic checkpoint
    pc = cfg.ppo
    base, env, alg, pull, (start, t_offset, steps_offset), warm_start = _start(cfg, out, prior, resume)
    stop = StopFlag()
    try:
        writer = tensorboard_writer(out / "tb")
        obs, n = env.get_observations(), env.num_envs
        t0 = time.time() - t_offset
        bar = progress_bar(pc.iterations, start, f"skill {cfg.task.scenario}")
        it = start
        while it < pc.iterations:
            pull.ce_coef, pull.kl_coef = prior_coef_at(it, pc), kl_coef_at(it, pc)
            obs, st = _rollout(env, alg, obs, pc.num_steps_per_env)
            torch.set_num_threads(UPDATE_THREADS)
            warmup = warm_start and it < pc.critic_warmup_iterations
            alg.get_policy().requires_grad_(not warmup)
            losses = alg.update()
            it += 1
            bar.update(1)
            env_steps = steps_offset + (it - start) * pc.num_steps_per_env * n
            row = _row(it, env_steps, time.time() - t0, st, losses, pull, warmup)
            log_iteration(out, writer, "skill", row)
            bar.set_postfix(succ=f"{row['success_rate']:.2f}", fell=f"{row['fall_rate']:.2f}")
            if checkpoint_due(it, pc.iterations, cfg.save_every):
                payload = {**alg.save(), "iter": it, "wall_s": row["wall_s"], "env_steps": env_steps}
                payload |= base.env.curriculum_state()
                save_periodic(
                    out,
                    it,
                    cfg.keep,
                    payload
                    | {
                        "config": config_to_dict(cfg),
                        "obs_layout": base.env.layout,
                        PRIMITIVE_KEY: base.primitive.fingerprint(),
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
                PRIMITIVE_KEY: base.primitive.fingerprint(),
                "iter": it,
            },
        )
        return final
    finally:
        stop.restore()
        env.close()
