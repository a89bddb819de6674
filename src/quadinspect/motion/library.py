"""The Go2 reference-motion library: retargeted clips plus a ``manifest.json`` describing them.

A library is a directory of ``.npz`` clips and one ``manifest.json`` (a JSON object with ``clips``:
a list of entries, one per clip, see :func:`manifest_entry`). ``quadinspect motions retarget``
writes one into its output directory; the shipped library lives in the package at
``quadinspect/motion/library/`` (built by ``scripts/build_motion_library.sh``) and is located through
``importlib.resources``, so it works from a wheel install as well as from the source tree.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
from pathlib import Path
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import check_sha256, file_sha256, write_json
from quadinspect.motion.clip import Clip, load_clip
from quadinspect.motion.kinematics import RobotKinematics, with_keypoints
from quadinspect.robots.experts import get_robot
from quadinspect.robots.spec import RobotSpec

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1
LIBRARY_FIELDS: tuple[str, ...] = ("name", "robot", "gait", "duration_s", "mean_speed_mps", "keypoint_error_mm")
"""Fields every manifest entry has (the ones ``quadinspect motions list`` shows); entries carry more."""


def library_dir() -> Path:
    """Directory of the shipped Go2 library inside the installed package."""
    return Path(str(importlib.resources.files("quadinspect.motion").joinpath("library")))


def manifest_entry(name: str, file: str, clip: Clip, report: dict[str, Any], command: str) -> dict[str, Any]:
    """One manifest entry for a retargeted clip saved as ``file`` (relative to the library directory)."""
    return {
        "name": name,
        "file": file,
        "robot": report["source_robot"],  # the expert the motion came from; every clip is a Go2 clip
        "target_robot": clip.robot,
        "gait": clip.gait,
        "source": clip.source,
        "fps": clip.fps,
        "frames": clip.num_frames,
        "duration_s": clip.duration,
        "mean_speed_mps": report["mean_speed_mps"],
        "mean_lateral_speed_mps": report["mean_lateral_speed_mps"],
        "mean_yaw_rate_radps": report["mean_yaw_rate_radps"],
        "keypoint_error_mm": report["keypoint_error_mm"],
        "joint_limit_violations": report["joint_limit_violations"],
        "foot_penetration_mm": report["foot_penetration_mm"],
        "foot_skating_mm_s": report["foot_skating_mm_s"],
        "collision_top_m": report["collision_top_m"],
        "scale": report["scale"],
        "command": command,
    }


def load_manifest(directory: str | Path | None = None) -> list[dict[str, Any]]:
    """Entries of ``directory``'s manifest (default: the shipped library), sorted by name.

    A missing library gives an empty list; a malformed manifest raises QuadinspectError naming it.
    """
    path = Path(directory or library_dir()) / MANIFEST_NAME
    if not path.is_file():
        return []
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise QuadinspectError(f"{path}: not valid JSON ({e})") from e
    clips = doc.get("clips") if isinstance(doc, dict) else None
    if not isinstance(clips, list):
        raise QuadinspectError(f"{path}: expected an object with a 'clips' list")
    for i, entry in enumerate(clips):
        missing = [k for k in (*LIBRARY_FIELDS, "file") if not isinstance(entry, dict) or k not in entry]
        if missing:
            raise QuadinspectError(f"{path}: entry {i} is missing {missing}")
    return sorted(clips, key=lambda e: e["name"])


def update_manifest(directory: str | Path, entries: list[dict[str, Any]]) -> Path:
    """Merge ``entries`` into ``directory``'s manifest (same name → replaced) and write it atomically."""
    directory = Path(directory)
    merged = {e["name"]: e for e in load_manifest(directory)}
    merged.update({e["name"]: e for e in entries})
    doc = {"version": MANIFEST_VERSION, "clips": [merged[k] for k in sorted(merged)]}
    return write_json(directory / MANIFEST_NAME, doc)


