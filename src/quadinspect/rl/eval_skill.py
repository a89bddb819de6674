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
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.checkpoint import load_checkpoint
from quadinspect.rl.codebook_env import CodebookEnv, make_skill_model, teacher_for
from quadinspect.rl.motion_matching import MotionMatchingConfig
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

EVAL_SEED_OFFSET = 2_000_000_000


@dataclass(kw_only=True)
class SkillEvalConfig:
    trials: int = 200
    parallel: int = 50
    """Trials run at once (envs)."""
    seed: int = 1
    sample: bool = False
    """Sample codes from the categorical instead of taking the most likely one."""
    trace_trial: int = 0
    """Trial whose speed is logged every step for the speed-vs-command figure."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)
    """Rules of the motion-matching teacher (``--policy teacher``)."""


def evaluate_skill(
    task: NavigationConfig, cfg: SkillEvalConfig, checkpoint: Path | None, primitive: str | None, policy: str
) -> tuple[dict, dict]:
    """Run the trials; returns (``eval.json`` document, raw arrays for figures)."""
    if cfg.trials < 1 or cfg.parallel < 1:
        raise QuadinspectError("--trials and --parallel must be >= 1")
    n = min(cfg.trials, cfg.parallel)
    task = dataclasses.replace(
        task, num_envs=n, seed=cfg.seed, world_refresh_prob=1.0, scenario_seed_offset=EVAL_SEED_OFFSET
    )
    env = CodebookEnv(NavigationEnv(task), load_primitive(primitive))
    try:
        obs = env.get_observations()
        if policy == "teacher":
            teacher = teacher_for(env.env, primitive, cfg.teacher)
            model = None
        else:
            if checkpoint is None:
                raise QuadinspectError("--checkpoint is required to evaluate a skill network")
            d = load_checkpoint(checkpoint, ("actor_state_dict",) if policy == "skill" else ("student_state_dict",))
            model = make_skill_model(obs)
            try:
                model.load_state_dict(d["actor_state_dict"] if "actor_state_dict" in d else d["student_state_dict"])
            except (RuntimeError, KeyError, TypeError, AttributeError) as e:
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise QuadinspectError(
                    f"{checkpoint}: its weights do not fit the skill network of this task ({first[:200]})"
                ) from e
            model.eval()
        trials: list[dict] = []
        slot_trial = list(range(n))  # trial index each env is running
        next_trial = n
        params = [dict(p) for p in env.env.scenario_params]
        codes = torch.zeros(0, dtype=torch.long)
        code_hist = torch.zeros(256, dtype=torch.long)
        trace: list[tuple[float, float, float]] = []
        t0 = time.time()
        torch.set_num_threads(1)
        with torch.inference_mode():
            while len(trials) < cfg.trials:
                if model is None:
                    e = env.env
                    codes = teacher.act(obs, e)
                    act = codes[:, None].float()
                else:
                    act = model(obs, stochastic_output=cfg.sample)
                    codes = act.reshape(-1).long()
                running = torch.tensor([t < cfg.trials for t in slot_trial])
                code_hist += torch.bincount(codes[running], minlength=256)
                obs, _, done, ex = env.step(act)
                if cfg.trace_trial in slot_trial:
                    k = slot_trial.index(cfg.trace_trial)
                    trace.append(
                        (
                            float(env.env.episode_length_buf[k]) * env.env.dt,
                            float(ex["v_along"][k]),
                            float(env.env.v_cmd[k]),
                        )
                    )
                if "done_ids" not in ex:
                    continue
                if model is not None:
                    model.reset(done)
                else:
                    teacher.reset(ex["done_ids"])
                for j, i in enumerate(ex["done_ids"].tolist()):
                    t = slot_trial[i]
                    if t < cfg.trials:
                        trials.append(
                            {
                                "trial": t,
                                "success": bool(ex["done_success"][j]),
                                "fell": bool(ex["done_fell"][j]),
                                "timeout": bool(ex["time_outs"][i]),
                                "avg_speed_mps": float(ex["done_v_bar"][j]),
                                "speed_cmd_mps": float(ex["done_v_cmd"][j]),
                                "params": params[i],
                            }
                        )
                    slot_trial[i] = next_trial
                    next_trial += 1
                    params[i] = dict(env.env.scenario_params[i])
        trials.sort(key=lambda r: r["trial"])
        trials = trials[: cfg.trials]
        ok = [r for r in trials if r["success"]]
        doc = {
            "scenario": task.scenario,
            "policy": policy,
            "trials": len(trials),
            "success_rate": len(ok) / len(trials),
            "avg_speed_mps": float(np.mean([r["avg_speed_mps"] for r in ok])) if ok else 0.0,
            "speed_cmd_mps": float(np.mean([r["speed_cmd_mps"] for r in ok])) if ok else 0.0,
            "falls": sum(r["fell"] for r in trials),
            "timeouts": sum(r["timeout"] for r in trials),
            "codes_in_use": int((code_hist > 0).sum()),
            "teacher": dataclasses.asdict(cfg.teacher) if policy == "teacher" else None,
            "wall_s": time.time() - t0,
            "per_trial": trials,
        }
        raw = {"code_counts": code_hist.numpy(), "trace": np.array(trace).reshape(-1, 3)}
        return doc, raw
    finally:
        env.close()
