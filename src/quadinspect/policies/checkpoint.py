"""Checkpoint files: written atomically, found by iteration, read with errors that name the file.

A checkpoint is a ``torch.save`` dict (rsl-rl's keys where they apply: ``actor_state_dict``,
``critic_state_dict``, ``optimizer_state_dict``, ``iter``) plus ours: ``config`` (the resolved config
as a plain dict), ``obs_layout``, RNG and environment state for an exact resume.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import torch

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import atomic_write

_MODEL_RE = re.compile(r"^model_(\d+)\.pt$")


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write ``payload`` to ``path`` through a temporary file and an atomic rename."""
    return atomic_write(path, lambda f: torch.save(payload, f))


def load_checkpoint(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """Read a checkpoint; a missing, truncated or foreign file raises QuadinspectError naming it."""
    path = Path(path)
    if not path.is_file():
        raise QuadinspectError(f"{path}: no such checkpoint file")
    try:
        d = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many kinds (pickle, zip, EOF, runtime) for a bad file
        raise QuadinspectError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(d, dict):
        raise QuadinspectError(f"{path}: not a quadinspect checkpoint (holds a {type(d).__name__})")
    missing = [k for k in required if k not in d]
    if missing:
        raise QuadinspectError(f"{path}: checkpoint lacks {missing} (written by another stage or tool?)")
    return d


def newest_checkpoint(directory: str | Path) -> Path | None:
    """The ``model_<iter>.pt`` with the highest iteration in ``directory`` (None if there is none)."""
    directory = Path(directory)
    if not directory.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _MODEL_RE.match(p.name))]
    return max(found)[1] if found else None


def prune_checkpoints(directory: str | Path, keep: int) -> None:
    """Delete all but the ``keep`` newest ``model_<iter>.pt`` files."""
    directory = Path(directory)
    found = sorted((int(m.group(1)), p) for p in directory.iterdir() if (m := _MODEL_RE.match(p.name)))
    for _, p in found[:-keep] if keep > 0 else []:
        p.unlink(missing_ok=True)


def rng_state() -> dict[str, Any]:
    """Torch's global RNG state (for an exact resume)."""
    return {"torch": torch.get_rng_state()}


def set_rng_state(d: dict[str, Any]) -> None:
    torch.set_rng_state(d["torch"])
