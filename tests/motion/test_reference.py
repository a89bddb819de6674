"""Sampling a clip at any time: exact at frames, interpolated between, MuJoCo's velocity frames."""

from __future__ import annotations

import numpy as np

from quadinspect.motion.library import load_library_clip
from quadinspect.motion.reference import ClipSampler, slerp
from quadinspect.robots.go2 import go2_robot
from quadinspect.rotations import quat_conj, quat_mul


def test_samples_at_frame_times_are_the_frames():
    clip = load_library_clip("a1_spin")
    s = ClipSampler(clip, go2_robot())
    idx = np.array([0, 7, 120, clip.num_frames - 1])
    st = s.sample(idx / clip.fps)
    assert np.allclose(st.root_pos, clip.root_pos[idx], atol=1e-9)
    assert np.allclose(np.abs(np.einsum("ij,ij->i", st.root_quat, clip.root_quat[idx])), 1.0, atol=1e-9)
    assert np.allclose(st.joint_pos, clip.joint_pos[idx], atol=1e-9)


def test_between_frames_positions_interpolate_and_quats_stay_unit():
    clip = load_library_clip("a1_run")
    s = ClipSampler(clip, go2_robot())
    st = s.sample(np.array([10.5 / clip.fps]))
    assert np.allclose(st.root_pos[0], 0.5 * (clip.root_pos[10] + clip.root_pos[11]), atol=1e-9)
    assert abs(np.linalg.norm(st.root_quat[0]) - 1.0) < 1e-9
    assert np.all(np.isfinite(st.foot_pos))


def test_angular_velocity_is_in_the_body_frame():
    clip = load_library_clip("a1_spin")  # spins about world z while the trunk is nearly level
    st = ClipSampler(clip, go2_robot()).sample(np.linspace(1, 9, 50))
    # Integrating the body-frame rate over one policy step reproduces the orientation change.
    dt = 0.01
    nxt = ClipSampler(clip, go2_robot()).sample(np.linspace(1, 9, 50) + dt)
    dq = quat_mul(quat_conj(st.root_quat), nxt.root_quat)  # body-frame increment
    rotvec = 2 * dq[:, 1:] * np.sign(dq[:, :1])
    assert np.allclose(rotvec / dt, st.root_ang_vel, atol=0.15)
    assert np.mean(st.root_ang_vel[:, 2]) > 0.5


def test_slerp_endpoints_and_midpoint():
    q0 = np.array([[1.0, 0, 0, 0]])
    q1 = np.array([[np.cos(0.5), 0, 0, np.sin(0.5)]])  # 1 rad about z
    assert np.allclose(slerp(q0, q1, np.array([0.0])), q0)
    assert np.allclose(slerp(q0, q1, np.array([1.0])), q1)
    assert np.allclose(slerp(q0, q1, np.array([0.5])), [[np.cos(0.25), 0, 0, np.sin(0.25)]])
