"""Expert capture: clips are consistent and the robots stay upright at speed."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from quadinspect.motion.capture import CaptureConfig, capture_command, run_capture
from quadinspect.motion.clip import GAITS, load_clip
from quadinspect.robots.experts import EXPERT_ROBOTS, get_robot
from quadinspect.robots.spec import LEGS, SEGMENTS


def test_a1_walk_capture_command_writes_upright_clip_at_speed(tmp_path: Path) -> None:
    rc = capture_command("a1", "walk", tmp_path, capture=CaptureConfig(duration_s=3.0))
    assert rc == 0
    report = json.loads((tmp_path / "a1_walk.json").read_text())
    assert report["fell"] is False and report["within_tolerance"] is True
    assert abs(report["ratio"] - 1.0) <= 0.15
    clip = load_clip(tmp_path / "a1_walk.npz")
    assert clip.robot == "a1" and clip.gait == "walk" and clip.source == "capture:a1:walk"
    assert clip.fps == 120.0 and clip.num_frames == 361
    assert len(clip.joint_names) == 12 and clip.joint_names[0].startswith("FL_hip")
    robot = get_robot("a1")
    # Upright and at the stand height the whole time.
    up_z = 1.0 - 2.0 * (clip.root_quat[:, 1] ** 2 + clip.root_quat[:, 2] ** 2)
    assert up_z.min() > 0.95
    assert np.abs(clip.root_pos[:, 2] - robot.stand_height).max() < 0.03
    # The clip's own derived velocity agrees with the report.
    assert clip.root_lin_vel[:, 0].mean() == pytest.approx(report["mean_vx_mps"], abs=0.03)
    # Keypoints: feet on the ground while in contact, lifted while not; hips at body height.
    feet_z = clip.keypoints[:, :4, 2]
    contact = clip.extra["contact"].astype(bool)
    assert 0.4 < contact.mean() < 0.8
    assert np.median(feet_z[contact]) == pytest.approx(robot.foot_radius, abs=0.008)
    assert np.percentile(feet_z[~contact], 75) > robot.foot_radius + 0.02
    assert np.abs(clip.keypoints[:, 4:, 2] - clip.root_pos[:, 2:3]).max() < 0.05


def test_fall_is_reported_not_raised(tmp_path: Path) -> None:
    # A fall threshold above the stand height makes the first step count as a fall.
    cfg = CaptureConfig(duration_s=1.0, settle_s=0.0, fall_height=1.5)
    result = run_capture(get_robot("a1"), "walk", cfg, progress=False)
    assert result.report["fell"] is True and result.report["within_tolerance"] is False
    assert result.clip.num_frames >= 2
    assert capture_command("a1", "walk", tmp_path, capture=cfg) == 1
    report = json.loads((tmp_path / "a1_walk.json").read_text())
    assert report["fell"] is True and report["config"] == asdict(cfg)  # the report records the resolved config
    assert report["start_transient_ratio"] is None and report["steady_start"]  # too short to tell: no NaN in JSON


def test_bad_arguments_raise_user_errors(tmp_path: Path) -> None:
    from quadinspect.errors import QuadinspectError

    with pytest.raises(QuadinspectError, match="gallop"):
        run_capture(get_robot("a1"), "gallop", progress=False)
    with pytest.raises(QuadinspectError, match="duration"):
        capture_command("a1", "walk", tmp_path, capture=CaptureConfig(duration_s=0.0))
    with pytest.raises(QuadinspectError, match="max.urdf"):
        capture_command("max", "walk", tmp_path)


def test_joint_names_follow_canonical_order() -> None:
    for name in EXPERT_ROBOTS:
        robot = get_robot(name)
        # Each name carries its leg (the file order differs: A1, Laikago, Spirit40 list FR first).
        for i, leg in enumerate(LEGS):
            for j, _seg in enumerate(SEGMENTS):
                assert leg in robot.joint_names[3 * i + j]


MAX_URDF = Path(__file__).resolve().parents[3] / "shared" / "experts" / "max" / "max.urdf"  # ../shared beside the repo


@pytest.mark.slow
@pytest.mark.parametrize("gait", [g for g in GAITS if g in ("walk", "run", "backward", "spin", "jump")])
@pytest.mark.parametrize("name", [*EXPERT_ROBOTS, "max", "go2"])
def test_every_expert_performs_every_gait_for_10_s(name: str, gait: str) -> None:
    # Issue 3's gaits on every robot; issue 10's gaits are checked on the shipped library
    # (tests/motion/test_gait_library.py), with per-robot parameters and documented omissions.
    if name == "max" and not MAX_URDF.is_file():
        pytest.skip("MAX URDF (../shared/experts/max) not available")
    robot = get_robot(name, MAX_URDF if name == "max" else None)
    result = run_capture(robot, gait, CaptureConfig(duration_s=10.0), progress=False)
    r = result.report
    assert r["fell"] is False, r
    assert r["duration_s"] == pytest.approx(10.0, abs=0.01)
    if gait == "jump":
        assert r["airborne_fraction"] > 0.1 and r["hops"] >= 10
    else:
        assert abs(r["ratio"] - 1.0) <= 0.15, r


def test_start_transient_ratio_tells_a_start_from_a_steady_cycle() -> None:
    from quadinspect.motion.capture_report import START_TRANSIENT_LIMIT, start_transient_ratio

    dt = 1 / 120
    t = np.arange(0, 4, dt)
    steady = np.stack([np.sin(2 * np.pi * 3 * t), 0.5 * np.cos(2 * np.pi * 3 * t), 0.2 * np.ones_like(t)], 1)
    assert start_transient_ratio(steady, dt) == pytest.approx(1.0, abs=0.05)
    start = steady.copy()
    start[t < 0.6, 2] += 3.0  # the body still yawing hard in its first 0.6 s
    assert start_transient_ratio(start, dt) > START_TRANSIENT_LIMIT
    late = steady.copy()
    late[(t > 2) & (t < 2.6), 2] += 3.0  # the same burst later is not the start
    assert start_transient_ratio(late, dt) < START_TRANSIENT_LIMIT
    assert np.isnan(start_transient_ratio(steady[:180], dt))  # 1.5 s: too short to tell


def test_a_fast_run_recorded_too_soon_is_reported_unsteady(tmp_path: Path) -> None:
    """A1's fast run 1 s after the start still swings its body (the library's first fast-run clips
    did); after 3 s of settling it is in its cycle. The report says which, and the line says so."""
    from quadinspect.motion.capture import GaitParams
    from quadinspect.motion.capture_report import capture_summary_line

    reports = {}
    for settle in (1.0, 3.0):
        out = tmp_path / f"s{settle:g}"
        cfg = CaptureConfig(duration_s=3.0, settle_s=settle)
        assert capture_command("a1", "fast_run", out, capture=cfg, params=GaitParams(speed_mps=3.0)) == 0
        reports[settle] = json.loads((out / "a1_fast_run.json").read_text())
    early, late = reports[1.0], reports[3.0]
    assert early["within_tolerance"] and late["within_tolerance"]  # both at speed: speed alone cannot tell
    assert early["steady_start"] is False and early["start_transient_ratio"] > 2.0
    assert late["steady_start"] is True and late["start_transient_ratio"] < 1.3
    assert "UNSTEADY START" in capture_summary_line(early) and "UNSTEADY" not in capture_summary_line(late)
