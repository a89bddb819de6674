"""`quadinspect play skill`: one held-out episode rendered offscreen, with the world it ran in."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadinspect.cli import main
from quadinspect.rl.play import gl_available
from quadinspect.rl.play_skill import TARGET_RGBA, episode_scene
from quadinspect.terrain.scenario import make_scenario

needs_gl = pytest.mark.skipif(gl_available() is None, reason="no headless OpenGL backend (EGL or OSMesa) works here")


def test_scene_holds_the_episode_world_and_a_collision_free_target() -> None:
    sc = make_scenario("cubes", 7)
    model = episode_scene(sc.world, np.asarray(sc.target, dtype=float)).compile()
    names = [model.geom(i).name for i in range(model.ngeom)]
    obstacles = [i for i, n in enumerate(names) if n.startswith("obstacle_")]
    assert len(obstacles) == len(sc.world.obstacles) > 0
    for i, ob in zip(obstacles, sc.world.obstacles, strict=True):
        np.testing.assert_allclose(model.geom_rgba[i], ob.rgba)  # obstacles keep their colours
    t = names.index("target")
    assert model.geom_contype[t] == 0 and model.geom_conaffinity[t] == 0
    np.testing.assert_allclose(model.geom_rgba[t], TARGET_RGBA)
    np.testing.assert_allclose(model.geom_pos[t][:2], sc.target[:2])


@needs_gl
def test_play_skill_renders_the_shipped_skill(tmp_path, capsys) -> None:
    import imageio.v2 as imageio
    from PIL import Image

    out = tmp_path / "play"
    argv = ["play", "skill", "flat", "--seconds", "0.5", "--fps", "20", "--width", "64", "--height", "48"]
    assert main([*argv, "--strip-frames", "3", "--out", str(out)]) == 0, capsys.readouterr().err
    reader = imageio.get_reader(out / "flat.mp4")
    frames = [np.asarray(f) for f in reader]
    reader.close()
    assert len(frames) == 10 and frames[0].shape == (48, 64, 3)  # 50 policy steps, a frame every 5
    assert frames[0].std() > 5
    doc = json.loads((out / "flat_play.json").read_text())
    assert doc["policy_steps"] == 50 and not doc["ended"]  # cut by --seconds, not an episode end
    assert doc["checkpoint"] == "shipped: quadinspect/pretrained/skills/flat/skill.pt"
    assert 0.5 <= doc["speed_cmd_mps"] <= 3.0 and doc["fps"] == pytest.approx(20.0)
    assert (out / "flat_strip.png").is_file() and not list(out.glob(".*tmp*"))
    # without the video only the strip's frames are drawn, from the same camera path: the same strip
    bare = tmp_path / "bare"
    assert main([*argv, "--strip-frames", "3", "--no-video", "--out", str(bare)]) == 0
    assert not (bare / "flat.mp4").exists()
    a, b = (np.asarray(Image.open(d / "flat_strip.png")) for d in (out, bare))
    assert a.shape == (24, 3 * 32 + 2 * 2, 3)  # 3 half-size frames, 2 px gaps
    np.testing.assert_array_equal(a, b)


def test_play_skill_refuses_bad_settings(tmp_path, capsys) -> None:
    assert main(["play", "skill", "flat", "--seconds", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--seconds" in err
