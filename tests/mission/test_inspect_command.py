"""`quadinspect inspect` and `quadinspect report` end to end through the CLI, and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadinspect.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
METRICS = {
    "path_length_m",
    "total_time_s",
    "avg_speed_mps",
    "coverage_rate",
    "area_coverage",
    "hazard_detection_rate",
    "resets",
    "skipped",
    "wall_time_s",
    "real_time_factor",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("inspect") / "run"
    rc = main(["inspect", "--out", str(out), "--size", "30", "--max-waypoints", "3", "--no-progress"])
    assert rc == 0
    return out


def test_inspect_writes_mission_trajectory_and_figures(run_dir: Path) -> None:
    rec = json.loads((run_dir / "mission.json").read_text())
    assert set(rec["metrics"]) == METRICS
    assert rec["controller"] == "go2-expert" and rec["robot"] == "go2"
    assert len(rec["waypoints"]) == 3 and rec["waypoints"][0]["outcome"] == "reached"
    assert rec["config"]["reach_radius_m"] == 0.5 and rec["config"]["max_steps_between_points"] == 1000
    assert rec["config"]["speed_mps"] == 2.0 and rec["config"]["friction"] == 0.7
    assert rec["events"][0]["kind"] == "start" and all("t" in e for e in rec["events"])
    with np.load(run_dir / "trajectory.npz") as z:
        t, pos = z["t"], z["pos"]
        assert pos.shape == (len(t), 3) and z["quat"].shape == (len(t), 4)
        assert np.all(np.diff(t) >= 0) and np.median(np.diff(t)) <= 0.1 + 1e-9  # ≥ 10 Hz
    assert rec["metrics"]["path_length_m"] > 0
    for name in rec["figures"]:
        assert (run_dir / name).read_bytes()[:8] == PNG_MAGIC
    assert (run_dir / "site" / "site.json").is_file() and (run_dir / "route" / "route.json").is_file()
    assert not list(run_dir.glob(".*tmp*"))


def test_report_compares_runs_with_the_paper_rows(run_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main(["report", "--runs", str(run_dir), str(run_dir / "mission.json"), "--out", str(out)]) == 0
    table = json.loads((out / "table.json").read_text())
    assert len(table["runs"]) == 2 and table["runs"][0]["coverage_rate"] == table["runs"][1]["coverage_rate"]
    assert [r["name"] for r in table["paper"]][1] == "A1 (paper)" and table["paper"][1]["resets"] == 62
    md = (out / "table.md").read_text()
    assert "| go2-expert" in md and "86.96" in md and "Coverage rate (%)" in md
    assert (out / "table.png").read_bytes()[:8] == PNG_MAGIC
    assert main(["report", "--runs", str(run_dir), "--out", str(out), "--no-paper"]) == 0
    assert json.loads((out / "table.json").read_text())["paper"] == []


def test_report_tells_apart_runs_of_one_controller_by_their_folder(run_dir: Path, tmp_path: Path) -> None:
    rec = json.loads((run_dir / "mission.json").read_text())
    for folder, controller in (("flat-skill", "go2-skill"), ("rough-skill", "go2-skill"), ("expert", "go2-expert")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "mission.json").write_text(json.dumps(dict(rec, controller=controller)))
    out = tmp_path / "report"
    runs = [str(tmp_path / f) for f in ("flat-skill", "rough-skill", "expert")]
    assert main(["report", "--runs", *runs, "--out", str(out), "--no-paper"]) == 0
    names = [r["name"] for r in json.loads((out / "table.json").read_text())["runs"]]
    assert names == ["go2-skill (flat-skill)", "go2-skill (rough-skill)", "go2-expert"]
    assert "| go2-skill (rough-skill) |" in (out / "table.md").read_text()


def test_inspect_and_report_bad_input_name_the_argument(run_dir: Path, tmp_path: Path, capsys) -> None:
    assert main(["inspect", "--out", str(tmp_path / "x"), "--controller", "gallop-bot"]) == 2
    assert "gallop-bot" in capsys.readouterr().err
    missing = tmp_path / "nope" / "route.json"
    rc = main(["inspect", "--out", str(tmp_path / "x"), "--site", str(run_dir / "site"), "--route", str(missing)])
    assert rc == 2 and str(missing) in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", "--runs", str(tmp_path / "empty"), "--out", str(tmp_path / "r")]) == 2
    assert "mission.json" in capsys.readouterr().err


def test_video_frames_are_the_start_plus_windows_around_the_first_resets() -> None:
    from quadinspect.report.mission_video import VideoConfig, frame_indices

    t = np.arange(0, 100, 0.05)
    idx = frame_indices(t, [30.0, 60.0, 90.0], VideoConfig(seconds=5.0, around_reset_s=1.0, max_resets=2))
    shown = t[idx]
    assert ((shown < 5.0) | (np.abs(shown - 30) <= 1.0) | (np.abs(shown - 60) <= 1.0)).all()
    assert len(idx) == 100 + 2 * 41 and not (np.abs(shown - 90) <= 1.0).any()


@pytest.mark.slow
def test_video_renders_an_mp4(run_dir: Path) -> None:
    from quadinspect.report.mission_video import VideoConfig, render_video

    path = render_video(run_dir, VideoConfig(seconds=1.0, max_resets=1, width=160, height=120))
    assert path.stat().st_size > 1000 and path.read_bytes()[4:8] == b"ftyp"


def test_model_flag_is_taken_by_max_and_go2_skill_and_refused_by_the_others(tmp_path) -> None:
    from quadinspect.errors import QuadinspectError
    from quadinspect.mission.commands import _check_args

    for name in ("max", "go2-skill"):
        _check_args(tmp_path / "o", name, tmp_path / "m.pt", 2.0, 0.0, None, None)  # accepted
    with pytest.raises(QuadinspectError, match="takes no model file"):
        _check_args(tmp_path / "o", "a1", tmp_path / "m.pt", 2.0, 0.0, None, None)
