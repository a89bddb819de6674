"""Mirrored clips: a CCW spin becomes CW, feet swap sides, mirroring twice is the identity."""

from __future__ import annotations

import numpy as np

from quadinspect.motion.kinematics import clip_keypoints, motion_summary
from quadinspect.motion.library import load_library_clip
from quadinspect.motion.mirror import mirror_clip
from quadinspect.robots.go2 import go2_robot


def test_spin_turns_the_other_way_and_side_steps_swap():
    spin = load_library_clip("a1_spin")
    m = mirror_clip(spin)
    assert motion_summary(spin)["mean_yaw_rate_radps"] > 0.8
    assert abs(motion_summary(m)["mean_yaw_rate_radps"] + motion_summary(spin)["mean_yaw_rate_radps"]) < 1e-6
    side = load_library_clip("a1_side_left")
    vy = np.gradient(side.root_pos[:, 1]).mean()
    assert np.sign(np.gradient(mirror_clip(side).root_pos[:, 1]).mean()) == -np.sign(vy)


def test_mirrored_feet_are_the_reflected_feet_of_the_other_side():
    robot = go2_robot()
    clip = load_library_clip("a1_turn_left")
    k = clip_keypoints(clip, robot)[:200]
    km = clip_keypoints(mirror_clip(clip), robot)[:200]
    reflect = np.array([1.0, -1.0, 1.0])
    swap = [1, 0, 3, 2, 5, 4, 7, 6]  # FL↔FR, RL↔RR for feet then hips
    assert np.allclose(km, k[:, swap] * reflect, atol=1e-6)


def test_mirroring_twice_is_the_identity():
    clip = load_library_clip("laikago_walk")
    back = mirror_clip(mirror_clip(clip))
    assert np.allclose(back.joint_pos, clip.joint_pos) and np.allclose(back.root_pos, clip.root_pos)
    assert np.allclose(np.abs(np.einsum("ij,ij->i", back.root_quat, clip.root_quat)), 1.0)
