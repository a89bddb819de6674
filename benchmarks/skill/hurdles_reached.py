"""Which hurdle stopped each hurdles trial: per-hurdle pass rates from an ``eval skill hurdles`` result.

    .venv/bin/python benchmarks/skill/hurdles_reached.py EVAL_JSON [EVAL_JSON ...] [--json FILE]

A whole-course success needs every one of 2–6 hurdles, so while a policy is far from the target rate
its success stays near 0 and says little; the hurdles it crossed say more. From each trial's scenario
parameters (``per_trial[*].params``) the hurdle centres are rebuilt (:func:`hurdle_positions`), and a
hurdle counts as crossed when the robot's last position (the course distance less ``distance_left_m``)
lies ``CLEAR_M`` beyond its far edge (the hind feet over it and a step on: a trial that stops closer
fell or stalled on that hurdle). The first hurdle not crossed is the one that stopped the trial; the report
gives, per kind (bar / gap), how many were met and how many crossed, and the pass rate by bar height
and gap width.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from quadinspect.terrain.base import Course
from quadinspect.terrain.hurdles import HurdlesParams, hurdle_positions

CLEAR_M = 0.5
"""How far past a hurdle's far edge the root must be for the hurdle to count as crossed (m): the Go2's
hind feet trail its root by ≈ 0.3 m."""


def course_params(params: dict) -> HurdlesParams:
    """The hurdles parameter vector of a trial record's ``params``."""
    course = Course(
        distance_m=params["distance_m"],
        corridor_width_m=params["corridor_width_m"],
        body_friction=params["body_friction"],
    )
    fields = ("count", "spacing_m", "height_m", "bar_depth_m", "gap_width_m", "gap_depth_m")
    return HurdlesParams(course=course, kinds=tuple(params["kinds"]), **{k: params[k] for k in fields})


def hurdles_crossed(trial: dict) -> tuple[int, HurdlesParams]:
    """(how many hurdles the trial crossed, its parameters); a success crossed them all."""
    p = course_params(trial["params"])
    if trial["success"]:
        return p.count, p
    reached = p.course.distance_m - trial["distance_left_m"]
    half = np.where(np.array(p.kinds) == "bar", p.bar_depth_m, p.gap_width_m) / 2
    far_edges = hurdle_positions(p) + half
    return int(np.sum(far_edges + CLEAR_M < reached)), p


def report(trials: list[dict]) -> dict:
    """Met / crossed counts per kind, the stopping hurdle's kind per ending, and pass rates by size."""
    met, crossed, stopped = Counter(), Counter(), Counter()
    by_size: dict[str, list[tuple[float, bool]]] = {"bar": [], "gap": []}
    for t in trials:
        if "distance_left_m" not in t:
            raise SystemExit("these trials have no distance_left_m: evaluate again with the current eval skill")
        n, p = hurdles_crossed(t)
        size = {"bar": p.height_m, "gap": p.gap_width_m}
        for k, kind in enumerate(p.kinds[: n + 1]):
            met[kind] += 1
            crossed[kind] += k < n
            by_size[kind].append((size[kind], k < n))
        if n < p.count:
            ending = "fell" if t["fell"] else "timeout"
            stopped[f"{ending} at {p.kinds[n]}"] += 1
    bins = {"bar": [0.08, 0.12, 0.16, 0.2], "gap": [0.15, 0.23, 0.32, 0.4]}
    rates = {}
    for kind, rows in by_size.items():
        edges = bins[kind]
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = [ok for s, ok in rows if lo <= s < hi or (hi == edges[-1] and s == hi)]
            rates[f"{kind} {lo:.2f}-{hi:.2f} m"] = {"met": len(sel), "crossed": int(sum(sel))}
    return {
        "trials": len(trials),
        "successes": sum(t["success"] for t in trials),
        "met": dict(met),
        "crossed": dict(crossed),
        "stopped_by": dict(stopped),
        "by_size": rates,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("evals", nargs="+", type=Path)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    out = {}
    for path in a.evals:
        doc = json.loads(path.read_text())
        if doc.get("scenario") != "hurdles":
            raise SystemExit(f"{path}: not a hurdles evaluation (scenario {doc.get('scenario')!r})")
        r = out[str(path)] = report(doc["per_trial"])
        print(f"{path}: {r['successes']} of {r['trials']} arrived")
        for kind in ("bar", "gap"):
            print(f"  {kind}s: met {r['met'].get(kind, 0)}, crossed {r['crossed'].get(kind, 0)}")
        print("  stopped by: " + ", ".join(f"{k} {v}" for k, v in sorted(r["stopped_by"].items())))
        for k, v in r["by_size"].items():
            print(f"  {k}: {v['crossed']} of {v['met']}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
