"""The skill-level network (paper Sec. II.C.3, Sec. III.B, Fig. 2b): perception → codebook logits.

Exteroception arrives flattened (rsl-rl's storage handles 1-D observation groups) and is reshaped here:

* height map ``[L, W]`` and depth map ``[H, W]``: each through 4 conv2d layers — 1×1@4, 4×4@4, 2×2@4,
  2×2@1 (kernel@channels, stride 1, no padding, ELU between) — then flattened;
* 360° rays ``[R]``: a circular conv1d 4@4 (wrap-around padding: ray 0 and ray R−1 are neighbours)
  then three conv1d 4@4, 4@4, 4@1, flattened;
* l_t = the three embeddings concatenated; [s^p, s^c, l_t] → FC 256 → LSTM 32 → FC → 256 logits: a
  categorical distribution over the frozen primitive's codebook. A sampled index is decoded by the
  frozen primitive (:mod:`quadinspect.policies.primitive`) into joint targets.
* optional (``target_features``, off in the paper's network): three features of s^c — the unit vector
  toward the target and a proximity exp(−d / 1 m) (:func:`target_features`) — enter the same FC 256
  through their own bias-free columns. The normalised (x, y) of s^c carry the bearing only weakly
  near the target (normalised by a spread of metres), where the students miss it
  (``docs/skill_log.md``). The columns start at zero, so a checkpoint without them loads unchanged.

The value head (critic) is a second network of the same architecture with one output: it has its own
perception and LSTM, so value learning never perturbs the policy's features.

:class:`SkillModel` implements the model interface rsl-rl's ``PPO`` calls (forward with masks and
hidden states for recurrent mini-batches, log-prob, entropy, KL, normalisation); rsl-rl has no
categorical distribution, so :class:`CategoricalDistribution` adds one through its ``Distribution`` API.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.modules import EmpiricalNormalization
from rsl_rl.modules.distribution import Distribution
from rsl_rl.modules.rnn import RNN
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

EXTEROCEPTION: tuple[str, ...] = ("height_map", "depth", "rays")
"""Observation groups that go through the perception encoder; every other group is a flat vector."""
TARGET_FEATURE_KEY = "target_fc.weight"
"""State-dict key of the target-feature columns: a checkpoint holding it was trained with them."""
PROXIMITY_SCALE_M = 1.0
"""Length scale of the proximity feature exp(−d / scale): ≈ 1 within a metre of the target, ≈ 0 beyond 4 m."""


def target_features(command: torch.Tensor) -> torch.Tensor:
    """``[..., 3]`` from s^c ``[..., ≥2]`` (target x, y in the heading frame, m): cos and sin of the
    target's bearing and exp(−d / ``PROXIMITY_SCALE_M``), all bounded, so they need no normaliser."""
    xy = command[..., :2]
    d = torch.linalg.vector_norm(xy, dim=-1, keepdim=True)
    unit = xy / d.clamp(min=1e-3)
    return torch.cat((unit, torch.exp(-d / PROXIMITY_SCALE_M)), dim=-1)


