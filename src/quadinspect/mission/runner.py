"""The inspection mission (paper Sec. II.D.1, IV.C, Table IV): a controller walks the planned route.

Rules, each a :class:`MissionConfig` field (paper values as defaults):

* Route points are targets in planner order; one counts as **reached** when the base is within
  ``reach_radius_m`` (0.5 m) horizontally. The robot spawns on the first point, facing the second.
* ``critical_fraction`` (10 %) of the points, drawn with ``seed``, are **critical points** standing
  for hazards to detect (:func:`quadinspect.mission.metrics.hazards_detected`).
* An **attempt** at a target fails when the robot falls (base tilt over ``fall_tilt_deg`` or base
  lower than ``fall_height_fraction`` of its stand height above the terrain), takes more than
  ``max_steps_between_points`` (1000) policy steps, leaves the site, returns a non-finite action,
  raises, or the simulation diverges (non-finite or runaway state, MuJoCo's bad-acceleration
  warning). Every failure is a **reset**: the robot respawns standing at its last position (the
  nearest safe spot when that one is steep or obstructed, :mod:`quadinspect.mission.respawn`),
  facing its target, and the step count restarts.
* A target that fails ``max_consecutive_failures`` (5) times in a row is **skipped** (the fifth
  failure is still a counted reset) and the next one becomes the target; with ``carry_past_skipped``
  the robot respawns at the skipped point (nearest safe spot) rather than where it stood.

Because every attempt is bounded in steps and every target in attempts, a mission always ends.
Where the time goes is measured per phase (observation, sensors, controller, physics, bookkeeping)
and written with the result.

This module is the stepping loop and the reset/skip rules; the settings live in
:mod:`~quadinspect.mission.rules`, the simulated robot and its failure checks in
:mod:`~quadinspect.mission.rig`, the recording in :mod:`~quadinspect.mission.log` and mission.json's
content in :mod:`~quadinspect.mission.summary`.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from quadinspect.mission.controllers import Command, Controller
from quadinspect.mission.log import MissionLog, PhaseTimer, WaypointTally
from quadinspect.mission.rig import MissionRig
from quadinspect.mission.rules import FAILURES, MissionConfig, critical_points, validate
from quadinspect.mission.summary import summarise
from quadinspect.sim.world import World

__all__ = ["FAILURES", "MissionConfig", "MissionResult", "critical_points", "run_mission"]


@dataclass
class MissionResult:
    """``record`` is the content of mission.json; ``trajectory`` the arrays of trajectory.npz."""

    record: dict[str, Any]
    trajectory: dict[str, np.ndarray]


class _Mission:
    """One mission in progress: the current target, the attempt counters and the rules that move them."""

    def __init__(self, rig: MissionRig, wp: np.ndarray, cfg: MissionConfig, timer: PhaseTimer, bar: tqdm) -> None:
        self.rig, self.wp, self.cfg, self.timer, self.bar = rig, wp, cfg, timer, bar
        self.n = len(wp)
        self.log = MissionLog(self.n)
        self.tally = WaypointTally(self.n)
        self.sim_t = 0.0
        self.segment = 0  # respawns so far
        self.target = 0
        self.steps = 0  # policy steps of the current attempt
        self.failures = 0  # consecutive failed attempts at the current target
        self.tick = 0  # policy steps of the mission
        self.log_every = max(1, int(round(1.0 / (cfg.log_hz * rig.dt))))  # policy steps per trajectory sample
        self.last_xy = np.zeros(2)
        self.first_error: str | None = None
        self.truncated = False
        self.wall0 = 0.0
        self.next_postfix = 0.0

    def event(self, kind: str, xy: np.ndarray, **extra: Any) -> None:
        self.log.event(self.sim_t, self.target, kind, xy, **extra)

    def sample(self) -> None:
        self.log.sample(self.sim_t, self.rig.data, self.rig.jm, self.target, self.segment)

    def start(self) -> None:
        """Spawn on the first point facing the second (east when the route is one point)."""
        wp = self.wp
        face0 = wp[1] if self.n > 1 else wp[0] + np.array([1.0, 0.0])
        spot, safe = self.rig.spawn(wp[0], face0, self.sim_t)
        self.event("start", spot, safe_spot=safe)
        self.sample()
        self.last_xy = spot.copy()

    def fail(self, kind: str, detail: str | None = None) -> None:
        """A failed attempt: count it, reset, skip the target after too many in a row, respawn."""
        t = self.target
        self.failures += 1
        self.tally.attempts[t] += 1
        self.tally.fail_kinds[t].append(kind)
        extra = {"attempt": self.tally.attempts[t]} | ({"detail": detail} if detail else {})
        self.event(kind, self.last_xy, **extra)
        self.event("reset", self.last_xy)
        if self.failures >= self.cfg.max_consecutive_failures:
            self.tally.outcome[t] = "skipped"
            self.event("skip", self.last_xy, failures=self.failures)
            if self.cfg.carry_past_skipped:
                gap = float(np.hypot(*(self.wp[t] - self.last_xy)))
                self.event(
                    "carried", self.wp[t], from_xy=[round(float(v), 3) for v in self.last_xy], distance_m=round(gap, 3)
                )
                self.last_xy = np.asarray(self.wp[t], dtype=float).copy()
            self.target += 1
            self.failures = 0
            self.bar.update(1)
        self.steps = 0
        if self.target < self.n:
            self._respawn()

    def _respawn(self) -> None:
        """Stand up again at the last position (or the nearest safe spot), facing the target."""
        self.segment += 1
        spot, safe = self.rig.spawn(self.last_xy, self.wp[self.target], self.sim_t)
        moved = np.hypot(*(spot - self.last_xy))
        if not safe or moved > 1e-9:
            self.event("respawn_moved", spot, safe_spot=safe, moved_m=round(float(moved), 3))
        self.last_xy = spot.copy()
        self.sample()

    def time_up(self) -> bool:
        """Past ``max_sim_time_s``: the mission ends truncated."""
        limit = self.cfg.max_sim_time_s
        if limit is not None and self.sim_t >= limit - 1e-9:
            self.truncated = True
            self.event("time_limit", self.last_xy)
            return True
        return False

    def reached(self) -> bool:
        """The base is within the reach radius of the target: count it and move on to the next."""
        pos, t = self.rig.base_pos, self.target
        if math.hypot(pos[0] - self.wp[t, 0], pos[1] - self.wp[t, 1]) >= self.cfg.reach_radius_m:
            return False
        self.tally.outcome[t] = "reached"
        self.tally.attempts[t] += 1
        self.tally.t_reached[t] = self.sim_t
        self.event("reached", pos)
        self.target += 1
        self.failures = 0
        self.steps = 0
        self.bar.update(1)
        return True

    def timed_out(self) -> bool:
        """The attempt used up ``max_steps_between_points``: a failure."""
        if self.steps >= self.cfg.max_steps_between_points:
            self.fail("timeout")
            return True
        return False

    def act(self) -> np.ndarray | None:
        """Sense and ask the controller; None when it raised or returned a non-finite action (failed)."""
        obs = self.rig.observe(self.sim_t)
        self.timer.lap("bookkeeping_s")
        if self.rig.read_sensors(self.tick):
            self.timer.lap("sensors_s")
        command = Command(target_xy=self.wp[self.target].copy(), speed=self.cfg.speed_mps)
        try:
            action = np.asarray(self.rig.controller.act(obs, command), dtype=np.float64).reshape(12)
        except Exception as e:  # whatever the controller does, the mission goes on (counted, logged)
            self.timer.lap("controller_s")
            if self.first_error is None:
                self.first_error = traceback.format_exc(limit=5)
            self.fail("controller_error", f"{e.__class__.__name__}: {e}"[:200])
            return None
        self.timer.lap("controller_s")
        if not np.all(np.isfinite(action)):
            self.fail("nan_action")
            return None
        return action

    def step(self, action: np.ndarray) -> None:
        """One policy step of physics, then the checks that end the attempt, then logging."""
        self.rig.step(action)
        self.timer.lap("physics_s")
        self.sim_t += self.rig.dt
        self.steps += 1
        self.tick += 1
        kind = self.rig.failure()
        if kind == "diverged":
            self.fail(kind)
            return
        if kind is not None:  # out_of_site keeps the last position on the site, a fall moves it here
            self.sample()
            if kind == "fall":
                self.last_xy = self.rig.base_xy()
            self.fail(kind)
            return
        self.last_xy = self.rig.base_xy()
        if self.tick % self.log_every == 0:
            self.sample()
        self._show_progress()

    def _show_progress(self) -> None:
        if self.bar.disable or time.perf_counter() < self.next_postfix:
            return
        wall = time.perf_counter() - self.wall0
        rtf = f"{self.sim_t / max(wall, 1e-9):.1f}"
        self.bar.set_postfix(resets=self.segment, rtf=rtf, t=f"{self.sim_t:.0f}s", refresh=False)
        self.next_postfix = time.perf_counter() + 1.0

    def run(self) -> None:
        """Walk the route until every point is reached or skipped, or the time is up."""
        while self.target < self.n and not self.time_up():
            if self.reached() or self.timed_out():
                continue
            action = self.act()
            if action is not None:
                self.step(action)
        self.sample()


def _controller_says(controller: Controller, method: str) -> Any:
    """``controller.method()`` for the mission record, None where the controller has no such method; a
    broken one leaves an error entry instead of costing the mission's record."""
    fn = getattr(controller, method, None)
    if not callable(fn):
        return None
    try:
        return fn()
    except Exception as e:
        return {"error": f"{type(e).__name__}: {e}"[:200]}


