"""The teacher's gap cue reads only the ray ring: straight at the target when the corridor to it is
free, else toward the open ray direction nearest the target's bearing — checked on real sensor rays
against boxes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from quadinspect.rl.gap import RayGapCue
from quadinspect.sim.sensors import RayRingConfig, SensorConfig, SensorSuite
from quadinspect.sim.world import Obstacle, World

RING = RayRingConfig()


def _rays(obstacles: list[Obstacle], yaw: float = 0.0) -> torch.Tensor:
    """The sensor's ray ring [1, K] for a robot at the origin (base 0.3 m up) with heading ``yaw``."""
    suite = SensorSuite(SensorConfig(rays=RING), World(obstacles=obstacles, bounds=(-10, -10, 10, 10)))
    out = np.zeros(RING.num_rays, np.float32)
    suite.rays(np.array([0.0, 0.0, 0.3]), yaw, out)
    return torch.from_numpy(out)[None]


def _bearing(cmd: torch.Tensor) -> float:
    return math.atan2(float(cmd[0, 1]), float(cmd[0, 0]))


def _box(x: float, y: float, hx: float, hy: float) -> Obstacle:
    return Obstacle(kind="box", pos=(x, y, 0.5), size=(hx, hy, 0.5))


def test_free_corridor_or_nearer_target_leaves_the_command_alone() -> None:
    cue = RayGapCue(RING.num_rays, RING.max_range_m)
    cmd = torch.tensor([[6.0, 0.5, 2.0]])
    assert torch.equal(cue(_rays([]), cmd), cmd)
    # a box beside the line (0.6 m off it, corridor half width 0.3) does not block
    assert torch.equal(
        cue(_rays([_box(1.5, -0.85, 0.3, 0.2)]), torch.tensor([[6.0, 0.0, 2.0]])), torch.tensor([[6.0, 0.0, 2.0]])
    )
    # a wall beyond a target 1 m ahead does not block it
    near = torch.tensor([[1.0, 0.0, 1.0]])
    assert torch.equal(cue(_rays([_box(2.5, 0.0, 0.1, 1.0)]), near), near)


def test_blocked_target_steers_to_the_nearest_open_side_and_mirrors() -> None:
    cue = RayGapCue(RING.num_rays, RING.max_range_m, half_width_m=0.3, length_m=2.0, lookahead_m=1.0)
    # a 1.2 m wide box 1.2 m ahead, its left edge nearer the line: the way round is to the left
    rays = _rays([_box(1.4, -0.2, 0.2, 0.6)])
    cmd = torch.tensor([[8.0, 0.0, 1.5]])
    out = cue(rays, cmd)
    assert out[0, 2] == cmd[0, 2]
    assert float(out[0, :2].norm()) == pytest.approx(1.0, abs=1e-5)
    b = _bearing(out)
    assert 0.0 < b < math.pi / 2
    # the chosen corridor is open and every ray direction nearer the target's bearing is not
    theta = cue.theta
    free = cue.open_directions(rays, cue.dirs[None], torch.tensor([2.0]))[0]
    k = int(torch.argmin((theta - (b % (2 * math.pi))).abs()))
    assert bool(free[k])
    nearer = (torch.remainder(theta + math.pi, 2 * math.pi) - math.pi).abs() < abs(b) - 1e-4
    assert not bool(free[nearer].any())
    # the mirrored world gives the mirrored sub-goal
    out_m = cue(_rays([_box(1.4, 0.2, 0.2, 0.6)]), cmd)
    assert _bearing(out_m) == pytest.approx(-b, abs=1e-5)


def test_rays_are_read_in_the_heading_frame() -> None:
    """The same box seen by a robot turned by 90° (box moved with it) gives the same heading-frame
    sub-goal: the cue never needs the world frame."""
    cue = RayGapCue(RING.num_rays, RING.max_range_m)
    cmd = torch.tensor([[8.0, 0.0, 1.5]])
    a = cue(_rays([_box(1.4, -0.2, 0.2, 0.6)]), cmd)
    b = cue(_rays([_box(0.2, 1.4, 0.6, 0.2)], yaw=math.pi / 2), cmd)
    torch.testing.assert_close(a, b, atol=1e-5, rtol=0)


def test_boxed_in_heads_for_the_target() -> None:
    cue = RayGapCue(RING.num_rays, RING.max_range_m)
    walls = [
        _box(1.0, 0.0, 0.05, 1.1),
        _box(-1.0, 0.0, 0.05, 1.1),
        _box(0.0, 1.0, 1.1, 0.05),
        _box(0.0, -1.0, 1.1, 0.05),
    ]
    cmd = torch.tensor([[8.0, 0.0, 1.5]])
    assert torch.equal(cue(_rays(walls), cmd), cmd)
    with pytest.raises(ValueError, match="at least 4 rays"):
        RayGapCue(2, 5.0)
