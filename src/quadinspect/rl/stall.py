"""Stall detection for DAgger's teacher hand-over: an env that stopped getting nearer its target.

Why: a held-out holes student that stalls (crouched under or beside a rail, creeping back) arrives in 3
of 13 such episodes (seed 3; seed 4: 1 of 9), while the teacher taking over at the stall arrives in 11
of 13 (6 of 9; ``benchmarks/skill/holes_stalls.py``): the teacher's labels lead out of those states,
but with drivers drawn every rollout (0.24 s) a student-driven env almost never stays stuck for seconds
in training, so those states are missing from what the student learns on. With whole-episode drivers
the student meets them and the hand-over supplies the way out; measured, that student still collapsed
(:attr:`~quadinspect.rl.skill_config.SkillPriorConfig.stall_handover_s`), so the option is off.
"""

from __future__ import annotations

import torch


class StallWatch:
    """Ring of each env's distance to its target over the last ``window`` steps."""

    def __init__(self, num_envs: int, window: int, progress_m: float):
        if window < 1:
            raise ValueError(f"stall window must be >= 1 step, got {window}")
        self.window, self.progress_m = window, progress_m
        self.ring = torch.zeros(window, num_envs)
        self.t = 0

    def update(self, distance: torch.Tensor, age: torch.Tensor) -> torch.Tensor:
        """Record this step's distances ``[N]`` (m) after ``age`` ``[N]`` steps of each env's episode;
        returns [N] bool: got less than ``progress_m`` nearer over the last ``window`` steps. Only an
        episode older than the window can stall, so the entry compared is always its own (at the first
        steps of a run no entry exists for age 0; after a reset it would)."""
        oldest = self.ring[self.t % self.window].clone()  # written `window` steps ago
        self.ring[self.t % self.window] = distance
        self.t += 1
        return (age > self.window) & (oldest - distance < self.progress_m)
