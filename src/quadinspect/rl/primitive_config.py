"""Settings of ``quadinspect train primitive``: the run, the teacher's PPO and the student's DAgger."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from quadinspect.policies.vqvae import VQVAEConfig
from quadinspect.tasks.imitation import ImitationConfig


@dataclass(kw_only=True)
class PPOConfig:
    """rsl-rl PPO settings of the teacher."""

    num_steps_per_env: int = 24
    learning_rate: float = 3e-4
    """Fixed rate: rsl-rl's adaptive schedule drove it to its 1e-5 floor within ~6 iterations here."""
    schedule: Literal["fixed", "adaptive"] = "fixed"
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.0
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    desired_kl: float = 0.01
    actor_hidden: tuple[int, ...] = (256, 256, 256)
    critic_hidden: tuple[int, ...] = (256, 256, 256)
    init_std: float = 0.5
    """Initial action noise (in units of the action; × action_scale = rad)."""


@dataclass(kw_only=True)
class DAggerConfig:
    """Distillation of the teacher into the VQ-VAE student."""

    num_steps_per_env: int = 24
    buffer_size: int = 400_000
    """Samples kept (a ring; oldest overwritten)."""
    batch_size: int = 2048
    updates_per_iteration: int = 16
    learning_rate: float = 1e-3
    beta_iterations: int = 150
    """Iterations over which β (the share of envs driven by the teacher) falls from 1 to 0."""
    freeze_codebook: bool = False
    """Keep the codebook as it starts (no EMA update, no dead-code reseeding): with ``--student-init``,
    a primitive fine-tuned (e.g. onto inclined ground) keeps the code vectors the skill priors trained
    on choose from, so only how the decoder realises each code changes."""
    freeze_encoder: bool = False
    """Keep the encoder as it starts (with ``--student-init``): the skill teachers choose their codes
    through it, and an incline fine-tune that retrained it cost them their fast gaits (flat teacher at
    v* 2–3 m/s: 11 of 20 arrivals against 20 of 20; ``docs/skill_log.md``), while only the decoder
    needs to learn the new ground."""
    anchor: str = ""
    """An anchor file (:mod:`quadinspect.rl.decoder_anchor`: states the shipped skills visit, the actions
    the ``--student-init`` primitive decodes there): each update also regresses the decoder onto them, so
    the codes keep their meaning where the skills go. Needs ``freeze_codebook``."""
    anchor_weight: float = 1.0
    """Weight of the anchor regression against the imitation one (same batch size)."""
    encoder_anchor: str = ""
    """An encoder-anchor file (:mod:`quadinspect.rl.encoder_anchor`: the (s^p, reference) inputs the skill
    teachers encode, with the latents of a primitive whose codes ``--student-init`` keeps): each update
    also regresses the encoder onto them, so the teachers keep their code choices. Needs
    ``freeze_codebook``."""
    encoder_anchor_weight: float = 1.0
    """Weight of the encoder-anchor regression (latent MSE, same batch size)."""
    second_teacher: str = ""
    """A second imitation teacher (``teacher.pt``) that labels the envs playing ``second_teacher_clips``,
    the run's own teacher labelling the rest (:class:`~quadinspect.rl.student.ClipRoutedTeacher`): e.g. a
    specialist fine-tuned on the leaps alone. Why: one teacher fine-tuned on the whole library traded
    clips against each other as the hard ones joined (stage F2: Spirit40's leap 1 → 6 of 6, A1's 6 → 2,
    Laikago's run 6 → 0; ``docs/skill_log.md``, fourteenth session)."""
    second_teacher_clips: tuple[str, ...] = ()
    """Library clip names the ``second_teacher`` labels (each must be in the run's clip set)."""
    third_teacher: str = ""
    """A third specialist, as ``second_teacher``, for ``third_teacher_clips`` (none of them the second's):
    e.g. the leaps by one specialist and the fast runs by another, each trained on its clips alone."""
    third_teacher_clips: tuple[str, ...] = ()
    """Library clip names the ``third_teacher`` labels."""


@dataclass(kw_only=True)
class PrimitiveTrainConfig:
    """``quadinspect train primitive``: every field overridable from the command line."""

    out: str = "runs/primitive/default"
    """Run directory (config.yaml, teacher/ and student/ checkpoints, TensorBoard events)."""
    teacher_iterations: int = 900
    """PPO iterations of the teacher (256 envs × 24 steps ≈ 6k samples each)."""
    student_iterations: int = 400
    """DAgger iterations of the VQ-VAE student."""
    save_every: int = 50
    """Checkpoint period (iterations); a SIGINT/SIGTERM stops at the next checkpoint."""
    keep: int = 2
    """Checkpoints kept per stage."""
    teacher_init: str = ""
    """Warm start: a teacher checkpoint (``model_<iter>.pt`` or ``teacher.pt``) whose actor, critic and
    normaliser initialise a fresh teacher run — e.g. to grow the clip set without starting over.
    Only the network weights are taken (no optimiser, environment or RNG state)."""
    student_init: str = ""
    """Warm start: a primitive checkpoint (``student.pt``, the shipped ``primitive.pt``) whose VQ-VAE —
    encoder, codebook, decoder — initialises a fresh student run, so a primitive retrained on a larger
    library keeps its codes where the skill priors trained on the old one know them. Only the weights
    are taken; the optimiser and the DAgger buffer start fresh."""
    seed: int = 0
    task: ImitationConfig = field(default_factory=ImitationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dagger: DAggerConfig = field(default_factory=DAggerConfig)
    vqvae: VQVAEConfig = field(default_factory=VQVAEConfig)
