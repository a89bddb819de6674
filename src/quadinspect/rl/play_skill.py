"""Look at a skill: render one held-out navigation episode (``quadinspect play skill NAME --out DIR``).

One env of the skill's scenario, an instance drawn from the evaluation seeds (the same offset as
``eval skill``: never used in training), the skill network (shipped by default), its prior or the
teacher choosing a code every 10 ms, until the episode ends (arrival, fall or time-out) or
``--seconds``. The episode's world is rebuilt for drawing (obstacles in their colours, a green marker
at the target) and rendered offscreen, following the robot. Writes ``NAME.mp4`` (``--no-video``: none),
``NAME_strip.png`` and ``NAME_play.json`` (outcome, speed, command, scenario parameters, codes used).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tyro

from quadinspect.fileio import atomic_path, dumps_json
from quadinspect.policies.shipped_skills import checkpoint_label
from quadinspect.rl.motion_matching import MotionMatchingConfig
from quadinspect.rl.play import FollowCamera, Follower, check_render_settings, style_scene, write_strip

TARGET_RGBA = (0.1, 0.8, 0.2, 0.8)


@dataclass(kw_only=True)
class PlaySkillConfig:
    """``quadinspect play skill`` settings."""

    seed: int = 1
    """Evaluation seed: which held-out scenario instance, speed command and friction."""
    seconds: float | None = None
    """Longest video (s); None = until the episode ends."""
    video: bool = True
    """Write the mp4 (else only the frame strip and the JSON)."""
    fps: int = 30
    """Video frame rate (frames/s); the nearest rate a whole number of 10 ms policy steps gives (30 → 33.3)."""
    width: int = 480
    """Frame width (px)."""
    height: int = 360
    """Frame height (px)."""
    strip_frames: int = 6
    """Frames side by side in the PNG strip (evenly spaced over the episode)."""
    strip_scale: float = 0.5
    """Size of a strip frame relative to a video frame."""
    camera: FollowCamera = field(default_factory=lambda: FollowCamera(distance=3.0, azimuth=135.0, elevation=-25.0))
    """Where the camera looks from (it follows the robot)."""
    teacher: MotionMatchingConfig = field(default_factory=MotionMatchingConfig)
    """Rules of the motion-matching teacher (``--policy teacher``)."""


_DEFAULTS = PlaySkillConfig()


def episode_scene(world, target_xy: np.ndarray):
    """The episode's world + Go2, styled for drawing, with a collision-free marker at the target."""
    import mujoco

    from quadinspect.robots.go2 import go2_robot
    from quadinspect.sim.scene import build_spec

    spec = build_spec(world, go2_robot())
    style_scene(spec)
    ground = float(world.ground_height(np.array([target_xy[0]]), np.array([target_xy[1]]))[0])
    g = spec.worldbody.add_geom()
    g.name = "target"
    g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    g.size = [0.25, 0.01, 0.0]
    g.pos = [float(target_xy[0]), float(target_xy[1]), ground + 0.01]
    g.rgba = list(TARGET_RGBA)
    g.contype, g.conaffinity = 0, 0
    return spec


