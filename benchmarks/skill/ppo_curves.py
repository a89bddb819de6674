"""Learning curves of skill PPO runs side by side (training episodes per window of iterations).

    .venv/bin/python benchmarks/skill/ppo_curves.py --out checkpoints/skill/flat_v2/ppo_curves.png \\
        "no KL=checkpoints/skill/flat_v2/ppo/progress.jsonl" \\
        "no KL, lr 1e-4=checkpoints/skill/flat_v2/ppo_lr1e-4_ent0/progress.jsonl" \\
        "KL to the prior=checkpoints/skill/flat_v2/ppo_kl/progress.jsonl"

Per window of ``--window`` iterations: the share of the training episodes that ended there which
arrived and which fell, the code entropy and KL(π ‖ π_prior). Early windows are biased toward short
episodes (every env starts at once), so read them against each other, not as success rates.
Prints the same numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def windows(rows: list[dict], width: int) -> list[dict]:
    """Episode-weighted arrival and fall shares, mean entropy and KL per window of iterations."""
    out = []
    last = max(r["iter"] for r in rows)
    for lo in range(0, last, width):
        rr = [r for r in rows if lo < r["iter"] <= lo + width]
        n = sum(r["episodes"] for r in rr)
        out.append(
            {
                "iter": lo + width,
                "episodes": n,
                "arrived": sum(r["success_rate"] * r["episodes"] for r in rr) / max(n, 1),
                "fell": sum(r["fall_rate"] * r["episodes"] for r in rr) / max(n, 1),
                "entropy": sum(r["code_entropy"] for r in rr) / len(rr),
                "kl": sum(r.get("prior_kl", 0.0) for r in rr) / len(rr),
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="LABEL=progress.jsonl")
    ap.add_argument("--window", type=int, default=25)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.4))
    doc = {}
    for spec in a.runs:
        label, path = spec.split("=", 1)
        rows = [json.loads(x) for x in Path(path).read_text().splitlines() if x.strip()]
        w = windows(rows, a.window)
        doc[label] = w
        it = [x["iter"] for x in w]
        for ax, key in zip(axes, ("arrived", "fell", "entropy", "kl"), strict=True):
            ax.plot(it, [x[key] for x in w], marker=".", label=label)
    for ax, title in zip(
        axes, ("arrived (share of ended episodes)", "fell", "code entropy (nats)", "KL(π ‖ prior)"), strict=True
    ):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("PPO iteration")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
