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
  failure is still a counted reset) and the next one becomes the target.

Because every attempt is bounded in steps and every target in attempts, a mission always ends.
Where the time goes is measured per phase (observation, sensors, controller, physics, bookkeeping)
and written with the result.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np
from tqdm import tqdm

from quadinspect.errors import QuadinspectError
from quadinspect.mission import metrics as M
from quadinspect.mission.controllers import Command, Controller, MissionSim, Observation
from quadinspect.mission.respawn import RespawnConfig, SafeSpotFinder
from quadinspect.robots.spec import joint_map
from quadinspect.rotations import yaw_of_quat
from quadinspect.sim.scene import PhysicsConfig, build_spec
from quadinspect.sim.sensors import SensorSuite, surface_raster
from quadinspect.sim.world import SITE_FRICTION, World

FAILURES: tuple[str, ...] = ("fall", "timeout", "out_of_site", "nan_action", "controller_error", "diverged")
"""Kinds of failed attempt; each one is a reset."""


@dataclass(kw_only=True)
class MissionConfig:
    """Rules and measurement settings of a mission (see the module docstring)."""

    reach_radius_m: float = 0.5
    """A target is reached within this horizontal distance of the base (m). Paper: 0.5."""
    critical_fraction: float = 0.1
    """Share of route points drawn as critical points (hazards). Paper: 10 %. At least one is drawn."""
    seed: int = 0
    """Seed of the critical-point draw."""
    max_steps_between_points: int = 1000
    """Policy steps allowed for one attempt at a target before it fails (timeout). Paper: 1000."""
    max_consecutive_failures: int = 5
    """Failed attempts in a row after which the target is skipped. Paper: 5."""
    speed_mps: float = 2.0
    """Desired speed sent with every command (m/s). Paper: 2."""
    friction: float = SITE_FRICTION
    """Sliding friction of the robot's feet, which carry contact priority over the ground (-). Paper: 0.7."""
    policy_dt_s: float = 0.01
    """One policy step (s): the controller is called at 100 Hz, the PD runs every 2 ms physics step."""
    fall_tilt_deg: float = 60.0
    """A fall: the base's up axis tilted more than this from vertical (deg)."""
    fall_height_fraction: float = 0.5
    """A fall: the base lower than this fraction of the stand height above the terrain under it."""
    max_speed_mps: float = 50.0
    """Divergence: base speed above this (m/s); no legged gait gets near it."""
    sensing_radius_m: float = 2.5
    """Radius of the sensor footprint (m): half the 5 m grid cell the paper sized by perception range."""
    eye_height_m: float = 0.1
    """Height of the line-of-sight origin above the base (m)."""
    hazard_height_m: float = 0.05
    """Height of a hazard above the surface at its critical point (m)."""
    log_hz: float = 20.0
    """Trajectory sample rate (Hz); path length and detection are measured on these samples."""
    max_waypoints: int | None = None
    """Use only the first N route points (quick runs, tests); None: the whole route."""
    max_sim_time_s: float | None = None
    """Stop after this much simulated time, leaving the rest 'not_attempted'; None: no limit."""
    respawn: RespawnConfig = field(default_factory=RespawnConfig)
    """Where resets put the robot."""


@dataclass
class MissionResult:
    """``record`` is the content of mission.json; ``trajectory`` the arrays of trajectory.npz."""

    record: dict[str, Any]
    trajectory: dict[str, np.ndarray]


