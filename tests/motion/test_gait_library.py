"""Issue 10: crawl, fast-run, turn and side-step clips in the shipped library, and gait parameters
from the command line."""

from __future__ import annotations

import json
import typing
from pathlib import Path

import numpy as np
import pytest

from quadinspect.cli import main
from quadinspect.errors import QuadinspectError
from quadinspect.motion.capture import SPEED_TOLERANCE, GaitName, GaitParams, resolve_gait
from quadinspect.motion.clip import GAITS, load_clip
from quadinspect.motion.commands import merge_report
from quadinspect.motion.controller_config import controller_config
from quadinspect.motion.kinematics import RobotKinematics
from quadinspect.motion.library import library_clips, library_dir, load_library_clip, load_manifest
from quadinspect.robots.experts import get_robot
from quadinspect.robots.go2 import go2_robot

NEW_GAITS = ("crawl", "fast_run", "turn_left", "turn_right", "side_left", "side_right", "leap", "high_leap")
HOLE_CLEARANCE_M = 0.24
"""Holes leave 0.25–0.32 m under the rail (terrain/holes.py): the crawl stays below this."""
FAST_RUN_COMMAND = {"a1": 3.0, "spirit40": 2.0, "laikago": 2.0}
"""Fast-run speed each expert was captured at (scripts/build_motion_library.sh)."""


def _entries(gait: str) -> list[dict]:
    entries = library_clips(gait=gait)
    assert entries, f"no {gait} clip in the shipped library"
    return entries


def test_gait_names_are_one_definition() -> None:
    assert set(NEW_GAITS) <= set(GAITS)
    assert typing.get_args(GaitName) == GAITS  # the CLI's choices are the package's gaits


def test_new_gaits_are_in_the_manifest_and_motions_list(capsys: pytest.CaptureFixture[str]) -> None:
    gaits = {e["gait"] for e in load_manifest()}
    assert set(NEW_GAITS) <= gaits
    assert main(["motions", "list"]) == 0
    out = capsys.readouterr().out
    for g in NEW_GAITS:
        assert f" {g} " in out
    total = sum((library_dir() / e["file"]).stat().st_size for e in load_manifest())
    assert total < 15e6


def test_crawl_clips_stay_under_the_holes_envelope() -> None:
    kin = RobotKinematics(go2_robot())
    for e in _entries("crawl"):
        clip = load_clip(library_dir() / e["file"])
        top = clip.extra["collision_top_m"]
        assert top.shape == (clip.num_frames,)
        assert e["collision_top_m"]["max"] == pytest.approx(float(top.max()), abs=1e-6)
        assert top.max() < HOLE_CLEARANCE_M, e["name"]
        # Recomputed from the clip's poses on Go2's collision geometry: the stored heights are right.
        idx = np.arange(0, clip.num_frames, 37)
        again = kin.collision_top(clip.root_pos[idx], clip.root_quat[idx], clip.joint_pos[idx])
        np.testing.assert_allclose(again, top[idx], atol=1e-5)
        # A crawl, not a stand: well below the standing Go2's top (0.366 m), and moving forward.
        assert e["mean_speed_mps"] / e["scale"] == pytest.approx(0.4, rel=SPEED_TOLERANCE)


def test_leap_clips_fly_forward_over_a_bar_height() -> None:
    # Every expert's leap (the hurdles' gait, issue 10) retargeted onto Go2: it moves forward, it is in
    # the air a share of the time, and its feet all rise above the lowest bars (0.08 m) and well above
    # the in-place jump's hop.
    entries = _entries("leap")
    assert {e["robot"] for e in entries} == {"a1", "laikago", "spirit40"}
    jump = load_library_clip("a1_jump").keypoints[:, :4, 2].min(axis=1).max()
    for e in entries:
        clip = load_library_clip(e["name"])
        lowest = clip.keypoints[:, :4, 2].min(axis=1)
        radius = go2_robot().foot_radius
        assert e["mean_speed_mps"] > 0.3, e["name"]
        assert (lowest > radius + 0.02).mean() > 0.25, e["name"]
        assert lowest.max() > max(0.12, 2 * jump), e["name"]
    # The high leap (A1 and Spirit40; Laikago fell at its apex) flies further and higher than the leap.
    for robot in ("a1", "spirit40"):
        leap, high = load_library_clip(f"{robot}_leap"), load_library_clip(f"{robot}_high_leap")
        top = [c.keypoints[:, :4, 2].min(axis=1).max() for c in (leap, high)]
        assert top[1] > top[0] + 0.05, robot
        speed = {n: e["mean_speed_mps"] for n, e in ((x["name"], x) for x in load_manifest())}
        assert speed[f"{robot}_high_leap"] > speed[f"{robot}_leap"] + 0.15, robot


def test_other_clips_are_at_stand_height() -> None:
    # The envelope check has teeth: a walk clip does not pass it.
    walk = load_clip(library_dir() / _entries("walk")[0]["file"])
    top = RobotKinematics(go2_robot()).collision_top(walk.root_pos[:5], walk.root_quat[:5], walk.joint_pos[:5])
    assert top.min() > 0.3


