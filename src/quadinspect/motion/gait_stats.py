"""Gait statistics (paper Fig. 9): step height, step length, stride frequency and duty factor per leg,
from any foot trajectory — an expert capture, a retargeted clip or a simulated Go2 rollout.

Definitions (per leg, legs FL, FR, RL, RR):

- a **swing** runs from lift-off (first airborne frame) to touchdown (first contact frame after it);
  only swings bounded by contact on both sides count;
- **step height** (m): highest foot clearance during a swing, ``max(z − ground − foot_radius)``;
- **step length** (m): horizontal distance from the lift-off point (last contact frame) to the
  touchdown point;
- a **stride** runs from one touchdown to the next; **stride frequency** (Hz) is 1 / its duration
  and **duty factor** the fraction of it in contact.

Contact comes from the caller (e.g. the simulator's contact flags, stored in captured clips as
``extra["contact"]``) or is detected: foot bottom within ``height_threshold`` of the ground and
moving (in 3-D) slower than ``speed_threshold``, with phases shorter than ``min_phase_frames`` merged away.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import save_figure
from quadinspect.robots.spec import LEGS

PARAMETERS: tuple[str, ...] = ("step_height_m", "step_length_m", "stride_frequency_hz", "duty_factor")
"""The four gait parameters, in the order of Fig. 9."""
_LABELS = {
    "step_height_m": ("step height", "cm", 100.0),
    "step_length_m": ("step length", "cm", 100.0),
    "stride_frequency_hz": ("stride frequency", "Hz", 1.0),
    "duty_factor": ("duty factor", "-", 1.0),
}


def detect_contact(
    feet_pos: np.ndarray,
    fps: float,
    ground_z: float | np.ndarray = 0.0,
    foot_radius: float = 0.02,
    *,
    height_threshold: float = 0.005,
    speed_threshold: float = 0.75,
    min_phase_frames: int = 2,
) -> np.ndarray:
    """[T, 4] contact flags from foot height above the ground and foot speed."""
    clearance = feet_pos[..., 2] - _ground(ground_z, feet_pos.shape[:2]) - foot_radius
    # 3-D speed: a foot that is low but rising or descending (start/end of a swing) is airborne.
    speed = np.linalg.norm(np.gradient(feet_pos, 1.0 / fps, axis=0), axis=-1)
    contact = (clearance < height_threshold) & (speed < speed_threshold)
    return _merge_short_runs(contact, min_phase_frames)


def _ground(ground_z: float | np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    g = np.asarray(ground_z, dtype=np.float64)
    if g.ndim == 1:
        g = g[:, None]
    return np.broadcast_to(g, shape)


def _merge_short_runs(contact: np.ndarray, min_len: int) -> np.ndarray:
    """Flip interior runs shorter than ``min_len`` frames to their neighbours' state (debounce)."""
    out = contact.copy()
    if min_len <= 1:
        return out
    for leg in range(out.shape[1]):
        c = out[:, leg]
        starts, lengths, _ = _runs(c)
        for s, n in zip(starts, lengths, strict=True):
            if n < min_len and s > 0 and s + n < len(c):
                c[s : s + n] = ~c[s]
    return out


