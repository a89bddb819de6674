"""The main job end to end on a small site: site → route → a short mission, all summarised."""

from __future__ import annotations

import json

from quadinspect.cli import main


def test_pipeline_runs_every_stage_on_a_small_site(tmp_path, capsys):
    rc = main(["pipeline", "--out", str(tmp_path), "--size", "30", "--mission-time", "5"])
    assert rc == 0
    doc = json.loads((tmp_path / "pipeline.json").read_text())
    assert [s["stage"] for s in doc["stages"]] == ["site", "plan", "mission"]
    assert all(s["rc"] == 0 for s in doc["stages"]) and doc["ok"]
    m = doc["mission"]
    assert m["controller"] == "go2-expert"
    assert 4.9 <= m["total_time_s"] <= 5.1  # the mission stopped at the requested simulated time
    assert (tmp_path / "mission" / "mission.json").is_file()
