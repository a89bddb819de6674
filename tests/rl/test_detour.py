"""Detour cue: sub-goals along the shortest obstacle-free path; the target itself when nothing blocks."""

from __future__ import annotations

import numpy as np

from quadinspect.rl.detour import DetourCue
from quadinspect.sim.world import Obstacle, World

BOUNDS = (-1.0, -3.0, 11.0, 3.0)
START, TARGET = np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]])


def _wall(y_centre: float, half_y: float, bottom: float = 0.0, top: float = 0.6) -> Obstacle:
    """A box across the start-target line at x = 5 (its underside ``bottom`` above the ground)."""
    h = (top - bottom) / 2
    return Obstacle(kind="box", pos=(5.0, y_centre, bottom + h), size=(0.3, half_y, h))


def _walk(cue: DetourCue, world: World, steps: int = 80) -> np.ndarray:
    """Move 0.25 m per step toward each sub-goal: the path a robot steered by the cue would take."""
    xy, path = START.copy(), [START[0].copy()]
    for _ in range(steps):
        d = cue([world], xy, TARGET)[0] - xy[0]
        if np.linalg.norm(xy[0] - TARGET[0]) < 0.3:
            break
        xy = xy + 0.25 * d / max(np.linalg.norm(d), 1e-9)
        path.append(xy[0].copy())
    return np.array(path)


def test_the_path_goes_round_a_wall_through_its_gap():
    # a wall from y = -3 to y = 1.5: the only way is through y > 1.5 (+ clearance)
    world = World(obstacles=[_wall(-0.75, 2.25)], bounds=BOUNDS)
    cue = DetourCue(lookahead_m=1.0, clearance_m=0.4)
    first = cue([world], START, TARGET)[0]
    assert first[1] > 0.3  # steers to the gap's side, not straight at the target
    path = _walk(cue, world)
    assert np.linalg.norm(path[-1] - TARGET[0]) < 0.3  # it arrives
    # clear of the wall all the way (distance from the box > the Go2's half width; the pursuit of a point
    # 1 m ahead cuts the corner inside the planned 0.4 m clearance)
    gap = np.hypot(np.maximum(np.abs(path[:, 0] - 5.0) - 0.3, 0.0), np.maximum(path[:, 1] - 1.5, 0.0))
    assert gap.min() > 0.165


def test_without_blocking_obstacles_the_sub_goal_is_the_target():
    cue = DetourCue(lookahead_m=1.0, clearance_m=0.4)
    empty = World(bounds=BOUNDS)
    rail = World(obstacles=[_wall(0.0, 3.0, bottom=0.3, top=0.5)], bounds=BOUNDS)  # overhead: duck under it
    step = World(obstacles=[_wall(0.0, 3.0, top=0.1)], bounds=BOUNDS)  # lower than a step
    for world in (empty, rail, step):
        assert np.allclose(cue([world], START, TARGET), TARGET)


def test_an_unreachable_target_falls_back_to_the_target():
    world = World(obstacles=[_wall(0.0, 3.0)], bounds=BOUNDS)  # wall across the whole area
    assert np.allclose(DetourCue(1.0, 0.4)([world], START, TARGET), TARGET)


def test_a_robot_inside_the_clearance_zone_is_led_out_along_the_path():
    world = World(obstacles=[_wall(-0.75, 2.25)], bounds=BOUNDS)
    cue = DetourCue(lookahead_m=1.0, clearance_m=0.4)
    near = np.array([[4.5, 0.0]])  # 0.2 m from the wall's face
    goal = cue([world], near, TARGET)[0]
    assert goal[1] > near[0, 1] and not np.allclose(goal, TARGET[0])
