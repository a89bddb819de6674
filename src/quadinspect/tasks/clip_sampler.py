"""Which clip a new imitation episode tracks: clips drawn in proportion to how badly each is tracked."""

from __future__ import annotations

import torch


class ClipSampler:
    """Chooses the clip of each new episode: weight = floor + (1 − score), score = EMA over finished
    episodes of (reward collected / steps the episode could have lasted) — falls and poor tracking
    both lower it."""

    def __init__(self, num_clips: int, floor: float, ema: float, generator: torch.Generator):
        self.score = torch.zeros(num_clips)
        self.floor, self.ema, self.gen = floor, ema, generator

    @property
    def weights(self) -> torch.Tensor:
        w = self.floor + (1.0 - self.score).clamp(min=0.0)
        return w / w.sum()

    def sample(self, n: int) -> torch.Tensor:
        return torch.multinomial(self.weights, n, replacement=True, generator=self.gen)

    def update(self, clip: torch.Tensor, score: torch.Tensor) -> None:
        for c, s in zip(clip.tolist(), score.tolist(), strict=True):  # a handful per step
            self.score[c] += self.ema * (s - self.score[c])

    def state_dict(self) -> dict:
        return {"score": self.score.clone()}

    def load_state_dict(self, d: dict) -> None:
        self.score.copy_(d["score"])
