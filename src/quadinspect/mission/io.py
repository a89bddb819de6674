"""Atomic file writes for the mission outputs (the package's one helper: :mod:`quadinspect.fileio`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadinspect.fileio import read_json, write_json, write_text
from quadinspect.fileio import save_npz as _save_npz

__all__ = ["read_json", "save_npz", "write_json", "write_text"]


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    """Arrays as an uncompressed ``.npz`` at ``path``, atomically."""
    _save_npz(path, **arrays)
