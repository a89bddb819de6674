"""Retargeting (Eq. 1): equal morphology returns its own poses, limits hold, report fields are sane."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadinspect.motion.clip import Clip
from quadinspect.motion.importers import load_tencent
from quadinspect.motion.kinematics import RobotKinematics, clip_keypoints
from quadinspect.motion.retarget import (
    RetargetConfig,
    foot_skating,
    gaussian_smooth,
    limit_violations,
    report_fields,
    retarget,
    scale_keypoints,
)
from quadinspect.robots.experts import get_robot

MAX_DIR = Path(__file__).resolve().parents[3] / "shared" / "experts" / "max"


def trot_clip(robot, seconds: float = 1.5, fps: float = 120.0, speed: float = 0.5, height: float = 0.30) -> Clip:
    """A smooth kinematic trot of ``robot`` around its stand pose (2 Hz), walking forward and yawing."""
    t = np.arange(int(seconds * fps)) / fps
    phase = 2 * np.pi * 2.0 * t
    offsets = np.array([0.0, np.pi, np.pi, 0.0])  # FL, FR, RL, RR: diagonal pairs in phase
    joints = np.repeat(np.asarray(robot.stand_pose).reshape(1, 4, 3), len(t), axis=0)
    for leg in range(4):
        p = phase + offsets[leg]
        joints[:, leg, 0] += 0.05 * np.sin(p + 0.3)
        joints[:, leg, 1] += 0.25 * np.sin(p)
        joints[:, leg, 2] -= 0.15 * (1 + np.cos(p))
    yaw, pitch = 0.2 * np.sin(np.pi * t), 0.03 * np.sin(phase)
    quat = np.stack(
        [
            np.cos(yaw / 2) * np.cos(pitch / 2),
            -np.sin(yaw / 2) * np.sin(pitch / 2),
            np.cos(yaw / 2) * np.sin(pitch / 2),
            np.sin(yaw / 2) * np.cos(pitch / 2),
        ],
        axis=-1,
    )
    pos = np.stack([speed * t, 0.02 * np.sin(phase / 2), height + 0.01 * np.sin(2 * phase)], axis=-1)
    return Clip(fps=fps, root_pos=pos, root_quat=quat, joint_pos=joints.reshape(len(t), 12),
                joint_names=robot.joint_names, robot=robot.name, gait="walk", source="synthetic")  # fmt: skip


@pytest.fixture(scope="module")
def go2():
    return get_robot("go2")


@pytest.fixture(scope="module")
def go2_result(go2):
    clip = trot_clip(go2)
    return clip, *retarget(clip, go2, go2)


def test_equal_morphology_returns_its_own_poses(go2, go2_result):
    clip, out, report = go2_result
    assert report["scale"] == pytest.approx(1.0)
    assert np.abs(out.joint_pos - clip.joint_pos).max() < 1e-2
    assert np.abs(out.root_pos - clip.root_pos).max() < 2e-3
    assert np.min(np.abs(np.sum(out.root_quat * clip.root_quat, axis=1))) > 1 - 1e-5
    assert report["keypoint_error_mm"]["max"] < 2.0
    np.testing.assert_allclose(out.keypoints, clip_keypoints(clip, go2), atol=2e-3)


def test_report_fields_present_and_sane(go2_result):
    clip, out, report = go2_result
    assert set(report_fields()) <= set(report)
    for key in ("keypoint_error_mm", "foot_error_mm", "hip_error_mm"):
        e = report[key]
        assert 0 <= e["mean"] <= e["p95"] <= e["max"]
    assert report["frames"] == clip.num_frames and report["fps"] == clip.fps
    assert report["joint_limit_violations"] == {"count": 0, "max_rad": 0.0}
    assert report["foot_penetration_mm"] < 1e-6
    assert report["solver_frames_per_s"] > 0
    assert 1 <= report["iterations"]["mean"] <= report["iterations"]["max"] <= RetargetConfig().max_iterations * 10
    assert report["mean_speed_mps"] == pytest.approx(0.5, abs=0.05)
    # Same skating in the retargeted clip as in its (identical) source.
    assert report["foot_skating_mm_s"] == pytest.approx(report["source_foot_skating_mm_s"], rel=0.05, abs=5)
    # The retargeted clip carries the source's rate and gait and says where it came from.
    assert (out.fps, out.gait, out.robot) == (clip.fps, "walk", "go2")
    assert out.source == "retarget:go2:synthetic"
    assert out.keypoints.shape == (clip.num_frames, 8, 3)
    assert out.extra["keypoint_error_m"].shape == (clip.num_frames, 8)
    assert out.extra["source_feet"].shape == (clip.num_frames, 4, 3)


def test_joint_limits_never_violated_even_for_unreachable_targets(go2):
    clip = trot_clip(go2, seconds=0.5)
    bent = clip.joint_pos.copy()
    bent[:, 2::3] = -0.3  # knees straighter than Go2's calf limit (−0.84): targets it cannot reach
    src = replace(clip, joint_pos=bent, extra={})
    kin = RobotKinematics(go2)
    assert limit_violations(bent, kin)[0] == len(bent) * 4  # the metric does see violations
    out, report = retarget(src, go2, go2)
    assert report["joint_limit_violations"]["count"] == 0
    assert limit_violations(out.joint_pos, kin) == (0, 0.0)
    assert report["keypoint_error_mm"]["mean"] > 1.0  # the targets really were out of reach


def test_feet_lifted_out_of_the_ground(go2):
    clip = trot_clip(go2, seconds=0.5, height=0.22)  # root too low: feet would sink ~5 cm
    assert clip_keypoints(clip, go2)[:, :4, 2].min() < go2.foot_radius - 0.03
    out, report = retarget(clip, go2, go2)
    assert out.keypoints[:, :4, 2].min() >= go2.foot_radius - 1e-6
    assert report["foot_penetration_mm"] < 1e-3


def test_more_iterations_where_needed(go2):
    clip = trot_clip(go2, seconds=0.5, speed=1.5)
    jumpy = clip.joint_pos.copy()
    jumpy[30:] += 0.3  # an abrupt change halfway: the warm start is far off at frame 30
    src = replace(clip, joint_pos=jumpy, extra={})
    cfg = RetargetConfig(smoothing_sigma_s=0.0)
    _, adaptive = retarget(src, go2, go2, cfg)
    _, single = retarget(src, go2, go2, replace(cfg, max_iterations=1))
    assert adaptive["iterations"]["max"] > 1
    assert adaptive["keypoint_error_mm"]["max"] < 0.5 * single["keypoint_error_mm"]["max"]


def test_leg_lengths_and_scaling():
    lengths = {n: RobotKinematics(get_robot(n)).leg_length() for n in ("go2", "a1", "laikago", "spirit40")}
    assert lengths["go2"] == pytest.approx(0.426, abs=0.003)
    assert lengths["a1"] == pytest.approx(0.400, abs=0.003)
    assert lengths["laikago"] == pytest.approx(0.504, abs=0.004)
    assert lengths["spirit40"] == pytest.approx(0.412, abs=0.004)
    kp = np.array([[[1.0, 2.0, 0.02], [1.5, 2.0, 0.32]]])
    out = scale_keypoints(kp, np.array([1.0, 2.0]), 0.5, 0.02, 0.03)
    np.testing.assert_allclose(out, [[[1.0, 2.0, 0.03], [1.25, 2.0, 0.18]]])  # ground contact stays on the ground


def test_expert_stand_retargets_close(go2):
    """A1 standing still: a near-Go2 morphology, so the residual is small and the stand is held."""
    a1 = get_robot("a1")
    n = 20
    clip = Clip(
        fps=120.0,
        root_pos=np.tile([0.0, 0.0, a1.stand_height], (n, 1)),
        root_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
        joint_pos=np.tile(a1.stand_pose, (n, 1)),
        joint_names=a1.joint_names,
        robot="a1",
        gait="walk",
    )
    out, report = retarget(clip, a1, go2)
    assert report["scale"] == pytest.approx(0.426 / 0.400, abs=0.01)
    assert report["keypoint_error_mm"]["mean"] < 10.0
    assert np.abs(out.keypoints[:, :4, 2] - go2.foot_radius).max() < 5e-3  # feet on the ground
    assert np.abs(out.joint_pos - np.asarray(go2.stand_pose)).max() < 0.15


def test_smoothing_and_skating_helpers():
    t = np.arange(50.0)[:, None]
    line = 0.3 * t + 1.0
    np.testing.assert_allclose(gaussian_smooth(line, 2.0), line, atol=1e-12)  # linear trend unbiased
    noisy = line + np.random.default_rng(0).normal(scale=0.1, size=line.shape)
    inner = slice(8, -8)  # point reflection pins the end samples; the interior is filtered
    assert np.std((gaussian_smooth(noisy, 2.0) - line)[inner]) < 0.5 * np.std((noisy - line)[inner])
    feet = np.zeros((100, 4, 3))
    feet[:, 0, 0] = 0.01 * np.arange(100)  # foot 0 slides at 1 m/s on the ground (100 fps)
    feet[:, 1:, 2] = 0.2  # the others are in the air
    assert foot_skating(feet, 100.0, ground_z=0.0, contact_height=0.01) == pytest.approx(1.0)
    feet[:, 0, 0] = 0.0
    assert foot_skating(feet, 100.0, ground_z=0.0, contact_height=0.01) == pytest.approx(0.0)


def _max_clip(name: str):
    robot = get_robot("max", model_path=MAX_DIR / "max.urdf")
    return robot, load_tencent(MAX_DIR / "clips" / f"{name}_ret.txt", robot)


@pytest.mark.skipif(not MAX_DIR.is_dir(), reason="../shared/experts/max is absent")
def test_max_backward_clip_retargets_within_40mm(go2):
    robot, clip = _max_clip("dog_back_001")
    out, report = retarget(clip, robot, go2)
    assert report["keypoint_error_mm"]["mean"] < 40.0
    assert report["joint_limit_violations"]["count"] == 0 and report["foot_penetration_mm"] < 1e-3
    assert report["mean_speed_mps"] == pytest.approx(report["scale"] * -0.41, abs=0.08)
    assert out.num_frames == clip.num_frames


@pytest.mark.slow
@pytest.mark.skipif(not MAX_DIR.is_dir(), reason="../shared/experts/max is absent")
@pytest.mark.parametrize(
    "name", ["dog_zig_walk_001", "dog_quad_walkrun_001", "dog_fast_run_02_004", "dog_jump_002", "dog_star_walk_003"]
)
def test_every_max_clip_retargets_within_40mm(go2, name):
    robot, clip = _max_clip(name)
    _, report = retarget(clip, robot, go2)
    assert report["keypoint_error_mm"]["mean"] < 40.0
    assert report["joint_limit_violations"]["count"] == 0 and report["foot_penetration_mm"] < 1e-3
