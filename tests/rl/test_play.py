"""`quadinspect play primitive`: a short offscreen render of Go2 tracking a clip beside its reference ghost."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from quadinspect.cli import main
from quadinspect.policies.primitive import PRIMITIVE_KIND
from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy
from quadinspect.rl.checkpoint import save_checkpoint
from quadinspect.rl.play import GHOST_PREFIX, gl_available, render_spec
from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import joint_map
from quadinspect.tasks.imitation import ImitationConfig, observation_layout

_BACKEND = gl_available()
needs_gl = pytest.mark.skipif(
    _BACKEND is None,
    reason="no headless OpenGL backend (EGL or OSMesa) works here; scripts/setup.sh installs Debian's Mesa EGL",
)


def _checkpoint(path: Path) -> Path:
    """A primitive checkpoint in the shipped format (random weights: the render, not the skill, is tested)."""
    torch.manual_seed(0)
    task = ImitationConfig()
    layout = observation_layout(task)
    p, r = layout["proprio"][-1][2], layout["reference"][-1][2]
    net = VQVAEPolicy(VQVAEConfig(), p, r)
    with torch.no_grad():
        net.obs_std.fill_(5.0)  # small actions: the robot stays on its feet for the short clip
    robot = go2_robot()
    save_checkpoint(
        path,
        {
            "kind": PRIMITIVE_KIND,
            "student_state_dict": net.state_dict(),
            "vqvae": dataclasses.asdict(net.cfg),
            "task": json.loads(json.dumps(dataclasses.asdict(task))) | {"action_base": "current"},
            "obs_layout": layout,
            "proprio_dim": p,
            "reference_dim": r,
            "joint_names": list(robot.joint_names),
            "stand_pose": list(robot.stand_pose),
        },
    )
    return path


def test_ghost_is_a_translucent_collision_free_second_go2():
    model = render_spec(ghost_alpha=0.3).compile()
    robot = go2_robot()
    jm, gm = joint_map(model, robot), joint_map(model, robot, GHOST_PREFIX)
    assert set(jm.qpos).isdisjoint(gm.qpos) and jm.root_qpos != gm.root_qpos
    ghost_bodies = {b for b in range(model.nbody) if model.body(b).name.startswith(GHOST_PREFIX)}
    ghost_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in ghost_bodies]
    assert ghost_geoms
    assert all(model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0 for g in ghost_geoms)
    assert np.allclose(model.geom_rgba[ghost_geoms, 3], 0.3)
    assert model.nu == 12  # the ghost has no actuators
    # posing the ghost kinematically moves only the ghost
    data = mujoco.MjData(model)
    data.qpos[gm.root_qpos : gm.root_qpos + 3] = [1.0, 2.0, 0.3]
    data.qpos[gm.root_qpos + 3] = 1.0
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[gm.root_body], [1.0, 2.0, 0.3])
    np.testing.assert_allclose(data.xpos[jm.root_body], model.qpos0[jm.root_qpos : jm.root_qpos + 3])


@needs_gl
def test_play_renders_mp4_with_expected_frames_and_a_strip(tmp_path, capsys):
    import imageio.v2 as imageio
    from PIL import Image

    ckpt = _checkpoint(tmp_path / "p.pt")
    out = tmp_path / "play"
    argv = [
        "play",
        "primitive",
        "--clip",
        "a1_walk",
        "--checkpoint",
        str(ckpt),
        "--seconds",
        "0.4",
        "--width",
        "320",
        "--height",
        "240",
        "--fps",
        "30",
        "--strip-frames",
        "4",
        "--out",
        str(out),
    ]
    assert main(argv) == 0, capsys.readouterr().err
    video = out / "a1_walk.mp4"
    assert video.is_file() and video.stat().st_size > 1000
    reader = imageio.get_reader(video)
    frames = [np.asarray(f) for f in reader]
    reader.close()
    assert len(frames) == 12  # 0.4 s at 30 fps
    assert frames[0].shape == (240, 320, 3)
    assert frames[0].std() > 10  # a scene, not a blank image
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5  # something moved
    strip = Image.open(out / "a1_walk_strip.png")
    assert strip.size == (4 * 160 + 3 * 2, 120)  # 4 half-size frames, 2 px gaps
    doc = json.loads((out / "a1_walk_play.json").read_text())
    assert doc["frames"] == 12 and doc["fps"] == 30 and doc["gl_backend"] == _BACKEND
    assert doc["policy_steps"] == round(11 / 30 / 0.01)  # last frame at 11/30 s, policy at 100 Hz
    assert not list(out.glob(".*tmp*"))


def test_play_unknown_clip_is_a_one_line_error(tmp_path, capsys):
    ckpt = _checkpoint(tmp_path / "p.pt")
    assert main(["play", "primitive", "--clip", "no_such_clip", "--checkpoint", str(ckpt), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no_such_clip" in err


def test_play_missing_checkpoint_names_the_file(tmp_path, capsys):
    missing = tmp_path / "nope.pt"
    assert main(["play", "primitive", "--clip", "a1_walk", "--checkpoint", str(missing), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(missing) in err
