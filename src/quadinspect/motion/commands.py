"""``quadinspect motions import | retarget | show | list``: clip files in, clip files + JSON + figures out."""

from __future__ import annotations

import dataclasses
import json
import shlex
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tyro

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import ensure_dir, file_sha256, save_figure, staged_dir, write_json
from quadinspect.motion.clip import KEYPOINT_NAMES, Clip, load_clip
from quadinspect.motion.importers import load_motion_imitation, load_tencent
from quadinspect.motion.kinematics import RobotKinematics, clip_keypoints, motion_summary, with_keypoints
from quadinspect.motion.library import (
    LIBRARY_FIELDS,
    library_dir,
    load_manifest,
    manifest_entry,
    repack_library,
    update_manifest,
    write_library_clip,
)
from quadinspect.motion.retarget import RetargetConfig, retarget
from quadinspect.robots.spec import LEGS, SEGMENTS, RobotSpec

DEFAULT_IMPORT_ROBOT = {"motion_imitation": "laikago", "tencent": "max"}
"""Robot a format's clips are performed by when ``--robot`` is not given."""


def _robot(name: str, model: Path | None) -> RobotSpec:
    from quadinspect.robots.experts import get_robot

    return get_robot(name, model_path=model)


def _write_json(path: Path, doc: Any) -> Path:
    return write_json(path, doc)


def import_command(
    file: tyro.conf.Positional[Path],
    format: Literal["motion_imitation", "tencent"],
    out: Path,
    model: Path | None = None,
    robot: str | None = None,
    gait: str | None = None,
    y_up_root: bool = True,
) -> int:
    """Import a kinematic clip from a text format into the clip format (keypoints by forward kinematics).

    Writes OUT/<stem>.npz and OUT/<stem>.import.json.

    Args:
        file: The text clip (motion_imitation .txt or Tencent *_ret.txt).
        format: Which text format FILE is in.
        out: Output directory.
        model: URDF of a user-supplied robot (MAX's max.urdf).
        robot: Robot performing the clip (default: laikago for motion_imitation, max for tencent).
        gait: Gait label (default: guessed from the file name, e.g. dog_pace → walk).
        y_up_root: motion_imitation only: the root orientation is in Laikago's y-up URDF frame (as in
            motion_imitation's own data); --no-y-up-root for files already in the z-up model frame.
    """
    ensure_dir(out, "--out")
    from quadinspect.robots.experts import check_model_flag

    check_model_flag(robot or DEFAULT_IMPORT_ROBOT[format], model)
    spec = _robot(robot or DEFAULT_IMPORT_ROBOT[format], model)
    if format == "motion_imitation":
        clip = load_motion_imitation(file, spec, gait=gait, y_up_root=y_up_root)
    else:
        clip = load_tencent(file, spec, gait=gait)
    clip = with_keypoints(clip, spec)
    dest = clip.save(Path(out) / f"{Path(file).stem}.npz")
    feet_z = clip.keypoints[:, :4, 2]
    summary = {
        "file": str(dest),
        "from": str(file),
        "format": format,
        "robot": clip.robot,
        "gait": clip.gait,
        "fps": clip.fps,
        "frames": clip.num_frames,
        "duration_s": clip.duration,
        "min_foot_height_m": float(feet_z.min()),
        **motion_summary(clip),
    }
    _write_json(dest.with_suffix(".import.json"), summary)
    print(
        f"imported {file} → {dest}: {clip.robot} {clip.gait}, {clip.num_frames} frames at {clip.fps:g} fps "
        f"({clip.duration:.2f} s), mean speed {summary['mean_speed_mps']:+.2f} m/s"
    )
    return 0


def _changed_flags(cfg: RetargetConfig) -> list[str]:
    """Command-line flags for the config fields that differ from the defaults."""
    flags = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if value != getattr(RetargetConfig(), f.name):
            flags += [f"--ik.{f.name.replace('_', '-')}", str(value)]
    return flags


REPORT_NAME = "retarget_report.json"


