"""The primitive-level policy: a VQ-VAE from state to action (paper Sec. II.A.3, Sec. III.B, Fig. 2a).

encoder MLP [256, 256] : normalised (s^p, s^f) → z_e ∈ R^32
quantiser              : z_q = nearest of 256 codes (codebook 256 × 32), straight-through gradient
decoder MLP [128, 256, 256] : (z_q, normalised s^p) → action mean (12)

Reading of the paper: its text feeds the decoder z_q only. With z_q alone the vocabulary would be 256
fixed joint residuals, independent of the robot's state — a code could not mean "the next step of a
trot" from whatever pose the robot is in. We feed the decoder z_q together with the proprioceptive
state s^p (no reference), so at the skill level a code plus proprioception gives an action; this is
the reading the primitive issue asks to document (``decoder_sees_proprio`` switches it off).

The codebook is learned by exponential moving averages (van den Oord et al. 2017, App. A.1) with a
commitment loss on the encoder; codes unused for long are re-seeded from recent encoder outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
import torch.nn as nn
import torch.nn.functional as F


@dataclass(kw_only=True)
class VQVAEConfig:
    """Network sizes of Sec. III.B and the codebook learning rule."""

    encoder_hidden: tuple[int, ...] = (256, 256)
    code_dim: int = 32
    num_codes: int = 256
    decoder_hidden: tuple[int, ...] = (128, 256, 256)
    decoder_sees_proprio: bool = True
    """Decoder input = [z_q, s^p] (True, our reading) or z_q alone (the paper's text)."""
    activation: Literal["elu", "relu", "tanh"] = "elu"
    ema_decay: float = 0.99
    """EMA decay of code counts and sums."""
    commitment: float = 0.25
    """β of the commitment loss ‖z_e − sg(z_q)‖²."""
    dead_code_count: float = 0.03
    """A code whose EMA count (assignments per update, smoothed) falls below this is re-seeded."""


def mlp(sizes: list[int], activation: str = "elu") -> nn.Sequential:
    """Fully connected layers with ``activation`` between them (none after the last)."""
    act = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}[activation]
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def nearest_code(z: torch.Tensor, codebook: torch.Tensor) -> torch.Tensor:
    """Index of the nearest codebook row (Euclidean) for each row of ``z``."""
    d = z.square().sum(-1, keepdim=True) - 2.0 * z @ codebook.T + codebook.square().sum(-1)
    return d.argmin(-1)


class VQVAEPolicy(nn.Module):
    """Encoder + codebook + decoder, with the observation normaliser as buffers (exported with it)."""

    def __init__(self, cfg: VQVAEConfig, proprio_dim: int, reference_dim: int, action_dim: int = 12):
        super().__init__()
        self.cfg = cfg
        self.proprio_dim, self.reference_dim, self.action_dim = proprio_dim, reference_dim, action_dim
        obs_dim = proprio_dim + reference_dim
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.encoder = mlp([obs_dim, *cfg.encoder_hidden, cfg.code_dim], cfg.activation)
        dec_in = cfg.code_dim + (proprio_dim if cfg.decoder_sees_proprio else 0)
        self.decoder = mlp([dec_in, *cfg.decoder_hidden, action_dim], cfg.activation)
        self.register_buffer("codebook", torch.randn(cfg.num_codes, cfg.code_dim) * 0.1)
        self.register_buffer("ema_count", torch.ones(cfg.num_codes))
        self.register_buffer("ema_sum", self.codebook.clone())
        self.register_buffer("reseeded", torch.zeros((), dtype=torch.long))

    # --- pieces -----------------------------------------------------------------------------------------
    def normalize_proprio(self, proprio: torch.Tensor) -> torch.Tensor:
        p = self.proprio_dim
        return (proprio - self.obs_mean[:p]) / self.obs_std[:p]

    def encode(self, proprio: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
        """z_e ∈ R^D of raw (unnormalised) observations."""
        x = (torch.cat((proprio, reference), dim=-1) - self.obs_mean) / self.obs_std
        return self.encoder(x)

    def quantize(self, z_e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(z_q with a straight-through gradient to z_e, code indices)."""
        idx = nearest_code(z_e.detach(), self.codebook)
        z_q = self.codebook[idx]
        return z_e + (z_q - z_e).detach(), idx

    def decode(self, z_q: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        """Action mean from code vectors and raw proprioception."""
        x = torch.cat((z_q, self.normalize_proprio(proprio)), dim=-1) if self.cfg.decoder_sees_proprio else z_q
        return self.decoder(x)

    def penultimate(self, z_q: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        """Output of the decoder's last hidden layer (the features Fig. 8's t-SNE shows)."""
        x = torch.cat((z_q, self.normalize_proprio(proprio)), dim=-1) if self.cfg.decoder_sees_proprio else z_q
        return self.decoder[:-1](x)

    def forward(
        self, proprio: torch.Tensor, reference: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action mean, code index, z_e)."""
        z_e = self.encode(proprio, reference)
        z_q, idx = self.quantize(z_e)
        return self.decode(z_q, proprio), idx, z_e

    # --- codebook learning ------------------------------------------------------------------------------
    def commitment_loss(self, z_e: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        return self.cfg.commitment * F.mse_loss(z_e, self.codebook[idx].detach())

    @torch.no_grad()
    def ema_update(self, z_e: torch.Tensor, idx: torch.Tensor) -> None:
        """One EMA step of code counts and sums toward the encoder outputs assigned to each code."""
        k = self.cfg.num_codes
        onehot = F.one_hot(idx, k).to(z_e.dtype)
        decay = self.cfg.ema_decay
        self.ema_count.mul_(decay).add_(onehot.sum(0), alpha=1 - decay)
        self.ema_sum.mul_(decay).add_(onehot.T @ z_e, alpha=1 - decay)
        n = self.ema_count.sum()
        count = (self.ema_count + 1e-5) / (n + k * 1e-5) * n  # Laplace smoothing
        # Codes with (almost) no recent assignments keep their vector until re-seeded: dividing two
        # vanishing EMAs would drag them to the origin.
        live = self.ema_count > 1e-3
        self.codebook[live] = self.ema_sum[live] / count[live, None]

    @torch.no_grad()
    def reseed_dead_codes(self, z_e: torch.Tensor, generator: torch.Generator | None = None) -> int:
        """Move codes whose EMA count fell below ``dead_code_count`` onto random recent encoder outputs."""
        dead = (self.ema_count < self.cfg.dead_code_count).nonzero().flatten()
        if len(dead) == 0 or len(z_e) == 0:
            return 0
        pick = torch.randint(len(z_e), (len(dead),), generator=generator)
        self.codebook[dead] = z_e[pick]
        self.ema_sum[dead] = z_e[pick]
        self.ema_count[dead] = 1.0
        self.reseeded += len(dead)
        return len(dead)


def code_usage(idx: torch.Tensor, num_codes: int) -> tuple[int, float]:
    """(codes used at least once, perplexity exp(H)) of a batch of code indices."""
    counts = torch.bincount(idx.flatten(), minlength=num_codes).float()
    p = counts / counts.sum().clamp(min=1.0)
    h = -(p[p > 0] * p[p > 0].log()).sum()
    return int((counts > 0).sum()), float(h.exp())
