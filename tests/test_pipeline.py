"""The main job end to end on a small site: site → route → a short mission, all summarised."""

from __future__ import annotations

import json

from quadinspect.cli import main


def test_pipeline_runs_every_stage_on_a_small_site(tmp_path, capsys):
    rc = main(["pipeline", "--out", str(tmp_path), "--quick", "--mission-time", "5"])
    assert rc == 0
    doc = json.loads((tmp_path / "pipeline.json").read_text())
    assert doc["size_m"] == 30.0 and doc["mission_time_s"] == 5.0  # --quick's site, the explicit time
    assert [s["stage"] for s in doc["stages"]] == ["site", "plan", "mission", "report"]
    assert all(s["rc"] == 0 for s in doc["stages"]) and doc["ok"]
    m = doc["mission"]
    assert m["controller"] == "go2-expert"
    assert 4.9 <= m["total_time_s"] <= 5.1  # the mission stopped at the requested simulated time
    assert (tmp_path / "mission" / "mission.json").is_file()
    report = json.loads((tmp_path / "report" / "table.json").read_text())
    assert len(report["runs"]) == 1 and report["paper"]  # this mission beside the paper's Table IV rows
    assert report["runs"][0]["coverage_rate"] == m["coverage_rate"]
    assert "Go2 (paper)" in (tmp_path / "report" / "table.md").read_text()