def _runs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start index, length and value of each run of equal values in a 1-D bool array."""
    if len(x) == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool)
    change = np.flatnonzero(np.diff(x.astype(np.int8))) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [len(x)]]))
    return starts, lengths, x[starts]


def gait_statistics(
    feet_pos: np.ndarray,
    fps: float,
    ground_z: float | np.ndarray = 0.0,
    contact: np.ndarray | None = None,
    foot_radius: float = 0.02,
) -> dict:
    """Per-leg gait parameters of a foot trajectory.

    Args:
        feet_pos: [T, 4, 3] foot (contact-sphere centre) positions, world frame, legs FL, FR, RL, RR.
        fps: Sample rate (Hz).
        ground_z: Ground height (m): a scalar, [T] or [T, 4].
        contact: Optional [T, 4] contact flags; detected from height and speed when None.
        foot_radius: Foot sphere radius (m).

    Returns:
        ``{"legs", "fps", "num_strides": [4], "per_leg": {param: [4 means or None]},
        "samples": {param: [4 lists]}, "pooled": {param: {"mean", "std", "n"}}}`` with
        ``param`` in :data:`PARAMETERS`.
    """
    feet, contact, clearance = _checked_inputs(feet_pos, fps, ground_z, contact, foot_radius)
    samples: dict[str, list[list[float]]] = {p: [[] for _ in LEGS] for p in PARAMETERS}
    for leg in range(4):
        _add_leg_samples(samples, leg, feet[:, leg], contact[:, leg], clearance[:, leg], fps)
    return {
        "legs": list(LEGS),
        "fps": float(fps),
        "num_strides": [len(x) for x in samples["stride_frequency_hz"]],
        "per_leg": {p: [_mean(x) for x in samples[p]] for p in PARAMETERS},
        "samples": samples,
        "pooled": {p: _pooled([v for leg in samples[p] for v in leg]) for p in PARAMETERS},
    }


def _checked_inputs(
    feet_pos: np.ndarray, fps: float, ground_z: float | np.ndarray, contact: np.ndarray | None, foot_radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated feet [T, 4, 3], contact flags [T, 4] (detected when None) and foot clearance [T, 4] (m)."""
    feet = np.asarray(feet_pos, dtype=np.float64)
    if feet.ndim != 3 or feet.shape[1:] != (4, 3):
        raise QuadinspectError(f"feet_pos must have shape [T, 4, 3], got {feet.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise QuadinspectError(f"fps must be > 0, got {fps}")
    if not np.isfinite(feet).all():
        raise QuadinspectError("feet_pos contains NaN or Inf")
    t = len(feet)
    if contact is None:
        contact = detect_contact(feet, fps, ground_z, foot_radius)
    contact = np.asarray(contact, dtype=bool)
    if contact.shape != (t, 4):
        raise QuadinspectError(f"contact must have shape [{t}, 4], got {contact.shape}")
    clearance = feet[..., 2] - _ground(ground_z, (t, 4)) - foot_radius
    return feet, contact, clearance


def _add_leg_samples(
    samples: dict[str, list[list[float]]],
    leg: int,
    feet: np.ndarray,
    contact: np.ndarray,
    clearance: np.ndarray,
    fps: float,
) -> None:
    """Append one leg's swings (step height and length) and strides (frequency, duty) to ``samples``."""
    t = len(feet)
    starts, lengths, values = _runs(contact)
    # Swings bounded by contact on both sides.
    for k in np.flatnonzero(~values):
        s, n = starts[k], lengths[k]
        if s == 0 or s + n >= t:
            continue
        lift, land = s - 1, s + n
        samples["step_height_m"][leg].append(float(clearance[s : s + n].max()))
        samples["step_length_m"][leg].append(float(np.linalg.norm(feet[land, :2] - feet[lift, :2])))
    # Strides: touchdown (start of a contact run after a swing) to the next touchdown.
    touchdowns = [int(starts[k]) for k in np.flatnonzero(values) if starts[k] > 0]
    for a, b in zip(touchdowns[:-1], touchdowns[1:], strict=True):
        samples["stride_frequency_hz"][leg].append(float(fps / (b - a)))
        samples["duty_factor"][leg].append(float(contact[a:b].mean()))


def _mean(x: list[float]) -> float | None:
    return float(np.mean(x)) if x else None


def _pooled(values: list[float]) -> dict:
    """Mean, std and count of every leg's samples of one parameter together."""
    return {
        "mean": _mean(values),
        "std": float(np.std(values)) if values else None,
        "n": len(values),
    }


def clip_gait_statistics(clip, foot_radius: float = 0.02, ground_z: float = 0.0) -> dict:
    """:func:`gait_statistics` of a :class:`~quadinspect.motion.clip.Clip` (its foot keypoints, and
    its recorded ``extra["contact"]`` flags when it has them)."""
    if clip.keypoints is None:
        raise QuadinspectError(f"clip {clip.source or clip.robot}: has no keypoints for gait statistics")
    contact = clip.extra.get("contact")
    if contact is not None and np.asarray(contact).shape != (clip.num_frames, 4):
        contact = None
    return gait_statistics(clip.keypoints[:, :4], clip.fps, ground_z, contact, foot_radius)


def plot_gait_comparison(stats_a: dict, stats_b: dict, labels: tuple[str, str], path: Path) -> Path:
    """A Fig. 9–like figure: distributions of the four gait parameters (all legs pooled) of two sets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4))
    colors = ("tab:blue", "tab:orange")
    for ax, p in zip(axes, PARAMETERS, strict=True):
        name, unit, scale = _LABELS[p]
        data = [np.array([v for leg in s["samples"][p] for v in leg]) * scale for s in (stats_a, stats_b)]
        both = np.concatenate([d for d in data if len(d)]) if any(len(d) for d in data) else np.zeros(1)
        lo, hi = float(both.min()), float(both.max())
        if hi - lo < 1e-9:
            lo, hi = lo - 0.5 * max(abs(lo), 1e-3), hi + 0.5 * max(abs(hi), 1e-3)
        bins = np.linspace(lo, hi, 21)
        for d, lab, col in zip(data, labels, colors, strict=True):
            if len(d):
                ax.hist(d, bins=bins, density=True, alpha=0.45, color=col, label=f"{lab} (n={len(d)})")
                ax.axvline(float(np.mean(d)), color=col, lw=1.5, ls="--")
        ax.set_xlabel(f"{name} ({unit})")
        ax.set_yticks([])
    axes[0].set_ylabel("density")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(f"Gait parameter distributions, all legs: {labels[0]} vs {labels[1]}")
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
    return path
