"""The teacher's slope cue reads the terrain (not the obstacles) along the heading (the tilted
reference it drives: ``tests/rl/test_motion_matching.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadinspect.rl.slope import ground_gradient
from quadinspect.sim.world import Heightfield, Obstacle, World


def _ramp(grade: float) -> World:
    x = np.arange(0.0, 10.01, 0.1)
    heights = np.tile(grade * x, (41, 1))  # rows along +y, columns along +x
    return World(heightfield=Heightfield(heights=heights, resolution=0.1, origin=(0.0, -2.0)))


def test_the_gradient_follows_the_heading_and_ignores_obstacles():
    ramp = _ramp(0.2)
    plane_with_box = World(obstacles=[Obstacle(kind="box", pos=(5.8, 0.0, 0.25), size=(0.1, 1.0, 0.25))])
    worlds = [ramp, ramp, ramp, plane_with_box]
    xy = np.array([[5.0, 0.0], [5.0, 0.0], [5.0, 0.0], [5.0, 0.0]])
    yaw = np.array([0.0, math.pi, math.pi / 2, 0.0])
    g = ground_gradient(worlds, xy, yaw)
    assert g == pytest.approx([0.2, -0.2, 0.0, 0.0], abs=1e-6)
