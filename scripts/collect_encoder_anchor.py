"""Record the encoder anchor of a primitive fine-tune: the skill teachers' encoder inputs and latents.

    .venv/bin/python scripts/collect_encoder_anchor.py --out runs/enc_anchor.npz --scenario holes \\
        [--append] [--steps 1500] [--envs 32] [--seed 0] [--primitive FILE] [--speed-range LO HI] \\
        [--teacher.FIELD value …]

One scenario and one set of teacher rules per call (the rules each scenario's skill trains with);
``--append`` adds to an existing file of the same primitive. Then ``quadinspect train primitive …
--student-init <a primitive keeping those codes> --dagger.freeze-codebook --dagger.encoder-anchor FILE``
(see :mod:`quadinspect.rl.encoder_anchor`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import tyro

from quadinspect.fileio import ensure_dir, save_npz
from quadinspect.rl.encoder_anchor import collect_encoder_anchor, merge_encoder_anchors, read_encoder_anchor
from quadinspect.rl.motion_matching import MotionMatchingConfig


@dataclass
class Args:
    out: Path
    """The anchor file (.npz)."""
    scenario: str = "flat"
    append: bool = False
    """Add this collection to the samples already in ``out``."""
    steps: int = 1500
    """Policy steps (10 ms each)."""
    envs: int = 32
    seed: int = 0
    primitive: str | None = None
    """The primitive whose encoder the teachers were written for (default: shipped)."""
    speed_range: tuple[float, float] | None = None
    """Speed commands U(lo, hi) m/s (default: the task's)."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)


def main(a: Args) -> None:
    t0 = time.time()
    d = collect_encoder_anchor(a.scenario, a.teacher, a.steps, a.envs, a.seed, a.primitive, a.speed_range)
    if a.append and a.out.is_file():
        d = merge_encoder_anchors([read_encoder_anchor(a.out), d])
    ensure_dir(a.out.parent, "--out")
    save_npz(a.out, compressed=True, **d)  # atomic: a half-written anchor never takes the name
    print(f"wrote {a.out}: {len(d['latents'])} samples, {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main(tyro.cli(Args))