class CategoricalDistribution(Distribution):
    """A categorical over ``num_codes`` codes; an action is the code index as a float ``[..., 1]``."""

    def __init__(self, output_dim: int, num_codes: int = 256) -> None:
        super().__init__(output_dim)
        self.num_codes = num_codes
        self._logits: torch.Tensor | None = None

    @property
    def input_dim(self) -> int:
        return self.num_codes

    def update(self, mlp_output: torch.Tensor) -> None:
        self._logits = mlp_output - mlp_output.logsumexp(-1, keepdim=True)

    def sample(self) -> torch.Tensor:
        assert self._logits is not None
        probs = self._logits.exp()
        idx = torch.multinomial(probs.reshape(-1, self.num_codes), 1).reshape(*probs.shape[:-1], 1)
        return idx.to(probs.dtype)

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return mlp_output.argmax(-1, keepdim=True).to(mlp_output.dtype)

    def as_deterministic_output_module(self) -> nn.Module:
        return _Argmax()

    @property
    def probs(self) -> torch.Tensor:
        assert self._logits is not None
        return self._logits.exp()

    @property
    def mean(self) -> torch.Tensor:
        return self.probs

    @property
    def std(self) -> torch.Tensor:
        """Not a spread of a continuous action: the perplexity exp(H) of the code distribution."""
        return self.entropy.exp()

    @property
    def entropy(self) -> torch.Tensor:
        assert self._logits is not None
        return -(self._logits.exp() * self._logits).sum(-1)

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        assert self._logits is not None
        return (self._logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        assert self._logits is not None
        return self._logits.gather(-1, outputs.long()).squeeze(-1)

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        old, new = old_params[0], new_params[0]
        return (old.exp() * (old - new)).sum(-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        pass


class _Argmax(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.argmax(-1, keepdim=True)


def _conv2d_stack(act: type[nn.Module]) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(1, 4, 1), act(), nn.Conv2d(4, 4, 4), act(), nn.Conv2d(4, 4, 2), act(), nn.Conv2d(4, 1, 2), act()
    )


class CircularConv1d(nn.Conv1d):
    """conv1d whose input wraps around (a ring of rays has no ends)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        k = self.kernel_size[0]
        left = (k - 1) // 2
        return super().forward(F.pad(x, (left, k - 1 - left), mode="circular"))


class PerceptionEncoder(nn.Module):
    """Height map, depth map and rays → l_t (Sec. III.B)."""

    def __init__(self, height_shape: tuple[int, int], depth_shape: tuple[int, int], num_rays: int):
        super().__init__()
        self.height_shape, self.depth_shape, self.num_rays = tuple(height_shape), tuple(depth_shape), num_rays
        self.height = _conv2d_stack(nn.ELU)
        self.depth = _conv2d_stack(nn.ELU)
        self.rays = nn.Sequential(
            CircularConv1d(1, 4, 4),
            nn.ELU(),
            nn.Conv1d(4, 4, 4),
            nn.ELU(),
            nn.Conv1d(4, 4, 4),
            nn.ELU(),
            nn.Conv1d(4, 1, 4),
            nn.ELU(),
        )
        with torch.no_grad():
            self.out_dim = self.forward(
                torch.zeros(1, self.height_shape[0] * self.height_shape[1]),
                torch.zeros(1, self.depth_shape[0] * self.depth_shape[1]),
                torch.zeros(1, num_rays),
            ).shape[-1]

    def forward(self, height: torch.Tensor, depth: torch.Tensor, rays: torch.Tensor) -> torch.Tensor:
        """Flattened inputs ``[..., L·W]``, ``[..., H·W]``, ``[..., R]`` (any leading dims) → ``[..., out_dim]``."""
        lead = height.shape[:-1]
        h = self.height(height.reshape(-1, 1, *self.height_shape)).flatten(1)
        d = self.depth(depth.reshape(-1, 1, *self.depth_shape)).flatten(1)
        r = self.rays(rays.reshape(-1, 1, self.num_rays)).flatten(1)
        return torch.cat((h, d, r), dim=-1).reshape(*lead, -1)


class SkillModel(nn.Module):
    """rsl-rl-compatible recurrent model: [s^p, s^c] (normalised) + perception → FC → LSTM → FC."""

    is_recurrent: bool = True

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        height_shape: tuple[int, int] = (17, 11),
        depth_shape: tuple[int, int] = (12, 16),
        num_rays: int = 72,
        fc_dim: int = 256,
        rnn_hidden_dim: int = 32,
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        target_features: bool = False,
    ) -> None:
        super().__init__()
        groups = obs_groups[obs_set]
        self.vector_groups = [g for g in groups if g not in EXTEROCEPTION]
        self.obs_groups = groups
        self.vec_dim = sum(obs[g].shape[-1] for g in self.vector_groups)
        self.obs_dim = self.vec_dim
        self.obs_normalization = obs_normalization
        self.obs_normalizer = EmpiricalNormalization(self.vec_dim) if obs_normalization else nn.Identity()
        self.perception = PerceptionEncoder(height_shape, depth_shape, num_rays)
        self.fc = nn.Sequential(nn.Linear(self.vec_dim + self.perception.out_dim, fc_dim), nn.ELU())
        self.target_fc: nn.Linear | None = None
        if target_features:
            self.enable_target_features()
        self.rnn = RNN(fc_dim, rnn_hidden_dim, 1, "lstm")
        if distribution_cfg is not None:
            dist_class, dist_cfg = resolve_class(distribution_cfg)
            self.distribution: Distribution | None = dist_class(output_dim, **dist_cfg)
            head_out = self.distribution.input_dim
        else:
            self.distribution = None
            head_out = output_dim
        self.head = nn.Linear(rnn_hidden_dim, head_out)
        if self.distribution is not None:  # near-uniform codes at the start
            nn.init.normal_(self.head.weight, std=0.01)
            nn.init.zeros_(self.head.bias)

    def enable_target_features(self) -> None:
        """Add the target-feature columns (zero: the network's output is unchanged until they learn)."""
        if self.target_fc is None:
            lin = self.fc[0]
            self.target_fc = nn.Linear(3, lin.out_features, bias=False)
            nn.init.zeros_(self.target_fc.weight)

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """As :meth:`nn.Module.load_state_dict`, and: a state with target-feature columns turns them on
        here; a state without them, loaded into a network that has them, leaves them at zero (a warm
        start from a checkpoint trained without them behaves exactly as that checkpoint)."""
        if TARGET_FEATURE_KEY in state_dict:
            self.enable_target_features()
        elif self.target_fc is not None:
            state_dict = {**state_dict, TARGET_FEATURE_KEY: torch.zeros_like(self.target_fc.weight)}
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    # --- rsl-rl model interface -------------------------------------------------------------------------
    def _features(self, obs: TensorDict) -> torch.Tensor:
        vec = self.obs_normalizer(torch.cat([obs[g] for g in self.vector_groups], dim=-1))
        per = self.perception(obs["height_map"], obs["depth"], obs["rays"])
        pre = self.fc[0](torch.cat((vec, per), dim=-1))
        if self.target_fc is not None:
            pre = pre + self.target_fc(target_features(obs["command"]))
        return self.fc[1](pre)

    def forward(
        self,
        obs: TensorDict,
        masks: torch.Tensor | None = None,
        hidden_state=None,
        stochastic_output: bool = False,
    ) -> torch.Tensor:
        latent = self.rnn(self._features(obs), masks, hidden_state).squeeze(0)
        out = self.head(latent)
        if self.distribution is not None:
            if stochastic_output:
                self.distribution.update(out)
                return self.distribution.sample()
            return self.distribution.deterministic_output(out)
        return out

    def logits(self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state=None) -> torch.Tensor:
        """Raw logits (updates the recurrent state in rollout mode, like :meth:`forward`)."""
        return self.head(self.rnn(self._features(obs), masks, hidden_state).squeeze(0))

    def reset(self, dones: torch.Tensor | None = None, hidden_state=None) -> None:
        self.rnn.reset(dones, hidden_state)

    def get_hidden_state(self):
        return self.rnn.hidden_state

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        self.rnn.detach_hidden_state(dones)

    @property
    def output_mean(self) -> torch.Tensor:
        return self.distribution.mean

    @property
    def output_std(self) -> torch.Tensor:
        return self.distribution.std

    @property
    def output_entropy(self) -> torch.Tensor:
        return self.distribution.entropy

    @property
    def output_distribution_params(self) -> tuple[torch.Tensor, ...]:
        return self.distribution.params

    def get_output_log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        return self.distribution.log_prob(outputs)

    def get_kl_divergence(self, old_params, new_params) -> torch.Tensor:
        return self.distribution.kl_divergence(old_params, new_params)

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            self.obs_normalizer.update(torch.cat([obs[g] for g in self.vector_groups], dim=-1))


def sharpen_(model: SkillModel, temperature: float) -> None:
    """Divide the model's code logits by ``temperature`` (in place, by scaling the last layer): < 1 makes
    sampling closer to the most likely code, > 1 flatter; the argmax is unchanged."""
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0, got {temperature}")
    with torch.no_grad():
        model.head.weight.div_(temperature)
        model.head.bias.div_(temperature)


def latent_mean_code(logits: torch.Tensor, codebook: torch.Tensor) -> torch.Tensor:
    """[N] the code nearest the expected code vector Σ_k p_k e_k under ``softmax(logits)`` ([N, K]; codebook
    [K, D]). The prior is fit to soft labels q_k ∝ exp(−‖z_e − e_k‖²/τ) around the teacher's latent z_e, so
    the expected code vector estimates z_e, and its nearest code is the teacher's; the argmax of a broad
    distribution instead flips between near-tied codes that may decode to different gaits. Measured worse
    than the argmax (``eval skill --decision``); a diagnostic."""
    mean = torch.softmax(logits, dim=-1) @ codebook
    return torch.cdist(mean, codebook).argmin(-1)


def action_mode_code(
    logits: torch.Tensor,
    decode: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    proprio: torch.Tensor,
    top: int = 32,
    sigma: float = 0.5,
) -> torch.Tensor:
    """[N] the code at the densest point of the policy's *action* distribution: of the ``top`` most
    likely codes, the one whose decoded action has the most probability mass within ≈ ``sigma`` of it
    (Gaussian kernel, in the decoder's action units). ``decode(codes [B], proprio [B, P]) → [B, 12]``
    is the frozen primitive's decoder, ``proprio`` [N, P] its raw input. Several codes may decode to
    nearly one action; the argmax takes the single most likely code even where a group of near-equal
    codes holds more mass on another gait."""
    n = logits.shape[0]
    top = min(top, logits.shape[-1])
    p, idx = torch.softmax(logits, dim=-1).topk(top, dim=-1)
    actions = decode(idx.reshape(-1), proprio.repeat_interleave(top, dim=0)).view(n, top, -1)
    kernel = torch.exp(-torch.cdist(actions, actions).square() / (2.0 * sigma**2))
    mass = (kernel * p[:, None, :]).sum(-1)
    return idx.gather(1, mass.argmax(-1, keepdim=True)).squeeze(1)


def transition_log_prior(counts: torch.Tensor, pseudo_count: float = 1.0) -> torch.Tensor:
    """[K, K] log P(next code | code) from counts of consecutive code pairs (row = the earlier code, e.g. a
    teacher's ``code_transitions`` in ``eval_raw.npz``), each row smoothed by ``pseudo_count`` per cell."""
    c = counts.double() + pseudo_count
    return (c / c.sum(-1, keepdim=True)).log().float()


def transition_code(logits: torch.Tensor, prev: torch.Tensor, log_prior: torch.Tensor, weight: float) -> torch.Tensor:
    """[N] argmax of log π(k) + ``weight`` · log P(k | previous code): the policy's choice tilted toward
    the code sequences the teacher emits (``prev`` [N], −1 at a trial's first step: no prior). A code is
    10 ms of one gait at one phase, and a student whose distribution is broad can flip to a code of
    another phase; this asks whether such flips cost arrivals (a diagnostic)."""
    score = torch.log_softmax(logits, dim=-1)
    has = prev >= 0
    if bool(has.any()):
        score[has] += weight * log_prior[prev[has]]
    return score.argmax(-1)
