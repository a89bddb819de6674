"""Figures of a skill evaluation (paper Figs. 11–12), from ``eval.json`` + ``eval_raw.npz``.

* ``speed_trace.png`` — speed toward the target against the command over one trial (Fig. 11);
* ``codes.png`` — how often each codebook entry was chosen (Fig. 12);
* ``success_by_param.png`` — success rate against the speed command and each numeric scenario
  parameter (which commands, holes or hurdles are still too hard).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadinspect.fileio import save_figure  # noqa: E402
from quadinspect.terrain.rough import friction_margin  # noqa: E402

FRICTION_MARGIN_CAP = 6.0
"""μ / tan θ is drawn capped here: gentler hills (up to level ground's inf) share the last bin."""


def _save(fig, path: Path) -> Path:
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return path


def param_columns(trials: list[dict]) -> dict[str, list[float]]:
    """The per-trial values the success figure bins: the speed command, the foot friction, each numeric
    scenario parameter and, on courses with a hill (``slope_deg``), the friction margin μ / tan θ."""
    if not trials:
        return {}
    keys = sorted(
        k
        for k in trials[0]["params"]
        if k != "seed"
        and all(
            isinstance(t["params"].get(k), (int, float)) and not isinstance(t["params"].get(k), bool) for t in trials
        )
    )
    columns = {"speed command v* (m/s)": [t["speed_cmd_mps"] for t in trials]}
    with_friction = all("foot_friction" in t for t in trials)  # older records lack it
    if with_friction:
        columns["foot friction (-)"] = [t["foot_friction"] for t in trials]
    if with_friction and "slope_deg" in keys:
        margin = friction_margin([t["foot_friction"] for t in trials], [t["params"]["slope_deg"] for t in trials])
        columns[f"friction margin μ/tan θ (cap {FRICTION_MARGIN_CAP:g})"] = np.minimum(
            margin, FRICTION_MARGIN_CAP
        ).tolist()
    return columns | {k: [t["params"][k] for t in trials] for k in keys}


def skill_figures(directory: Path) -> list[Path]:
    """Write the evaluation's figures into ``directory`` (beside its ``eval.json``); returns their paths."""
    directory = Path(directory)
    doc = json.loads((directory / "eval.json").read_text())
    with np.load(directory / "eval_raw.npz") as z:
        counts, trace = z["code_counts"], z["trace"]
    out = []
    fig, ax = plt.subplots(figsize=(7, 3))
    if len(trace):
        ax.plot(trace[:, 0], trace[:, 1], label="speed toward target")
        ax.plot(trace[:, 0], trace[:, 2], "k--", label="command v*")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("m/s")
    ax.legend(fontsize=8)
    ax.set_title(f"{doc['scenario']}: speed over one trial")
    fig.tight_layout()
    out.append(_save(fig, directory / "speed_trace.png"))
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.bar(np.arange(len(counts)), counts / max(counts.sum(), 1), width=1.0)
    ax.set_xlabel("code index")
    ax.set_ylabel("share of steps")
    ax.set_title(f"{doc['scenario']}: code selection ({int((counts > 0).sum())} codes used)")
    fig.tight_layout()
    out.append(_save(fig, directory / "codes.png"))
    columns = param_columns(doc["per_trial"])
    if columns:
        trials = doc["per_trial"]
        fig, axes = plt.subplots(1, len(columns), figsize=(3.2 * len(columns), 3), squeeze=False)
        ok = np.array([t["success"] for t in trials], dtype=float)
        for ax, (k, col) in zip(axes[0], columns.items(), strict=True):
            v = np.array(col, dtype=float)
            edges = np.unique(np.quantile(v, np.linspace(0, 1, 6)))
            if len(edges) < 2:
                ax.set_title(f"{k} (constant)")
                continue
            b = np.clip(np.digitize(v, edges[1:-1]), 0, len(edges) - 2)
            rate = [ok[b == i].mean() if (b == i).any() else np.nan for i in range(len(edges) - 1)]
            ax.bar(0.5 * (edges[:-1] + edges[1:]), rate, width=np.diff(edges) * 0.9)
            ax.set_ylim(0, 1)
            ax.set_xlabel(k, fontsize=8)
        axes[0][0].set_ylabel("success rate")
        fig.suptitle(f"{doc['scenario']}: success by scenario parameter ({len(trials)} trials)")
        fig.tight_layout()
        out.append(_save(fig, directory / "success_by_param.png"))
    return out
