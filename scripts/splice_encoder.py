"""A primitive with another primitive's encoder: ``rest_from``'s codebook, decoder and metadata.

    .venv/bin/python scripts/splice_encoder.py --encoder-from checkpoints/primitive/v4_shipped/primitive.pt \\
        --rest-from checkpoints/primitive/incline_v3/primitive.pt --out runs/primitive/spliced.pt

Stage E of ``scripts/train_primitive.sh`` starts from it (see :func:`quadinspect.rl.encoder_anchor.splice_encoder`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from quadinspect.fileio import atomic_write, ensure_dir
from quadinspect.rl.encoder_anchor import splice_encoder


@dataclass
class Args:
    encoder_from: Path
    rest_from: Path
    out: Path


def main(a: Args) -> None:
    ckpt = splice_encoder(a.encoder_from, a.rest_from)
    ensure_dir(a.out.parent, "--out")
    atomic_write(a.out, lambda f: torch.save(ckpt, f))
    print(f"wrote {a.out}: the encoder of {a.encoder_from}, the rest of {a.rest_from}")


if __name__ == "__main__":
    main(tyro.cli(Args))
