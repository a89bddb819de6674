"""The skill level's environment side: codes in, joint targets out, and the teacher's labels.

:class:`CodebookEnv` is the rsl-rl ``VecEnv`` whose action is one code index per env, decoded by the
frozen primitive; :class:`TeacherLabels` adds the motion-matching teacher's code of every step as an
observation group (for PPO's pull toward the teacher) and :class:`PriorLogits` the frozen prior
network's log-probabilities over codes (for PPO's KL term); :func:`teacher_for` builds that teacher over
the clips the primitive tracks.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import torch
from tensordict import TensorDict

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import FrozenPrimitive, load_vqvae, shipped_primitive_path
from quadinspect.policies.skill import CategoricalDistribution, SkillModel
from quadinspect.rl.checkpoint import load_checkpoint
from quadinspect.rl.clip_bank import build_clip_bank, untracked_clips
from quadinspect.rl.motion_matching import MotionMatchingConfig, MotionMatchingTeacher
from quadinspect.tasks.imitation import ImitationConfig, load_clips
from quadinspect.tasks.navigation import NavigationEnv

ACTOR_GROUPS = ["proprio", "command", "height_map", "depth", "rays"]
CRITIC_GROUPS = [*ACTOR_GROUPS, "privileged"]


class _WrapsEnv:
    """A wrapper whose ``episode_length_buf`` is its inner env's (rsl-rl reads and randomises it)."""

    env: object

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value


class CodebookEnv(_WrapsEnv):
    """rsl-rl VecEnv over a :class:`NavigationEnv` whose action is one code index per env ``[N, 1]``."""

    def __init__(self, env: NavigationEnv, primitive: FrozenPrimitive):
        if primitive.proprio_dim != env.history.buf.shape[1] * env.history.buf.shape[2]:
            raise QuadinspectError(
                f"the primitive reads {primitive.proprio_dim} proprioceptive values; the task builds"
                f" {env.history.buf.shape[1] * env.history.buf.shape[2]} (history {env.cfg.history})"
            )
        self.env, self.primitive = env, primitive
        self.num_envs, self.num_actions, self.device = env.num_envs, 1, "cpu"
        self.cfg = env.cfg
        self.max_episode_length = env.max_episode_length

    def get_observations(self) -> TensorDict:
        return self.env.get_observations()

    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """PD targets of code indices ``[N]`` in the current state."""
        return self.primitive.joint_targets(codes, self.env.history.flat(), self.env.joint_pos)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        codes = actions.reshape(-1).round().long().clamp(0, self.primitive.num_codes - 1)
        obs, rew, done, extras = self.env.step_targets(self.decode(codes))
        extras["codes"] = codes
        return obs, rew, done, extras

    def close(self) -> None:
        self.env.close()


def make_skill_model(obs: TensorDict, critic: bool = False, target_features: bool = False) -> SkillModel:
    """The skill network (actor: logits over the 256 codes) or its critic (one value); ``target_features``
    adds the actor's target-feature columns (:func:`~quadinspect.policies.skill.target_features`; loading a
    checkpoint that has them adds them too)."""
    groups = {"actor": ACTOR_GROUPS, "critic": CRITIC_GROUPS}
    if critic:
        return SkillModel(obs, groups, "critic", 1)
    return SkillModel(
        obs,
        groups,
        "actor",
        1,
        distribution_cfg={"class_name": CategoricalDistribution, "num_codes": 256},
        target_features=target_features,
    )


SKILL_WEIGHT_KEYS: tuple[str, ...] = ("actor_state_dict", "student_state_dict")
PRIMITIVE_KEY = "primitive_fingerprint"
"""Skill checkpoints record :meth:`FrozenPrimitive.fingerprint` of the primitive they were trained on."""
AVERAGE_KEY = "average_state_dict"
"""A DAgger checkpoint's Polyak average of its student (``--prior.ema-decay``), beside ``student_state_dict``."""


def check_primitive(d: dict, fingerprints: tuple[str, ...], path: Path | str) -> None:
    """Refuse a skill checkpoint ``d`` trained on another primitive than the one in use, whose
    :meth:`~quadinspect.policies.primitive.FrozenPrimitive.code_fingerprints` are ``fingerprints`` (its
    own first, then those whose codebook it kept): the code indices would mean other motions
    (checkpoints older than the fingerprint pass unchecked)."""
    want = d.get(PRIMITIVE_KEY)
    if want is not None and want not in fingerprints:
        raise QuadinspectError(
            f"{path}: trained on the primitive with fingerprint {want}, the one in use is {fingerprints[0]} (its "
            "code indices mean other motions); pass --primitive with the primitive it was trained on"
        )


def read_skill_weights(
    path: Path, keys: tuple[str, ...] = SKILL_WEIGHT_KEYS, primitive: FrozenPrimitive | None = None
) -> dict:
    """The skill-network weights of checkpoint ``path``: the first of ``keys`` it holds (a PPO checkpoint's
    actor, a prior's student); a clear error when it holds none or was trained on another ``primitive``
    than the given one."""
    return _skill_state(load_checkpoint(path), path, keys, primitive)


