"""Which hurdles each library gait could cross, if its steps were timed perfectly.

    .venv/bin/python benchmarks/motion/hurdle_windows.py [--gaits walk run ...] [--library DIR] [--json FILE]

A hurdle lies across the course (``terrain/hurdles.py``): a ditch opens 0.2–0.45 m along it (0.15–0.4
m plus one 0.05 m heightfield cell), a bar is 0.08–0.25 m deep and 0.08–0.2 m tall. Whatever the
timing, a gait crosses one cleanly only if no foot of any leg ever comes inside it: a ditch's opening
must fall between footholds (a foot centre within 1 cm of its resting height is on the ground), a
bar's depth between the places where some foot passes lower than the bar's top. So from each Go2
library clip every frame gives, for each foot, its position along the clip's direction of travel and
its height; at a given height limit (the ground for a ditch, the bar's top for a bar) the feet below
it mark positions the hurdle must not cover, and the empty stretches between them (less a foot's
diameter) are where it fits. Per clip and hurdle:

* ``widest_m`` — the widest hurdle (ditch opening or bar depth) any stretch leaves: the best-timed
  crossing; a hurdle wider than this cannot be crossed by that gait at all;
* ``share`` — for the hurdle sizes asked (``--widths``), the share of positions along the course at
  which a hurdle of that size falls in a free stretch: what the gait crosses when its steps are not
  timed to the hurdle.

Only the feet are checked (knees and trunk would only make it worse); the turning clips and spins,
which cross nothing, are left out.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from quadinspect.motion.library import library_clips, library_dir, load_entry
from quadinspect.robots.go2 import go2_robot

CONTACT_TOL_M = 0.01
"""A foot counts as on the ground when its centre is within this of its resting height (m)."""
DITCH_OPENINGS_M = (0.2, 0.3, 0.45)
"""Ditch openings reported by default: the hurdles' narrowest, middle and widest."""
BAR_HEIGHTS_M = (0.08, 0.14, 0.2)
"""Bar tops reported by default: the hurdles' lowest, middle and tallest."""
BAR_DEPTHS_M = (0.08, 0.25)
"""Bar depths reported at each bar height: the hurdles' thinnest and deepest."""


def feet_along_travel(keypoints: np.ndarray, root_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(position along the clip's direction of travel [T·4], foot-centre height [T·4]) of every foot
    in every frame ([T, 8, 3] keypoints, feet first); None for a clip that travels less than 0.5 m."""
    travel = root_pos[-1, :2] - root_pos[0, :2]
    norm = float(np.linalg.norm(travel))
    if norm < 0.5:
        return None
    feet = keypoints[:, :4]
    return (feet[..., :2] @ (travel / norm)).ravel(), feet[..., 2].ravel()


def free_stretches(along: np.ndarray, height: np.ndarray, limit_m: float, foot_radius: float) -> np.ndarray:
    """Lengths (m) of the empty stretches between the positions where a foot centre is lower than
    ``limit_m``, foot edge to foot edge."""
    blocked = np.sort(along[height < limit_m])
    if len(blocked) < 2:
        return np.zeros(0)
    return np.diff(blocked) - 2 * foot_radius


def window_report(free: np.ndarray, sizes: tuple[float, ...], span_m: float) -> dict:
    """The widest stretch and, for each hurdle size, the share of positions along ``span_m`` where it fits."""
    share = {f"{s:.2f}": float(np.clip(free - s, 0.0, None).sum() / span_m) if len(free) else 0.0 for s in sizes}
    return {"widest_m": max(float(free.max()), 0.0) if len(free) else 0.0, "share": share}


def clip_windows(keypoints: np.ndarray, root_pos: np.ndarray, foot_radius: float) -> dict | None:
    """Ditch and bar windows of one clip (see the module docstring); None for a clip that does not travel."""
    feet = feet_along_travel(keypoints, root_pos)
    if feet is None:
        return None
    along, height = feet
    span = float(np.ptp(along))
    ditch = free_stretches(along, height, foot_radius + CONTACT_TOL_M, foot_radius)
    out = {"ditch": window_report(ditch, DITCH_OPENINGS_M, span)}
    for h in BAR_HEIGHTS_M:
        # a foot passes over a bar of top h only with its lowest point above it
        bar = free_stretches(along, height, h + foot_radius, foot_radius)
        out[f"bar {h:.2f}"] = window_report(bar, BAR_DEPTHS_M, span)
    return out


def _row(res: dict, key: str) -> str:
    """One hurdle's columns of the printed table: its widest window and its shares."""
    return f"{res[key]['widest_m']:6.3f} " + " ".join(f"{v:5.2f}" for v in res[key]["share"].values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--gaits",
        nargs="+",
        default=["walk", "run", "fast_run", "flying_trot", "crawl", "fast_crawl", "high_step", "leap", "high_leap"],
    )
    ap.add_argument("--library", type=Path, help="a Go2 motion library (default: the shipped one)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    directory = a.library or library_dir()
    r = go2_robot().foot_radius
    out = {}
    head = "ditch widest " + " ".join(f"@{w:.2f}" for w in DITCH_OPENINGS_M)
    bars = "  ".join(f"bar{h:.2f} widest " + " ".join(f"@{d:.2f}" for d in BAR_DEPTHS_M) for h in BAR_HEIGHTS_M)
    print(f"{'clip':22s} {'m/s':>5s}  {head}  {bars}")
    for entry in library_clips(directory=directory):
        if entry["gait"] not in a.gaits:
            continue
        clip = load_entry(directory, entry)
        res = clip_windows(np.asarray(clip.keypoints), np.asarray(clip.root_pos), r)
        if res is None:
            continue
        dur = (len(clip.root_pos) - 1) / clip.fps
        res["speed_mps"] = float(np.linalg.norm(clip.root_pos[-1, :2] - clip.root_pos[0, :2]) / dur)
        out[entry["name"]] = res
        cols = "  ".join(f"      {_row(res, f'bar {h:.2f}')}" for h in BAR_HEIGHTS_M)
        print(f"{entry['name']:22s} {res['speed_mps']:5.2f}  {_row(res, 'ditch'):>27s}  {cols}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
