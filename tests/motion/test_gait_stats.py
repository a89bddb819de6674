"""Gait statistics recover the parameters of synthetic foot trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.motion.gait_stats import (
    PARAMETERS,
    clip_gait_statistics,
    detect_contact,
    gait_statistics,
    plot_gait_comparison,
)

R = 0.02


def synthetic_gait(
    height: float, length: float, freq: float, duty: float, fps: float = 120.0, seconds: float = 6.0
) -> tuple[np.ndarray, np.ndarray]:
    """Trotting feet: stance still on the ground, swing forward by ``length`` on a sine arc."""
    t = np.arange(0.0, seconds, 1.0 / fps)
    offsets = np.array([0.0, 0.5, 0.5, 0.0])
    base = np.array([[0.2, 0.1], [0.2, -0.1], [-0.2, 0.1], [-0.2, -0.1]])
    feet = np.zeros((len(t), 4, 3))
    contact = np.zeros((len(t), 4), dtype=bool)
    for leg in range(4):
        cycles = t * freq + offsets[leg]
        k = np.floor(cycles)
        ph = cycles - k
        swing = ph >= duty
        s = np.clip((ph - duty) / (1 - duty), 0, 1)
        smooth = s * s * (3 - 2 * s)
        feet[:, leg, 0] = base[leg, 0] + length * (k + np.where(swing, smooth, 0.0))
        feet[:, leg, 1] = base[leg, 1]
        feet[:, leg, 2] = R + np.where(swing, height * np.sin(np.pi * s), 0.0)
        contact[:, leg] = ~swing
    return feet, contact


@pytest.mark.parametrize(
    "height, length, freq, duty",
    [(0.06, 0.15, 2.0, 0.6), (0.10, 0.40, 3.0, 0.45), (0.03, 0.08, 1.5, 0.7)],
)
@pytest.mark.parametrize("given_contact", [True, False])
def test_recovers_known_parameters(height: float, length: float, freq: float, duty: float, given_contact: bool) -> None:
    feet, contact = synthetic_gait(height, length, freq, duty)
    stats = gait_statistics(feet, 120.0, contact=contact if given_contact else None, foot_radius=R)
    assert stats["legs"] == ["FL", "FR", "RL", "RR"]
    for leg in range(4):
        assert stats["num_strides"][leg] >= int(6 * freq) - 2
        # Sampling at 120 fps quantises phase boundaries to one frame.
        assert stats["per_leg"]["step_height_m"][leg] == pytest.approx(height, abs=0.003)
        assert stats["per_leg"]["step_length_m"][leg] == pytest.approx(length, rel=0.04)
        assert stats["per_leg"]["stride_frequency_hz"][leg] == pytest.approx(freq, rel=0.02)
        # Detection cannot see the first/last few mm of a slow lift-off: a little more stance.
        assert stats["per_leg"]["duty_factor"][leg] == pytest.approx(duty, abs=0.02 if given_contact else 0.04)
    for p in PARAMETERS:
        assert stats["pooled"][p]["n"] == sum(len(x) for x in stats["samples"][p])


def test_detection_matches_truth_and_ignores_ground_offset() -> None:
    feet, contact = synthetic_gait(0.06, 0.15, 2.0, 0.6)
    agree = (detect_contact(feet, 120.0, foot_radius=R) == contact).mean()
    assert agree > 0.97
    raised = feet.copy()
    raised[..., 2] += 0.5  # the same gait on a 0.5 m platform
    stats = gait_statistics(raised, 120.0, ground_z=0.5, foot_radius=R)
    assert stats["per_leg"]["step_height_m"][0] == pytest.approx(0.06, abs=0.003)


def test_standing_has_no_steps_and_bad_input_is_named() -> None:
    feet = np.zeros((100, 4, 3))
    feet[..., 2] = R
    stats = gait_statistics(feet, 120.0, foot_radius=R)
    assert stats["num_strides"] == [0, 0, 0, 0]
    assert stats["per_leg"]["duty_factor"] == [None] * 4 and stats["pooled"]["step_height_m"]["n"] == 0
    with pytest.raises(QuadinspectError, match=r"\[T, 4, 3\]"):
        gait_statistics(np.zeros((10, 3)), 120.0)
    with pytest.raises(QuadinspectError, match="fps"):
        gait_statistics(feet, 0.0)
    with pytest.raises(QuadinspectError, match="contact"):
        gait_statistics(feet, 120.0, contact=np.ones((5, 4), dtype=bool))


def test_clip_statistics_and_comparison_figure(tmp_path: Path) -> None:
    from quadinspect.motion.clip import Clip

    feet, contact = synthetic_gait(0.06, 0.15, 2.0, 0.6)
    t = len(feet)
    keypoints = np.concatenate([feet, feet + [0, 0, 0.25]], axis=1)
    clip = Clip(
        fps=120.0,
        root_pos=np.zeros((t, 3)),
        root_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
        joint_pos=np.zeros((t, 12)),
        joint_names=[f"j{i}" for i in range(12)],
        robot="test",
        gait="walk",
        keypoints=keypoints,
        extra={"contact": contact},
    )
    a = clip_gait_statistics(clip, foot_radius=R)
    assert a["per_leg"]["duty_factor"][0] == pytest.approx(0.6, abs=0.02)
    feet_b, contact_b = synthetic_gait(0.1, 0.3, 3.0, 0.5)
    b = gait_statistics(feet_b, 120.0, contact=contact_b, foot_radius=R)
    out = plot_gait_comparison(a, b, ("expert", "go2"), tmp_path / "fig9.png")
    assert out.is_file() and out.stat().st_size > 10_000
