"""The leap's take-off timing: the hurdle profile along the heading, and which entries keep the feet out."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from quadinspect.rl.clip_bank import ClipBank
from quadinspect.rl.hurdle_timing import LeapTiming, hurdle_profile
from quadinspect.terrain.base import Course
from quadinspect.terrain.hurdles import HurdlesParams, generate, hurdle_positions

R = 0.02  # foot radius of the synthetic clip (m)


def _world(kind: str, width: float = 0.2, height: float = 0.15):
    p = HurdlesParams(
        course=Course(distance_m=10.0, corridor_width_m=3.0, body_friction=0.5),
        count=1,
        kinds=(kind,),
        gap_width_m=width,
        gap_depth_m=0.3,
        height_m=height,
        bar_depth_m=width,
    )
    return generate(p).world, float(hurdle_positions(p)[0])


def test_the_profile_shows_a_bar_at_its_top_and_a_ditch_below_the_ground():
    along = np.arange(-0.5, 1.5, 0.01)
    world, x = _world("bar", width=0.2, height=0.15)
    prof = hurdle_profile(world, np.array([x - 0.5, 0.0]), 0.0, along)
    on = along[prof > 0]
    assert prof.max() == pytest.approx(0.15) and on.min() == pytest.approx(0.4, abs=0.011)
    assert on.max() == pytest.approx(0.6, abs=0.011)
    world, x = _world("gap", width=0.3)
    prof = hurdle_profile(world, np.array([x - 0.5, 0.0]), 0.0, along)
    assert prof.min() < -0.2 and (prof > 0).sum() == 0
    low = along[prof < 0]
    assert 0.3 < low.min() < 0.45 and 0.55 < low.max() < 0.7  # about the ditch's 0.35–0.65
    # seen from the other side (heading back), the bar is behind the robot
    prof = hurdle_profile(world, np.array([x - 0.5, 0.0]), np.pi, along)
    assert (prof[along > 0] == 0).all()


def _bank() -> ClipBank:
    """One clip, 150 frames at 0.01 s: all feet down at 0.2 m, a flight 0.3 m up, down again at 0.9 m."""
    t = 150
    feet = torch.zeros(t, 4, 3)
    feet[:, :, 2] = R
    feet[:50, :, 0] = 0.2
    feet[50:100, :, 0] = torch.linspace(0.2, 0.9, 50)[:, None]
    feet[50:100, :, 2] = 0.3
    feet[100:, :, 0] = 0.9
    z = torch.zeros(t)
    pos = torch.zeros(t, 3)
    pos[50:100, 0] = torch.linspace(0.0, 0.7, 50)
    pos[100:, 0] = 0.7
    quat = torch.tensor([1.0, 0.0, 0.0, 0.0]).repeat(t, 1)
    return ClipBank(
        names=["hop"], category=["leap"], speed=torch.tensor([0.5]), start=torch.tensor([0]),
        length=torch.tensor([t]), pos=pos, quat=quat, yaw=z, joint_pos=torch.zeros(t, 12),
        joint_vel=torch.zeros(t, 12), lin_vel=torch.zeros(t, 3), ang_vel_body=torch.zeros(t, 3), feet=feet,
        foot_radius=R,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("kind", "width", "height", "robot_behind", "clear"),
    [
        ("gap", 0.2, 0.15, 0.5, True),  # ditch 0.4–0.6 m ahead: flown over
        ("gap", 0.2, 0.15, 0.9, False),  # ditch at 0.8–1.0 m: the landing at 0.9 m is in it
        ("bar", 0.2, 0.15, 0.5, True),  # a 0.15 m bar under a 0.3 m flight
        ("bar", 0.2, 0.24, 0.2, False),  # a bar at 0.1–0.3 m: the feet stand at 0.2 m
    ],
)
def test_an_entry_is_clear_only_if_no_foot_comes_inside_the_hurdle(kind, width, height, robot_behind, clear):
    world, x = _world(kind, width, height)
    timing = LeapTiming(_bank(), 0.01, horizon_s=1.5, margin_m=0.02)
    ok, first = timing.clear(
        [world], np.array([[x - robot_behind, 0.0]]), np.zeros(1), torch.tensor([0]), torch.tensor([0])
    )
    assert bool(ok[0]) is clear
    assert float(first[0]) == pytest.approx(robot_behind - width / 2, abs=0.06)


def test_a_later_entry_frame_moves_the_footholds_with_it():
    # Entered after the landing, the feet stay where they landed, 0.9 − 0.7 = 0.2 m ahead of the root
    # there: a ditch 0.4–0.6 m ahead is not reached within the horizon; one at 0.1–0.3 m is stood in.
    world, x = _world("gap", 0.2)
    timing = LeapTiming(_bank(), 0.01, horizon_s=1.5)
    ok, _ = timing.clear([world], np.array([[x - 0.5, 0.0]]), np.zeros(1), torch.tensor([0]), torch.tensor([100]))
    assert bool(ok[0])
    ahead, _ = timing.foot_paths(torch.tensor([0]), torch.tensor([100]))
    assert torch.allclose(ahead, torch.full_like(ahead, 0.2))
    ok, _ = timing.clear([world], np.array([[x - 0.2, 0.0]]), np.zeros(1), torch.tensor([0]), torch.tensor([100]))
    assert not bool(ok[0])
