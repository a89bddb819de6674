"""Checkpoint files: re-exported from :mod:`quadinspect.policies.checkpoint`, where they live so that
the frozen-primitive API (``policies``) reads them without importing the training stage."""

from __future__ import annotations

from quadinspect.policies.checkpoint import (
    load_checkpoint,
    newest_checkpoint,
    prune_checkpoints,
    rng_state,
    save_checkpoint,
    set_rng_state,
)

__all__ = ["load_checkpoint", "newest_checkpoint", "prune_checkpoints", "rng_state", "save_checkpoint", "set_rng_state"]
