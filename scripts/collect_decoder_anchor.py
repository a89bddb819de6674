"""Record the anchor of a primitive fine-tune: the shipped skills' states, codes and decoded actions.

    .venv/bin/python scripts/collect_decoder_anchor.py --out runs/anchor.npz [--scenarios flat holes cubes rough]
        [--steps 500] [--envs 64] [--seed 0] [--primitive FILE]

Then ``quadinspect train primitive … --student-init <that primitive> --dagger.freeze-codebook
--dagger.anchor runs/anchor.npz`` (see :mod:`quadinspect.rl.decoder_anchor`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadinspect.fileio import ensure_dir, save_npz
from quadinspect.rl.decoder_anchor import collect_anchor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scenarios", nargs="+", default=["flat", "holes", "cubes", "rough"])
    ap.add_argument("--steps", type=int, default=500, help="policy steps per scenario (10 ms each)")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--primitive", default=None, help="the primitive the skills were trained on (default: shipped)")
    a = ap.parse_args()
    t0 = time.time()
    d = collect_anchor(tuple(a.scenarios), a.steps, a.envs, a.seed, a.primitive)
    ensure_dir(a.out.parent, "--out")
    save_npz(a.out, compressed=True, **d)  # atomic: a half-written anchor never takes the name
    print(f"wrote {a.out}: {len(d['codes'])} samples, {len(np.unique(d['codes']))} codes, {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
