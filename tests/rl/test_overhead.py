"""The teacher's crawl cue: an obstacle overhead, above the base or just ahead of it."""

from __future__ import annotations

import math

import numpy as np

from quadinspect.rl.overhead import OverheadCue
from quadinspect.sim.world import Obstacle, World


def _world() -> World:
    rail = Obstacle(kind="box", pos=(2.0, 0.0, 0.35), size=(0.05, 3.0, 0.05))  # underside 0.30 m
    post = Obstacle(kind="box", pos=(5.0, 0.0, 0.2), size=(0.05, 0.05, 0.2))  # stands on the ground
    high = Obstacle(kind="box", pos=(8.0, 0.0, 0.65), size=(0.05, 3.0, 0.05))  # underside 0.60 m: walk under
    return World(obstacles=[rail, post, high])


def test_crawl_cue_before_under_and_just_past_a_low_rail_only():
    cue = OverheadCue(lookahead_m=0.8, clearance_m=0.40, margin_m=0.45)
    w = _world()
    x = np.array([0.0, 1.0, 2.0, 2.4, 3.0, 4.5, 7.5, 8.0])
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    got = cue([w] * len(x), xy, np.zeros(len(x)))
    assert got.tolist() == [False, True, True, True, False, False, False, False]
    # facing away from the rail at x = 1.0: only the margin around the rail counts, and it is 0.55 m off
    assert not cue([w], np.array([[1.0, 0.0]]), np.array([math.pi]))[0]
    # a rotated rail (90° about z) spans x instead of y: the robot beside it at y = 1 sees nothing
    turned = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.35), size=(0.05, 3.0, 0.05),
                                       quat=(math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)))])  # fmt: skip
    assert cue([turned], np.array([[2.0, 1.0]]), np.array([0.0]))[0] == False  # noqa: E712
    assert cue([turned], np.array([[2.0, 0.0]]), np.array([0.0]))[0]


def test_no_cue_without_lookahead_or_obstacles():
    assert not OverheadCue(lookahead_m=0.0)([_world()], np.array([[2.0, 0.0]]), np.zeros(1)).any()
    assert not OverheadCue()([World()], np.array([[0.0, 0.0]]), np.zeros(1)).any()


def test_leap_cue_before_a_bar_and_a_ditch_of_a_hurdles_course_only():
    from quadinspect.rl.overhead import LeapCue
    from quadinspect.terrain.hurdles import HurdlesParams, centreline_gaps, generate, hurdle_positions

    p = HurdlesParams(count=2, spacing_m=4.0, kinds=("bar", "gap"), height_m=0.15, gap_width_m=0.3)
    world = generate(p).world
    bar_x, gap_x = hurdle_positions(p)
    (g0, g1), = centreline_gaps(world, 0.0, p.course.distance_m)  # fmt: skip
    assert g0 < gap_x < g1
    cue = LeapCue(lookahead_m=0.6, max_top_m=0.25, margin_m=0.3)
    x = np.array([bar_x - 2.0, bar_x - 0.6, bar_x, gap_x - 2.0, g0 - 0.5, gap_x, g1 + 0.2, g1 + 1.0])
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    got = cue([world] * len(x), xy, np.zeros(len(x)))
    assert got.tolist() == [False, True, True, False, True, True, True, False]
    # the segment turns with the heading: 0.5 m past the ditch facing back it is ahead again
    assert not cue([world], np.array([[g1 + 0.5, 0.0]]), np.array([0.0]))[0]
    assert cue([world], np.array([[g1 + 0.5, 0.0]]), np.array([math.pi]))[0]
    # a bar taller than max_top_m is not leapt, and flat ground never asks for a leap
    assert not LeapCue(max_top_m=0.1)([world], np.array([[bar_x - 0.3, 0.0]]), np.zeros(1))[0]
    assert not cue([World()], np.zeros((1, 2)), np.zeros(1))[0]


def test_a_smaller_margin_ends_the_crawl_sooner_behind_the_rail():
    xy = np.array([[2.4, 0.0]])  # 0.35 m past the rail's far edge (x = 2.05), facing on
    assert OverheadCue(lookahead_m=0.5, margin_m=0.45)([_world()], xy, np.zeros(1))[0]
    assert not OverheadCue(lookahead_m=0.5, margin_m=0.3)([_world()], xy, np.zeros(1))[0]
