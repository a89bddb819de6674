"""Average the weights of several checkpoints of one DAgger run (a uniform "model soup").

    .venv/bin/python benchmarks/skill/checkpoint_soup.py OUT.pt RUN/prior/checkpoints/model_{250,300,350}.pt
    quadinspect eval skill holes --policy prior --checkpoint OUT.pt --trials 50 --seed 1 --out DIR

Neighbouring checkpoints of a run differ by 1–2% in weight norm yet score 20–40 points apart; a soup
tests whether the mean of the weights sits in a better, flatter place. Floating-point tensors of
``student_state_dict`` are averaged (the normaliser's std recomputed from its averaged variance); all
else is the last file's.
"""

from __future__ import annotations

import sys

import torch

from quadinspect.policies.checkpoint import load_checkpoint, save_checkpoint


def soup(files: list[str]) -> dict:
    """The last checkpoint of ``files`` with its student weights replaced by the mean over all of them."""
    docs = [load_checkpoint(f, required=("student_state_dict",)) for f in files]
    base = dict(docs[-1])
    avg = {}
    for k, v in base["student_state_dict"].items():
        if v.is_floating_point() and not k.endswith("count"):
            avg[k] = torch.stack([d["student_state_dict"][k] for d in docs]).mean(0)
        else:
            avg[k] = v
    if "obs_normalizer._var" in avg and "obs_normalizer._std" in avg:
        avg["obs_normalizer._std"] = avg["obs_normalizer._var"].sqrt()
    base["student_state_dict"] = avg
    base["soup_of"] = list(files)
    return base


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    save_checkpoint(sys.argv[1], soup(sys.argv[2:]))
    print(f"wrote {sys.argv[1]} (mean of {len(sys.argv) - 2} checkpoints)")
