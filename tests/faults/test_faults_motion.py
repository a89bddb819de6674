"""`motions import | retarget | show | capture` under bad clips, bad IK settings and kills mid-write."""

from __future__ import annotations

import json
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
from faults_harness import assert_clean_error, cli, leftovers, run_killed, snapshot

from quadinspect.motion.library import load_library_clip, load_manifest
from quadinspect.robots.experts import get_robot


def _arrays(n: int = 40) -> dict[str, np.ndarray]:
    """A short physical Go2 clip as the arrays of its .npz file."""
    go2 = get_robot("go2")
    t = np.arange(n) / 120.0
    joints = np.tile(go2.stand_pose, (n, 1))
    joints[:, 1::3] += 0.2 * np.sin(2 * np.pi * 2 * t)[:, None]
    return {
        "fps": np.array(120.0),
        "root_pos": np.stack([0.6 * t, np.zeros(n), np.full(n, 0.29)], axis=1),
        "root_quat": np.tile([1.0, 0, 0, 0], (n, 1)),
        "joint_pos": joints,
        "joint_names": np.array(go2.joint_names),
        "robot": np.array("go2"),
        "gait": np.array("walk"),
        "source": np.array("test"),
    }


def _clip(tmp_path: Path, name: str = "go2_walk", **changes) -> Path:
    arrays = _arrays()
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        elif callable(v):
            arrays[k] = v(arrays[k])
        else:
            arrays[k] = v
    path = tmp_path / f"{name}.npz"
    np.savez(path, **arrays)
    return path


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    """A two-clip library written by the retarget command (copied per test)."""
    from quadinspect.cli import main

    root = tmp_path_factory.mktemp("lib")
    a, b = _clip(root, "walk_a"), _clip(root, "walk_b")
    assert main(["motions", "retarget", str(a), str(b), "--out", str(root / "L")]) == 0
    return root / "L"


@pytest.fixture
def lib(library, tmp_path) -> Path:
    d = tmp_path / "L"
    shutil.copytree(library, d)
    return d


def _set(index, value):
    def f(a):
        a = np.array(a, dtype=np.float64)
        a[index] = value
        return a

    return f


BAD_CLIPS = [
    ("nan_root", {"root_pos": _set((3, 0), np.nan)}, ["root_pos", "NaN"]),
    ("nan_joint", {"joint_pos": _set((5, 2), np.inf)}, ["joint_pos", "NaN/Inf"]),
    ("nan_keypoint", {"keypoints": np.full((40, 8, 3), np.nan)}, ["keypoints", "NaN"]),
    ("nan_quat", {"root_quat": _set((0, 0), np.nan)}, ["root_quat"]),
    ("zero_quat", {"root_quat": _set(2, 0.0)}, ["root_quat", "zero quaternion"]),
    ("fps_zero", {"fps": np.array(0.0)}, ["fps"]),
    ("fps_huge", {"fps": np.array(1e6)}, ["fps", "frame duration"]),
    ("fps_nan", {"fps": np.array(np.nan)}, ["fps"]),
    ("fps_vector", {"fps": np.array([120.0, 60.0])}, ["fps", "one number"]),
    ("root_high", {"root_pos": _set((slice(None), 2), 1e6)}, ["root_pos", "height"]),
    ("root_far", {"root_pos": _set((slice(None), 0), 1e5)}, ["root_pos", "from the origin"]),
    ("teleport", {"root_pos": _set((slice(20, None), 0), 50.0)}, ["root_pos", "jumps", "frames 19 and 20"]),
    ("degrees", {"joint_pos": lambda a: np.degrees(a)}, ["joint_pos", "radians"]),
    ("short", {"root_pos": lambda a: a[:1]}, ["at least 2 frames"]),
    ("wide_joints", {"joint_pos": lambda a: a[:, :11]}, ["joint_pos shape"]),
    ("no_fps", {"fps": None}, ["missing", "fps"]),
    ("kp_shape", {"keypoints": np.zeros((40, 4, 3))}, ["keypoints shape"]),
    ("extra_nan", {"extra_keypoint_error_m": np.full((40, 8), np.nan)}, ["extra_keypoint_error_m", "NaN"]),
]


@pytest.mark.parametrize("command", ["show", "retarget"])
@pytest.mark.parametrize(("name", "changes", "needles"), BAD_CLIPS, ids=[c[0] for c in BAD_CLIPS])
def test_bad_clip_files_are_refused_naming_the_field(command, name, changes, needles, tmp_path, capsys):
    path = _clip(tmp_path, name, **changes)
    rc, out, err = cli(["motions", command, path, "--out", tmp_path / "out"], capsys)
    assert_clean_error(rc, err, str(path), *needles)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["show", "retarget"])
