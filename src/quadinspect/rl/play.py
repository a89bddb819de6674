"""Look at a primitive: render Go2 tracking a library clip beside a ghost of the reference (issue 7, item 9).

``quadinspect play primitive --clip NAME --out DIR`` runs the VQ-VAE through :class:`ImitationEnv`
(one env, the clip from its first frame, foot friction fixed) and renders, offscreen, the simulated
robot next to a translucent, collision-free second Go2 posed kinematically at the reference frame of
the same instant. Writes ``DIR/NAME.mp4`` (H.264 via imageio-ffmpeg), ``DIR/NAME_strip.png`` (evenly
spaced frames side by side) and ``DIR/NAME_play.json``.

Headless GL: :mod:`quadinspect.rl.offscreen` (EGL, else OSMesa; ``MUJOCO_GL=egl|osmesa`` picks one).
Where the episode ends (fall or end of
the clip) the task resets to the clip's first frame and the video goes on; ``resets`` counts them.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import tyro

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import dumps_json
from quadinspect.rl.offscreen import BACKENDS as BACKENDS  # re-exported: the renderer lived here
from quadinspect.rl.offscreen import OffscreenRenderer
from quadinspect.rl.offscreen import gl_available as gl_available
from quadinspect.rl.offscreen import open_gl_context as open_gl_context
from quadinspect.sim.world import SITE_FRICTION

if TYPE_CHECKING:
    from quadinspect.tasks.imitation import ImitationConfig

GHOST_PREFIX = "ghost/"


@dataclass(kw_only=True)
class FollowCamera:
    """A free camera that follows a point through a first-order filter (so the gait does not shake it)."""

    distance: float = 1.8
    """Camera distance (m) from the followed point."""
    azimuth: float = 60.0
    """Camera azimuth (deg, MuJoCo convention: 90 looks along +y)."""
    elevation: float = -18.0
    """Camera elevation (deg, negative looks down)."""
    smoothing_s: float = 0.3
    """Time constant (s) of the follow filter."""


class Follower:
    """Renders frames at ``fps`` from ``renderer`` with its camera set by ``cfg``, looking at a filtered
    copy of the point each frame is given."""

    def __init__(self, renderer: OffscreenRenderer, cfg: FollowCamera, fps: float):
        self.renderer, self.look = renderer, None
        cam = renderer.camera
        cam.distance, cam.azimuth, cam.elevation = cfg.distance, cfg.azimuth, cfg.elevation
        self.alpha = 1.0 - math.exp(-1.0 / (fps * max(cfg.smoothing_s, 1e-6)))

    def follow(self, centre: np.ndarray) -> None:
        """Move the camera one filter step toward ``centre`` (a frame that is not drawn)."""
        self.look = centre.copy() if self.look is None else self.look + self.alpha * (centre - self.look)
        self.renderer.camera.lookat[:] = self.look

    def frame(self, data, centre: np.ndarray) -> np.ndarray:
        """RGB frame of ``data`` with the camera moved a filter step toward ``centre``."""
        self.follow(centre)
        return self.renderer.render(data)


@dataclass(kw_only=True)
class PlayConfig:
    """``quadinspect play primitive`` settings."""

    seconds: float | None = None
    """Video length (s); None = one pass of the clip."""
    fps: int = 30
    """Video frame rate (frames/s)."""
    width: int = 480
    """Frame width (px)."""
    height: int = 360
    """Frame height (px)."""
    friction: float = SITE_FRICTION
    """Foot friction of the run (-): the site's ``SITE_FRICTION`` (training samples U(0.4, 1.0))."""
    ghost_offset: tuple[float, float, float] = (0.0, 0.7, 0.0)
    """World-frame offset (m) of the reference ghost from the reference pose; zeros overlay it on the robot."""
    ghost_alpha: float = 0.3
    """Opacity of the ghost."""
    strip_frames: int = 6
    """Frames side by side in the PNG strip."""
    strip_scale: float = 0.5
    """Size of a strip frame relative to a video frame."""
    camera: FollowCamera = field(default_factory=FollowCamera)
    """Where the camera looks from (it follows the midpoint of robot and ghost)."""


