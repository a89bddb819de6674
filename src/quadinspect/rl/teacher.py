"""Stage 1 of the primitive recipe: the reference-residual MLP teacher, trained by rsl-rl's PPO.

The teacher's action is a residual on the *reference* pose and its critic sees privileged state, so
standing is easy from the first iteration (:mod:`quadinspect.rl.primitive` tells the whole recipe).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import time
from pathlib import Path
from typing import Any

import torch

from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint
from quadinspect.rl.primitive_config import PPOConfig, PrimitiveTrainConfig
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
from quadinspect.tasks.imitation import ImitationEnv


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
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the model architecture
        return PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu")


def load_teacher_actor(path: Path, env: ImitationEnv, ppo: PPOConfig) -> torch.nn.Module:
    """The teacher's actor (rsl-rl MLPModel) from its final checkpoint."""
    d = load_checkpoint(path, ("actor_state_dict",))
    alg = make_teacher(env, ppo)
    alg.get_policy().load_state_dict(d["actor_state_dict"])
    actor = alg.get_policy()
    actor.eval()
    return actor


def train_teacher(cfg: PrimitiveTrainConfig, resume: bool, stop: StopFlag) -> Path:
    """PPO of the reference-residual teacher; returns its final checkpoint path."""
    out = Path(cfg.out) / "teacher"
    final = out / "teacher.pt"
    if resume and stage_finished(final, cfg.teacher_iterations):
        return final
    task = dataclasses.replace(cfg.task, action_base="reference", seed=cfg.seed)
    torch.manual_seed(cfg.seed)
    env = ImitationEnv(task)
    try:
        alg = make_teacher(env, cfg.ppo)
        start, t_offset, steps_offset = _start_teacher(cfg, alg, env, out, resume)
        writer = tensorboard_writer(out / "tb")
        obs = env.get_observations()
        stats = EpisodeStats()
        n_steps = cfg.ppo.num_steps_per_env
        t0 = time.time() - t_offset
        bar = progress_bar(cfg.teacher_iterations, start, "teacher")
        it = start
        while it < cfg.teacher_iterations:
            obs, losses, timing = _teacher_iteration(alg, env, obs, stats, n_steps)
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
                _save_teacher_periodic(cfg, alg, env, out, it, row)
                obs = env.get_observations()
                if stop.requested:
                    break
        bar.close()
        writer.close()
        if it >= cfg.teacher_iterations:
            env_steps = steps_offset + (it - start) * n_steps * env.num_envs
            _save_teacher_final(cfg, alg, env, final, it, time.time() - t0, env_steps)
        return final
    finally:
        env.close()


def _start_teacher(
    cfg: PrimitiveTrainConfig, alg: Any, env: ImitationEnv, out: Path, resume: bool
) -> tuple[int, float, int]:
    """Fresh stage (optionally warm-started from ``cfg.teacher_init``) or the newest periodic checkpoint;
    returns the (iteration, wall seconds, env steps) the run continues from."""
    ckpt = newest_checkpoint(out / "checkpoints") if resume else None
    if ckpt is None:
        fresh_stage(out)
    if ckpt is None and cfg.teacher_init:
        init = load_checkpoint(cfg.teacher_init, ("actor_state_dict",))
        alg.get_policy().load_state_dict(init["actor_state_dict"])
        if "critic_state_dict" in init:
            alg.critic.load_state_dict(init["critic_state_dict"])
    if ckpt is None:
        return 0, 0.0, 0
    d = load_checkpoint(ckpt, ("actor_state_dict", "env_state", "iter"))
    alg.load(d, None, strict=True)
    env.load_state_dict(d["env_state"])
    torch.set_rng_state(d["rng"])
    return d["iter"], d["wall_s"], d["env_steps"]


def _teacher_iteration(
    alg: Any, env: ImitationEnv, obs: Any, stats: EpisodeStats, n_steps: int
) -> tuple[Any, dict, dict[str, float]]:
    """One PPO iteration: ``n_steps`` rollout steps per env (1 torch thread, the simulator workers own
    the other core), returns, the update (2 threads). Returns the next observation, losses, timing."""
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
    return obs, losses, {"collect": tu - tc, "update": time.time() - tu}


def _save_teacher_periodic(
    cfg: PrimitiveTrainConfig, alg: Any, env: ImitationEnv, out: Path, it: int, row: dict
) -> None:
    """A periodic checkpoint with the environment and RNG state of an exact resume."""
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
            "env_steps": row["env_steps"],
            "config": config_to_dict(cfg),
            "obs_layout": env.layout,
            "sampler_weights": env.sampler.weights.tolist(),
            "clip_names": env.ref.names,
        },
    )


def _save_teacher_final(
    cfg: PrimitiveTrainConfig, alg: Any, env: ImitationEnv, final: Path, it: int, wall_s: float, env_steps: int
) -> None:
    """The teacher's final checkpoint: the actor only (what the student stage reads)."""
    save_checkpoint(
        final,
        {
            "actor_state_dict": alg.get_policy().state_dict(),
            "config": config_to_dict(cfg),
            "obs_layout": env.layout,
            "iter": it,
            "wall_s": wall_s,
            "env_steps": env_steps,
        },
    )