def _stand_on_plane(plane: np.ndarray, xy: np.ndarray, yaw: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Base position and wxyz orientation standing on the terrain plane z = a·dx + b·dy + c at ``xy``:
    trunk parallel to the plane, heading ``yaw`` projected into it, base ``height`` (+5 mm) along the normal."""
    a, b, c = (float(v) for v in plane)
    n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1.0)
    h = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    x = h - (h @ n) * n
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(n, x), n], axis=1)  # columns: body x, y, z in the world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    pos = np.array([xy[0], xy[1], c]) + (height + 0.005) * n
    return pos, quat


def _validate(cfg: MissionConfig, waypoints: np.ndarray) -> None:
    checks = [
        (cfg.reach_radius_m > 0, "reach_radius_m must be > 0"),
        (0 <= cfg.critical_fraction <= 1, "critical_fraction must be in [0, 1]"),
        (cfg.max_steps_between_points >= 1, "max_steps_between_points must be >= 1"),
        (cfg.max_consecutive_failures >= 1, "max_consecutive_failures must be >= 1"),
        (cfg.speed_mps > 0, "speed_mps must be > 0"),
        (cfg.policy_dt_s > 0, "policy_dt_s must be > 0"),
        (cfg.log_hz > 0, "log_hz must be > 0"),
        (cfg.max_waypoints is None or cfg.max_waypoints >= 1, "max_waypoints must be >= 1"),
    ]
    for ok, msg in checks:
        if not ok:
            raise QuadinspectError(f"mission config: {msg}")
    if waypoints.ndim != 2 or waypoints.shape[1] != 2 or len(waypoints) == 0:
        raise QuadinspectError(f"route: waypoints must be a non-empty [N, 2] array, got shape {waypoints.shape}")
    if not np.all(np.isfinite(waypoints)):
        raise QuadinspectError("route: waypoints contain NaN or Inf")


def critical_points(n: int, fraction: float, seed: int) -> np.ndarray:
    """Sorted indices of the critical points among ``n`` route points (at least one when fraction > 0)."""
    k = 0 if fraction <= 0 else min(n, max(1, int(round(fraction * n))))
    rng = np.random.default_rng([seed, 0xC817])
    return np.sort(rng.choice(n, size=k, replace=False)) if k else np.zeros(0, dtype=np.int64)


class _Timer:
    """Wall time per phase; perf_counter calls cost ~0.1 µs, negligible against a 1 ms step."""

    def __init__(self) -> None:
        self.s: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        t = time.perf_counter()
        self.s[name] = self.s.get(name, 0.0) + t - self._t
        self._t = t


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
    _validate(cfg, wp_all)
    wp = wp_all[: cfg.max_waypoints] if cfg.max_waypoints else wp_all
    n = len(wp)
    wall0 = time.perf_counter()
    timer = _Timer()

    robot = controller.robot
    spec = build_spec(world, robot, foot_friction=cfg.friction, physics=PhysicsConfig())
    model = spec.compile()
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    substeps = max(1, int(round(cfg.policy_dt_s / model.opt.timestep)))
    sim = MissionSim(
        model=model, data=data, robot=robot, jmap=jm, world=world, policy_dt_s=substeps * model.opt.timestep
    )
    dt = sim.policy_dt_s
    raster = surface_raster(world)
    finder = SafeSpotFinder(world, raster.heights, raster.origin, raster.resolution, cfg.respawn)
    suite = SensorSuite(controller.sensors, world, raster) if controller.sensors is not None else None
    sensor_buf: dict[str, np.ndarray] = {}
    if suite is not None:
        sc = controller.sensors
        if sc.height_map is not None:
            sensor_buf["height_map"] = np.zeros(sc.height_map.shape, dtype=np.float32)
        if sc.depth is not None:
            sensor_buf["depth"] = np.zeros((sc.depth.height, sc.depth.width), dtype=np.float32)
            depth_every = max(1, int(round(1.0 / (sc.depth.rate_hz * dt))))
        if sc.rays is not None:
            sensor_buf["rays"] = np.zeros(sc.rays.num_rays, dtype=np.float32)

    crit = critical_points(n, cfg.critical_fraction, cfg.seed)
    b = world.bounds
    cos_tilt = math.cos(math.radians(cfg.fall_tilt_deg))
    fall_h = cfg.fall_height_fraction * robot.stand_height
    rq, rv = jm.root_qpos, jm.root_qvel
    warn_ids = [
        int(mujoco.mjtWarning.mjWARN_BADQACC),
        int(mujoco.mjtWarning.mjWARN_BADQPOS),
        int(mujoco.mjtWarning.mjWARN_BADQVEL),
    ]

    events: list[dict[str, Any]] = []
    outcome = ["not_attempted"] * n
    attempts = [0] * n
    fail_kinds: list[list[str]] = [[] for _ in range(n)]
    t_reached: list[float | None] = [None] * n
    log: list[tuple] = []
    log_every = max(1, int(round(1.0 / (cfg.log_hz * dt))))
    first_error: str | None = None
    sim_t = 0.0
    segment = 0
    target = 0

    def event(kind: str, xy: np.ndarray, **extra: Any) -> None:
        events.append(
            {
                "t": round(sim_t, 4),
                "kind": kind,
                "waypoint": int(target) if target < n else None,
                "xy": [round(float(xy[0]), 3), round(float(xy[1]), 3)],
                **extra,
            }
        )

    def record_sample() -> None:
        q = data.qpos
        log.append((sim_t, *q[rq : rq + 7], *data.qvel[rv : rv + 3], min(target, n - 1), segment, *q[jm.qpos]))

    def spawn(xy: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, bool]:
        spot, safe = finder.find(xy)
        yaw = math.atan2(float(face[1] - spot[1]), float(face[0] - spot[0])) if np.any(face != spot) else 0.0
        mujoco.mj_resetData(model, data)  # clears velocities, warnings and any diverged state
        pos, quat = _stand_on_plane(finder.plane(spot), spot, yaw, robot.stand_height)
        data.qpos[rq : rq + 3] = pos
        data.qpos[rq + 3 : rq + 7] = quat
        data.qpos[jm.qpos] = robot.stand_pose
        data.time = sim_t
        mujoco.mj_forward(model, data)
        controller.reset(sim)
        return spot, safe

    face0 = wp[1] if n > 1 else wp[0] + np.array([1.0, 0.0])
    spot, safe = spawn(wp[0], face0)
    event("start", spot, safe_spot=safe)
    record_sample()
    last_xy = spot.copy()
    steps = 0
    failures = 0
    tick = 0
    truncated = False
    bar = tqdm(total=n, unit="pt", desc=f"inspect {controller_name or robot.name}", disable=not progress or None)
    next_postfix = time.perf_counter()
    timer.lap("setup_s")

    def fail(kind: str, detail: str | None = None) -> None:
        nonlocal failures, steps, segment, target, last_xy
        failures += 1
        attempts[target] += 1
        fail_kinds[target].append(kind)
        extra = {"attempt": attempts[target]} | ({"detail": detail} if detail else {})
        event(kind, last_xy, **extra)
        event("reset", last_xy)
        if failures >= cfg.max_consecutive_failures:
            outcome[target] = "skipped"
            event("skip", last_xy, failures=failures)
            target += 1
            failures = 0
            bar.update(1)
        steps = 0
        if target < n:
            segment += 1
            spot, safe = spawn(last_xy, wp[target])
            if not safe or np.hypot(*(spot - last_xy)) > 1e-9:
                event("respawn_moved", spot, safe_spot=safe, moved_m=round(float(np.hypot(*(spot - last_xy))), 3))
            last_xy = spot.copy()
            record_sample()

    obs = Observation(
        t=0.0,
        root_pos=data.qpos[rq : rq + 3],
        root_quat=data.qpos[rq + 3 : rq + 7],
        lin_vel=data.qvel[rv : rv + 3],
        ang_vel=data.qvel[rv + 3 : rv + 6],
        joint_pos=data.qpos[jm.qpos],
        joint_vel=data.qvel[jm.qvel],
        sensors=sensor_buf,
    )
    while target < n:
        if cfg.max_sim_time_s is not None and sim_t >= cfg.max_sim_time_s - 1e-9:
            truncated = True
            event("time_limit", last_xy)
            break
        pos = data.qpos[rq : rq + 3]
        if math.hypot(pos[0] - wp[target, 0], pos[1] - wp[target, 1]) < cfg.reach_radius_m:
            outcome[target] = "reached"
            attempts[target] += 1
            t_reached[target] = sim_t
            event("reached", pos)
            target += 1
            failures = 0
            steps = 0
            bar.update(1)
            continue
        if steps >= cfg.max_steps_between_points:
            fail("timeout")
            continue
        # Observation: the arrays are views of qpos/qvel (fresh after every step); joint indices copy.
        obs.t = sim_t
        obs.joint_pos = data.qpos[jm.qpos]
        obs.joint_vel = data.qvel[jm.qvel]
        timer.lap("bookkeeping_s")
        if suite is not None:
            yaw = yaw_of_quat(data.qpos[rq + 3 : rq + 7])
            if "height_map" in sensor_buf:
                suite.height_map(pos, yaw, sensor_buf["height_map"])
            if "rays" in sensor_buf:
                suite.rays(pos, yaw, sensor_buf["rays"])
            if "depth" in sensor_buf and tick % depth_every == 0:
                suite.depth(pos, data.xmat[jm.root_body].reshape(3, 3), sensor_buf["depth"])
            timer.lap("sensors_s")
        try:
            action = np.asarray(
                controller.act(obs, Command(target_xy=wp[target].copy(), speed=cfg.speed_mps)), dtype=np.float64
            ).reshape(12)
        except Exception as e:  # whatever the controller does, the mission goes on (counted, logged)
            timer.lap("controller_s")
            if first_error is None:
                first_error = traceback.format_exc(limit=5)
            fail("controller_error", f"{e.__class__.__name__}: {e}"[:200])
            continue
        timer.lap("controller_s")
        if not np.all(np.isfinite(action)):
            fail("nan_action")
            continue
        data.ctrl[jm.actuator] = action
        warn0 = sum(data.warning[w].number for w in warn_ids)
        mujoco.mj_step(model, data, substeps)
        timer.lap("physics_s")
        sim_t += dt
        steps += 1
        tick += 1
        q = data.qpos[rq : rq + 7]
        if (
            sum(data.warning[w].number for w in warn_ids) != warn0
            or not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)))
            or float(np.linalg.norm(data.qvel[rv : rv + 3])) > cfg.max_speed_mps
        ):
            fail("diverged")
            continue
        x, y = float(q[0]), float(q[1])
        if not (b[0] <= x <= b[2] and b[1] <= y <= b[3]):
            record_sample()
            fail("out_of_site")
            continue
        up_z = data.xmat[jm.root_body, 8]
        if up_z < cos_tilt or q[2] - float(world.ground_height(np.array(x), np.array(y))) < fall_h:
            record_sample()
            last_xy = np.array([x, y])
            fail("fall")
            continue
        last_xy = np.array([x, y])
        if tick % log_every == 0:
            record_sample()
        if progress and time.perf_counter() >= next_postfix:
            wall = time.perf_counter() - wall0
            bar.set_postfix(resets=segment, rtf=f"{sim_t / max(wall, 1e-9):.1f}", t=f"{sim_t:.0f}s", refresh=False)
            next_postfix = time.perf_counter() + 1.0
    record_sample()
    bar.close()
    timer.lap("bookkeeping_s")
    wall = time.perf_counter() - wall0

    traj = np.array(log, dtype=np.float64)
    trajectory = {
        "t": traj[:, 0],
        "pos": traj[:, 1:4],
        "quat": traj[:, 4:8],
        "lin_vel": traj[:, 8:11],
        "target": traj[:, 11].astype(np.int64),
        "segment": traj[:, 12].astype(np.int64),
        "joint_pos": traj[:, 13:25],
        "waypoints": wp,
        "critical": crit,
    }
    record = _summarise(
        cfg,
        world,
        wp,
        crit,
        trajectory,
        raster,
        outcome,
        attempts,
        fail_kinds,
        t_reached,
        events,
        sim_t,
        wall,
        timer,
        truncated,
    )
    record |= {
        "controller": controller_name,
        "robot": robot.name,
        "robot_source": robot.source,
        "sensors": asdict(controller.sensors) if controller.sensors is not None else None,
        "first_controller_error": first_error,
    }
    record["timing"]["setup_s"] = round(timer.s.get("setup_s", 0.0), 3)
    return MissionResult(record=record, trajectory=trajectory)


def _summarise(
    cfg, world, wp, crit, traj, raster, outcome, attempts, fail_kinds, t_reached, events, sim_t, wall, timer, truncated
) -> dict[str, Any]:
    xy, seg = traj["pos"][:, :2], traj["segment"]
    eyes = traj["pos"] + np.array([0.0, 0.0, cfg.eye_height_m])
    hz = np.zeros((len(crit), 3))
    if len(crit):
        hz[:, :2] = wp[crit]
        hz[:, 2] = (
            M.surface_at(raster.heights, raster.origin, raster.resolution, hz[:, 0], hz[:, 1]) + cfg.hazard_height_m
        )
    seen, first = M.hazards_detected(eyes, hz, cfg.sensing_radius_m, raster.heights, raster.origin, raster.resolution)
    length = M.path_length(xy, seg)
    kinds = [e["kind"] for e in events]
    resets = kinds.count("reset")
    metrics = {
        "path_length_m": round(length, 3),
        "total_time_s": round(sim_t, 3),
        "avg_speed_mps": round(length / sim_t, 4) if sim_t > 0 else 0.0,
        "coverage_rate": round(100.0 * M.coverage_rate(outcome), 3),
        "area_coverage": round(100.0 * M.area_coverage(xy, seg, cfg.sensing_radius_m, world.bounds), 3),
        "hazard_detection_rate": round(100.0 * float(seen.mean()), 3) if len(crit) else 100.0,
        "resets": resets,
        "skipped": outcome.count("skipped"),
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(sim_t / wall, 3) if wall > 0 else 0.0,
    }
    crit_set = {int(i): k for k, i in enumerate(crit)}
    waypoints = []
    for i in range(len(wp)):
        k = crit_set.get(i)
        waypoints.append(
            {
                "index": i,
                "xy": [round(float(wp[i, 0]), 3), round(float(wp[i, 1]), 3)],
                "critical": k is not None,
                "outcome": outcome[i],
                "attempts": attempts[i],
                "failures": fail_kinds[i],
                "t_reached": None if t_reached[i] is None else round(t_reached[i], 3),
                "hazard_detected": None if k is None else bool(seen[k]),
                "t_detected": None if k is None or first[k] < 0 else round(float(traj["t"][first[k]]), 3),
            }
        )
    steps_total = sim_t / cfg.policy_dt_s
    timing = {k: round(v, 3) for k, v in timer.s.items() if k != "setup_s"}
    loop = sum(v for k, v in timer.s.items() if k != "setup_s")
    timing["loop_real_time_factor"] = round(sim_t / loop, 3) if loop > 0 else 0.0
    timing["per_policy_step_ms"] = {
        k.removesuffix("_s"): round(1000 * v / max(steps_total, 1), 4) for k, v in timer.s.items() if k != "setup_s"
    }
    return {
        "format": "quadinspect-mission/1",
        "metrics": metrics,
        "metric_definitions": {
            "path_length_m": "horizontal length of the logged base trajectory, per segment between resets (m)",
            "total_time_s": "simulated mission time (s); resets take none",
            "avg_speed_mps": "path_length_m / total_time_s",
            "coverage_rate": "route points reached within reach_radius_m, % of all points (skipped = not covered)",
            "area_coverage": "site area within sensing_radius_m of the walked path, % (shapely buffer union)",
            "hazard_detection_rate": "critical points seen within sensing_radius_m with line of sight over the "
            "surface (terrain + obstacle tops) from eye_height_m above the base, %",
            "resets": "failed attempts (fall, timeout, out_of_site, nan_action, controller_error, diverged)",
            "skipped": f"targets abandoned after {cfg.max_consecutive_failures} consecutive failures",
            "wall_time_s": "wall-clock time of the mission, including setup (s)",
            "real_time_factor": "total_time_s / wall_time_s",
        },
        "counts": {
            "waypoints": len(wp),
            "reached": outcome.count("reached"),
            "skipped": outcome.count("skipped"),
            "not_attempted": outcome.count("not_attempted"),
            "critical_points": len(crit),
            "hazards_detected": int(seen.sum()),
            **{k: kinds.count(k) for k in FAILURES},
            "respawn_moved": kinds.count("respawn_moved"),
        },
        "planned_length_m": round(M.path_length(wp), 3),
        "site_bounds_m": [float(v) for v in world.bounds],
        "truncated": truncated,
        "config": asdict(cfg),
        "rules": {
            "start": "spawn standing on the first route point (nearest safe spot), facing the second",
            "reached": f"base within {cfg.reach_radius_m} m horizontally of the current target",
            "failure": "fall (tilt > fall_tilt_deg or base below fall_height_fraction × stand height above the "
            "terrain), > max_steps_between_points policy steps, leaving the site, non-finite action, controller "
            "exception, divergence",
            "reset": "every failure; respawn standing at the last position or the nearest safe spot "
            "(respawn config), facing the target; the step count restarts",
            "skip": f"after {cfg.max_consecutive_failures} consecutive failures on one target "
            "(that failure also resets)",
            "critical_points": f"{cfg.critical_fraction:.0%} of route points drawn with seed {cfg.seed}",
        },
        "waypoints": waypoints,
        "events": events,
        "timing": timing,
        "num_samples": int(len(traj["t"])),
    }