_DEFAULTS = PlayConfig()


# --- scene ----------------------------------------------------------------------------------------------
def render_spec(ghost_alpha: float):
    """Plane + Go2 + a collision-free translucent Go2 attached under :data:`GHOST_PREFIX`, for drawing only."""
    from quadinspect.robots.go2 import go2_robot
    from quadinspect.sim.scene import build_spec
    from quadinspect.sim.world import World

    robot = go2_robot()
    spec = build_spec(World(), robot)
    style_scene(spec)
    ghost = robot.load_spec()
    for g in ghost.geoms:
        g.contype, g.conaffinity = 0, 0
        g.rgba = [0.35, 0.65, 1.0, ghost_alpha]
    for a in list(ghost.actuators):
        ghost.delete(a)
    ghost.option.cone, ghost.option.impratio = spec.option.cone, spec.option.impratio  # no attach conflict
    spec.attach(ghost, prefix=GHOST_PREFIX, frame=spec.worldbody.add_frame())
    return spec


def style_scene(spec) -> None:
    """Colours for a rendered world + robot spec (:func:`quadinspect.sim.scene.build_spec`): dark trunk,
    orange legs, a checkered ground, a sky and a key light; obstacles keep their own colours."""
    import mujoco

    robot_root = spec.worldbody.first_body()
    for g in spec.geoms:
        if g.name == "terrain" or g.parent.name == spec.worldbody.name:
            continue
        trunk = g.parent.name == robot_root.name
        g.rgba = [0.22, 0.24, 0.28, 1.0] if trunk else [0.95, 0.55, 0.15, 1.0]
    checker, skybox = mujoco.mjtBuiltin.mjBUILTIN_CHECKER, mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=checker,
        width=256,
        height=256,
        rgb1=[0.80, 0.80, 0.78],
        rgb2=[0.68, 0.68, 0.66],
    )
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=skybox,
        width=256,
        height=256,
        rgb1=[0.55, 0.70, 0.90],
        rgb2=[0.95, 0.96, 1.0],
    )
    spec.add_material(name="grid", textures=["", "grid"], texrepeat=[8, 8], reflectance=0.0)
    for g in spec.geoms:
        if g.name == "terrain":
            g.material, g.rgba = "grid", [1.0, 1.0, 1.0, 1.0]
    light = spec.worldbody.add_light()
    light.pos, light.dir = [0.0, -1.0, 4.0], [0.0, 0.3, -1.0]
    light.diffuse = [0.6, 0.6, 0.6]
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]


# --- the run --------------------------------------------------------------------------------------------
def check_render_settings(cfg, out: Path) -> None:
    """Refuse a frame size, rate or length no video can have, and an ``--out`` that is a file."""
    if cfg.fps < 1 or cfg.width < 16 or cfg.height < 16:
        raise QuadinspectError(f"--fps/--width/--height must be ≥ 1/16/16, got {cfg.fps}/{cfg.width}/{cfg.height}")
    if cfg.seconds is not None and cfg.seconds <= 0:
        raise QuadinspectError(f"--seconds must be positive, got {cfg.seconds}")
    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")


def _task_config(meta: dict, clip: str, friction: float) -> ImitationConfig:
    """One env, ``clip`` from frame 0, fixed friction; observation settings from the checkpoint."""
    from quadinspect.sim.config import SimConfig
    from quadinspect.tasks.imitation import ImitationConfig

    task = meta["task"]
    if task.get("action_base", "current") != "current":
        raise QuadinspectError(f"checkpoint task action_base is {task['action_base']!r}; play needs 'current'")
    keep = ("history", "action_scale", "max_tilt_rad", "max_root_error_m", "max_orientation_error_rad")
    return ImitationConfig(
        num_envs=1,
        clips=(clip,),
        start_uniform=False,
        action_base="current",
        ref_offsets_s=tuple(task["ref_offsets_s"]),
        sim=SimConfig(num_envs=1, num_workers=1, foot_friction_range=(friction, friction)),
        **{k: task[k] for k in keep if k in task},
    )


def _write_atomic(path: Path, write) -> None:
    from quadinspect.fileio import atomic_path

    atomic_path(path, write)


