"""The robot of one mission on its site: the compiled scene, the policy-rate step, the sensors,
respawning standing on the terrain, and the per-step checks for a fall, leaving the site or a
diverged simulation (the rules of :mod:`quadinspect.mission.runner`)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from quadinspect.mission.controllers import Controller, MissionSim, Observation
from quadinspect.mission.respawn import SafeSpotFinder
from quadinspect.mission.rules import MissionConfig
from quadinspect.robots.spec import joint_map
from quadinspect.rotations import yaw_of_quat
from quadinspect.sim.scene import PhysicsConfig, build_spec
from quadinspect.sim.sensors import SensorConfig, SensorSuite, surface_raster
from quadinspect.sim.world import World

_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
"""MuJoCo's warnings that mean the state went bad during a step (counted as a divergence)."""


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


def _sensor_buffers(sc: SensorConfig, dt: float) -> tuple[dict[str, np.ndarray], int]:
    """Zeroed output arrays of the configured sensors, and every how many policy steps the depth
    camera renders (its rate is below the policy's)."""
    buf: dict[str, np.ndarray] = {}
    depth_every = 1
    if sc.height_map is not None:
        buf["height_map"] = np.zeros(sc.height_map.shape, dtype=np.float32)
    if sc.depth is not None:
        buf["depth"] = np.zeros((sc.depth.height, sc.depth.width), dtype=np.float32)
        depth_every = max(1, int(round(1.0 / (sc.depth.rate_hz * dt))))
    if sc.rays is not None:
        buf["rays"] = np.zeros(sc.rays.num_rays, dtype=np.float32)
    return buf, depth_every