def run_mission(
    world: World,
    waypoints: np.ndarray,
    controller: Controller,
    config: MissionConfig | None = None,
    *,
    controller_name: str = "",
    progress: bool = True,
) -> MissionResult:
    """Run ``controller`` over ``waypoints`` [N, 2] (m) on ``world`` under the paper's rules."""
    cfg = config or MissionConfig()
    wp_all = np.asarray(waypoints, dtype=np.float64)
    validate(cfg, wp_all)
    wp = wp_all[: cfg.max_waypoints] if cfg.max_waypoints else wp_all
    wall0 = time.perf_counter()
    timer = PhaseTimer()
    rig = MissionRig(world, controller, cfg)
    crit = critical_points(len(wp), cfg.critical_fraction, cfg.seed)
    desc = f"inspect {controller_name or rig.robot.name}"
    with tqdm(total=len(wp), unit="pt", desc=desc, disable=not progress or None) as bar:
        mission = _Mission(rig, wp, cfg, timer, bar)
        mission.start()
        mission.wall0, mission.next_postfix = wall0, time.perf_counter()
        timer.lap("setup_s")
        mission.run()
    timer.lap("bookkeeping_s")
    wall = time.perf_counter() - wall0
    trajectory = mission.log.trajectory(wp, crit)
    clock = (mission.sim_t, wall, timer)
    record = summarise(
        cfg, world, wp, crit, trajectory, rig.raster, mission.tally, mission.log.events, clock, mission.truncated
    )
    record |= {
        "controller": controller_name,
        "robot": rig.robot.name,
        "robot_source": rig.robot.source,
        "sensors": asdict(controller.sensors) if controller.sensors is not None else None,
        "first_controller_error": mission.first_error,
    }
    record["timing"]["setup_s"] = round(timer.s.get("setup_s", 0.0), 3)
    # what a controller says of itself: a learned one names its weights and primitive, and times its parts
    if (detail := _controller_says(controller, "describe")) is not None:
        record["controller_detail"] = detail
    if (split := _controller_says(controller, "timing")) is not None:
        record["timing"]["controller_parts"] = split
    return MissionResult(record=record, trajectory=trajectory)
