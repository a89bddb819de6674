"""The pieces of the mission runner on their own: the rig's spawn and failure checks, the event log."""

from __future__ import annotations

import math

import numpy as np

from quadinspect.mission.controllers import make_controller
from quadinspect.mission.log import MissionLog, WaypointTally
from quadinspect.mission.rig import MissionRig, _stand_on_plane
from quadinspect.mission.rules import MissionConfig
from quadinspect.sim.world import Heightfield, World


def _flat_world(size: float = 6.0) -> World:
    n = int(round(size / 0.1)) + 1
    return World(heightfield=Heightfield(heights=np.zeros((n, n)), resolution=0.1), bounds=(0.0, 0.0, size, size))


def test_stand_on_a_slope_puts_the_trunk_parallel_to_it_heading_uphill() -> None:
    plane = np.array([0.2, 0.0, 1.0])  # z = 0.2·dx + 1 around the spot
    pos, quat = _stand_on_plane(plane, np.array([2.0, 3.0]), 0.0, 0.3)
    w, x, y, z = quat
    up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])  # body z in the world
    normal = np.array([-0.2, 0.0, 1.0]) / math.sqrt(1.04)
    assert np.allclose(up, normal)
    assert np.allclose(pos, np.array([2.0, 3.0, 1.0]) + 0.305 * normal)


def test_rig_spawns_standing_facing_the_target_and_reports_no_failure() -> None:
    rig = MissionRig(_flat_world(), make_controller("go2-expert"), MissionConfig())
    spot, safe = rig.spawn(np.array([2.0, 2.0]), np.array([2.0, 5.0]), 0.0)
    assert safe and np.allclose(spot, [2.0, 2.0]) and np.allclose(rig.base_xy(), [2.0, 2.0])
    rig.step(np.asarray(rig.robot.stand_pose, dtype=float))
    assert rig.failure() is None
    assert rig.read_sensors(0) is False  # the expert has no sensors


def test_rig_failures_are_checked_divergence_first_then_leaving_the_site_then_falls() -> None:
    rig = MissionRig(_flat_world(), make_controller("go2-expert"), MissionConfig())
    rig.spawn(np.array([2.0, 2.0]), np.array([4.0, 2.0]), 0.0)
    rq = rig.jm.root_qpos
    rig.data.qpos[rq + 2] = 0.05  # lying on the ground: a fall ...
    assert rig.failure() == "fall"
    rig.data.qpos[rq] = -1.0  # ... off the site: leaving it wins
    assert rig.failure() == "out_of_site"
    rig.data.qvel[rig.jm.root_qvel] = np.nan  # ... a non-finite state wins over both
    assert rig.failure() == "diverged"


def test_log_names_no_waypoint_once_the_route_is_done_and_tally_starts_untouched() -> None:
    log = MissionLog(2)
    log.event(1.23456, 1, "reached", np.array([1.0004, 2.0]))
    log.event(2.0, 2, "time_limit", np.array([0.0, 0.0]), extra=1)
    assert log.events[0] == {"t": 1.2346, "kind": "reached", "waypoint": 1, "xy": [1.0, 2.0]}
    assert log.events[1]["waypoint"] is None and log.events[1]["extra"] == 1
    tally = WaypointTally(3)
    assert tally.outcome == ["not_attempted"] * 3 and tally.attempts == [0, 0, 0] and tally.t_reached == [None] * 3
    tally.fail_kinds[0].append("fall")
    assert tally.fail_kinds[1] == []  # one list per point, not one shared list
