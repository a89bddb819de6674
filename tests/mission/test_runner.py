"""Reset, skip and respawn rules of the mission runner, forced with scripted controllers on a flat
site; a short real mission with the Go2 expert on a 30 m highway site; determinism; atomic writes."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.mission import io
from quadinspect.mission.controllers import (
    CONTROLLERS,
    Controller,
    MissionSim,
    Observation,
    make_controller,
    register_controller,
)
from quadinspect.mission.respawn import RespawnConfig, SafeSpotFinder
from quadinspect.mission.runner import MissionConfig, run_mission
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.sensors import SensorConfig, surface_raster
from quadinspect.sim.world import Heightfield, Obstacle, World

WAYPOINTS = np.array([[3.0, 3.0], [3.0, 8.0], [8.0, 8.0], [8.0, 3.0]])


def _flat_world(size: float = 12.0) -> World:
    n = int(round(size / 0.1)) + 1
    return World(heightfield=Heightfield(heights=np.zeros((n, n)), resolution=0.1), bounds=(0.0, 0.0, size, size))


class Scripted:
    """Holds the stand pose; subclasses break the rules in one way each."""

    sensors: SensorConfig | None = None

    def __init__(self) -> None:
        self.robot = go2_robot()
        self.calls = 0
        self.resets = 0

    def reset(self, sim: MissionSim) -> None:
        self.sim = sim
        self.resets += 1

    def stand(self) -> np.ndarray:
        return np.asarray(self.robot.stand_pose, dtype=float)

    def act(self, obs: Observation, command) -> np.ndarray:
        self.calls += 1
        return self.stand()

    def base(self) -> np.ndarray:
        return self.sim.data.qpos[self.sim.jmap.root_qpos : self.sim.jmap.root_qpos + 7]


class Teleporter(Scripted):
    """Stands 0.1 s at each point, then jumps onto the next target."""

    def act(self, obs, command):
        self.calls += 1
        if self.calls % 10 == 0:
            self.base()[:2] = command.target_xy
        return self.stand()


class Faller(Scripted):
    """Turns the base upside down after 0.2 s of every attempt."""

    def reset(self, sim):
        super().reset(sim)
        self.since = 0

    def act(self, obs, command):
        self.since += 1
        if self.since > 20:
            self.base()[3:7] = [0.0, 1.0, 0.0, 0.0]
        return self.stand()


class NaNs(Scripted):
    def act(self, obs, command):
        return np.full(12, np.nan)


class Raiser(Scripted):
    def act(self, obs, command):
        raise RuntimeError("policy exploded")


class Diverger(Scripted):
    def act(self, obs, command):
        self.sim.data.qvel[:] = 1e12
        return self.stand()


class WalksOff(Scripted):
    """Steps off the site's west edge after 0.1 s."""

    def reset(self, sim):
        super().reset(sim)
        self.since = 0

    def act(self, obs, command):
        self.since += 1
        if self.since == 10:
            self.base()[0] = -0.5
        return self.stand()


def _run(ctrl: Controller, **cfg) -> dict:
    return run_mission(_flat_world(), WAYPOINTS, ctrl, MissionConfig(**cfg), progress=False)


def test_teleporter_covers_everything_without_resets_and_walks_the_planned_length() -> None:
    res = run_mission(_flat_world(), WAYPOINTS, Teleporter(), MissionConfig(), progress=False)
    m, rec = res.record["metrics"], res.record
    assert m["coverage_rate"] == 100.0 and m["resets"] == 0 and m["skipped"] == 0
    assert [w["outcome"] for w in rec["waypoints"]] == ["reached"] * 4
    # Standing at each point between jumps: the walked path is the route, 15 m.
    assert m["path_length_m"] == pytest.approx(15.0, abs=0.05)
    assert rec["planned_length_m"] == pytest.approx(15.0)
    assert m["total_time_s"] == pytest.approx(3 * 0.1, abs=0.02)
    assert m["avg_speed_mps"] == pytest.approx(m["path_length_m"] / m["total_time_s"], rel=1e-3)
    assert m["hazard_detection_rate"] == 100.0  # every point stood on is seen


