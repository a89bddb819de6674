"""The shipped Go2 reference library: manifest consistent with the files; manifest helpers."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import GAITS, load_clip
from quadinspect.motion.library import (
    LIBRARY_FIELDS,
    MANIFEST_NAME,
    library_clips,
    library_dir,
    load_entry,
    load_library_clip,
    load_manifest,
    repack_library,
    update_manifest,
    write_library_clip,
)
from quadinspect.robots.experts import EXPERT_ROBOTS


def test_library_is_inside_the_installed_package():
    import quadinspect.motion

    assert library_dir().parent.samefile(next(iter(quadinspect.motion.__path__)))
    assert (library_dir() / MANIFEST_NAME).is_file()


def _omitted() -> set[str]:
    """Expert × gait pairs the build script leaves out (its ``SKIP``, each with its reason there)."""
    script = (Path(__file__).resolve().parents[2] / "scripts/build_motion_library.sh").read_text()
    m = re.search(r'^SKIP=\$\{SKIP:-"([^"]*)"\}', script, re.M)
    assert m, "scripts/build_motion_library.sh has no SKIP list"
    return set(m.group(1).split())


OMITTED = _omitted()


def test_manifest_has_every_expert_and_gait():
    names = {e["name"] for e in load_manifest()}
    expected = {f"{r}_{g}" for r, g in itertools.product(EXPERT_ROBOTS, GAITS)}
    assert sorted(expected - names - OMITTED) == [], "clips missing from the shipped library"
    assert not OMITTED & names, "an omitted clip is in the library: drop it from OMITTED"


def test_manifest_consistent_with_the_files():
    entries = load_manifest()
    assert entries
    total = 0
    for e in entries:
        assert set(LIBRARY_FIELDS) <= set(e)
        path = library_dir() / e["file"]
        assert load_clip(path).keypoints is None  # left out of the file: forward kinematics gives them
        clip = load_entry(library_dir(), e)
        total += path.stat().st_size
        assert (clip.robot, e["target_robot"]) == ("go2", "go2") and e["robot"] in EXPERT_ROBOTS
        assert clip.gait == e["gait"] and e["name"] == f"{e['robot']}_{e['gait']}"
        assert clip.source.startswith(f"retarget:{e['robot']}:")
        assert clip.num_frames == e["frames"] and clip.fps == pytest.approx(e["fps"])
        assert clip.duration == pytest.approx(e["duration_s"])
        assert clip.keypoints is not None and clip.keypoints.shape == (clip.num_frames, 8, 3)
        k = e["keypoint_error_mm"]
        assert 0 <= k["mean"] <= k["p95"] <= k["max"]
        assert k["max"] == pytest.approx(1000 * clip.extra["keypoint_error_m"].max(), rel=1e-3)
        assert e["joint_limit_violations"]["count"] == 0
        assert e["foot_penetration_mm"] < 1e-3
        assert e["command"].startswith("quadinspect motions retarget")
    assert total < 15e6  # the whole library stays small (issue 10)


def test_manifest_speeds_match_the_gaits():
    by_gait = {g: [e["mean_speed_mps"] for e in library_clips(gait=g)] for g in GAITS}
    assert all(v > 0.2 for v in by_gait["walk"] + by_gait["run"])
    assert all(v < -0.2 for v in by_gait["backward"])
    spin_yaw = [abs(e["mean_yaw_rate_radps"]) for e in library_clips(gait="spin")]
    assert all(w > 0.5 for w in spin_yaw)


def test_load_library_clip_by_name():
    first = load_manifest()[0]
    assert load_library_clip(first["name"]).gait == first["gait"]
    with pytest.raises(QuadinspectError, match="no clip 'nonexistent'"):
        load_library_clip("nonexistent")


def test_update_manifest_merges_by_name(tmp_path):
    base = {"robot": "go2", "gait": "walk", "duration_s": 1.0, "mean_speed_mps": 0.5, "file": "x.npz"}
    base["keypoint_error_mm"] = {"mean": 1.0, "p95": 2.0, "max": 3.0}
    update_manifest(tmp_path, [{**base, "name": "b"}, {**base, "name": "a"}])
    update_manifest(tmp_path, [{**base, "name": "b", "gait": "run"}])
    entries = load_manifest(tmp_path)
    assert [(e["name"], e["gait"]) for e in entries] == [("a", "walk"), ("b", "run")]
    assert library_clips(gait="run", directory=tmp_path)[0]["name"] == "b"


def test_malformed_manifest_names_the_file(tmp_path):
    (tmp_path / MANIFEST_NAME).write_text('{"clips": [')
    with pytest.raises(QuadinspectError, match=MANIFEST_NAME):
        load_manifest(tmp_path)
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"clips": [{"name": "a"}]}))
    with pytest.raises(QuadinspectError, match="entry 0 is missing"):
        load_manifest(tmp_path)


def test_library_keypoints_are_the_forward_kinematics_of_the_stored_pose():
    from quadinspect.motion.kinematics import clip_keypoints
    from quadinspect.robots.experts import get_robot

    e = load_manifest()[0]
    clip = load_entry(library_dir(), e)
    stored = np.load(library_dir() / e["file"])
    assert stored["joint_pos"].dtype == np.float32 and "keypoints" not in stored.files
    assert clip.joint_pos.dtype == np.float64
    np.testing.assert_allclose(clip.keypoints, clip_keypoints(clip, get_robot("go2")), atol=1e-9)
    # the feet of a walking clip touch the ground: the recomputed keypoints are positions, not zeros
    assert clip.keypoints[:, :4, 2].min() < 0.05 < clip.keypoints[:, 4:, 2].min()


def _old_format_library(tmp_path: Path, names: tuple[str, ...]) -> Path:
    """A library of shipped clips written as before the repack (float64, keypoints in the file)."""
    from quadinspect.fileio import file_sha256

    lib = tmp_path / "lib"
    lib.mkdir()
    entries = []
    for name in names:
        e = next(x for x in load_manifest() if x["name"] == name)
        clip = load_entry(library_dir(), e)
        arrays = dict(
            fps=np.array(clip.fps), root_pos=clip.root_pos, root_quat=clip.root_quat, joint_pos=clip.joint_pos,
            joint_names=np.array(clip.joint_names), robot=np.array(clip.robot), gait=np.array(clip.gait),
            source=np.array(clip.source), keypoints=clip.keypoints,
            **{f"extra_{k}": np.asarray(v, dtype=np.float64) for k, v in clip.extra.items()},
        )  # fmt: skip
        np.savez_compressed(lib / e["file"], **arrays)
        entries.append({**e, "sha256": file_sha256(lib / e["file"])})
    update_manifest(lib, entries)
    return lib


def test_repack_halves_an_old_library_and_keeps_its_motion(tmp_path):
    names = ("a1_walk", "laikago_spin")
    lib = _old_format_library(tmp_path, names)
    before_clips = {n: load_library_clip(n, lib) for n in names}
    before, after = repack_library(lib)
    assert after < 0.55 * before
    for n in names:
        new, old = load_library_clip(n, lib), before_clips[n]  # checks the rewritten sha256 too
        assert "keypoints" not in np.load(lib / f"{n}.npz").files
        np.testing.assert_allclose(new.joint_pos, old.joint_pos, atol=1e-6)
        np.testing.assert_allclose(new.root_pos, old.root_pos, atol=1e-5)
        np.testing.assert_allclose(new.keypoints, old.keypoints, atol=2e-5)
        np.testing.assert_allclose(new.joint_vel, old.joint_vel, atol=1e-3)


def test_a_clip_without_keypoints_of_an_unknown_robot_is_a_clear_error(tmp_path):
    clip = load_library_clip("a1_walk")
    clip.robot = "not_a_robot"
    write_library_clip(clip, tmp_path / "x.npz")
    with pytest.raises(QuadinspectError, match=r"x\.npz: has no keypoints.*not_a_robot"):
        load_entry(tmp_path, {"file": "x.npz"})


def test_repack_command_reports_sizes_and_refuses_a_folder_without_a_manifest(tmp_path, capsys):
    from quadinspect.motion.commands import repack_command

    lib = _old_format_library(tmp_path, ("a1_walk",))
    assert repack_command(lib) == 0
    assert re.search(r"repacked 1 clip\(s\) in .*: \d+\.\d\d → \d+\.\d\d MB", capsys.readouterr().out)
    assert load_library_clip("a1_walk", lib).keypoints is not None
    with pytest.raises(QuadinspectError, match="no manifest.json"):
        repack_command(tmp_path / "empty")


def test_recomputed_keypoints_are_a_fresh_copy_each_load_and_follow_a_rewritten_file(tmp_path):
    lib = _old_format_library(tmp_path, ("a1_walk",))
    repack_library(lib)
    first = load_library_clip("a1_walk", lib)
    first.keypoints[:] = 0.0  # a caller scribbling on its clip must not change the next load
    second = load_library_clip("a1_walk", lib)
    assert np.abs(second.keypoints).max() > 0.1
    # the file rewritten with another pose: the keypoints are its own, not the first file's
    moved = load_library_clip("a1_walk", lib)
    moved.root_pos = moved.root_pos + np.array([1.0, 0.0, 0.0])
    write_library_clip(moved, lib / "a1_walk.npz")
    from quadinspect.fileio import file_sha256

    entry = {"file": "a1_walk.npz", "sha256": file_sha256(lib / "a1_walk.npz")}
    third = load_entry(lib, entry)
    np.testing.assert_allclose(third.keypoints[..., 0], second.keypoints[..., 0] + 1.0, atol=1e-5)


def test_every_library_clip_starts_in_its_steady_cycle():
    """No clip still holds the start of its gait (the capture's ``steady_start``, read on the Go2
    clip): a policy is checked from each clip's first frame, and the fast runs recorded after 1 s of
    settling could not be tracked from there (their first second turned the body 2.5–2.8× its steady
    peak)."""
    from quadinspect.motion.capture_report import START_TRANSIENT_LIMIT, start_transient_ratio

    ratios = {
        e["name"]: start_transient_ratio(load_library_clip(e["name"]).root_ang_vel, 1 / e["fps"])
        for e in load_manifest()
    }
    unsteady = {n: round(r, 2) for n, r in ratios.items() if not r <= START_TRANSIENT_LIMIT}
    assert not unsteady
