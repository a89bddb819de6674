"""Training a skill: the skill network picks codes, the frozen primitive turns them into joint targets.

Stage 1, **prior** (:mod:`quadinspect.rl.skill_prior`): DAgger from the motion-matching teacher
(:mod:`quadinspect.rl.motion_matching`) — a policy that already walks toward the target at the
commanded speed before any reward is seen (a categorical from scratch only jitters in place for
millions of steps, ``../shared/facts.md``).

Stage 2, **PPO** in the scenario (:mod:`quadinspect.rl.skill_ppo`), starting from the prior, with a
cross-entropy pull toward the teacher's code that decays to zero, so the reward takes over.

Configuration: :mod:`quadinspect.rl.skill_config`; environment side: :mod:`quadinspect.rl.codebook_env`.
"""

from __future__ import annotations

from pathlib import Path

from quadinspect.rl.codebook_env import (
    ACTOR_GROUPS,
    CRITIC_GROUPS,
    CodebookEnv,
    PriorLogits,
    TeacherLabels,
    make_skill_model,
    teacher_for,
)
from quadinspect.rl.runlog import write_run_config
from quadinspect.rl.skill_config import SkillPPOConfig, SkillPriorConfig, SkillTrainConfig
from quadinspect.rl.skill_ppo import PriorPull, kl_coef_at, make_skill_ppo, prior_coef_at, train_skill_ppo
from quadinspect.rl.skill_prior import dagger_beta, train_skill_prior

_teacher_for = teacher_for  # the name other modules used before the split

__all__ = [
    "ACTOR_GROUPS",
    "CRITIC_GROUPS",
    "CodebookEnv",
    "PriorLogits",
    "PriorPull",
    "SkillPPOConfig",
    "SkillPriorConfig",
    "SkillTrainConfig",
    "TeacherLabels",
    "dagger_beta",
    "kl_coef_at",
    "make_skill_model",
    "make_skill_ppo",
    "prior_coef_at",
    "teacher_for",
    "train_skill",
    "train_skill_ppo",
    "train_skill_prior",
]


def train_skill(cfg: SkillTrainConfig, resume: bool = False) -> dict:
    """Run the stages ``cfg.stage`` asks for; returns their checkpoint paths."""
    out = Path(cfg.out or f"runs/skill/{cfg.task.scenario}")
    out.mkdir(parents=True, exist_ok=True)
    write_run_config(out, cfg, resume)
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
