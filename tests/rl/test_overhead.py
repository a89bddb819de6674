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
