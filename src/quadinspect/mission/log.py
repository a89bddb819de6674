"""What a mission records while it runs: the event list, the trajectory samples, the per-waypoint
tally of outcomes and attempts, and the wall time per phase. Turned into files by
:mod:`quadinspect.mission.summary` and :func:`quadinspect.mission.runner.run_mission`."""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from quadinspect.robots.spec import JointMap


class PhaseTimer:
    """Wall time per phase; perf_counter calls cost ~0.1 µs, negligible against a 1 ms step."""

    def __init__(self) -> None:
        self.s: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        """Charge the time since the previous lap to ``name``."""
        t = time.perf_counter()
        self.s[name] = self.s.get(name, 0.0) + t - self._t
        self._t = t


class WaypointTally:
    """Per route point: outcome (``not_attempted``, ``reached``, ``skipped``), attempts, the kinds of
    its failed attempts and the simulated time it was reached (s)."""

    def __init__(self, n: int) -> None:
        self.outcome: list[str] = ["not_attempted"] * n
        self.attempts: list[int] = [0] * n
        self.fail_kinds: list[list[str]] = [[] for _ in range(n)]
        self.t_reached: list[float | None] = [None] * n


class MissionLog:
    """Events (simulated time, kind, current waypoint, position) and trajectory samples."""

    def __init__(self, n_waypoints: int) -> None:
        self.n = n_waypoints
        self.events: list[dict[str, Any]] = []
        self.samples: list[tuple] = []

    def event(self, t: float, target: int, kind: str, xy: np.ndarray, **extra: Any) -> None:
        """Append one event; ``target`` past the last waypoint is written as no waypoint."""
        self.events.append(
            {
                "t": round(t, 4),
                "kind": kind,
                "waypoint": int(target) if target < self.n else None,
                "xy": [round(float(xy[0]), 3), round(float(xy[1]), 3)],
                **extra,
            }
        )

    def sample(self, t: float, data: mujoco.MjData, jm: JointMap, target: int, segment: int) -> None:
        """Append one trajectory sample of the base and joints (the current target clipped to the route)."""
        q, rq, rv = data.qpos, jm.root_qpos, jm.root_qvel
        self.samples.append(
            (t, *q[rq : rq + 7], *data.qvel[rv : rv + 3], min(target, self.n - 1), segment, *q[jm.qpos])
        )

    def trajectory(self, waypoints: np.ndarray, critical: np.ndarray) -> dict[str, np.ndarray]:
        """The arrays of trajectory.npz (see :mod:`quadinspect.mission.commands`)."""
        traj = np.array(self.samples, dtype=np.float64)
        return {
            "t": traj[:, 0],
            "pos": traj[:, 1:4],
            "quat": traj[:, 4:8],
            "lin_vel": traj[:, 8:11],
            "target": traj[:, 11].astype(np.int64),
            "segment": traj[:, 12].astype(np.int64),
            "joint_pos": traj[:, 13:25],
            "waypoints": waypoints,
            "critical": critical,
        }