def test_captured_speeds_are_within_tolerance() -> None:
    # Go2 clips move at scale × the expert's speed (retarget scaling); yaw rates are unscaled.
    tol = SPEED_TOLERANCE
    for e in _entries("fast_run"):
        assert e["mean_speed_mps"] / e["scale"] == pytest.approx(FAST_RUN_COMMAND[e["robot"]], rel=tol), e["name"]
    assert {e["robot"] for e in _entries("fast_run")} == set(FAST_RUN_COMMAND)
    for gait, wz in (("turn_left", 0.5), ("turn_right", -0.5)):
        for e in _entries(gait):
            assert e["mean_speed_mps"] / e["scale"] == pytest.approx(0.5, rel=tol), e["name"]
            assert e["mean_yaw_rate_radps"] == pytest.approx(wz, rel=tol), e["name"]
    for gait, vy in (("side_left", 0.3), ("side_right", -0.3)):
        for e in _entries(gait):
            assert e["mean_lateral_speed_mps"] / e["scale"] == pytest.approx(vy, rel=tol), e["name"]
            assert abs(e["mean_speed_mps"]) < 0.05 and abs(e["mean_yaw_rate_radps"]) < 0.1, e["name"]


def test_resolve_gait_applies_parameters() -> None:
    ctrl = controller_config(get_robot("a1"))
    cmd, timing = resolve_gait("walk", GaitParams(), ctrl)
    assert (cmd.vx, cmd.vy, cmd.wz, cmd.height) == (0.5, 0.0, 0.0, 1.0)
    assert timing == ctrl.timings["walk"]
    params = GaitParams(
        speed_mps=0.8, lateral_speed_mps=0.1, yaw_rate_radps=-0.2, body_height=0.7, period=1.5, duty=0.5
    )
    params.swing_height = 0.1
    cmd, timing = resolve_gait("walk", params, ctrl)
    assert (cmd.gait, cmd.vx, cmd.vy, cmd.wz, cmd.height) == ("walk", 0.8, 0.1, -0.2, 0.7)
    assert timing.period_s == pytest.approx(1.5 * ctrl.timings["walk"].period_s)
    assert timing.duty == 0.5 and timing.swing_height_m == pytest.approx(0.1 * ctrl.stand_height_m)
    assert ctrl.timings["walk"].duty == 0.6  # the robot's defaults are not modified
    with pytest.raises(QuadinspectError, match="duty"):
        resolve_gait("walk", GaitParams(duty=1.5), ctrl)
    with pytest.raises(QuadinspectError, match="jump"):
        resolve_gait("jump", GaitParams(speed_mps=1.0), ctrl)
    cmd, timing = resolve_gait("leap", GaitParams(speed_mps=0.5), ctrl)
    assert (cmd.gait, cmd.vx) == ("leap", 0.5) and timing == ctrl.timings["leap"]
    with pytest.raises(QuadinspectError, match="it takes --params.speed"):
        resolve_gait("leap", GaitParams(duty=0.5), ctrl)
    with pytest.raises(QuadinspectError, match="take-off speed"):
        resolve_gait("leap", GaitParams(speed_mps=-0.5), ctrl)
    cmd, timing = resolve_gait("leap", GaitParams(jump_height=0.5, crouch=0.7), ctrl)
    assert (timing.hop_apex, timing.hop_crouch) == (0.5, 0.7) and ctrl.timings["leap"].hop_apex == 0.3
    with pytest.raises(QuadinspectError, match="shape a leap only"):
        resolve_gait("walk", GaitParams(jump_height=0.5), ctrl)
    with pytest.raises(QuadinspectError, match="crouch"):
        resolve_gait("leap", GaitParams(crouch=0.2), ctrl)


def test_capture_cli_takes_gait_parameters(tmp_path: Path) -> None:
    rc = main(
        ["motions", "capture", "--robot", "a1", "--gait", "walk", "--out", str(tmp_path), "--duration", "1.5"]
        + ["--params.speed", "0.8", "--params.body-height", "0.8", "--label", "walk_low"]
    )
    assert rc == 0
    report = json.loads((tmp_path / "a1_walk_low.json").read_text())
    assert report["command"]["vx"] == 0.8 and report["command"]["height"] == 0.8
    assert report["gait"] == "walk_low" and report["schedule"] == "walk"
    clip = load_clip(tmp_path / "a1_walk_low.npz")
    assert clip.gait == "walk_low" and clip.source == "capture:a1:walk_low"
    # The robot did what the parameters said: 0.8 m/s (default 0.5) at 0.8 of its stand height.
    assert report["within_tolerance"] and report["ratio"] == pytest.approx(1.0, abs=SPEED_TOLERANCE)
    z = clip.root_pos[60:, 2]  # after the first half second
    stand_z = 0.268  # A1's trotting root height at h = 1 (walk capture)
    assert z.mean() == pytest.approx(0.8 * stand_z, abs=0.02)


def test_retarget_report_merges_by_name(tmp_path: Path) -> None:
    path = tmp_path / "retarget_report.json"
    path.write_text(json.dumps({"command": "old", "config": {"a": 1}, "clips": [{"name": "x"}, {"name": "y"}]}))
    doc = merge_report(path, "new", {"a": 1}, [{"name": "y", "v": 2}, {"name": "z"}])
    rows = {r["name"]: r for r in doc["clips"]}
    assert sorted(rows) == ["x", "y", "z"] and doc["command"] == "new"
    assert rows["x"]["command"] == "old" and rows["y"] == {"name": "y", "v": 2, "command": "new"}
    assert "config" not in rows["x"]
    doc = merge_report(path, "new", {"a": 2}, [])
    assert doc["clips"][0]["config"] == {"a": 1}
