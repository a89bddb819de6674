"""Configuration of skill training (``quadinspect train skill NAME``): the DAgger prior and PPO stages."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from quadinspect.rl.motion_matching import LabelScale, MotionMatchingConfig
from quadinspect.tasks.navigation import NavigationConfig


@dataclass(kw_only=True)
class SkillPriorConfig:
    """DAgger of the motion-matching teacher into the skill network."""

    iterations: int = 300
    num_steps_per_env: int = 24
    learning_rate: float = 1e-3
    epochs: int = 4
    """Passes per iteration: each draws as many windows as there are envs from the replay and fits them
    in ``num_mini_batches`` mini-batches (with ``replay_rollouts`` = 1: the rollout just collected)."""
    num_mini_batches: int = 4
    replay_rollouts: int = 16
    """Rollouts kept for the update (dataset aggregation, :mod:`quadinspect.rl.sequence_replay`);
    1 = on-policy DAgger, the rollout fit and dropped."""
    beta_iterations: int = 100
    """β (share of envs the teacher drives) falls linearly from 1 to ``beta_min`` over these iterations;
    0 = ``beta_min`` from the first iteration. Warm-started students need 0 with ``driver_switch=
    "episode"``: the first draw at β = 1 keeps every env on the teacher for its whole first episode (≈ 80
    iterations in holes), and fitting the teacher's states alone for that long broke the holes prior
    (16% of 50 held-out trials → 0% at iteration 75, 26 falls; holes v7)."""
    beta_min: float = 0.5
    """Floor of β: teacher-driven envs keep walking states in every batch. Without one (β → 0, no replay)
    the prior forgot them: the committed 225-iteration prior, run on teacher-driven flat episodes, picked
    the teacher's code 2% of the time and codes whose decoded action lay farther from the teacher's
    (1.91) than a random code's does (0.77, action units; measured by
    ``benchmarks/skill/prior_diagnosis.py``)."""
    driver_switch: Literal["rollout", "episode", "stint"] = "rollout"
    """When an env's driver (the teacher with probability β, else the student) is drawn: afresh every
    rollout of ``num_steps_per_env`` steps, so each episode is driven by both in turns of 0.24 s and the
    teacher keeps pulling the student's states back toward walking; ``"episode"``: at each episode start,
    so student-driven episodes are the student's alone, as in evaluation. Measured on holes from the
    shipped prior (16% of 50 held-out trials, seed 1): per episode, its training episodes fell in 53 of 53
    and the prior collapsed to 11 codes, 49 falls in 50 held-out trials after 50 iterations (lr 3e-4;
    holes v9); per rollout, 2–32% at iterations 100–200 (holes v6), although its mixed training episodes
    arrive far more often (60–80%) than the student alone does. ``"stint"``: every ``stint_s`` seconds
    of each env (staggered across envs) and at each episode start, in between the two."""
    stint_s: float = 3.0
    """Length of a driver's turn with ``driver_switch="stint"`` (s): long enough for a student-driven env
    to reach the states where the held-out student stalls (3 s crouched in a crawl zone,
    ``benchmarks/skill/holes_stalls.py``), short enough that the teacher soon drives it out again.
    Measured from the shipped holes prior (59.0% of 200), β = 0.5, lr 1e-4, 3 s turns: 50 held-out
    trials (seed 1) at 50 iterations 0% (50 falls, 13 codes in use), at 100 0% (39 falls; holes v14) —
    it collapses as whole-episode drivers do, so "rollout" stays the default."""
    teacher_resync: bool = False
    """Where the student drives, re-match the teacher's clip phase and anchor to the robot every step
    (:meth:`~quadinspect.rl.motion_matching.MotionMatchingTeacher.resync`), so each label is the code a
    teacher taking over there would pick; False: its clip clock runs on under the student, and after a
    long student turn its label is for a phase the robot is not in. Measured, the clock does not drift
    away: while the shipped holes skill drives, the following teacher's clip frame is 0.18–0.21 rad (RMS
    over the joints) from the robot's pose whether it matched 0.25 s or 8 s ago, the best-matching frame
    0.13–0.15 (``benchmarks/skill/label_drift.py``). And the resynced label teaches standing: a teacher
    anchored at the robot sees no lead to close (with 3 s turns: 26% of 50 held-out trials at 50
    iterations, 0% at 100 with 50 time-outs; holes v15; the teacher re-matching every step drives 8% of
    holes trials against 90%). Off by default."""
    stall_handover_s: float = 0.0
    """> 0: a student-driven env that got less than ``stall_progress_m`` nearer its target over this many
    seconds is driven by the teacher for ``stall_recover_s`` (:mod:`quadinspect.rl.stall`); meant for
    ``driver_switch="episode"``, whose student stints are long enough to stall. 0 = off. Measured from
    the shipped holes prior (59.0% of 200 held-out trials) with whole-episode drivers, β = 0.5, lr 1e-4,
    3 s: 743 hand-overs in 142 iterations, all 59 student-driven training episodes timed out, and at 50
    iterations the prior fell in 37 of 50 held-out trials (0% success, 64 codes), at 100 in 45 (holes v13) — the
    episode drivers still collapse it, hand-over or not."""
    stall_progress_m: float = 0.2
    stall_recover_s: float = 2.0
    stagger_s: float = 0.0
    """> 0: before the first update (of a fresh or a resumed stage) each env's first episode is cut short
    at a uniform random age up to this (s, :meth:`~quadinspect.tasks.navigation.NavigationEnv.cut_episodes`)
    and rollouts fill the replay for this long without updates, so training starts on episodes of every
    age. Without it all episodes start together, and an iteration covers 0.24 s of them: the first 50
    iterations fit only the first 12 s of every course, the replay a 3.8 s slice of it. Measured (20 s,
    lr 1e-4, 50 held-out trials, seed 1): from the holes v10 prior (62%) 64% at 50 iterations, where the
    same run without it scored 28% (holes v11; 32% with a larger replay, v12), then 48 / 28 / 62 / 66% at
    100–250 (holes v16); from the shipped cubes prior (62%) 74 / 68 / 72 / 72% at 50–200 (cubes v9),
    where three continuations without it scored 28–58% at 100–200; but from the shipped holes prior
    (66%) 38 / 44 / 20% at 50 / 75 / 100 (holes v17), so it does not always keep a warm start level.
    Off by default, so that older runs resume as they were trained."""
    label_temperature: float = 0.1
    """Soft labels: q_k ∝ exp(−‖z_e − e_k‖²/τ), τ = this × the batch's ``label_scale`` nearest-code
    distance; 0 = the teacher's code as a hard label. Measured on flat ground (256 envs): hard labels
    reached agreement 0.12 after 30 iterations; factor 1.0 made the labels nearly uniform (≈ 5.4 nats)
    and reached 0.16 after 75; 0.1 reached 0.29 after 250 — but that prior still does not walk to the
    target (0 of 30 held-out trials, argmax uses 15 codes and stands; sampled, it drifts at −0.2 m/s)."""
    label_scale: LabelScale = "mean"
    """Which statistic of the batch's nearest-code distances τ scales with (``soft_labels`` in
    ``rl/motion_matching.py``). "mean" (the default, every shipped skill's) is blown up by the few envs
    whose latent lies far from every code: on hurdles (G3 primitive, 64 envs, leap teacher) the mean
    was 5.8× the median at the median step and up to 217×, the labels' entropy 4.23 nats against 3.20 on
    flat (``benchmarks/skill/results/label_scale/``), and a prior warm-started from the flat skill fell
    to agreement 0.02 with a loss near ln 256 in 30 iterations. "median" ignores those envs; at the same
    temperature it is sharper everywhere (flat: top-code mass 0.46 against 0.19)."""
    spin_label_weight: float = 1.0
    """Steps where the teacher turns on the spot (a spin clip) weigh this much in the loss, the others 1
    (each rollout's weights rescaled to mean 1; needs soft labels). Why: the shipped flat skill, driving
    on slow commands (``benchmarks/skill/approach_probe.py``), times out circling the target 0.55–0.87 m
    away; there the teacher asks for a spin on 67% of the steps, the student picks its code on 2.6% and
    walks on at 0.48 m/s. Spins are a few per cent of the steps, so the plain loss barely sees them."""
    ema_decay: float = 0.0
    """Polyak average of the student's weights, ``avg ← d·avg + (1 − d)·student`` after every iteration
    (0 = off), checkpointed beside the student as ``average_state_dict`` (``eval skill --policy average``);
    the student itself keeps rolling out and learning. Tried because held-out success swung 10–15 points
    between checkpoints 25 iterations apart (holes v5: 16, 0, 2, 4% at 300–375), more than the 50-trial
    noise (±6 points). Measured (d = 0.98, 50 held-out trials, student / average): holes v6 100: 2 / 8%,
    200: 32 / 16%; holes v10 150: 50 / 40%, 300: 8 / 36% — it softens the dips but is not better on the
    whole, so it is off by default."""
    target_features: bool = False
    """Give the student's FC layer the target's bearing (unit vector) and proximity exp(−d / 1 m) as three
    more inputs (:func:`~quadinspect.policies.skill.target_features`), zero-initialised, so a warm start
    from a checkpoint without them starts as that checkpoint. Why: the students' largest holes failure is
    a near miss — they pass the target 0.5–1 m off, or stand by it facing away and walk off, where the
    teacher turns toward it (``benchmarks/skill/miss_trace.py``) — and the normalised (x, y) of s^c show
    the bearing only weakly there. Off by default: the paper's network has no such inputs."""
    target_features_lr: float = 1e-3
    """Learning rate of the target-feature columns (0 = ``learning_rate``). A warm start fine-tunes at
    1e-4, where Adam moves each new weight by ≈ 1e-4 a step: after 75 iterations (1200 steps) of holes v26
    the three columns had norms 0.03–0.28 against 1.9–6.3 for the command's own columns, too small to
    change a decision."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)
    init_checkpoint: str = ""
    """Start the student from this skill network (a ``prior.pt``, or a PPO ``skill.pt`` / ``model_N.pt``:
    its actor) instead of random weights, e.g. to refit a prior to a revised teacher or a retrained
    primitive (it may come from another one: the teacher relabels every step); the optimiser and β
    schedule start fresh."""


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
    critic_warmup_iterations: int = 30
    """A fresh run from the prior first trains only the critic for these iterations (the actor frozen):
    from a random critic, the first PPO updates wrecked the prior (sampled, it reached 26% of 50
    held-out flat trials; 100 PPO iterations later not one of ≈ 150 training episodes had arrived)."""
    init_temperature: float = 0.3
    """A fresh run from the prior divides the prior's logits by this (:func:`~quadinspect.policies.skill.
    sharpen_`): PPO samples its codes, and the prior's soft labels leave its distribution broad. The
    400-iteration flat prior on 50 held-out trials: argmax 46% success (4 falls), sampled at 1.0 26% (18
    falls), sampled at 0.3 48% (10 falls) (``eval skill --policy prior [--sample --temperature T]``)."""
    prior_decay_iterations: int = 500
    """The pull falls linearly to zero over these iterations."""
    kl_coef: float = 0.0
    """Initial weight of KL(π ‖ π_prior), the policy's divergence from the frozen prior network (sharpened
    by ``init_temperature``, so the term starts at 0). Unlike the teacher pull it leaves π free wherever
    the prior is unsure and only penalises mass on codes the prior rules out. 0 = off."""
    kl_decay_iterations: int = 0
    """The KL weight falls linearly to ``kl_coef_min`` over these iterations; 0 = constant."""
    kl_coef_min: float = 0.0
    init_checkpoint: str = ""
    """Start the actor from this skill checkpoint instead of the run's own prior: a PPO checkpoint
    (``skill.pt``, ``model_N.pt``; its logits as they are) or a ``prior.pt`` (divided by
    ``init_temperature``) — e.g. a flat-ground skill for a scenario. The KL term's reference is this
    starting policy; the critic starts fresh (``critic_warmup_iterations`` apply)."""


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
