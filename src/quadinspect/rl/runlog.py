"""What every training loop of the package shares: threads, progress, logs, periodic checkpoints, stop.

Each stage writes into its own directory: ``progress.jsonl`` (one JSON row per iteration), ``tb/``
(TensorBoard, x axis = env steps), ``checkpoints/model_<iter>.pt`` (atomic, the newest ``keep``
kept) and its final file. SIGINT/SIGTERM stop a run at its next checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
from pathlib import Path
from typing import Any

from quadinspect.rl.checkpoint import prune_checkpoints, save_checkpoint

ROLLOUT_THREADS = 1
"""Torch threads while the simulator workers step (a second thread spins on the workers' core)."""
UPDATE_THREADS = int(os.environ.get("QUADINSPECT_UPDATE_THREADS", "2"))
"""Torch threads during the network update: 2 on an idle 2-core machine; set the environment variable
``QUADINSPECT_UPDATE_THREADS=1`` when anything else runs, because 2 threads collapse 10–40× under one
core of outside load (a skill-prior iteration went 5 s → 51–84 s), 1 thread only to ≈ 0.8×
(``../shared/facts.md``)."""


def config_to_dict(cfg: Any) -> dict:
    """A dataclass config as plain JSON-able data (tuples → lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def write_config(path: Path, cfg: Any) -> None:
    """The resolved config as YAML, written atomically."""
    import yaml

    from quadinspect.fileio import write_text

    write_text(path, yaml.safe_dump(config_to_dict(cfg), sort_keys=False))


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out |= _flatten(v, f"{prefix}.{k}" if prefix else str(k))
    return out


EXTENDS = ("iterations", "out")
"""Settings a resume is expected to change (more iterations; a run copied under a new name): not listed."""


def config_changes(path: Path, cfg: Any) -> list[str]:
    """``"field: saved → now"`` for every setting of ``cfg`` (but :data:`EXTENDS`) that differs from the
    run's saved config (``path``, a :func:`write_config` YAML; none when it is missing). Why: ``--resume``
    trains on the command line's config, so flags left off a resume command silently fall back to their
    defaults (a rough continuation lost its run's staggered starts and warm-start record that way)."""
    import yaml

    if not path.is_file():
        return []
    old = _flatten(yaml.safe_load(path.read_text()) or {})
    new = _flatten(yaml.safe_load(yaml.safe_dump(config_to_dict(cfg), sort_keys=False)))
    keys = [k for k in new | old if old.get(k) != new.get(k) and k.split(".")[-1] not in EXTENDS]
    return [f"{k}: {old.get(k, '(absent)')!r} → {new.get(k, '(absent)')!r}" for k in keys]


def write_run_config(out: Path, cfg: Any, resume: bool) -> None:
    """Write the run's ``config.yaml``; on a resume first warn with every setting that differs from the
    config the run was saved with (:func:`config_changes`)."""
    import warnings

    path = out / "config.yaml"
    changes = config_changes(path, cfg) if resume else []
    if changes:
        warnings.warn(
            f"--resume with a config that differs from {path} (repeat the run's flags to keep them): "
            + "; ".join(changes),
            stacklevel=2,
        )
    write_config(path, cfg)


class StopFlag:
    """SIGINT/SIGTERM → stop at the next checkpoint; a third signal interrupts at once."""

    def __init__(self) -> None:
        self.requested = 0
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, frame) -> None:
        self.requested += 1
        if self.requested >= 3:
            raise KeyboardInterrupt

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def tensorboard_writer(path: Path):
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(path))


def progress_bar(total: int, initial: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="it", dynamic_ncols=True, mininterval=5.0)


def log_iteration(out: Path, writer, tag: str, row: dict) -> None:
    """Append ``row`` to ``progress.jsonl`` and every numeric field to TensorBoard at ``row['env_steps']``."""
    append_row(out / "progress.jsonl", row)
    for k, v in row.items():
        if k != "iter" and isinstance(v, (int, float)):
            writer.add_scalar(f"{tag}/{k}", v, row["env_steps"])


def append_row(path: Path, row: dict) -> None:
    """Append one JSON line in a single write; a row left half-written by a killed run is cut off first,
    so a resumed run never glues its rows onto a broken one."""
    line = (json.dumps(row, allow_nan=True) + "\n").encode()
    with open(path, "ab+") as f:
        end = f.seek(0, os.SEEK_END)
        if end:
            f.seek(end - 1)
            if f.read(1) != b"\n":
                f.seek(0)
                data = f.read()
                f.truncate(data.rfind(b"\n") + 1)
        os.write(f.fileno(), line)


def checkpoint_due(it: int, total: int, save_every: int) -> bool:
    """Whether iteration ``it`` (1-based, after it ran) saves a periodic checkpoint."""
    return it % save_every == 0 or it == total


def save_periodic(out: Path, it: int, keep: int, payload: dict) -> None:
    """Write ``checkpoints/model_<it>.pt`` atomically and keep the newest ``keep``."""
    save_checkpoint(out / "checkpoints" / f"model_{it}.pt", payload)
    prune_checkpoints(out / "checkpoints", keep)


def fresh_stage(out: Path) -> None:
    """Start a stage from scratch: drop its periodic checkpoints, progress log and final file, so a later
    ``--resume`` can never pick up a checkpoint of an earlier, different run."""
    for p in (out / "checkpoints").glob("model_*.pt") if (out / "checkpoints").is_dir() else []:
        p.unlink()
    for name in ("progress.jsonl", "teacher.pt", "student.pt", "prior.pt", "skill.pt"):
        (out / name).unlink(missing_ok=True)
