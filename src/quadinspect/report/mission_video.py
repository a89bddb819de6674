"""Mission video: the first seconds of a mission plus a window around each reset, as an mp4.

Rendered after the mission from files only (``mission.json``, ``trajectory.npz`` with its joint
angles, the site directory it names): every logged sample (20 Hz) is one frame, the scene rebuilt
with MuJoCo's offscreen renderer (headless: EGL unless ``MUJOCO_GL`` says otherwise). A chase camera
follows the base. Encoded by imageio's ffmpeg plugin.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import atomic_path
from quadinspect.report.mission import load_mission

VIDEO_FILE = "mission.mp4"


@dataclass(kw_only=True)
class VideoConfig:
    """What the mission video shows."""

    seconds: float = 10.0
    """Rendered from the start of the mission (s of simulated time)."""
    around_reset_s: float = 2.0
    """Rendered before and after every reset (s)."""
    max_resets: int = 10
    """Resets shown at most (the first ones): a long mission has hundreds."""
    width: int = 480
    """Frame width (px)."""
    height: int = 360
    """Frame height (px)."""
    camera_distance_m: float = 3.0
    """Chase camera distance from the base (m)."""


def _headless_gl() -> None:
    """Use EGL unless the user chose a GL backend: MuJoCo picks its backend when first imported (the
    mission imported it long before), and its default (GLFW) needs a display."""
    if os.environ.get("MUJOCO_GL"):
        return
    os.environ["MUJOCO_GL"] = os.environ["PYOPENGL_PLATFORM"] = "egl"
    from mujoco.egl import GLContext
    from mujoco.rendering.classic import gl_context

    gl_context.GLContext = GLContext


def frame_indices(t: np.ndarray, reset_times: list[float], cfg: VideoConfig) -> np.ndarray:
    """Indices of the samples to render: ``t < seconds`` or within ``around_reset_s`` of a shown reset."""
    keep = t < cfg.seconds
    for te in reset_times[: cfg.max_resets]:
        keep |= np.abs(t - te) <= cfg.around_reset_s
    return np.flatnonzero(keep)


def render_video(run: Path, cfg: VideoConfig | None = None, out: Path | None = None) -> Path:
    """Render ``run``'s video to ``out`` (default ``run/mission.mp4``); returns the path."""
    import imageio.v2 as imageio
    import mujoco

    _headless_gl()

    from quadinspect.robots.experts import get_robot
    from quadinspect.robots.spec import joint_map
    from quadinspect.sim.scene import build_spec
    from quadinspect.terrain.site import load_site

    cfg = cfg or VideoConfig()
    run = Path(run)
    rec, traj = load_mission(run)
    if "joint_pos" not in traj:
        raise QuadinspectError(f"{run / 'trajectory.npz'}: no joint_pos; rerun the mission with this version")
    src = str(rec.get("robot_source", ""))
    model_path = src.removeprefix("user-supplied: ") if src.startswith("user-supplied: ") else None
    robot = get_robot(rec["robot"], model_path)
    spec = build_spec(load_site(Path(rec["site"])).world, robot)
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.global_.offwidth = max(cfg.width, 640)
    spec.visual.global_.offheight = max(cfg.height, 480)
    model = spec.compile()
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1  # robot collision geoms live in group 3 (their visual meshes are dropped)
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation = cfg.camera_distance_m, -20.0
    resets = [e["t"] for e in rec.get("events", []) if e["kind"] == "reset"]
    idx = frame_indices(traj["t"], resets, cfg)
    fps = max(1, int(round(rec.get("config", {}).get("log_hz", 20.0))))
    out = Path(out) if out is not None else run / VIDEO_FILE
    renderer = mujoco.Renderer(model, cfg.height, cfg.width)

    def write(tmp: Path) -> None:
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=6, macro_block_size=8) as w:
            for i in idx:
                data.qpos[jm.root_qpos : jm.root_qpos + 3] = traj["pos"][i]
                data.qpos[jm.root_qpos + 3 : jm.root_qpos + 7] = traj["quat"][i]
                data.qpos[jm.qpos] = traj["joint_pos"][i]
                mujoco.mj_kinematics(model, data)
                cam.lookat[:] = traj["pos"][i]
                v = traj["lin_vel"][i]
                if np.hypot(v[0], v[1]) > 0.2:  # behind the robot while it walks
                    cam.azimuth = float(np.degrees(np.arctan2(v[1], v[0])))
                renderer.update_scene(data, cam, scene_option=opt)
                w.append_data(renderer.render())

    try:
        atomic_path(out, write)
    finally:
        renderer.close()
    return out