def _skill_state(d: dict, path: Path, keys: tuple[str, ...], primitive: FrozenPrimitive | None) -> dict:
    """:func:`read_skill_weights` of the checkpoint ``d`` already read from ``path``."""
    if primitive is not None:
        check_primitive(d, primitive.code_fingerprints(), path)
    state = next((d[k] for k in keys if isinstance(d.get(k), dict)), None)
    if state is None:
        raise QuadinspectError(f"{path}: not a skill checkpoint (none of {list(keys)})")
    return state


def trained_scenario(d: dict) -> str | None:
    """The scenario a skill checkpoint ``d`` was trained in (its run config's ``task.scenario``), or None
    where it does not say."""
    task = d.get("config", {}).get("task", {})
    return task.get("scenario") if isinstance(task, dict) else None


def apply_skill_weights(model: SkillModel, state: dict, path: Path) -> None:
    """Load ``state`` (read from ``path``) into ``model``; a clear error when the weights do not fit."""
    try:
        model.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError, AttributeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise QuadinspectError(f"{path}: its weights do not fit the skill network of this task ({first[:200]})") from e


def load_skill_weights(
    model: SkillModel, path: Path, keys: tuple[str, ...] = SKILL_WEIGHT_KEYS, primitive: FrozenPrimitive | None = None
) -> str | None:
    """Load the skill-network weights of checkpoint ``path`` into ``model`` (:func:`read_skill_weights`,
    then :func:`apply_skill_weights`); returns the scenario it was trained in (:func:`trained_scenario`)."""
    d = load_checkpoint(path)
    apply_skill_weights(model, _skill_state(d, path, keys, primitive), path)
    return trained_scenario(d)


def teacher_for(
    env: NavigationEnv, primitive_path: str | None, cfg: MotionMatchingConfig | None = None
) -> MotionMatchingTeacher:
    """The motion-matching teacher over the library clips the primitive tracks (see
    :func:`~quadinspect.rl.motion_matching.untracked_clips`)."""
    cfg = cfg or MotionMatchingConfig()
    net, meta = load_vqvae(primitive_path)
    offsets = [max(1, round(o / env.dt)) for o in meta["task"]["ref_offsets_s"]]
    path = Path(primitive_path) if primitive_path else shipped_primitive_path()
    if not (path.parent / "eval.json").is_file():
        # Without it the teacher also drives the clips this primitive fails to track (the fast runs of
        # the shipped ones): a fast-command teacher score fell from 100% to 95% that way.
        warnings.warn(
            f"{path.parent / 'eval.json'} not found: the teacher uses every library clip, also those this "
            "primitive may not track (`quadinspect eval primitive --checkpoint FILE --out DIR` writes one)",
            stacklevel=2,
        )
    clips = load_clips(ImitationConfig())
    skip = untracked_clips(path.parent / "eval.json", cfg.min_primitive_success, [n for n, _ in clips])
    if not cfg.fast_runs:
        skip |= {n for n, c in clips if c.gait == "fast_run"}
    bank = build_clip_bank(clips, env.sim.robot, env.dt, exclude=skip | set(cfg.exclude_clips))
    return MotionMatchingTeacher(net, bank, env.num_envs, offsets, env.dt, cfg)


class TeacherLabels(_WrapsEnv):
    """Adds the teacher's code of every step to the observations (group ``teacher_code``, ``[N, 1]``)."""

    def __init__(self, env: CodebookEnv, teacher: MotionMatchingTeacher):
        self.env, self.teacher = env, teacher
        self.num_envs, self.num_actions, self.device = env.num_envs, env.num_actions, env.device
        self.cfg, self.max_episode_length = env.cfg, env.max_episode_length
        self._obs = self._label(env.get_observations())

    def _label(self, obs: TensorDict) -> TensorDict:
        e = self.env.env
        code = self.teacher.act(obs, e)
        obs["teacher_code"] = code[:, None].float()
        return obs

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor):
        obs, rew, done, extras = self.env.step(actions)
        if "done_ids" in extras:
            self.teacher.reset(extras["done_ids"])
        self._obs = self._label(obs)
        return self._obs, rew, done, extras

    def close(self) -> None:
        self.env.close()


class PriorLogits(_WrapsEnv):
    """Adds a frozen skill network's log-probabilities over the codes to the observations (group
    ``prior_logp``, ``[N, num_codes]``), its LSTM state reset with the episodes like the actor's."""

    def __init__(self, env, prior: SkillModel):
        self.env, self.prior = env, prior.eval().requires_grad_(False)
        self.num_envs, self.num_actions, self.device = env.num_envs, env.num_actions, env.device
        self.cfg, self.max_episode_length = env.cfg, env.max_episode_length
        self._obs = self._label(env.get_observations(), None)

    def _label(self, obs: TensorDict, done: torch.Tensor | None) -> TensorDict:
        with torch.inference_mode():
            if done is not None:
                self.prior.reset(done)
            obs["prior_logp"] = torch.log_softmax(self.prior.logits(obs), dim=-1).clone()
        return obs

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor):
        obs, rew, done, extras = self.env.step(actions)
        self._obs = self._label(obs, done)
        return self._obs, rew, done, extras

    def close(self) -> None:
        self.env.close()
