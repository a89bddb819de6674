"""Skill evaluation figures (Figs. 11–12 and success by command / scenario parameter) from files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from quadinspect.report.skill import param_columns, skill_figures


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


def test_rough_trials_are_also_binned_by_friction_margin():
    trials = [
        {"success": True, "speed_cmd_mps": 1.0, "foot_friction": mu, "params": {"seed": i, "slope_deg": s}}
        for i, (mu, s) in enumerate([(0.2, 15.0), (0.7, 5.0), (0.5, 0.0)])
    ]
    columns = param_columns(trials)
    (name,) = [k for k in columns if k.startswith("friction margin")]
    # 0.2 / tan 15° = 0.746; 0.7 / tan 5° = 8.0 and level ground (inf) both drawn at the cap
    np.testing.assert_allclose(columns[name], [0.2 / np.tan(np.radians(15.0)), 6.0, 6.0], rtol=1e-6)
    assert columns["slope_deg"] == [15.0, 5.0, 0.0]


def test_courses_without_a_hill_get_no_friction_margin():
    trials = [{"success": True, "speed_cmd_mps": 1.0, "foot_friction": 0.4, "params": {"seed": 0, "height_m": 0.1}}]
    assert not [k for k in param_columns(trials) if k.startswith("friction margin")]
    assert "foot friction (-)" in param_columns(trials)
