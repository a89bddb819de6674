"""Rough courses by incline and foot friction: where the arrivals are, and what share of the space each cell is.

    .venv/bin/python benchmarks/skill/rough_friction.py EVAL_JSON [EVAL_JSON ...] [--samples 200000]
        [--json FILE]

A foot holds on an incline θ only while the ground force stays inside its friction cone, so the
ratio μ / tan θ of the trial's foot friction to its hill's slope bounds what any gait can climb: below
1 not even a robot standing still holds, and a walking gait, whose feet also push along the ground,
needs a margin above it. The rough space draws θ from U(0°, 15°) (``terrain/rough.py``) and the skill
level draws μ from U(0.2, 0.7) (``sim/config.py``), independently, so some courses ask the robot to
climb at a ratio near 1. This tabulates every trial of the given ``eval skill rough`` results by
slope band and μ / tan θ band, and estimates each cell's share of the sampling space by Monte Carlo
over the same two distributions. The ceiling line is the success rate a policy would reach by
arriving on every course of every cell except those where the given results arrived in none.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from quadinspect.sim.config import SKILL_FRICTION_RANGE
from quadinspect.terrain.rough import RoughSpace, friction_margin

SLOPE_BANDS = ((0.0, 5.0), (5.0, 10.0), (10.0, 15.0001))
"""Incline bands (deg)."""
RATIO_BANDS = ((0.0, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, 3.0), (3.0, math.inf))
"""Bands of μ / tan θ (the friction cone's margin: < 1 slides even standing)."""


def cell_of(slope_deg: np.ndarray, ratio: np.ndarray) -> np.ndarray:
    """[N, 2] (slope band, ratio band) indices; -1 where a value falls outside every band."""
    s = np.full(len(slope_deg), -1)
    r = np.full(len(ratio), -1)
    for k, (lo, hi) in enumerate(SLOPE_BANDS):
        s[(slope_deg >= lo) & (slope_deg < hi)] = k
    for k, (lo, hi) in enumerate(RATIO_BANDS):
        r[(ratio >= lo) & (ratio < hi)] = k
    return np.stack([s, r], axis=1)


def space_shares(samples: int, seed: int = 0) -> np.ndarray:
    """[slope bands, ratio bands] share of the rough × skill-friction sampling space in each cell."""
    rng = np.random.default_rng(seed)
    lo, hi = RoughSpace().slope_deg
    slope = rng.uniform(lo, hi, samples)
    mu = rng.uniform(*SKILL_FRICTION_RANGE, samples)
    cells = cell_of(slope, friction_margin(mu, slope))
    shares = np.zeros((len(SLOPE_BANDS), len(RATIO_BANDS)))
    np.add.at(shares, (cells[:, 0], cells[:, 1]), 1.0)
    return shares / samples


def tabulate(trials: list[dict], shares: np.ndarray) -> dict:
    """Per cell: trials, arrivals, falls, time-outs and the space share; plus the ceiling."""
    slope = np.array([t["params"]["slope_deg"] for t in trials])
    mu = np.array([t["foot_friction"] for t in trials])
    cells = cell_of(slope, friction_margin(mu, slope))
    rows, blocked = [], 0.0
    for i, (slo, shi) in enumerate(SLOPE_BANDS):
        for j, (rlo, rhi) in enumerate(RATIO_BANDS):
            m = (cells[:, 0] == i) & (cells[:, 1] == j)
            n = int(m.sum())
            if n == 0 and shares[i, j] == 0:
                continue
            won = int(sum(trials[k]["success"] for k in np.flatnonzero(m)))
            if n > 0 and won == 0:
                blocked += shares[i, j]
            rows.append(
                {
                    "slope_deg": [slo, round(min(shi, 15.0), 1)],
                    "mu_over_tan": [rlo, None if math.isinf(rhi) else rhi],
                    "trials": n,
                    "arrived": won,
                    "fell": int(sum(trials[k]["fell"] for k in np.flatnonzero(m))),
                    "timeouts": int(sum(trials[k]["timeout"] for k in np.flatnonzero(m))),
                    "space_share": round(float(shares[i, j]), 4),
                }
            )
    by_ratio = []
    for j, (rlo, rhi) in enumerate(RATIO_BANDS):
        m = cells[:, 1] == j
        by_ratio.append(
            {
                "mu_over_tan": [rlo, None if math.isinf(rhi) else rhi],
                "trials": int(m.sum()),
                "arrived": int(sum(trials[k]["success"] for k in np.flatnonzero(m))),
                "space_share": round(float(shares[:, j].sum()), 4),
            }
        )
    return {"cells": rows, "by_ratio": by_ratio, "ceiling_if_every_other_cell_arrives": round(1.0 - blocked, 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("evals", nargs="+", help="eval.json files of `quadinspect eval skill rough`")
    ap.add_argument("--samples", type=int, default=200_000, help="Monte Carlo samples of the space")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    trials: list[dict] = []
    for path in args.evals:
        record = json.loads(Path(path).read_text())
        if record.get("scenario") != "rough":
            raise SystemExit(f"{path}: scenario {record.get('scenario')!r}, not rough")
        trials += record["per_trial"]
    out = {"evals": args.evals, "trials": len(trials), **tabulate(trials, space_shares(args.samples))}
    print(f"{'slope (deg)':>12} {'mu/tan':>9} {'trials':>6} {'arrived':>7} {'fell':>4} {'t/o':>4} {'space':>6}")
    for r in out["cells"]:
        hi = "inf" if r["mu_over_tan"][1] is None else f"{r['mu_over_tan'][1]:g}"
        print(
            f"{r['slope_deg'][0]:>5g}-{r['slope_deg'][1]:<6g} {r['mu_over_tan'][0]:>4g}-{hi:<4} {r['trials']:>6}"
            f" {r['arrived']:>7} {r['fell']:>4} {r['timeouts']:>4} {r['space_share']:>6.3f}"
        )
    for r in out["by_ratio"]:
        hi = "inf" if r["mu_over_tan"][1] is None else f"{r['mu_over_tan'][1]:g}"
        share = r["space_share"]
        print(f"mu/tan {r['mu_over_tan'][0]:g}-{hi}: {r['arrived']} of {r['trials']} arrived, {share:.3f} of the space")
    print(f"ceiling if every cell with an arrival arrived every time: {out['ceiling_if_every_other_cell_arrives']:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
