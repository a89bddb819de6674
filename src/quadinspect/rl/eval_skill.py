"""Evaluation of a skill: ``trials`` episodes, each in a freshly sampled scenario instance (Table III).

Scenario seeds are offset by :data:`EVAL_SEED_OFFSET` so no training run ever drew them; every trial
gets a new instance, speed command and friction. A trial succeeds when the root comes within ε of the
target before the time limit; ``avg_speed_mps`` is the mean over successful trials of the average
speed toward the target (d_0 − d_T) / T — the paper's v̄. The policy is the skill network (its most
likely code each step, or sampled with ``sample``) or, as a baseline, the blind motion-matching
teacher alone (``policy="teacher"``).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.shipped_skills import shipped_skill_path
from quadinspect.policies.skill import (
    action_mode_code,
    latent_mean_code,
    sharpen_,
    transition_code,
    transition_log_prior,
)
from quadinspect.rl.codebook_env import (
    AVERAGE_KEY,
    SKILL_WEIGHT_KEYS,
    CodebookEnv,
    load_skill_weights,
    make_skill_model,
    teacher_for,
)
from quadinspect.rl.motion_matching import MotionMatchingConfig
from quadinspect.tasks.navigation import CurriculumConfig, NavigationConfig, NavigationEnv

EVAL_SEED_OFFSET = 2_000_000_000


@dataclass(kw_only=True)
class SkillEvalConfig:
    trials: int = 200
    parallel: int = 50
    """Trials run at once (envs)."""
    seed: int = 1
    sample: bool = False
    """Sample codes from the categorical instead of taking the most likely one."""
    temperature: float = 1.0
    """With ``sample``: the logits are divided by this first (< 1 sharper; PPO's ``init_temperature``)."""
    decision: Literal["argmax", "latent_mean", "action_mode", "transition"] = "argmax"
    """Without ``sample``: the most likely code, or (a diagnostic) the code nearest the probability-weighted
    mean of the code vectors (:func:`~quadinspect.policies.skill.latent_mean_code`). Tried because two holes
    priors 50 iterations apart (8% and 62% of 50 held-out trials) agree on the argmax in only 56% of
    teacher-driven steps: their distributions are broad (entropy 4.6 nats against the labels' 2.7, top
    code 0.11). The mean is worse: the 62% prior scored 0% (18 falls, 32 time-outs; holes v10 350).
    ``action_mode``: of the ``--mode-top`` most likely codes, the one whose decoded action gathers the most
    probability within ``--mode-sigma`` (:func:`~quadinspect.policies.skill.action_mode_code`): the
    shipped holes skill 12% of 50 (13 falls) against 66% argmax, also a diagnostic."""
    transitions: str = ""
    """``transition``: an ``eval_raw.npz`` whose ``code_transitions`` (counts of consecutive code pairs,
    e.g. from a ``--policy teacher`` evaluation) give P(next code | code)
    (:func:`~quadinspect.policies.skill.transition_code`); a diagnostic."""
    transition_weight: float = 0.5
    """``transition``: weight of log P(next code | code) beside the policy's log-probability."""
    mode_top: int = 32
    """``action_mode``: codes considered (the most likely ones)."""
    mode_sigma: float = 0.5
    """``action_mode``: kernel width in the decoder's action units (× action_scale = rad of PD target)."""
    speed_range: tuple[float, float] | None = None
    """Draw the commanded speeds from this range (m/s) instead of the task's U(0.5, 3): one speed band's
    success, e.g. ``--speed-range 0.5 0.9`` for the slow commands."""
    trace_trial: int = 0
    """Trial whose speed is logged every step for the speed-vs-command figure."""
    hold_steps: int = 1
    """Apply a new code only every this many policy steps of a trial and hold it in between (the policy
    still sees every step): a diagnostic of whether the vocabulary tolerates a slower decision rate."""
    bearing_gain: float = 1.0
    """Show the network the target at this multiple of its true bearing (clamped to ±π, the distance
    kept): a diagnostic of whether the student under-steers (it turns at about half the teacher's yaw
    rate as it nears the target, ``benchmarks/skill/miss_trace.py``). 1 = the true command."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)
    """Rules of the motion-matching teacher (``--policy teacher``)."""
    any_primitive: bool = False
    """Decode the skill through ``--primitive`` even if it was trained on another one: a measurement of
    how a retrained vocabulary changes a skill (the result is not that skill's)."""
    level: float = 1.0
    """Scenario difficulty the trials are drawn at (:mod:`quadinspect.terrain.curriculum`): 1 = the full
    space (held-out evaluation, Table III); lower, a curriculum level's space — a diagnostic of what a
    policy does on easier courses (``eval.json`` records it)."""


def eval_task(task: NavigationConfig, cfg: SkillEvalConfig) -> NavigationConfig:
    """The task the trials run: ``cfg``'s seed and batch, a fresh held-out instance every trial, the full
    scenario space (no curriculum; at ``cfg.level`` < 1 that level's space, fixed), v* uniform over the
    speed range (no training focus) and ``cfg``'s speed range where it sets one."""
    if not (math.isfinite(cfg.level) and 0.0 <= cfg.level <= 1.0):
        raise QuadinspectError(f"--level must be in [0, 1], got {cfg.level}")
    fixed = CurriculumConfig(enabled=True, init_min_level=cfg.level, init_max_level=cfg.level, step=0.0)
    task = dataclasses.replace(
        task,
        num_envs=min(cfg.trials, cfg.parallel),
        seed=cfg.seed,
        world_refresh_prob=1.0,
        focus_speed_fraction=0.0,
        scenario_seed_offset=EVAL_SEED_OFFSET,
        curriculum=fixed if cfg.level < 1.0 else CurriculumConfig(),
    )
    if cfg.speed_range is not None:
        task = dataclasses.replace(task, speed_range=tuple(cfg.speed_range))
    return task


def evaluate_skill(
    task: NavigationConfig, cfg: SkillEvalConfig, checkpoint: Path | None, primitive: str | None, policy: str
) -> tuple[dict, dict]:
    """Run the trials; returns (``eval.json`` document, raw arrays for figures)."""
    if cfg.trials < 1 or cfg.parallel < 1 or cfg.hold_steps < 1 or cfg.mode_top < 1:
        raise QuadinspectError("--trials, --parallel, --hold-steps and --mode-top must be >= 1")
    if not cfg.mode_sigma > 0:
        raise QuadinspectError(f"--mode-sigma must be > 0, got {cfg.mode_sigma}")
    if not (math.isfinite(cfg.transition_weight) and cfg.transition_weight >= 0):
        raise QuadinspectError(f"--transition-weight must be a number >= 0, got {cfg.transition_weight}")
    if not (math.isfinite(cfg.bearing_gain) and cfg.bearing_gain > 0):
        raise QuadinspectError(f"--bearing-gain must be a positive number, got {cfg.bearing_gain}")
    task = eval_task(task, cfg)
    env = CodebookEnv(NavigationEnv(task), load_primitive(primitive))
    try:
        obs = env.get_observations()
        if policy == "teacher":
            model, teacher = None, teacher_for(env.env, primitive, cfg.teacher)
        else:
            check = None if cfg.any_primitive else env.primitive
            model, teacher = load_skill_policy(obs, checkpoint, policy, check, task.scenario), None
            if cfg.sample and cfg.temperature != 1.0:
                sharpen_(model, cfg.temperature)
        t0 = time.time()
        trials, code_hist, trace, transitions = _run_trials(env, obs, cfg, model, teacher)
        doc = _document(task, cfg, policy, trials, code_hist, time.time() - t0)
        raw = {
            "code_counts": code_hist.numpy(),
            "code_transitions": transitions.numpy(),
            "trace": np.array(trace).reshape(-1, 3),
        }
        return doc, raw
    finally:
        env.close()


def load_skill_policy(obs, checkpoint: Path | None, policy: str, primitive, scenario: str):
    """The skill network (``policy="skill"``: a PPO checkpoint's actor, else the prior it holds), the
    prior (``"prior"``: a prior checkpoint's student) or the Polyak average of that student the run kept
    (``"average"``, ``--prior.ema-decay``), in eval mode; without a checkpoint, the shipped skill of
    ``scenario``."""
    model = make_skill_model(obs)
    if checkpoint is None:
        if policy != "skill":
            raise QuadinspectError(
                f"--policy {policy} needs --checkpoint PRIOR.pt (the shipped skills are --policy skill)"
            )
        checkpoint = shipped_skill_path(scenario)
    keys = {"skill": SKILL_WEIGHT_KEYS, "average": (AVERAGE_KEY,)}.get(policy, ("student_state_dict",))
    trained = load_skill_weights(model, checkpoint, keys, primitive)
    if trained and trained != scenario:
        # Allowed (the flat skill on hurdles is a baseline), but an easy slip with a run folder's file.
        warnings.warn(f"{checkpoint}: a {trained} skill run on {scenario}", stacklevel=2)
    return model.eval()


def scaled_bearing(command: torch.Tensor, gain: float) -> torch.Tensor:
    """``command`` [N, 3] (target x, y in the heading frame, v*) with the target's bearing multiplied by
    ``gain`` (clamped to ±π) at the same distance."""
    d = command[:, :2].norm(dim=-1)
    b = (torch.atan2(command[:, 1], command[:, 0]) * gain).clamp(-math.pi, math.pi)
    return torch.stack([d * torch.cos(b), d * torch.sin(b), command[:, 2]], -1)


def _run_trials(
    env: CodebookEnv, obs, cfg: SkillEvalConfig, model, teacher
) -> tuple[list[dict], torch.Tensor, list, torch.Tensor]:
    """Step all envs until ``cfg.trials`` episodes ended; each env starts a new trial when its episode ends.
    Returns (per-trial records, code-use histogram, speed trace of ``cfg.trace_trial``, [256, 256] counts
    of consecutive code pairs within a trial, row = the earlier code)."""
    n = env.num_envs
    trials: list[dict] = []
    slot_trial = list(range(n))  # trial index each env is running
    next_trial = n
    params = [dict(p) for p in env.env.scenario_params]
    friction = np.array(env.env.sim.foot_friction, dtype=float)  # each trial's, drawn at its reset
    code_hist = torch.zeros(256, dtype=torch.long)
    transitions = torch.zeros(256 * 256, dtype=torch.long)
    prev = torch.full((n,), -1, dtype=torch.long)  # each env's last code in its trial (-1: none yet)
    age = torch.zeros(n, dtype=torch.long)  # policy steps into each env's trial (for hold_steps)
    held = torch.zeros(n, 1)
    trace: list[tuple[float, float, float]] = []
    codebook = env.primitive.codebook if cfg.decision == "latent_mean" else None
    log_prior = _transition_prior(cfg) if cfg.decision == "transition" and not cfg.sample else None
    torch.set_num_threads(1)
    with torch.inference_mode():
        while len(trials) < cfg.trials:
            if model is not None and cfg.bearing_gain != 1.0:  # the env builds a fresh obs every step
                obs["command"] = scaled_bearing(obs["command"], cfg.bearing_gain)
            if model is None:
                act = teacher.act(obs, env.env)[:, None].float()
            elif cfg.decision == "latent_mean" and not cfg.sample:
                act = latent_mean_code(model.logits(obs), codebook)[:, None].float()
            elif log_prior is not None:
                act = transition_code(model.logits(obs), prev, log_prior, cfg.transition_weight)[:, None].float()
            elif cfg.decision == "action_mode" and not cfg.sample:
                proprio = env.env.history.flat()
                act = action_mode_code(model.logits(obs), env.primitive.decode, proprio, cfg.mode_top, cfg.mode_sigma)
                act = act[:, None].float()
            else:
                act = model(obs, stochastic_output=cfg.sample)
            if cfg.hold_steps > 1:
                act = torch.where((age % cfg.hold_steps == 0)[:, None], act, held)
                held = act.clone()
            codes = act.reshape(-1).long()
            running = torch.tensor([t < cfg.trials for t in slot_trial])
            code_hist += torch.bincount(codes[running], minlength=256)
            pair = running & (prev >= 0)
            pairs = prev[pair] * 256 + codes[pair]  # flat (earlier, later) index; a bincount would allocate 64 k
            transitions.index_put_((pairs,), torch.ones_like(pairs), accumulate=True)
            obs, _, done, ex = env.step(act)
            prev = torch.where(done, -1, codes)
            age = torch.where(done, 0, age + 1)
            k = slot_trial.index(cfg.trace_trial) if cfg.trace_trial in slot_trial else -1
            if k >= 0 and not bool(done[k]):  # on its last step the env has already reset into the next trial
                e = env.env
                trace.append((float(e.episode_length_buf[k]) * e.dt, float(ex["v_along"][k]), float(e.v_cmd[k])))
            if "done_ids" not in ex:
                continue
            if model is not None:
                model.reset(done)
            else:
                teacher.reset(ex["done_ids"])
            for j, i in enumerate(ex["done_ids"].tolist()):
                if slot_trial[i] < cfg.trials:
                    trials.append(_trial_record(slot_trial[i], ex, i, j, params[i], float(friction[i])))
                slot_trial[i] = next_trial
                next_trial += 1
                params[i] = dict(env.env.scenario_params[i])
                friction[i] = float(env.env.sim.foot_friction[i])
    trials.sort(key=lambda r: r["trial"])
    return trials[: cfg.trials], code_hist, trace, transitions.reshape(256, 256)


def _transition_prior(cfg: SkillEvalConfig) -> torch.Tensor:
    """log P(next code | code) from ``cfg.transitions`` (clear errors for a missing or foreign file)."""
    path = Path(cfg.transitions)
    if not cfg.transitions or not path.is_file():
        raise QuadinspectError(f"--decision transition needs --transitions EVAL_RAW.npz, got {cfg.transitions!r}")
    with np.load(path) as raw:
        if "code_transitions" not in raw.files:
            raise QuadinspectError(f"{path} holds no code_transitions (written by eval skill since 2026-12-23)")
        counts = torch.from_numpy(raw["code_transitions"])
    if counts.shape != (256, 256):
        raise QuadinspectError(f"{path}: code_transitions must be 256 × 256, got {tuple(counts.shape)}")
    return transition_log_prior(counts)


def _trial_record(trial: int, ex: dict, env_id: int, j: int, params: dict, foot_friction: float) -> dict:
    """One ended trial: ``j`` indexes the ``done_*`` extras, ``env_id`` the per-env ones; ``foot_friction``
    is the trial's own (the simulator draws it at each reset, apart from the scenario's parameters)."""
    return {
        "trial": trial,
        "success": bool(ex["done_success"][j]),
        "fell": bool(ex["done_fell"][j]),
        "off_course": bool(ex["done_off_course"][j]),
        "timeout": bool(ex["time_outs"][env_id]),
        "avg_speed_mps": float(ex["done_v_bar"][j]),
        "speed_cmd_mps": float(ex["done_v_cmd"][j]),
        "distance_left_m": float(ex["done_distance_m"][j]),
        "closest_m": float(ex["done_closest_m"][j]),
        "duration_s": float(ex["done_duration_s"][j]),
        "foot_friction": foot_friction,
        "params": params,
    }


def _document(
    task: NavigationConfig,
    cfg: SkillEvalConfig,
    policy: str,
    trials: list[dict],
    code_hist: torch.Tensor,
    wall_s: float,
) -> dict:
    """The ``eval.json`` document (Table III's columns plus the per-trial records)."""
    ok = [r for r in trials if r["success"]]
    return {
        "scenario": task.scenario,
        "policy": policy,
        "trials": len(trials),
        "success_rate": len(ok) / len(trials),
        "avg_speed_mps": float(np.mean([r["avg_speed_mps"] for r in ok])) if ok else 0.0,
        "speed_cmd_mps": float(np.mean([r["speed_cmd_mps"] for r in ok])) if ok else 0.0,
        "falls": sum(r["fell"] for r in trials),
        "off_course": sum(r["off_course"] for r in trials),
        "timeouts": sum(r["timeout"] for r in trials),
        "codes_in_use": int((code_hist > 0).sum()),
        "teacher": dataclasses.asdict(cfg.teacher) if policy == "teacher" else None,
        "sampled": cfg.sample,
        "temperature": cfg.temperature if cfg.sample else None,
        "hold_steps": cfg.hold_steps,
        "bearing_gain": cfg.bearing_gain,
        "level": cfg.level,
        "speed_range_mps": list(task.speed_range),
        "decision": None if cfg.sample or policy == "teacher" else cfg.decision,
        "mode_sigma": cfg.mode_sigma if cfg.decision == "action_mode" and not cfg.sample else None,
        "transitions": (
            {"file": cfg.transitions, "weight": cfg.transition_weight}
            if cfg.decision == "transition" and not cfg.sample
            else None
        ),
        "wall_s": wall_s,
        "per_trial": trials,
    }
