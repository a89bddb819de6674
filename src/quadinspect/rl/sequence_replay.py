"""A ring buffer of recent rollout windows for the skill prior's DAgger (dataset aggregation).

On-policy DAgger fits each rollout a few epochs and throws it away; the student then forgets the states
it no longer visits (the walking states, once β fell: see :class:`~quadinspect.rl.skill_config.
SkillPriorConfig`). Keeping the last ``capacity`` rollouts — windows ``[T, n_envs]`` of observations,
teacher labels and episode ends, each with the LSTM state it started from, as R2D2 stores them — lets
every gradient step see a mix of old and new states while staying close to the current policy.
Storage is preallocated on the first ``add`` (one slot per env per rollout) and overwritten in turn.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict


class SequenceReplay:
    """The last ``capacity`` rollouts, addressable per window (rollout slot × env)."""

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError("replay capacity must be >= 1 rollout")
        self.capacity = capacity
        self.obs: dict[str, torch.Tensor] = {}
        self.label: torch.Tensor | None = None
        self.done: torch.Tensor | None = None
        self.h0: tuple[torch.Tensor, ...] = ()
        self.n_envs = 0
        self.next_slot = 0
        self.filled = 0

    def add(
        self,
        obs: list[TensorDict],
        label: list[torch.Tensor],
        done: list[torch.Tensor],
        h0: tuple[torch.Tensor, ...] | None,
        hidden_shape: tuple[int, int],
    ) -> None:
        """Store one rollout: per-step observations ``[n, …]``, labels ``[n]`` or ``[n, K]``, dones ``[n]``,
        and the LSTM state ``(h, c)`` each ``[layers, n, H]`` at its start (None = zeros)."""
        t, n = len(obs), obs[0].batch_size[0]
        if not self.obs:
            self._allocate(obs[0], label[0], t, n, hidden_shape)
        if (t, n) != (self.done.shape[0], self.n_envs):
            raise ValueError(f"rollout of {t} steps × {n} envs; the buffer holds {self.done.shape[0]} × {self.n_envs}")
        rows = slice(self.next_slot * n, (self.next_slot + 1) * n)
        for k, buf in self.obs.items():
            buf[:, rows] = torch.stack([o[k] for o in obs])
        self.label[:, rows] = torch.stack(label)
        self.done[:, rows] = torch.stack(done)
        for buf, h in zip(self.h0, h0 if h0 is not None else (None,) * len(self.h0), strict=True):
            buf[:, rows] = 0.0 if h is None else h
        self.next_slot = (self.next_slot + 1) % self.capacity
        self.filled = min(self.filled + 1, self.capacity)

    def _allocate(self, obs: TensorDict, label: torch.Tensor, t: int, n: int, hidden_shape: tuple[int, int]) -> None:
        rows = self.capacity * n
        self.n_envs = n
        self.obs = {k: torch.zeros((t, rows, *v.shape[1:]), dtype=v.dtype) for k, v in obs.items()}
        self.label = torch.zeros((t, rows, *label.shape[1:]), dtype=label.dtype)
        self.done = torch.zeros((t, rows), dtype=torch.bool)
        layers, hidden = hidden_shape
        self.h0 = (torch.zeros(layers, rows, hidden), torch.zeros(layers, rows, hidden))

    @property
    def windows(self) -> int:
        """Number of stored windows."""
        return self.filled * self.n_envs

    def sample(self, count: int, generator: torch.Generator) -> torch.Tensor:
        """``count`` window indices drawn uniformly (without replacement) from the stored ones."""
        return torch.randperm(self.windows, generator=generator)[: min(count, self.windows)]

    def batch(
        self, idx: torch.Tensor
    ) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, tuple[torch.Tensor, ...]]:
        """The windows ``idx``: observations ``{group: [T, B, …]}``, labels ``[T, B(, K)]``, dones ``[T, B]``
        and their initial LSTM state (each ``[layers, B, H]``)."""
        return (
            {k: v[:, idx] for k, v in self.obs.items()},
            self.label[:, idx],
            self.done[:, idx],
            tuple(h[:, idx] for h in self.h0),
        )