def play_primitive(clip: str, out: Path, checkpoint: Path | None = None, cfg: PlayConfig | None = None) -> dict:
    """Render the primitive tracking ``clip``; returns the summary written to ``NAME_play.json``."""
    import mujoco
    import torch

    from quadinspect.policies.primitive import load_vqvae, shipped_primitive_path
    from quadinspect.robots.go2 import go2_robot
    from quadinspect.robots.spec import joint_map
    from quadinspect.tasks.imitation import ImitationEnv, load_clips

    cfg = cfg or PlayConfig()
    check_render_settings(cfg, out)
    torch.set_num_threads(1)
    ckpt = Path(checkpoint) if checkpoint is not None else shipped_primitive_path()
    net, meta = load_vqvae(ckpt)
    task = _task_config(meta, clip, cfg.friction)
    clips = load_clips(task)  # an unknown clip name fails before anything starts
    model = render_spec(cfg.ghost_alpha).compile()
    renderer = OffscreenRenderer(model, cfg.width, cfg.height)  # no GL: fail before the simulator starts
    env = None
    try:
        env = ImitationEnv(task, clips=clips)
        if env.hist.shape[1] * env.hist.shape[2] != net.proprio_dim:
            raise QuadinspectError(
                f"{ckpt}: network takes {net.proprio_dim} proprio values, the task gives "
                f"{env.hist.shape[1] * env.hist.shape[2]}"
            )
        data = mujoco.MjData(model)
        robot = go2_robot()
        jm, gm, sm = joint_map(model, robot), joint_map(model, robot, GHOST_PREFIX), env.sim.jmap
        out.mkdir(parents=True, exist_ok=True)
        summary = _run(env, net, data, model, renderer, (jm, gm, sm), cfg, out, clip)
    finally:
        renderer.close()
        if env is not None:
            env.close()
    summary["checkpoint"] = str(ckpt)
    _write_atomic(out / f"{clip}_play.json", lambda p: p.write_text(dumps_json(summary, p) + "\n"))
    return summary


def _run(env, net, data, model, renderer: OffscreenRenderer, maps, cfg: PlayConfig, out: Path, clip: str) -> dict:
    """Step the policy at 100 Hz, render at ``cfg.fps``; writes the mp4 and the strip."""
    import imageio.v2 as imageio
    import torch
    from tqdm import tqdm

    ref = env.ref
    env.forced_clip = torch.zeros(1, dtype=torch.long)
    clip_s = float(ref.length[0] - 1) * env.dt
    seconds = cfg.seconds if cfg.seconds is not None else clip_s
    n_frames = max(1, int(round(seconds * cfg.fps)))
    follow = Follower(renderer, cfg.camera, cfg.fps)
    offset = np.asarray(cfg.ghost_offset, dtype=np.float64)
    run = _Playback(env, net)
    strip_at = set(np.linspace(0, n_frames - 1, min(cfg.strip_frames, n_frames)).round().astype(int).tolist())
    strip: list[np.ndarray] = []
    video = out / f"{clip}.mp4"
    tmp_video = video.with_name(f".{video.stem}.tmp{os.getpid()}.mp4")
    writer = imageio.get_writer(
        tmp_video, fps=cfg.fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error"
    )
    try:
        for k in tqdm(range(n_frames), desc=f"play {clip}", unit="frame", mininterval=1.0, leave=False):
            run.advance_to(int(round(k / cfg.fps / env.dt)))
            frame = follow.frame(data, _pose_scene(env, data, model, maps, offset))
            writer.append_data(frame)
            if k in strip_at:
                strip.append(frame)
        writer.close()
        os.replace(tmp_video, video)
    finally:
        writer.close()
        tmp_video.unlink(missing_ok=True)
    strip_path = out / f"{clip}_strip.png"
    write_strip(strip, cfg.strip_scale, strip_path)
    return {
        "clip": clip,
        "video": str(video),
        "strip": str(strip_path),
        "frames": n_frames,
        "fps": cfg.fps,
        "seconds": n_frames / cfg.fps,
        "clip_seconds": clip_s,
        "policy_steps": run.step,
        "resets": run.resets,
        "falls_or_lost": run.falls,
        "mean_joint_error_rad": float(np.mean(run.joint_err)) if run.joint_err else None,
        "codes_used": len(set(run.codes)),
        "gl_backend": renderer.backend,
        "size": [cfg.width, cfg.height],
    }


