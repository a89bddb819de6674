"""`inspect`, `report` and `pipeline` under bad arguments, bad files and kills mid-write."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest
from faults_harness import assert_clean_error, cli, leftovers, run_killed, snapshot


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    from quadinspect.cli import main

    d = tmp_path_factory.mktemp("m") / "S"
    assert main(["site", "build", "--size", "20", "--out", str(d)]) == 0
    return d


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--speed", "0"], ["--speed", "> 0"]),
        (["--speed", "-2"], ["--speed"]),
        (["--max-time", "-5"], ["--max-time"]),
        (["--max-time", "0"], ["--max-time"]),
        (["--video", "-1"], ["--video"]),
        (["--max-waypoints", "0"], ["--max-waypoints"]),
        (["--controller", "nosuch"], ["--controller", "go2-expert"]),
        (["--seed", "-1"], ["--seed"]),
    ],
)
def test_inspect_refuses_bad_arguments(site, args, needles, tmp_path, capsys):
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--site", site, *args], capsys)
    assert_clean_error(rc, err, *needles)
    assert not (tmp_path / "I").exists()


@pytest.mark.parametrize("size", ["1", "0.2", "0", "-3"])
def test_inspect_refuses_a_site_too_small_to_build(size, tmp_path, capsys):
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--size", size], capsys)
    assert_clean_error(rc, err, "--size")


@pytest.mark.parametrize(
    ("text", "needles"),
    [("garbage", ["cannot read route"]), ("[1]", ["JSON object"]), ("{}", ["waypoints"]),
     ('{"waypoints": []}', ["non-empty"]), ('{"waypoints": [[0, NaN]]}', ["NaN"]),
     ('{"waypoints": [[0, 1, 2]]}', ["[x, y]"])],
)  # fmt: skip
def test_inspect_refuses_bad_routes(site, text, needles, tmp_path, capsys):
    route = tmp_path / "route.json"
    route.write_text(text)
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--site", site, "--route", route], capsys)
    assert_clean_error(rc, err, "route.json", *needles)


def test_inspect_on_a_missing_site(tmp_path, capsys):
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--site", tmp_path / "nowhere"], capsys)
    assert_clean_error(rc, err, "site file not found")


def test_inspect_on_a_site_with_nan_friction(site, tmp_path, capsys):
    import shutil

    bad = tmp_path / "S"
    shutil.copytree(site, bad)
    meta = json.loads((bad / "site.json").read_text())
    meta["friction"] = float("nan")
    (bad / "site.json").write_text(json.dumps(meta))  # NaN literal: a hand-edited or foreign file
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--site", bad], capsys)
    assert_clean_error(rc, err, "site.json", "NaN")
    meta["friction"] = 0.0
    (bad / "site.json").write_text(json.dumps(meta))
    rc, out, err = cli(["inspect", "--out", tmp_path / "I", "--site", bad], capsys)
    assert_clean_error(rc, err, "friction", "> 0")


METRICS = {"path_length_m": 10.0, "total_time_s": 5.0, "avg_speed_mps": 2.0, "coverage_rate": 50.0}


def _mission(tmp_path: Path, name: str, doc) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "mission.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return d


@pytest.mark.parametrize(
    ("doc", "needles"),
    [("garbage", ["cannot read mission"]), ([1], ["JSON object"]), ({}, ["no 'metrics'"]),
     ({"metrics": 3}, ["'metrics' must be a JSON object"]), ({"metrics": {"coverage_rate": "lots"}}, ["coverage_rate"]),
     ({"metrics": METRICS, "counts": 5}, ["'counts'"])],
)  # fmt: skip
def test_report_refuses_bad_mission_files(doc, needles, tmp_path, capsys):
    run = _mission(tmp_path, "run", doc)
    rc, out, err = cli(["report", "--runs", run, "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "mission.json", *needles)
    assert not (tmp_path / "R").exists()


def test_report_on_missing_runs(tmp_path, capsys):
    rc, out, err = cli(["report", "--runs", tmp_path / "nowhere", "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "not found")
    rc, out, err = cli(["report", "--runs", "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "--runs")


@pytest.mark.parametrize(("at", "nth", "sig", "rc"), [("fsync", 2, "SIGKILL", -signal.SIGKILL),
                                                      ("rename", 1, "SIGKILL", -signal.SIGKILL),
                                                      ("fsync", 3, "SIGINT", 130)])  # fmt: skip
def test_report_interrupted_mid_write_keeps_the_previous_table(at, nth, sig, rc, tmp_path, capsys):
    run = _mission(tmp_path, "run", {"metrics": METRICS, "controller": "a"})
    out = tmp_path / "R"
    assert cli(["report", "--runs", run, "--out", out], capsys)[0] == 0
    before = snapshot(out)
    (run / "mission.json").write_text(json.dumps({"metrics": {**METRICS, "coverage_rate": 99.0}, "controller": "b"}))
    res = run_killed(["report", "--runs", run, "--out", out], at=at, nth=nth, sig=sig)
    assert res.returncode == rc, res.stderr
    assert "Traceback" not in res.stderr
    assert snapshot(out) == before
    if sig == "SIGINT":
        assert leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("args", "needles"),
    [(["--mission-time", "-1"], ["--mission-time"]), (["--size", "1"], ["--size"]), (["--seed", "-1"], ["--seed"]),
     (["--mission-time", "nan"], ["--mission-time"]), (["--controller", "nosuch"], ["controller"])],
)  # fmt: skip
def test_pipeline_refuses_bad_arguments(args, needles, tmp_path, capsys):
    rc, out, err = cli(["pipeline", "--out", tmp_path / "P", *args], capsys)
    assert_clean_error(rc, err, *needles)


def test_report_refuses_nan_literals(tmp_path, capsys):
    run = _mission(tmp_path, "run", '{"metrics": {"coverage_rate": NaN}}')
    rc, out, err = cli(["report", "--runs", run, "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "mission.json", "NaN")
