"""Skill evaluation figures (Figs. 11–12 and success by command / scenario parameter) from files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from quadinspect.report.skill import skill_figures


def _write(directory: Path, trials: list[dict]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "eval.json").write_text(json.dumps({"scenario": "hurdles", "per_trial": trials}))
    trace = np.stack([np.linspace(0, 5, 50), np.linspace(0, 1.5, 50), np.full(50, 1.5)], axis=1)
    np.savez(directory / "eval_raw.npz", code_counts=np.arange(256), trace=trace)


def test_success_by_command_and_parameter_is_drawn(tmp_path: Path):
    rng = np.random.default_rng(0)
    trials = [
        {"success": bool(v < 1.5), "speed_cmd_mps": float(v), "params": {"seed": i, "height_m": float(h)}}
        for i, (v, h) in enumerate(zip(rng.uniform(0.5, 3, 40), rng.uniform(0.1, 0.4, 40), strict=True))
    ]
    _write(tmp_path, trials)
    names = {p.name for p in skill_figures(tmp_path)}
    assert names == {"speed_trace.png", "codes.png", "success_by_param.png"}
    assert all((tmp_path / n).stat().st_size > 1000 for n in names)


def test_no_trials_draws_no_success_figure(tmp_path: Path):
    _write(tmp_path, [])
    names = {p.name for p in skill_figures(tmp_path)}
    assert names == {"speed_trace.png", "codes.png"}