def test_faller_is_reset_five_times_per_target_then_skipped_at_its_last_position() -> None:
    ctrl = Faller()
    res = run_mission(_flat_world(), WAYPOINTS, ctrl, MissionConfig(carry_past_skipped=False), progress=False)
    rec, m = res.record, res.record["metrics"]
    # The first point is reached on the spawn; each of the other three fails 5 times and is skipped.
    assert [w["outcome"] for w in rec["waypoints"]] == ["reached", "skipped", "skipped", "skipped"]
    assert m["resets"] == 15 and m["skipped"] == 3 and rec["counts"]["fall"] == 15
    assert m["coverage_rate"] == pytest.approx(25.0)
    assert all(w["attempts"] == 5 and w["failures"] == ["fall"] * 5 for w in rec["waypoints"][1:])
    # Respawns (all but the one after the final skip) re-initialise the controller.
    assert ctrl.resets == 1 + 14
    # Respawn "at its last position": every segment starts where the previous one ended.
    traj = res.trajectory
    starts = np.flatnonzero(np.diff(traj["segment"]) != 0) + 1
    assert len(starts) == 14
    gaps = np.hypot(*(traj["pos"][starts, :2] - traj["pos"][starts - 1, :2]).T)
    assert gaps.max() < 0.1
    kinds = [e["kind"] for e in rec["events"]]
    assert kinds.count("reset") == 15 and kinds.count("skip") == 3


def test_after_a_skip_the_robot_is_carried_to_the_skipped_point() -> None:
    res = run_mission(_flat_world(), WAYPOINTS, Faller(), MissionConfig(), progress=False)
    rec, traj = res.record, res.trajectory
    assert rec["metrics"]["skipped"] == 3 and rec["metrics"]["resets"] == 15
    carried = [e for e in rec["events"] if e["kind"] == "carried"]
    assert [e["waypoint"] for e in carried] == [1, 2, 3]
    # the segment after each of the first two skips starts on the skipped point; within a target the
    # respawns stay where the robot fell
    starts = np.flatnonzero(np.diff(traj["segment"]) != 0) + 1
    first = traj["pos"][starts, :2]
    gaps = np.hypot(*(first - traj["pos"][starts - 1, :2]).T)
    jumped = first[gaps > 0.1]
    assert len(jumped) == 2
    assert np.hypot(*(jumped - WAYPOINTS[1:3]).T).max() < 0.05
    # carrying adds nothing to the walked path
    walked = run_mission(_flat_world(), WAYPOINTS, Faller(), MissionConfig(carry_past_skipped=False), progress=False)
    assert rec["metrics"]["path_length_m"] == pytest.approx(walked.record["metrics"]["path_length_m"], abs=0.5)


def test_stand_still_times_out_after_the_step_limit() -> None:
    ctrl = Scripted()
    res = _run(ctrl, max_steps_between_points=30)
    m = res.record["metrics"]
    assert res.record["counts"]["timeout"] == 15 and m["skipped"] == 3 and m["resets"] == 15
    # 3 targets × 5 attempts × 30 policy steps of 10 ms.
    assert m["total_time_s"] == pytest.approx(3 * 5 * 30 * 0.01, abs=1e-6)
    assert ctrl.calls == 3 * 5 * 30
    # With the paper's 1000-step limit the same robot fails at 10 s per attempt.
    res = run_mission(
        _flat_world(), WAYPOINTS[:2], Scripted(), MissionConfig(max_consecutive_failures=1), progress=False
    )
    assert res.record["metrics"]["total_time_s"] == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize(
    ("ctrl", "kind"),
    [(NaNs(), "nan_action"), (Raiser(), "controller_error"), (Diverger(), "diverged"), (WalksOff(), "out_of_site")],
)
def test_broken_controllers_become_counted_resets_and_skips(ctrl: Controller, kind: str) -> None:
    res = _run(ctrl, max_consecutive_failures=2)
    rec = res.record
    assert rec["counts"][kind] == 6 and rec["metrics"]["resets"] == 6 and rec["metrics"]["skipped"] == 3
    assert np.all(np.isfinite(res.trajectory["pos"]))
    b = (0.0, 0.0, 12.0, 12.0)
    pos = res.trajectory["pos"]
    inside = (pos[:, 0] >= b[0]) & (pos[:, 0] <= b[2])
    if kind == "out_of_site":
        assert not inside.all() and [e["kind"] for e in rec["events"][-2:]] == ["skip", "carried"]
        # Respawned inside the site: every segment start is inside.
        starts = np.flatnonzero(np.diff(res.trajectory["segment"]) != 0) + 1
        assert (pos[starts, 0] >= 1.0 - 1e-9).all()
    if kind == "controller_error":
        assert "policy exploded" in rec["first_controller_error"]