def play_skill(
    scenario: str,
    out: Path,
    checkpoint: Path | None = None,
    policy: str = "skill",
    primitive: Path | None = None,
    cfg: PlaySkillConfig | None = None,
) -> dict:
    """Render one held-out episode of ``scenario``; returns the summary written to ``NAME_play.json``."""
    import mujoco
    import torch

    from quadinspect.policies.primitive import load_primitive
    from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
    from quadinspect.rl.eval_skill import EVAL_SEED_OFFSET, load_skill_policy
    from quadinspect.rl.offscreen import OffscreenRenderer
    from quadinspect.robots.spec import joint_map
    from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

    cfg = cfg or PlaySkillConfig()
    check_render_settings(cfg, out)
    torch.set_num_threads(1)
    task = dataclasses.replace(
        NavigationConfig(scenario=scenario),
        num_envs=1,
        seed=cfg.seed,
        world_refresh_prob=1.0,
        scenario_seed_offset=EVAL_SEED_OFFSET,
    )
    task = dataclasses.replace(task, sim=dataclasses.replace(task.sim, num_workers=0))
    prim = str(primitive) if primitive else None
    env = CodebookEnv(NavigationEnv(task), load_primitive(prim))
    renderer = None
    try:
        obs = env.get_observations()
        if policy == "teacher":
            model, teacher = None, teacher_for(env.env, prim, cfg.teacher)
        else:
            model, teacher = load_skill_policy(obs, checkpoint, policy, env.primitive, scenario), None
        nav = env.env
        world, target = nav.sim.env_worlds[0], nav.target_xy[0].numpy().astype(float)
        model_vis = episode_scene(world, target).compile()
        renderer = OffscreenRenderer(model_vis, cfg.width, cfg.height)  # no GL: fail before the episode runs
        data = mujoco.MjData(model_vis)
        maps = (joint_map(model_vis, nav.sim.robot), nav.sim.jmap)
        summary = {
            "scenario": scenario,
            "policy": policy,
            "seed": cfg.seed,
            "params": dict(nav.scenario_params[0]),
            "speed_cmd_mps": float(nav.v_cmd[0]),
            "target_xy": target.tolist(),
            "time_limit_s": float(nav.time_limit[0]) * nav.dt,
        }
        out.mkdir(parents=True, exist_ok=True)
        summary |= _run(env, obs, model, teacher, data, model_vis, renderer, maps, cfg, out / f"{scenario}.mp4")
        summary["gl_backend"] = renderer.backend
    finally:
        if renderer is not None:
            renderer.close()
        env.close()
    strip = summary.pop("_strip")
    write_strip(strip, cfg.strip_scale, out / f"{scenario}_strip.png")
    summary["strip"] = str(out / f"{scenario}_strip.png")
    summary["checkpoint"] = checkpoint_label(scenario, checkpoint, policy)
    atomic_path(out / f"{scenario}_play.json", lambda p: p.write_text(dumps_json(summary, p) + "\n"))
    return summary


def _run(env, obs, model, teacher, data, model_vis, renderer, maps, cfg: PlaySkillConfig, video: Path) -> dict:
    """Step the policy at 100 Hz until the episode ends, keeping the robot's pose at every video frame;
    then render: every frame into the mp4 (``cfg.video``), the strip's frames either way."""
    import torch
    from tqdm import tqdm

    nav = env.env
    max_steps = int(nav.time_limit[0]) + 1
    if cfg.seconds is not None:
        max_steps = min(max_steps, max(1, int(round(cfg.seconds / nav.dt))))
    every = max(1, int(round(1.0 / (cfg.fps * nav.dt))))  # policy steps per video frame
    fps = 1.0 / (every * nav.dt)  # the nearest rate a whole number of policy steps makes (30 → 33.3)
    jm, sm = maps
    poses: list[np.ndarray] = []  # qpos of the drawing model, one per frame (19 floats, not an image)
    codes: list[int] = []
    speeds: list[float] = []
    outcome = {"success": False, "fell": False, "off_course": False, "timeout": False, "ended": False}
    with torch.inference_mode():
        for step in tqdm(range(max_steps), desc="play skill", unit="step", mininterval=1.0, leave=False):
            if step % every == 0:
                q = nav.sim.qpos[0]
                pose = data.qpos.copy()
                pose[jm.root_qpos : jm.root_qpos + 7] = q[sm.root_qpos : sm.root_qpos + 7]
                pose[jm.qpos] = q[sm.qpos]
                poses.append(pose)
            act = teacher.act(obs, nav)[:, None].float() if model is None else model(obs)
            obs, _, done, ex = env.step(act)
            codes.append(int(ex["codes"][0]))
            speeds.append(float(ex["v_along"][0]))
            if bool(done[0]):  # the env has already reset to the next instance: stop here
                outcome = {
                    "success": bool(ex["done_success"][0]),
                    "fell": bool(ex["done_fell"][0]),
                    "off_course": bool(ex["done_off_course"][0]),
                    "timeout": bool(ex["time_outs"][0]),
                    "ended": True,
                    "avg_speed_mps": float(ex["done_v_bar"][0]),
                }
                break
    picks = set(np.linspace(0, len(poses) - 1, min(cfg.strip_frames, len(poses))).round().astype(int).tolist())
    strip = _render(
        poses, picks, data, model_vis, Follower(renderer, cfg.camera, fps), jm, video if cfg.video else None, fps
    )
    return {
        **outcome,
        "policy_steps": len(codes),
        "seconds": len(codes) * nav.dt,
        "mean_speed_toward_target_mps": float(np.mean(speeds)) if speeds else 0.0,
        "codes_used": len(set(codes)),
        "video": str(video) if cfg.video else None,
        "frames": len(poses),
        "fps": fps,
        "size": [cfg.width, cfg.height],
        "_strip": strip,
    }


