"""``quadinspect report --runs DIR…``: a Table IV-style comparison of missions, from mission.json files.

Writes ``table.md`` (Markdown), ``table.json`` (the same rows) and ``table.png`` (bar charts of
coverage rate, resets, average speed and path length). The paper's own Table IV rows are added for
reference (marked ``paper``) unless ``--no-paper``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadinspect.errors import QuadinspectError  # noqa: E402
from quadinspect.fileio import save_figure, staged_dir  # noqa: E402
from quadinspect.mission.io import read_json, write_json, write_text  # noqa: E402

PAPER_TABLE_IV: tuple[dict, ...] = (
    {
        "name": "Go2 (paper)",
        "path_length_m": 3272.40,
        "total_time_s": 1446.85,
        "avg_speed_mps": 2.26,
        "coverage_rate": 100.00,
        "resets": 37,
    },
    {
        "name": "A1 (paper)",
        "path_length_m": 3687.17,
        "total_time_s": 2298.42,
        "avg_speed_mps": 1.60,
        "coverage_rate": 86.96,
        "resets": 62,
    },
    {
        "name": "Laikago (paper)",
        "path_length_m": 3864.56,
        "total_time_s": 2679.21,
        "avg_speed_mps": 1.44,
        "coverage_rate": 82.79,
        "resets": 69,
    },
    {
        "name": "MAX (paper)",
        "path_length_m": 3598.22,
        "total_time_s": 1944.37,
        "avg_speed_mps": 1.85,
        "coverage_rate": 91.12,
        "resets": 48,
    },
)
"""Table IV of the paper (Sec. IV.C), for comparison."""

COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("path_length_m", "Path length (m)", "{:.2f}"),
    ("total_time_s", "Total time (s)", "{:.2f}"),
    ("avg_speed_mps", "Average speed (m/s)", "{:.2f}"),
    ("coverage_rate", "Coverage rate (%)", "{:.2f}"),
    ("resets", "Resets", "{:d}"),
    ("skipped", "Skipped", "{:d}"),
    ("area_coverage", "Area coverage (%)", "{:.1f}"),
    ("hazard_detection_rate", "Hazards detected (%)", "{:.1f}"),
    ("real_time_factor", "RTF", "{:.2f}"),
)


def _row(run: Path) -> dict:
    path = run / "mission.json" if run.is_dir() else run
    rec = read_json(path, "mission file")
    if "metrics" not in rec:
        raise QuadinspectError(f"{path}: not a mission file (no 'metrics'); run 'quadinspect inspect' first")
    if not isinstance(rec["metrics"], dict):
        raise QuadinspectError(f"{path}: 'metrics' must be a JSON object, got {type(rec['metrics']).__name__}")
    for key, _, _ in COLUMNS:
        v = rec["metrics"].get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)):
            raise QuadinspectError(f"{path}: metrics.{key} must be a finite number, got {v!r}")
    c = rec.get("counts", {})
    if not isinstance(c, dict):
        raise QuadinspectError(f"{path}: 'counts' must be a JSON object, got {type(c).__name__}")
    name = rec.get("controller") or rec.get("robot") or path.parent.name
    return {
        "name": name,
        "source": str(path),
        "waypoints": c.get("waypoints"),
        "truncated": rec.get("truncated", False),
        **rec["metrics"],
    }


def _cell(row: dict, key: str, fmt: str) -> str:
    v = row.get(key)
    if v is None:
        return "–"
    return fmt.format(int(v)) if fmt == "{:d}" else fmt.format(float(v))


def _distinct_names(rows: list[dict]) -> list[dict]:
    """Rows whose controller name another row shares get their run folder's name beside it (two
    go2-skill missions with different skills would otherwise read as one controller twice)."""
    names = [r["name"] for r in rows]
    for r in rows:
        if names.count(r["name"]) > 1:
            r["name"] = f"{r['name']} ({Path(r['source']).parent.name})"
    return rows


def table_markdown(rows: list[dict]) -> str:
    """The rows as a Markdown table (missing values as –)."""
    head = "| Robot | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|---|" + "---:|" * len(COLUMNS)
    lines = [head, sep]
    for r in rows:
        name = r["name"] + (" (truncated)" if r.get("truncated") else "")
        lines.append(f"| {name} | " + " | ".join(_cell(r, k, f) for k, _, f in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def report_command(runs: list[Path], out: Path = Path("runs/report"), paper: bool = True) -> int:
    """Compare missions in a Table IV-style report (Markdown + JSON + bar chart).

    Args:
        runs: mission directories (each holding mission.json from 'quadinspect inspect') or mission.json files.
        out: output directory for table.md, table.json and table.png.
        paper: add the paper's Table IV rows for reference.
    """
    if not runs:
        raise QuadinspectError("--runs needs at least one mission directory")
    rows = _distinct_names([_row(Path(r)) for r in runs])
    ref = [dict(r, source="paper Table IV") for r in PAPER_TABLE_IV] if paper else []
    out = Path(out)
    md = "# Inspection missions (Table IV)\n\n" + table_markdown(rows + ref)
    with staged_dir(out, "--out") as stage:  # the three files change together
        write_text(stage / "table.md", md)
        write_json(stage / "table.json", {"columns": [c[0] for c in COLUMNS], "runs": rows, "paper": ref})
        _bar_chart(rows, ref, stage / "table.png")
    print(md)
    print(f"Wrote {out / 'table.md'}, {out / 'table.json'}, {out / 'table.png'}.")
    return 0


def _bar_chart(rows: list[dict], ref: list[dict], path: Path) -> None:
    allr = rows + ref
    names = [r["name"] for r in allr]
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.8))
    for ax, (key, label) in zip(
        axes,
        [
            ("coverage_rate", "coverage rate (%)"),
            ("resets", "resets"),
            ("avg_speed_mps", "average speed (m/s)"),
            ("path_length_m", "path length (m)"),
        ],
        strict=True,
    ):
        vals = np.array([float(r.get(key) or 0.0) for r in allr])
        colors = ["tab:blue"] * len(rows) + ["0.7"] * len(ref)
        ax.bar(range(len(allr)), vals, color=colors)
        ax.set_xticks(range(len(allr)), names, rotation=45, ha="right", fontsize=7)
        ax.set_title(label, fontsize=9)
    fig.suptitle("missions (blue) vs paper Table IV (grey)", fontsize=9)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