def test_respawn_moves_off_obstacles_and_slopes_to_the_nearest_safe_spot() -> None:
    world = _flat_world()
    world.obstacles.append(Obstacle(kind="box", pos=(6.0, 6.0, 0.2), size=(1.0, 1.0, 0.2)))
    ramp = world.heightfield.heights
    ramp[:, 90:] = np.tan(np.radians(30)) * (np.arange(ramp.shape[1] - 90) * 0.1)  # 30° from x = 9 m
    r = surface_raster(world)
    finder = SafeSpotFinder(world, r.heights, r.origin, r.resolution, RespawnConfig())
    spot, ok = finder.find(np.array([6.2, 6.0]))  # on the box
    assert ok and abs(spot[0] - 6.0) >= 1.0 + 0.5 - 1e-6 or abs(spot[1] - 6.0) >= 1.0 + 0.5 - 1e-6
    assert np.hypot(*(spot - [6.2, 6.0])) < 1.6  # nearest: just off the box's nearest edge
    spot, ok = finder.find(np.array([10.5, 3.0]))  # on the 30° ramp
    assert ok and spot[0] <= 9.0 - 0.5 + 0.1
    spot, ok = finder.find(np.array([3.0, 3.0]))  # flat and clear: stays put
    assert ok and np.allclose(spot, [3.0, 3.0])
    spot, _ = finder.find(np.array([-5.0, 20.0]))  # outside: clamped inside by the edge margin
    assert spot.tolist() == [1.0, 11.0]


def test_registry_is_a_plain_extensible_dict() -> None:
    assert {"a1", "laikago", "spirit40", "go2-expert"} <= set(CONTROLLERS)
    register_controller("scripted-test", lambda model: Scripted())
    try:
        assert isinstance(make_controller("scripted-test"), Scripted)
        with pytest.raises(QuadinspectError, match="already registered"):
            register_controller("scripted-test", lambda model: Scripted())
    finally:
        del CONTROLLERS["scripted-test"]
    with pytest.raises(QuadinspectError, match="--controller.*nope"):
        make_controller("nope")
    with pytest.raises(QuadinspectError, match="max.urdf"):
        make_controller("max")


def test_bad_route_and_config_are_clear_errors() -> None:
    with pytest.raises(QuadinspectError, match="waypoints"):
        run_mission(_flat_world(), np.zeros((0, 2)), Scripted(), progress=False)
    with pytest.raises(QuadinspectError, match="reach_radius_m"):
        run_mission(_flat_world(), WAYPOINTS, Scripted(), MissionConfig(reach_radius_m=0), progress=False)


@pytest.fixture(scope="module")
def small_site():
    from quadinspect.planning.coverage import boustrophedon
    from quadinspect.planning.grid import site_grid
    from quadinspect.terrain.highway import SiteConfig, build_site

    site = build_site(SiteConfig(size_m=30.0))
    grid = site_grid(site.world.bounds)
    return site.world, grid.waypoints(boustrophedon(grid.blocked, grid.start))


def test_real_go2_expert_mission_on_a_30m_site_is_deterministic(small_site) -> None:
    world, wp = small_site
    cfg = MissionConfig(max_waypoints=3, max_sim_time_s=8.0)
    a = run_mission(world, wp, make_controller("go2-expert"), cfg, progress=False)
    b = run_mission(world, wp, make_controller("go2-expert"), cfg, progress=False)
    ma, mb = a.record["metrics"], b.record["metrics"]
    for k in ("path_length_m", "total_time_s", "coverage_rate", "area_coverage", "resets", "skipped"):
        assert ma[k] == mb[k], k
    assert np.array_equal(a.trajectory["pos"], b.trajectory["pos"])
    # It really walks: it reaches the second point 5 m away at a trotting speed.
    assert a.record["waypoints"][1]["outcome"] == "reached"
    assert 0.5 < ma["avg_speed_mps"] < 2.5
    assert ma["path_length_m"] >= 4.5
    assert len(a.trajectory["t"]) >= 10 * ma["total_time_s"]  # ≥ 10 Hz log
    assert ma["real_time_factor"] > 0 and set(a.record["timing"]) >= {"controller_s", "physics_s"}


def test_atomic_write_leaves_the_old_file_when_killed(tmp_path, monkeypatch) -> None:
    path = tmp_path / "mission.json"
    io.write_json(path, {"old": 1})

    def killed(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        io.write_json(path, {"new": 2})
    with pytest.raises(KeyboardInterrupt):
        io.save_npz(tmp_path / "trajectory.npz", t=np.zeros(3))
    assert io.read_json(path, "mission file") == {"old": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.json"]
    assert not math.isnan(1.0)
