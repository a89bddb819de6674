"""Figures of a primitive evaluation (paper Figs. 7–9), from the files ``eval primitive`` writes.

Reads ``eval.json`` and ``eval_raw.npz`` (code counts, decoder features with gait labels, simulated
feet and contacts, reference feet) from an evaluation directory, and optionally the training
``progress.jsonl`` files; writes PNGs next to them:

* ``per_clip.png`` — success rate, completion and joint error per clip;
* ``codebook_usage.png`` — how often each code was chosen, codes sorted by use;
* ``tsne.png`` — t-SNE of the decoder's penultimate-layer outputs coloured by gait (Fig. 8);
* ``gait_params.png`` — robot vs reference gait-parameter distributions (Fig. 9);
* ``learning_curves.png`` — score / reward against env steps and wall hours (teacher + student).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadinspect.errors import QuadinspectError  # noqa: E402
from quadinspect.fileio import save_figure  # noqa: E402
from quadinspect.motion.gait_stats import gait_statistics, plot_gait_comparison  # noqa: E402

GAIT_COLORS = {
    "walk": "tab:blue",
    "run": "tab:red",
    "backward": "tab:green",
    "spin": "tab:purple",
    "jump": "tab:orange",
    "spin_cw": "tab:pink",
    "high_step": "tab:cyan",
    "leap": "tab:brown",
    "high_leap": "tab:olive",
}


def _save(fig, path: Path) -> Path:
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return path


def per_clip_figure(doc: dict, path: Path) -> Path:
    names = list(doc["clips"])
    c = doc["clips"]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(8, 0.6 * len(names)), 4))
    ax.bar(x - 0.2, [c[n]["success_rate"] for n in names], 0.4, label="success rate")
    ax.bar(x + 0.2, [c[n]["completion"] for n in names], 0.4, label="completion")
    ax.set_ylim(0, 1.05)
    ax.axhline(0.9, color="k", lw=0.8, ls=":")
    ax2 = ax.twinx()
    ax2.plot(x, [c[n]["joint_error_rad"] for n in names], "kD", ms=4, label="joint error (rad)")
    ax2.set_ylabel("mean joint error (rad)")
    ax.set_xticks(x, names, rotation=60, ha="right", fontsize=8)
    ax.legend(loc="lower left", fontsize=8)
    ax2.legend(loc="lower right", fontsize=8)
    ax.set_title(f"Primitive tracking per clip ({doc['episodes_per_clip']} episodes each)")
    fig.tight_layout()
    return _save(fig, path)


def codebook_figure(counts: np.ndarray, path: Path) -> Path:
    order = np.argsort(-counts)
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.bar(np.arange(len(counts)), counts[order] / max(counts.sum(), 1), width=1.0)
    ax.set_xlabel("code (sorted by use)")
    ax.set_ylabel("share of steps")
    ax.set_title(f"Codebook usage: {int((counts > 0).sum())} of {len(counts)} codes in use")
    fig.tight_layout()
    return _save(fig, path)


def tsne_figure(features: np.ndarray, gaits: np.ndarray, path: Path, max_points: int = 3000, seed: int = 0) -> Path:
    """t-SNE of decoder features coloured by gait (scikit-learn)."""
    from sklearn.manifold import TSNE

    rng = np.random.default_rng(seed)
    if len(features) > max_points:
        pick = rng.choice(len(features), max_points, replace=False)
        features, gaits = features[pick], gaits[pick]
    emb = TSNE(
        n_components=2, perplexity=min(30.0, max(5.0, len(features) / 10)), random_state=seed, init="pca"
    ).fit_transform(features)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for g in sorted(set(gaits.tolist())):
        m = gaits == g
        ax.scatter(emb[m, 0], emb[m, 1], s=3, alpha=0.6, label=g, color=GAIT_COLORS.get(g))
    ax.legend(markerscale=4, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("t-SNE of the decoder's penultimate layer")
    fig.tight_layout()
    return _save(fig, path)


def pooled_gait_stats(feet: np.ndarray, contact: np.ndarray | None, fps: float, foot_radius: float) -> dict:
    """Gait statistics of many trajectories ``[N, T, 4, 3]`` (NaN after an episode ended), pooled."""
    pooled: dict | None = None
    for i in range(len(feet)):
        ok = np.isfinite(feet[i]).all(axis=(1, 2))
        t = int(ok.sum())
        if t < 10:
            continue
        s = gait_statistics(feet[i, :t], fps, 0.0, None if contact is None else contact[i, :t] > 0.5, foot_radius)
        if pooled is None:
            pooled = s
        else:
            for p, legs in s["samples"].items():
                for leg, vals in enumerate(legs):
                    pooled["samples"][p][leg].extend(vals)
    return pooled or gait_statistics(np.zeros((2, 4, 3)), fps, 0.0, np.ones((2, 4), bool), foot_radius)


def read_progress(path: Path) -> list[dict]:
    """The rows of a ``progress.jsonl``; a last line cut short by a killed run is left out, any other bad
    line is an error naming the file and line."""
    lines = path.read_text(errors="replace").splitlines()
    rows = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                break  # the row being written when the run was killed
            raise QuadinspectError(f"{path}: line {i + 1} is not a JSON row") from None
        if not isinstance(row, dict):
            raise QuadinspectError(f"{path}: line {i + 1} is not a JSON object")
        rows.append(row)
    return rows


def learning_curves_figure(progress: dict[str, Path], path: Path) -> Path | None:
    """Score and reward per step vs env steps and wall hours, one line per stage."""
    rows = {k: read_progress(p) for k, p in progress.items() if p.is_file()}
    rows = {k: v for k, v in rows.items() if v}
    if not rows:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    offset_steps, offset_wall = 0.0, 0.0
    for stage, r in rows.items():
        steps = np.array([x["env_steps"] for x in r]) + offset_steps
        wall = (np.array([x["wall_s"] for x in r]) + offset_wall) / 3600.0
        score = np.array([x["episode_score"] for x in r])
        rew = np.array([x["reward_per_step"] for x in r])
        axes[0].plot(steps / 1e6, score, label=f"{stage}: episode score")
        note = " (teacher-driven envs count 0)" if stage == "student" else ""
        axes[0].plot(steps / 1e6, rew, ls="--", label=f"{stage}: reward / step{note}")
        axes[1].plot(wall, score, label=f"{stage}: episode score")
        offset_steps, offset_wall = steps[-1], wall[-1] * 3600.0
    axes[0].set_xlabel("env steps (M)")
    axes[1].set_xlabel("wall time (h, this machine)")
    for ax in axes:
        ax.set_ylim(0, 1)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle("Primitive training: teacher PPO, then DAgger into the VQ-VAE (student score counts its own envs)")
    fig.tight_layout()
    return _save(fig, path)


def primitive_figures(
    directory: Path, progress: dict[str, Path] | None = None, tsne: bool = True, codebook: bool = True
) -> list[Path]:
    """All figures of an evaluation directory (``eval.json`` + ``eval_raw.npz``); ``codebook`` False
    for a policy without codes (a teacher)."""
    directory = Path(directory)
    doc = json.loads((directory / "eval.json").read_text())
    out = [per_clip_figure(doc, directory / "per_clip.png")]
    with np.load(directory / "eval_raw.npz", allow_pickle=False) as z:
        raw = {k: z[k] for k in z.files}
    if codebook:
        out.append(codebook_figure(raw["code_counts"], directory / "codebook_usage.png"))
    if tsne and len(raw["features"]) >= 20:
        out.append(tsne_figure(raw["features"], raw["feature_gaits"], directory / "tsne.png"))
    fps = 1.0 / float(raw["dt"])
    robot = pooled_gait_stats(raw["feet"], raw["contact"], fps, float(raw["foot_radius"]))
    ref = pooled_gait_stats(raw["ref_feet"], None, fps, float(raw["foot_radius"]))
    out.append(plot_gait_comparison(robot, ref, ("Go2 primitive", "reference"), directory / "gait_params.png"))
    if progress:
        lc = learning_curves_figure(progress, directory / "learning_curves.png")
        if lc is not None:
            out.append(lc)
    return out