class MissionRig:
    """``controller``'s robot on ``world``, stepped at the policy rate under ``cfg``'s physics and limits."""

    def __init__(self, world: World, controller: Controller, cfg: MissionConfig) -> None:
        self.world, self.controller, self.cfg = world, controller, cfg
        robot = self.robot = controller.robot
        self.model = build_spec(world, robot, foot_friction=cfg.friction, physics=PhysicsConfig()).compile()
        self.data = mujoco.MjData(self.model)
        self.jm = joint_map(self.model, robot)
        self.substeps = max(1, int(round(cfg.policy_dt_s / self.model.opt.timestep)))
        self.sim = MissionSim(
            model=self.model,
            data=self.data,
            robot=robot,
            jmap=self.jm,
            world=world,
            policy_dt_s=self.substeps * self.model.opt.timestep,
        )
        self.dt = self.sim.policy_dt_s
        self.raster = surface_raster(world)
        r = self.raster
        self.finder = SafeSpotFinder(world, r.heights, r.origin, r.resolution, cfg.respawn)
        self.suite = SensorSuite(controller.sensors, world, r) if controller.sensors is not None else None
        self.sensor_buf: dict[str, np.ndarray] = {}
        self.depth_every = 1
        if self.suite is not None:
            self.sensor_buf, self.depth_every = _sensor_buffers(controller.sensors, self.dt)
        self.cos_tilt = math.cos(math.radians(cfg.fall_tilt_deg))
        self.fall_h = cfg.fall_height_fraction * robot.stand_height
        self._warn0 = 0
        self.obs = self._observation()

    def _observation(self) -> Observation:
        """The controller's observation; the root arrays are views of qpos/qvel, fresh after every step."""
        d, jm = self.data, self.jm
        rq, rv = jm.root_qpos, jm.root_qvel
        return Observation(
            t=0.0,
            root_pos=d.qpos[rq : rq + 3],
            root_quat=d.qpos[rq + 3 : rq + 7],
            lin_vel=d.qvel[rv : rv + 3],
            ang_vel=d.qvel[rv + 3 : rv + 6],
            joint_pos=d.qpos[jm.qpos],
            joint_vel=d.qvel[jm.qvel],
            sensors=self.sensor_buf,
        )

    @property
    def base_pos(self) -> np.ndarray:
        """Base position (m), a view of ``qpos``."""
        return self.data.qpos[self.jm.root_qpos : self.jm.root_qpos + 3]

    def spawn(self, xy: np.ndarray, face: np.ndarray, t: float) -> tuple[np.ndarray, bool]:
        """Reset the robot standing at ``xy`` (or the nearest safe spot) facing ``face`` at time ``t``;
        returns the spot and whether ``xy``'s own neighbourhood was safe."""
        spot, safe = self.finder.find(xy)
        yaw = math.atan2(float(face[1] - spot[1]), float(face[0] - spot[0])) if np.any(face != spot) else 0.0
        mujoco.mj_resetData(self.model, self.data)  # clears velocities, warnings and any diverged state
        pos, quat = _stand_on_plane(self.finder.plane(spot), spot, yaw, self.robot.stand_height)
        rq = self.jm.root_qpos
        self.data.qpos[rq : rq + 3] = pos
        self.data.qpos[rq + 3 : rq + 7] = quat
        self.data.qpos[self.jm.qpos] = self.robot.stand_pose
        self.data.time = t
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset(self.sim)
        return spot, safe

    def observe(self, t: float) -> Observation:
        """The observation at time ``t``; joint indices copy, so they are taken again every step."""
        self.obs.t = t
        self.obs.joint_pos = self.data.qpos[self.jm.qpos]
        self.obs.joint_vel = self.data.qvel[self.jm.qvel]
        return self.obs

    def read_sensors(self, tick: int) -> bool:
        """Fill the sensor buffers for policy step ``tick``; False when the controller has no sensors."""
        if self.suite is None:
            return False
        buf, pos, rq = self.sensor_buf, self.base_pos, self.jm.root_qpos
        yaw = yaw_of_quat(self.data.qpos[rq + 3 : rq + 7])
        if "height_map" in buf:
            self.suite.height_map(pos, yaw, buf["height_map"])
        if "rays" in buf:
            self.suite.rays(pos, yaw, buf["rays"])
        if "depth" in buf and tick % self.depth_every == 0:
            self.suite.depth(pos, self.data.xmat[self.jm.root_body].reshape(3, 3), buf["depth"])
        return True

    def _warnings(self) -> int:
        return sum(self.data.warning[int(w)].number for w in _WARNINGS)

    def step(self, action: np.ndarray) -> None:
        """Send ``action`` (PD targets, canonical order) and run one policy step of physics."""
        self.data.ctrl[self.jm.actuator] = action
        self._warn0 = self._warnings()
        mujoco.mj_step(self.model, self.data, self.substeps)

    def failure(self) -> str | None:
        """The failure the last step ended in, checked in order: ``diverged`` (a bad-state warning,
        a non-finite or runaway state), ``out_of_site``, ``fall`` (tilt or height); None if none."""
        d, rv = self.data, self.jm.root_qvel
        vx, vy, vz = d.qvel[rv : rv + 3].tolist()
        if (
            self._warnings() != self._warn0
            # a sum is finite iff every term is (values near 1e308 overflow it: diverged anyway)
            or not math.isfinite(float(d.qpos.sum()) + float(d.qvel.sum()))
            or vx * vx + vy * vy + vz * vz > self.cfg.max_speed_mps**2
        ):
            return "diverged"
        q = d.qpos[self.jm.root_qpos : self.jm.root_qpos + 7]
        x, y = float(q[0]), float(q[1])
        b = self.world.bounds
        if not (b[0] <= x <= b[2] and b[1] <= y <= b[3]):
            return "out_of_site"
        up_z = d.xmat[self.jm.root_body, 8]
        if up_z < self.cos_tilt or q[2] - float(self.world.ground_height(np.array(x), np.array(y))) < self.fall_h:
            return "fall"
        return None

    def base_xy(self) -> np.ndarray:
        """Horizontal base position (m), a copy."""
        q = self.data.qpos
        return np.array([float(q[self.jm.root_qpos]), float(q[self.jm.root_qpos + 1])])