@pytest.mark.parametrize(
    ("kind", "needles"),
    [("npy", ["an .npy array", "not an .npz clip"]), ("garbage", ["not a readable"]), ("missing", ["no such clip"]),
     ("dir", ["no such clip"]), ("text", ["not a readable"])],
)  # fmt: skip
def test_files_that_are_not_clips(command, kind, needles, tmp_path, capsys):
    path = tmp_path / f"clip.{'npy' if kind == 'npy' else 'npz'}"
    if kind == "npy":
        np.save(path, np.zeros((40, 19)))
    elif kind == "garbage":
        path.write_bytes(b"PK\x03\x04 truncated zip")
    elif kind == "dir":
        path.mkdir()
    elif kind == "text":
        path.write_text("0 0 0 1 0 0 0\n")
    rc, out, err = cli(["motions", command, path, "--out", tmp_path / "out"], capsys)
    assert_clean_error(rc, err, *needles)


@pytest.mark.parametrize(
    ("flag", "value", "needles"),
    [
        ("--ik.solver", "nosuchsolver", ["--ik.solver", "not an installed QP solver", "daqp"]),
        ("--ik.scale", "0", ["--ik.scale", "> 0"]),
        ("--ik.scale", "-1", ["--ik.scale", "> 0"]),
        ("--ik.scale", "1000", ["--ik.scale"]),
        ("--ik.max-iterations", "0", ["--ik.max-iterations"]),
        ("--ik.foot-cost", "-1", ["--ik.foot-cost", "≥ 0"]),
        ("--ik.damping", "-1e-3", ["--ik.damping"]),
        ("--ik.smoothing-sigma-s", "5", ["--ik.smoothing-sigma-s"]),
        ("--ik.tolerance-m", "nan", ["--ik.tolerance-m"]),
    ],
)
def test_bad_ik_settings_are_refused(flag, value, needles, tmp_path, capsys):
    rc, out, err = cli(["motions", "retarget", _clip(tmp_path), "--out", tmp_path / "L", flag, value], capsys)
    assert_clean_error(rc, err, *needles)
    assert not (tmp_path / "L").exists()


def test_the_same_clip_twice_is_refused(tmp_path, capsys):
    p = _clip(tmp_path)
    rc, out, err = cli(["motions", "retarget", p, p, "--out", tmp_path / "L"], capsys)
    assert_clean_error(rc, err, "more than once")


@pytest.mark.parametrize(
    ("doc", "needles"),
    [
        ("not json", ["not valid JSON"]),
        ({"FrameDuration": 0, "Frames": [[0.0] * 19] * 3}, ["FrameDuration"]),
        ({"FrameDuration": -0.01, "Frames": [[0.0] * 19] * 3}, ["FrameDuration"]),
        ({"FrameDuration": 1e-9, "Frames": [[0, 0, 0.3, 0, 0, 0, 1] + [0.0] * 12] * 3}, ["fps", "frame duration"]),
        ({"FrameDuration": 1e9, "Frames": [[0, 0, 0.3, 0, 0, 0, 1] + [0.0] * 12] * 3}, ["fps"]),
        ({"FrameDuration": 0.01, "Frames": []}, ["zero frames"]),
        ({"FrameDuration": 0.01, "Frames": [[0.0] * 18] * 3}, ["expected 19"]),
        ({"FrameDuration": 0.01, "Frames": [[0, 0, 1e5, 0, 0, 0, 1] + [0.0] * 12] * 3}, ["height"]),
        ({"FrameDuration": 0.01, "Frames": [["a"] * 19] * 3}, ["non-numeric"]),
        ({"FrameDuration": 0.01, "Frames": [[0.0] * 19] * 3}, ["zero root quaternion"]),
        ([1, 2], ["JSON object"]),
    ],
)
def test_import_refuses_bad_text_clips(doc, needles, tmp_path, capsys):
    src = tmp_path / "dog_pace.txt"
    text = doc if isinstance(doc, str) else json.dumps({"LoopMode": "Wrap", **doc} if isinstance(doc, dict) else doc)
    src.write_text(text)
    rc, out, err = cli(["motions", "import", src, "--format", "motion_imitation", "--out", tmp_path / "o"], capsys)
    assert_clean_error(rc, err, "dog_pace.txt", *needles)


def test_import_nan_literal_frames_are_refused(tmp_path, capsys):
    src = tmp_path / "dog_pace.txt"
    frames = ",".join(["[NaN" + ", 0" * 18 + "]"] * 3)
    src.write_text('{"LoopMode": "Wrap", "FrameDuration": 0.01, "Frames": [' + frames + "]}")
    rc, out, err = cli(["motions", "import", src, "--format", "motion_imitation", "--out", tmp_path / "o"], capsys)
    assert_clean_error(rc, err, "NaN")


