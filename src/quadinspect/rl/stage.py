"""What the two stages of the primitive recipe share: episode statistics per iteration and whether a
stage already finished (its final checkpoint covers the iterations asked for)."""

from __future__ import annotations

from pathlib import Path

import torch

from quadinspect.rl.checkpoint import load_checkpoint


class EpisodeStats:
    """Per-iteration episode statistics from the env's ``extras``."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.done = 0
        self.terminated = 0
        self.score = 0.0
        self.reward = 0.0
        self.steps = 0

    def add(self, reward: torch.Tensor, extras: dict) -> None:
        self.reward += float(reward.sum())
        self.steps += reward.numel()
        if "done_clip" in extras:
            self.done += len(extras["done_clip"])
            self.terminated += int(extras["done_terminated"].sum())
            self.score += float(extras["done_score"].sum())

    def summary(self) -> dict[str, float]:
        return {
            "reward_per_step": self.reward / max(self.steps, 1),
            "episode_score": self.score / max(self.done, 1),
            "early_termination_rate": self.terminated / max(self.done, 1),
        }


def stage_finished(final: Path, iterations: int) -> bool:
    """A stage's final checkpoint exists and covers ``iterations`` (asking for more continues the run
    from its newest periodic checkpoint)."""
    if not final.is_file():
        return False
    return int(load_checkpoint(final).get("iter", iterations)) >= iterations