class _Playback:
    """The primitive driving the one-env task, with the counts the summary reports."""

    def __init__(self, env, net) -> None:
        self.env, self.net = env, net
        self.obs = env.get_observations()
        self.step, self.resets, self.falls = 0, 0, 0
        self.joint_err: list[float] = []
        self.codes: list[int] = []

    def advance_to(self, target: int) -> None:
        """Policy steps until ``target`` steps have run in all (an ended episode resets and goes on)."""
        import torch

        env, ref = self.env, self.env.ref
        while self.step < target:
            with torch.inference_mode():
                action, idx, _ = self.net(self.obs["proprio"], self.obs["reference"])
            self.obs, _, done, extras = env.step(action)
            self.codes.append(int(idx[0]))
            if bool(done[0]):
                self.resets += 1
                self.falls += int(bool(extras["terminated"][0]))
            else:
                row = int(ref.start[0] + env.frame[0])
                self.joint_err.append(float((ref.joint_pos[row] - env.joint_pos[0]).abs().mean()))
            self.step += 1


def _pose_scene(env, data, model, maps, offset: np.ndarray) -> np.ndarray:
    """The robot as simulated and the ghost at the reference frame of this instant (+ ``offset``) into
    ``data``; returns the point the camera follows."""
    import mujoco

    jm, gm, sm = maps
    ref = env.ref
    q = env.sim.qpos[0]
    row = int(ref.start[0] + min(int(env.frame[0]), int(ref.length[0]) - 1))
    g = ref.qpos0[row]
    data.qpos[jm.root_qpos : jm.root_qpos + 7] = q[sm.root_qpos : sm.root_qpos + 7]
    data.qpos[jm.qpos] = q[sm.qpos]
    data.qpos[gm.root_qpos : gm.root_qpos + 7] = g[sm.root_qpos : sm.root_qpos + 7]
    data.qpos[gm.root_qpos : gm.root_qpos + 3] += offset
    data.qpos[gm.qpos] = g[sm.qpos]
    mujoco.mj_kinematics(model, data)
    centre = 0.5 * (data.qpos[jm.root_qpos : jm.root_qpos + 3] + data.qpos[gm.root_qpos : gm.root_qpos + 3])
    centre[2] = 0.25
    return centre


def write_strip(strip: list[np.ndarray], scale: float, path: Path) -> None:
    """The strip frames side by side, scaled by ``scale``, 2 px white between them (PNG)."""
    from PIL import Image

    height, width = strip[0].shape[:2]
    w, h = max(1, round(width * scale)), max(1, round(height * scale))
    gap = np.full((h, 2, 3), 255, dtype=np.uint8)  # white 2 px between frames
    tiles = [np.asarray(Image.fromarray(f).resize((w, h), Image.LANCZOS)) for f in strip]
    img = Image.fromarray(np.concatenate([x for t in tiles for x in (t, gap)][:-1], axis=1))
    _write_atomic(path, lambda p: img.save(p, format="PNG"))


def play_primitive_command(
    clip: str,
    out: Path,
    checkpoint: Path | None = None,
    cfg: Annotated[PlayConfig, tyro.conf.arg(name="")] = _DEFAULTS,
) -> int:
    """Render an mp4 (and a PNG frame strip) of Go2 driven by the primitive tracking a library clip,
    beside a translucent ghost of the reference.

    Args:
        clip: Library clip name (see 'quadinspect motions list').
        out: Output directory (CLIP.mp4, CLIP_strip.png, CLIP_play.json).
        checkpoint: Primitive checkpoint (default: the shipped primitive).
        cfg: Rendering settings.
    """
    s = play_primitive(clip, out, checkpoint, cfg)
    print(
        f"wrote {s['video']} ({s['frames']} frames, {s['fps']} fps, {s['gl_backend']}) and {s['strip']}; "
        f"resets {s['resets']}, mean joint error {s['mean_joint_error_rad']}"
    )
    return 0