def merge_report(path: Path, command: str, config: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The retarget report at ``path`` with ``rows`` merged in by name (same name → replaced), as
    :func:`~quadinspect.motion.library.update_manifest` merges the manifest: retargeting a few clips
    into a library keeps the others' rows. Each row records the ``command`` that produced it; the
    top level holds the latest command and IK config (a row retargeted with another config keeps
    its own ``config``)."""
    old: dict[str, Any] = {}
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise QuadinspectError(f"{path}: not valid JSON ({e})") from e
        if not isinstance(old, dict) or not isinstance(old.get("clips", []), list):
            raise QuadinspectError(f"{path}: expected an object with a 'clips' list")
        if not all(isinstance(r, dict) and "name" in r for r in old.get("clips", [])):
            raise QuadinspectError(f"{path}: every entry of 'clips' needs a 'name'")
    merged: dict[str, dict[str, Any]] = {}
    for row in old.get("clips", []):
        row = dict(row)
        row.setdefault("command", old.get("command", ""))
        if old.get("config", config) != config:
            row.setdefault("config", old["config"])
        merged[row["name"]] = row
    merged.update({r["name"]: {**r, "command": command} for r in rows})
    return {"command": command, "config": config, "clips": list(merged.values())}


def _report_table(rows: list[dict[str, Any]]) -> str:
    head = (
        f"{'clip':<28} {'src':<9} {'gait':<9} {'frames':>6} {'kp mean':>8} {'p95':>6} {'max':>6} "
        f"{'lim':>4} {'pen':>5} {'skate':>6} {'fps':>6}"
    )
    lines = [head, " " * 56 + "(keypoint error mm, limit violations, penetration mm, skating mm/s, solver fps)"]
    for r in rows:
        e = r["keypoint_error_mm"]
        lines.append(
            f"{r['name']:<28} {r['source_robot']:<9} {r['gait']:<9} {r['frames']:>6} {e['mean']:>8.1f} "
            f"{e['p95']:>6.1f} {e['max']:>6.1f} {r['joint_limit_violations']['count']:>4} "
            f"{r['foot_penetration_mm']:>5.1f} {r['foot_skating_mm_s']:>6.0f} {r['solver_frames_per_s']:>6.0f}"
        )
    return "\n".join(lines)


def retarget_command(
    clips: tyro.conf.Positional[list[Path]],
    out: Path,
    model: Path | None = None,
    target: str = "go2",
    ik: RetargetConfig = RetargetConfig(),  # noqa: B008 - read-only default, tyro turns it into --ik.* flags
) -> int:
    """Retarget clips onto Go2 by keypoint IK (paper Eq. 1) and report the errors.

    The source robot of each clip is its ``robot`` field. Writes OUT/<stem>.npz per clip,
    OUT/retarget_report.json (one entry per clip: keypoint_error_mm mean/p95/max, joint-limit
    violations, foot penetration and skating, highest collision point, solver frames/s) and merges
    the clips into OUT/manifest.json, which makes OUT a motion library. Both files are merged by
    clip name: retargeting a few clips into an existing library keeps the other clips' entries.

    Args:
        clips: Clip files (.npz) to retarget.
        out: Output directory.
        model: URDF of a user-supplied source robot (MAX's max.urdf).
        target: Target robot.
        ik: Retargeting IK settings.
    """
    from quadinspect.motion.retarget import check_config

    if not clips:
        raise QuadinspectError("no clips given to retarget")
    check_config(ik)
    names = [Path(p).stem for p in clips]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise QuadinspectError(f"clips {dup} are given more than once (by name); each names one library entry")
    loaded = [load_clip(p) for p in clips]  # fail on a bad file before any work
    out = Path(out)
    command = shlex.join(
        ["quadinspect", "motions", "retarget", *map(str, clips), "--out", str(out)]
        + (["--model", str(model)] if model else [])
        + (["--target", target] if target != "go2" else [])
        + _changed_flags(ik)
    )
    rows, results = _retarget_all(clips, loaded, model, _robot(target, None), ik)
    _write_library(out, command, ik, rows, results)
    print(_report_table(rows))
    print(f"wrote {len(rows)} clip(s), {out / REPORT_NAME} and {out / 'manifest.json'}")
    return 0


def _retarget_all(
    clips: list[Path], loaded: list[Clip], model: Path | None, target_spec: RobotSpec, ik: RetargetConfig
) -> tuple[list[dict[str, Any]], list[tuple[str, Clip, dict[str, Any]]]]:
    """Retarget every clip (a failure names its file); returns the report rows and (name, clip, report)."""
    from tqdm import tqdm

    rows, results = [], []
    total = sum(c.num_frames for c in loaded)
    with tqdm(total=total, unit="frame", desc="retarget", leave=False, disable=None) as bar:  # None: off without a tty
        for path, clip in zip(clips, loaded, strict=True):
            try:
                source = _robot(clip.robot, model)
                result, report = retarget(clip, source, target_spec, ik, progress=bar.update)
            except QuadinspectError as e:
                raise QuadinspectError(f"{path}: {e}") from e
            name = Path(path).stem
            rows.append({"name": name, "file": f"{name}.npz", "from": str(path), **report})
            results.append((name, result, report))
    return rows, results


def _write_library(
    out: Path,
    command: str,
    ik: RetargetConfig,
    rows: list[dict[str, Any]],
    results: list[tuple[str, Clip, dict[str, Any]]],
) -> None:
    """Clips, the merged report and the merged manifest into ``out`` (an existing library keeps its
    other clips)."""
    # The library (clips + report + manifest) changes as one: built in a fresh folder, swapped in at the end.
    with staged_dir(out, "--out") as stage:
        report_doc = merge_report(stage / REPORT_NAME, command, dataclasses.asdict(ik), rows)
        write_json(stage / REPORT_NAME, report_doc)
        entries = []
        for name, result, report in results:
            dest = write_library_clip(result, stage / f"{name}.npz")
            entry = manifest_entry(name, dest.name, result, report, command)
            entries.append({**entry, "sha256": file_sha256(dest)})
        update_manifest(stage, entries)


def _plot_joints(clip: Clip, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(clip.num_frames) / clip.fps
    fig, axes = plt.subplots(4, 3, figsize=(11, 8), sharex=True)
    for j in range(12):
        ax = axes[j // 3, j % 3]
        ax.plot(t, clip.joint_pos[:, j], lw=1)
        ax.set_title(f"{LEGS[j // 3]} {SEGMENTS[j % 3]}", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("angle (rad)")
    fig.suptitle(f"{clip.robot} {clip.gait}: joint angles ({clip.source})", fontsize=10)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


def _plot_keypoint_error(clip: Clip, err_m: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(clip.num_frames) / clip.fps
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for k, ax in enumerate(axes):
        for i in range(4):
            ax.plot(t, 1000 * err_m[:, 4 * k + i], lw=1, label=KEYPOINT_NAMES[4 * k + i])
        ax.set_ylabel("error (mm)")
        ax.legend(fontsize=8, ncol=4)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"{clip.robot} {clip.gait}: retargeting keypoint error per frame", fontsize=10)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


def show_command(clip: tyro.conf.Positional[Path], out: Path, model: Path | None = None) -> int:
    """Plot a clip: joint-angle curves, keypoint error per frame (retargeted clips) and gait statistics.

    Writes OUT/<stem>_joints.png, OUT/<stem>_keypoint_error.png (when the clip has per-frame errors),
    OUT/<stem>_gait.png and OUT/<stem>.json (motion summary, error statistics, gait statistics).

    Args:
        clip: The clip file (.npz).
        out: Output directory.
        model: URDF of a user-supplied robot (MAX), needed only when the clip has no keypoints.
    """
    from quadinspect.motion.gait_stats import gait_statistics, plot_gait_comparison

    c = load_clip(clip)
    out = ensure_dir(out, "--out")
    stem = Path(clip).stem
    spec = _robot(c.robot, model)
    kp = c.keypoints if c.keypoints is not None else clip_keypoints(c, spec, RobotKinematics(spec))
    figures = {"joints": str(out / f"{stem}_joints.png")}
    _plot_joints(c, Path(figures["joints"]))
    doc: dict[str, Any] = {"clip": str(clip), "robot": c.robot, "gait": c.gait, "source": c.source}
    doc.update(fps=c.fps, frames=c.num_frames, duration_s=c.duration, **motion_summary(c))
    err = c.extra.get("keypoint_error_m")
    if err is not None and err.shape == (c.num_frames, 8):
        figures["keypoint_error"] = str(out / f"{stem}_keypoint_error.png")
        _plot_keypoint_error(c, err, Path(figures["keypoint_error"]))
        e = 1000.0 * err.astype(np.float64)
        doc["keypoint_error_mm"] = {"mean": float(e.mean()), "p95": float(np.percentile(e, 95)), "max": float(e.max())}
    stats = gait_statistics(kp[:, :4], c.fps, ground_z=0.0, foot_radius=spec.foot_radius)
    doc["gait_statistics"] = stats
    src = c.extra.get("source_feet")
    figures["gait"] = str(out / f"{stem}_gait.png")
    if src is not None and src.shape == (c.num_frames, 4, 3):
        # Retargeted clip: compare Go2's feet with the scaled source feet they were fitted to.
        src_stats = gait_statistics(src.astype(np.float64), c.fps, ground_z=0.0, foot_radius=spec.foot_radius)
        doc["source_gait_statistics"] = src_stats
        plot_gait_comparison(stats, src_stats, (f"{c.robot} (retargeted)", "source (scaled)"), figures["gait"])
    elif c.extra.get("contact") is not None and c.extra["contact"].shape == (c.num_frames, 4):
        # Captured clip: foot-height contact detection against the simulator's contact flags.
        sim_stats = gait_statistics(
            kp[:, :4], c.fps, ground_z=0.0, contact=c.extra["contact"].astype(bool), foot_radius=spec.foot_radius
        )
        doc["simulator_contact_gait_statistics"] = sim_stats
        labels = (f"{c.robot} (contact from foot height)", f"{c.robot} (simulator contact)")
        plot_gait_comparison(stats, sim_stats, labels, figures["gait"])
    else:
        plot_gait_comparison(stats, stats, (f"{c.robot} {c.gait}", f"{c.robot} {c.gait}"), figures["gait"])
    doc["figures"] = figures
    _write_json(out / f"{stem}.json", doc)
    line = f"{stem}: {c.robot} {c.gait}, {c.duration:.2f} s, mean speed {doc['mean_speed_mps']:+.2f} m/s"
    if "keypoint_error_mm" in doc:
        line += f", keypoint error {doc['keypoint_error_mm']['mean']:.1f} mm mean"
    print(line)
    print(f"wrote {', '.join(figures.values())} and {out / f'{stem}.json'}")
    return 0


def repack_command(library: Path | None = None) -> int:
    """Rewrite a motion library's clips in the current file format (float32, keypoints left out and
    recomputed on load), updating its manifest; a library written by an older version halves in size.

    Args:
        library: Library folder (one with a manifest.json); default: the shipped library.
    """
    directory = Path(library) if library is not None else library_dir()
    if not (directory / "manifest.json").is_file():
        raise QuadinspectError(f"--library {directory}: no manifest.json there (not a motion library)")
    before, after = repack_library(directory)
    print(f"repacked {len(load_manifest(directory))} clip(s) in {directory}: {before / 1e6:.2f} → {after / 1e6:.2f} MB")
    return 0


def list_command(json: bool = False) -> int:
    """List the shipped Go2 reference-motion library (its manifest).

    Args:
        json: Print the manifest entries as a JSON list instead of a table.
    """
    import json as json_module

    entries = load_manifest()
    if json:
        print(json_module.dumps(entries, indent=1))
        return 0
    if not entries:
        print(f"no clips in the motion library at {library_dir()} (run scripts/build_motion_library.sh)")
        return 0
    head = f"{'name':<18} {'robot':<9} {'gait':<9} {'dur s':>6} {'speed m/s':>9} {'yaw rad/s':>9}"
    print(f"{head} {'kp err mm mean/p95/max':>24}")
    for e in entries:
        k = e["keypoint_error_mm"]
        err = f"{k['mean']:.1f}/{k['p95']:.1f}/{k['max']:.1f}"
        yaw = e.get("mean_yaw_rate_radps", float("nan"))
        print(
            f"{e['name']:<18} {e['robot']:<9} {e['gait']:<9} "
            f"{e['duration_s']:>6.2f} {e['mean_speed_mps']:>+9.2f} {yaw:>+9.2f} {err:>24}"
        )
    print(f"{len(entries)} clip(s) in {library_dir()}; fields: {', '.join(LIBRARY_FIELDS)} (+ more with --json)")
    return 0
