"""Where a mission fails: per-waypoint outcomes grouped by the site component (strip) under each point.

    .venv/bin/python benchmarks/missions/where_it_fails.py RUN [RUN …] [--site SITE_DIR]

Reads ``mission.json`` of each run (a run directory, or the file itself, e.g. a kept
``mission_stage_d.json``) and the site's ``site.json`` (default: the one the run names) and prints,
per strip of the site (west unpaved ground, drainage ditch, …, in x order), the route points reached /
skipped / not attempted and the failed attempts by kind. Markdown, one table per run.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path


def strips(site: dict) -> list[tuple[float, float, str]]:
    """(xmin, xmax, name) of the full-height strips of the site (components spanning the whole y range)."""
    out = []
    y0, y1 = site["bounds_m"][1], site["bounds_m"][3]
    for c in site["components"]:
        x0, cy0, x1, cy1 = c["extent"]
        if (
            c["type"]
            in ("rough_ground", "drainage_ditch", "embankment_slope", "shoulder", "carriageway", "median", "cut_slope")
            and cy0 <= y0 + 1e-6
            and cy1 >= y1 - 1e-6
        ):
            out.append((x0, x1, c["name"]))
    return sorted(out)


def strip_of(x: float, table: list[tuple[float, float, str]]) -> str:
    for x0, x1, name in table:
        if x0 <= x < x1:
            return name
    return "?"


def analyse(run: Path, site_dir: Path | None) -> str:
    """Markdown table of one run: ``run`` is a run directory or its ``mission.json`` (or a renamed copy)."""
    path = run if run.is_file() else run / "mission.json"
    if not path.is_file():
        raise SystemExit(f"{run}: neither a mission.json nor a run directory holding one")
    rec = json.loads(path.read_text())
    site_path = (site_dir or Path(rec["site"])) / "site.json"
    if not site_path.is_file():
        raise SystemExit(f"{run}: its site {site_path} is missing; pass --site SITE_DIR")
    table = strips(json.loads(site_path.read_text()))
    rows: dict[str, Counter] = {}
    order: list[str] = []
    for w in rec["waypoints"]:
        s = strip_of(w["xy"][0], table)
        if s not in rows:
            rows[s] = Counter()
            order.append(s)
        rows[s][w["outcome"]] += 1
        rows[s]["points"] += 1
        for f in w["failures"]:
            rows[s][f] += 1
    m = rec["metrics"]
    lines = [
        f"### {rec.get('controller') or rec['robot']} — {m['coverage_rate']:.2f} % covered, {m['resets']} resets, "
        f"{m['skipped']} skipped{' (truncated)' if rec.get('truncated') else ''}",
        "",
        "| strip (x range) | points | reached | skipped | not attempted | falls | timeouts | other failures |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    spans = {name: (x0, x1) for x0, x1, name in table}
    for s in order:
        c = rows[s]
        other = sum(v for k, v in c.items() if k in ("out_of_site", "nan_action", "controller_error", "diverged"))
        x0, x1 = spans.get(s, (float("nan"), float("nan")))
        lines.append(
            f"| {s} ({x0:g}–{x1:g} m) | {c['points']} | {c['reached']} | {c['skipped']} | {c['not_attempted']} | "
            f"{c['fall']} | {c['timeout']} | {other} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", type=Path, help="run directories or mission.json files")
    ap.add_argument("--site", type=Path, default=None)
    args = ap.parse_args()
    for r in args.runs:
        print(analyse(r, args.site))
        print()


if __name__ == "__main__":
    main()