def _render(poses, picks: set[int], data, model_vis, follow: Follower, jm, video: Path | None, fps: float):
    """Frames of ``poses`` seen by ``follow``: all into ``video`` (mp4, swapped in when complete) if
    given, else only those in ``picks``; returns the ``picks`` frames in order."""
    import imageio.v2 as imageio
    import mujoco

    strip: list[np.ndarray] = []
    tmp = video.with_name(f".{video.stem}.tmp{os.getpid()}.mp4") if video is not None else None
    writer = (
        imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error")
        if tmp is not None
        else None
    )
    try:
        for k, pose in enumerate(poses):
            centre = pose[jm.root_qpos : jm.root_qpos + 3]
            if writer is None and k not in picks:
                follow.follow(centre)  # the camera filter still sees every frame
                continue
            data.qpos[:] = pose
            mujoco.mj_kinematics(model_vis, data)
            frame = follow.frame(data, centre)
            if writer is not None:
                writer.append_data(frame)
            if k in picks:
                strip.append(frame)
        if writer is not None:
            writer.close()
            os.replace(tmp, video)
    finally:
        if writer is not None:
            writer.close()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return strip


def play_skill_command(
    scenario: Annotated[Literal["flat", "holes", "hurdles", "rough", "cubes"], tyro.conf.Positional],
    out: Path,
    checkpoint: Path | None = None,
    policy: Literal["skill", "prior", "average", "teacher"] = "skill",
    primitive: Path | None = None,
    cfg: Annotated[PlaySkillConfig, tyro.conf.arg(name="")] = _DEFAULTS,
) -> int:
    """Render one held-out episode of a skill (mp4, PNG frame strip, JSON with its outcome).

    Args:
        scenario: Scenario family.
        out: Output directory (SCENARIO.mp4, SCENARIO_strip.png, SCENARIO_play.json).
        checkpoint: skill.pt or model_N.pt (policy skill), prior.pt (policy prior); default with policy
            skill: the shipped skill of this scenario.
        policy: The skill network, its DAgger prior, or the motion-matching teacher.
        primitive: Frozen primitive the skill decodes through (default: the shipped one).
        cfg: Episode and rendering settings.
    """
    s = play_skill(scenario, out, checkpoint, policy, primitive, cfg)
    fell = "walked off the course" if s["off_course"] else "fell"
    what = "arrived" if s["success"] else fell if s["fell"] else "timed out" if s["timeout"] else "cut at --seconds"
    print(
        f"{scenario} ({policy}, seed {cfg.seed}): {what} after {s['seconds']:.1f} s, command "
        f"{s['speed_cmd_mps']:.2f} m/s; wrote {s['video'] or 'no video'}, {s['strip']}"
    )
    return 0