def load_library_clip(name: str, directory: str | Path | None = None) -> Clip:
    """Load the library clip called ``name`` (default library: the shipped one)."""
    directory = Path(directory or library_dir())
    entries = {e["name"]: e for e in load_manifest(directory)}
    if name not in entries:
        known = ", ".join(sorted(entries)) or "none"
        raise QuadinspectError(f"no clip {name!r} in the motion library at {directory} (has: {known})")
    return load_entry(directory, entries[name])


def load_entry(directory: str | Path, entry: dict[str, Any]) -> Clip:
    """The clip a manifest entry names, checked against the entry's sha256 (when it records one):
    a clip changed or half-written behind the manifest is an error naming it, never silently used.
    Keypoints the file leaves out (library files do, :func:`write_library_clip`) are recomputed by
    forward kinematics of the clip's robot."""
    path = Path(directory) / entry["file"]
    check_sha256(path, entry.get("sha256"), Path(directory) / MANIFEST_NAME)
    clip = load_clip(path)
    if clip.keypoints is None:
        clip.keypoints = _recomputed_keypoints(clip, path)
    return clip


_KEYPOINTS: dict[tuple[str, int, int, int, str], np.ndarray] = {}
"""Keypoints recomputed per clip file (path, inode, mtime, size, robot: an atomic rewrite is a new
file): forward kinematics of a 10 s clip takes ~35 ms, and a process (a test run, a training with its
evaluations) loads the library many times."""


def _recomputed_keypoints(clip: Clip, path: Path) -> np.ndarray:
    """[T, 8, 3] keypoints of ``clip`` (loaded from ``path``) by forward kinematics, a fresh copy."""
    st = path.stat()
    key = (str(path.resolve()), st.st_ino, st.st_mtime_ns, st.st_size, clip.robot)
    hit = _KEYPOINTS.get(key)
    if hit is None:
        if len(_KEYPOINTS) > 512:
            _KEYPOINTS.clear()
        hit = with_keypoints(clip, *_kinematics(clip.robot, path)).keypoints
        _KEYPOINTS[key] = hit
    return hit.copy()


@functools.cache
def _cached_kinematics(robot: str) -> tuple[RobotSpec, RobotKinematics]:
    spec = get_robot(robot)
    return spec, RobotKinematics(spec)


def _kinematics(robot: str, path: Path) -> tuple[RobotSpec, RobotKinematics]:
    """The spec and kinematics of a library clip's robot (built once per robot: loading the whole
    library must not compile a model per clip)."""
    try:
        return _cached_kinematics(robot)
    except QuadinspectError as e:
        raise QuadinspectError(f"{path}: has no keypoints and its robot cannot give them ({e})") from None


def write_library_clip(clip: Clip, path: str | Path) -> Path:
    """Save a library clip without its keypoints: they are forward kinematics of the stored pose, and
    half of the file (the shipped library's 15 MB budget, issue 10); :func:`load_entry` recomputes them."""
    return clip.save(path, keypoints=False)


def repack_library(directory: str | Path | None = None) -> tuple[int, int]:
    """Rewrite every clip of a library in the current storage format (float32, no keypoints) and its
    manifest's sha256s; returns the (before, after) bytes of its clips. Each clip is checked against its
    sha256 before it is rewritten; the manifest is rewritten last (atomic files throughout)."""
    directory = Path(directory or library_dir())
    entries = load_manifest(directory)
    before = after = 0
    for entry in entries:
        path = directory / entry["file"]
        clip = load_entry(directory, entry)
        before += path.stat().st_size
        write_library_clip(clip, path)
        after += path.stat().st_size
        entry["sha256"] = file_sha256(path)
    update_manifest(directory, entries)
    return before, after


def library_clips(
    gait: str | None = None, robot: str | None = None, directory: str | Path | None = None
) -> list[dict[str, Any]]:
    """Manifest entries filtered by gait and/or expert robot (e.g. every ``walk`` clip)."""
    return [
        e
        for e in load_manifest(directory)
        if (gait is None or e["gait"] == gait) and (robot is None or e["robot"] == robot)
    ]
