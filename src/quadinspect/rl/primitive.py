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

The stages live in :mod:`quadinspect.rl.teacher` and :mod:`quadinspect.rl.student`, their settings in
:mod:`quadinspect.rl.primitive_config`; every name is importable from here as well.

Exact resume: at every checkpoint the environments are snapshotted and restored through the same path
(``ImitationEnv.load_state_dict``) whether or not the run continues in the same process, so a resumed
run equals an uninterrupted one of the same seed.
"""

from __future__ import annotations

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import ensure_dir, write_json
from quadinspect.rl.primitive_config import DAggerConfig, PPOConfig, PrimitiveTrainConfig
from quadinspect.rl.runlog import StopFlag, write_run_config
from quadinspect.rl.stage import EpisodeStats, stage_finished
from quadinspect.rl.student import make_student, primitive_payload, train_student
from quadinspect.rl.teacher import load_teacher_actor, make_teacher, train_teacher
from quadinspect.tasks.imitation import load_clips

__all__ = [  # the recipe's public names, wherever they live
    "DAggerConfig",
    "EpisodeStats",
    "PPOConfig",
    "PrimitiveTrainConfig",
    "load_teacher_actor",
    "make_student",
    "make_teacher",
    "primitive_payload",
    "train_primitive",
    "train_student",
    "train_teacher",
]


def train_primitive(cfg: PrimitiveTrainConfig, resume: bool = False) -> dict:
    """Run (or resume) the whole recipe; returns a summary dict (also written as ``train.json``)."""
    if cfg.teacher_iterations < 1 or cfg.student_iterations < 1:
        raise QuadinspectError("teacher_iterations and student_iterations must be >= 1")
    if cfg.save_every < 1:
        raise QuadinspectError(f"save_every must be >= 1, got {cfg.save_every}")
    load_clips(cfg.task)  # fail early, naming the clip, before any process is forked
    out = ensure_dir(cfg.out, "--out")
    write_run_config(out, cfg, resume)
    stop = StopFlag()
    try:
        teacher_done = resume and stage_finished(out / "teacher" / "teacher.pt", cfg.teacher_iterations)
        teacher = train_teacher(cfg, resume, stop)
        if not stage_finished(teacher, cfg.teacher_iterations):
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
