"""Atomic file writes: a killed mission never leaves a half-written ``mission.json`` or trajectory."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError

_UMASK = os.umask(0)
os.umask(_UMASK)


def _atomic(path: Path, write) -> None:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadinspectError(f"{path.parent}: cannot create directory ({e.strerror})") from None
    # Same directory as the target: os.replace is atomic only within one file system.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON (no NaN) at ``path``, atomically."""
    text = json.dumps(data, indent=1, allow_nan=False).encode()
    _atomic(path, lambda f: f.write(text + b"\n"))


def write_text(path: Path, text: str) -> None:
    """``text`` at ``path``, atomically."""
    _atomic(path, lambda f: f.write(text.encode()))


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    """Arrays as an uncompressed ``.npz`` at ``path``, atomically."""
    _atomic(path, lambda f: np.savez(f, **arrays))


def read_json(path: Path, what: str) -> dict:
    """A JSON object from ``path``, or a QuadinspectError naming the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise QuadinspectError(f"{path}: cannot read {what} ({e.__class__.__name__}: {e})") from None
    if not isinstance(data, dict):
        raise QuadinspectError(f"{path}: {what} must be a JSON object")
    return data