def test_capture_refuses_bad_arguments(tmp_path, capsys):
    for args, needle in [(["--duration", "0"], "--duration"), (["--duration", "nan"], "--duration"),
                         (["--label", "a/b"], "--label"), (["--seed", "-3"], "--seed")]:  # fmt: skip
        rc, out, err = cli(["motions", "capture", "--robot", "a1", "--gait", "walk", "--out", tmp_path / "c", *args],
                           capsys)  # fmt: skip
        assert_clean_error(rc, err, needle)


# ------------------------------------------------------------------------------ library integrity


def test_a_clip_changed_behind_the_manifest_is_detected(lib, capsys):
    entry = load_manifest(lib)[0]
    p = lib / entry["file"]
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])  # half-written
    with pytest.raises(Exception, match="sha256"):
        load_library_clip(entry["name"], lib)


def test_a_bad_report_in_the_library_is_a_clean_error(lib, tmp_path, capsys):
    (lib / "retarget_report.json").write_text("[1, 2]")
    before = snapshot(lib)
    rc, out, err = cli(["motions", "retarget", _clip(tmp_path, "walk_c"), "--out", lib], capsys)
    assert_clean_error(rc, err, "retarget_report.json", "clips")
    assert snapshot(lib) == before


@pytest.mark.parametrize(("at", "nth"), [("fsync", 1), ("fsync", 2), ("replace", 2), ("rename", 1)])
def test_retarget_killed_mid_write_leaves_the_library_whole(lib, tmp_path, at, nth):
    before = snapshot(lib)
    new = _clip(tmp_path, "walk_a", root_pos=_set((slice(None), 1), 0.01))  # replaces an existing entry
    res = run_killed(["motions", "retarget", new, _clip(tmp_path, "walk_d"), "--out", lib], at=at, nth=nth)
    assert res.returncode == -signal.SIGKILL, res.stderr
    assert snapshot(lib) == before
    for e in load_manifest(lib):  # the next reader: every entry is there and matches its hash
        load_library_clip(e["name"], lib)


def test_retarget_interrupted_cleans_up(lib, tmp_path):
    before = snapshot(lib)
    res = run_killed(["motions", "retarget", _clip(tmp_path, "walk_e"), "--out", lib], at="fsync", nth=2, sig="SIGINT")
    assert res.returncode == 130 and "Traceback" not in res.stderr
    assert snapshot(lib) == before and leftovers(lib.parent) == []


def test_retarget_into_a_library_keeps_the_other_entries(lib, tmp_path, capsys):
    rc, out, err = cli(["motions", "retarget", _clip(tmp_path, "walk_f"), "--out", lib], capsys)
    assert rc == 0, err
    names = {e["name"] for e in load_manifest(lib)}
    assert names == {"walk_a", "walk_b", "walk_f"}
    assert all("sha256" in e for e in load_manifest(lib))
    for n in names:
        load_library_clip(n, lib)


@pytest.mark.parametrize("command", ["show", "retarget"])
def test_a_missing_model_file_is_refused_even_when_unused(command, tmp_path, capsys):
    rc, out, err = cli(["motions", command, _clip(tmp_path), "--model", tmp_path / "nowhere.urdf",
                        "--out", tmp_path / "o"], capsys)  # fmt: skip
    assert_clean_error(rc, err, "--model", "nowhere.urdf")


@pytest.mark.parametrize(
    "argv",
    [["motions", "capture", "--robot", "a1", "--gait", "walk"],
     ["motions", "import", "x.txt", "--format", "motion_imitation", "--robot", "laikago"],
     ["inspect", "--controller", "go2-expert"]],
)  # fmt: skip
def test_a_model_file_for_a_shipped_robot_is_refused_not_ignored(argv, tmp_path, capsys):
    model = tmp_path / "robot.urdf"
    model.write_text("<robot/>")
    rc, out, err = cli([*argv, "--model", model, "--out", tmp_path / "o"], capsys)
    assert_clean_error(rc, err, "--model", "max")


@pytest.mark.parametrize("label", ["", "a b", "../x", "x/y"])
def test_capture_refuses_labels_that_are_not_file_names(label, tmp_path, capsys):
    rc, out, err = cli(["motions", "capture", "--robot", "a1", "--gait", "walk", "--label", label,
                        "--out", tmp_path / "c"], capsys)  # fmt: skip
    assert_clean_error(rc, err, "--label")
