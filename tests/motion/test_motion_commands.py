"""`quadinspect motions import | retarget | show | list` end to end on small clips (fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadinspect.cli import main
from quadinspect.motion import commands, library
from quadinspect.motion.clip import Clip, load_clip
from quadinspect.robots.experts import get_robot


def _go2_clip(n: int = 60) -> Clip:
    """A short Go2 clip: stand pose, root moving forward at 0.6 m/s, legs swinging (2 Hz)."""
    go2 = get_robot("go2")
    t = np.arange(n) / 120.0
    joints = np.tile(go2.stand_pose, (n, 1))
    joints[:, 1::3] += 0.2 * np.sin(2 * np.pi * 2 * t)[:, None] * np.array([1, -1, -1, 1])
    pos = np.stack([0.6 * t, np.zeros(n), np.full(n, 0.29)], axis=1)
    return Clip(fps=120.0, root_pos=pos, root_quat=np.tile([1.0, 0, 0, 0], (n, 1)), joint_pos=joints,
                joint_names=go2.joint_names, robot="go2", gait="walk", source="test")  # fmt: skip


@pytest.fixture(scope="module")
def retargeted(tmp_path_factory):
    """A retargeted clip written by the retarget command (shared by the show and list tests)."""
    root = tmp_path_factory.mktemp("motions")
    src = _go2_clip().save(root / "go2_walk.npz")
    code = main(["motions", "retarget", str(src), "--out", str(root / "lib")])
    assert code == 0
    return root / "lib"


def test_import_tencent_writes_a_clip_with_keypoints(tmp_path, capsys):
    rows = [[0.1 * i, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0] + [0.0, 0.9, -1.8] * 4 for i in range(5)]
    src = tmp_path / "dog_walk_ret.txt"
    src.write_text(json.dumps({"FrameDuration": 1 / 120, "LegOrder": ["FR", "FL", "HR", "HL"], "Frames": rows}))
    assert (
        main(["motions", "import", str(src), "--format", "tencent", "--robot", "go2", "--out", str(tmp_path / "o")])
        == 0
    )
    clip = load_clip(tmp_path / "o" / "dog_walk_ret.npz")
    assert (clip.robot, clip.gait, clip.num_frames, clip.fps) == ("go2", "walk", 5, pytest.approx(120.0))
    assert clip.keypoints.shape == (5, 8, 3)
    # Stand pose (thigh 0.9, knee −1.8, links 0.213 m): feet centres 2 · 0.213 cos(0.9) below the hips.
    assert clip.keypoints[0, :4, 2] == pytest.approx(0.3 - 2 * 0.213 * np.cos(0.9), abs=0.003)
    summary = json.loads((tmp_path / "o" / "dog_walk_ret.import.json").read_text())
    assert summary["frames"] == 5 and summary["robot"] == "go2"
    assert "dog_walk_ret.npz" in capsys.readouterr().out


def test_import_motion_imitation_defaults_to_laikago_in_its_y_up_frame(tmp_path):
    # q_clip = q0 = (0.5, 0.5, 0.5, 0.5) xyzw is Laikago standing level in the y-up frame.
    rows = [[0.0, 0.0, 0.45, 0.5, 0.5, 0.5, 0.5] + [0.0, 0.07, -0.59] * 4] * 3
    src = tmp_path / "dog_pace.txt"
    src.write_text(json.dumps({"LoopMode": "Wrap", "FrameDuration": 1 / 30, "Frames": rows}))
    assert main(["motions", "import", str(src), "--format", "motion_imitation", "--out", str(tmp_path / "a")]) == 0
    clip = load_clip(tmp_path / "a" / "dog_pace.npz")
    assert (clip.robot, clip.gait) == ("laikago", "walk")
    np.testing.assert_allclose(np.abs(clip.root_quat[0]), [1.0, 0, 0, 0], atol=1e-12)  # level in z-up
    # Level stand: the four toes at one height, 0.456 m below the chassis.
    np.testing.assert_allclose(clip.keypoints[0, :4, 2], 0.45 - 0.456, atol=0.003)
    argv = [
        "motions",
        "import",
        str(src),
        "--format",
        "motion_imitation",
        "--no-y-up-root",
        "--out",
        str(tmp_path / "b"),
    ]
    assert main(argv) == 0
    assert np.abs(load_clip(tmp_path / "b" / "dog_pace.npz").root_quat[0, 0]) == pytest.approx(0.5)


def test_import_malformed_file_is_a_one_line_error(tmp_path, capsys):
    src = tmp_path / "cut_off.txt"
    src.write_text('{"LoopMode": "Wrap", "FrameDuration": 0.03, "Frames": [[0.0, 0.1')
    assert main(["motions", "import", str(src), "--format", "motion_imitation", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "cut_off.txt" in err and "not valid JSON" in err and "\n" not in err


def test_retarget_writes_report_and_manifest(retargeted, capsys):
    report = json.loads((retargeted / "retarget_report.json").read_text())
    (entry,) = report["clips"]
    assert entry["name"] == "go2_walk" and entry["source_robot"] == "go2"
    e = entry["keypoint_error_mm"]
    assert 0 <= e["mean"] <= e["p95"] <= e["max"] < 2.0  # equal morphology
    assert report["command"].startswith("quadinspect motions retarget ")
    (m,) = library.load_manifest(retargeted)
    assert m["file"] == "go2_walk.npz" and m["keypoint_error_mm"] == e
    assert m["mean_speed_mps"] == pytest.approx(0.6, abs=0.05)
    clip = load_clip(retargeted / m["file"])
    assert clip.robot == "go2" and clip.source == "retarget:go2:test"


def test_retarget_missing_clip_fails_cleanly(tmp_path, capsys):
    assert main(["motions", "retarget", str(tmp_path / "nope.npz"), "--out", str(tmp_path)]) == 2
    assert "nope.npz" in capsys.readouterr().err


def test_retarget_user_supplied_robot_without_model_names_the_clip(tmp_path, capsys):
    clip = _go2_clip(10)
    clip.robot = "max"
    src = clip.save(tmp_path / "from_max.npz")
    assert main(["motions", "retarget", str(src), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "from_max.npz" in err and "--model" in err


def test_show_writes_figures_and_json(retargeted, tmp_path, capsys):
    assert main(["motions", "show", str(retargeted / "go2_walk.npz"), "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "go2_walk.json").read_text())
    for fig in ("joints", "keypoint_error", "gait"):
        assert Path(doc["figures"][fig]).stat().st_size > 5000, fig
    assert doc["keypoint_error_mm"]["max"] < 2.0
    assert "gait_statistics" in doc and "source_gait_statistics" in doc
    assert "go2_walk" in capsys.readouterr().out


def test_list_shows_the_manifest(retargeted, monkeypatch, capsys):
    monkeypatch.setattr(library, "library_dir", lambda: retargeted)
    monkeypatch.setattr(commands, "library_dir", lambda: retargeted)
    assert main(["motions", "list", "--json"]) == 0
    (entry,) = json.loads(capsys.readouterr().out)
    assert set(library.LIBRARY_FIELDS) <= set(entry) and entry["name"] == "go2_walk"
    assert main(["motions", "list"]) == 0
    out = capsys.readouterr().out
    assert "go2_walk" in out and "walk" in out


def test_show_a_captured_clip_compares_contact_detection(tmp_path):
    clip = _go2_clip(240)
    clip.extra["contact"] = np.zeros((240, 4), dtype=bool)
    clip.extra["contact"][:, [0, 3]] = (np.arange(240) // 30 % 2 == 0)[:, None]
    src = clip.save(tmp_path / "cap.npz")
    assert main(["motions", "show", str(src), "--out", str(tmp_path / "show")]) == 0
    doc = json.loads((tmp_path / "show" / "cap.json").read_text())
    assert "simulator_contact_gait_statistics" in doc and "keypoint_error_mm" not in doc
    assert Path(doc["figures"]["gait"]).is_file() and "keypoint_error" not in doc["figures"]
