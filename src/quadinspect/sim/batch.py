"""N Go2 environments stepped together on all cores.

Each env owns a persistent ``MjData`` and its own ``MjModel`` (its own scenario instance and foot
friction). The envs are split into contiguous shares: this process steps the first, forked worker
processes the others (:mod:`quadinspect.sim.workers`), all reading and writing the typed record of
numpy arrays in anonymous shared memory (:class:`~quadinspect.sim.shared.SimArrays`). A policy step is
one ``mj_step(model, data, nstep=substeps)`` per env (:class:`~quadinspect.sim.envgroup.EnvGroup`) —
MuJoCo's C loop runs the 500 Hz PD (position actuators) — followed by the sensors, so sensing runs in
parallel too. ``quadinspect bench sim`` measures this against ``mujoco.rollout`` on the same model in
the same run. Settings: :mod:`quadinspect.sim.config`.

A diverging env (NaN/Inf in state or action, one of MuJoCo's instability resets, or velocities
beyond physical limits) is put back to its last reset state and flagged in
:attr:`BatchedSim.diverged`; the caller ends that episode. Divergences are counted, never raised.

What the simulator is *given* is checked instead (:class:`SimInputError`). Refused: a reset state that
is non-finite, has a zero quaternion or lies outside the physical envelope (:data:`ROOT_ABS_MAX_M`,
:data:`ROOT_Z_RANGE_M`, joint angles beyond a full turn); a non-finite or non-positive foot friction; env
ids out of range; joint targets of the wrong shape; a config without substeps; any call after
:meth:`BatchedSim.close`. A reset state with speeds beyond the divergence limits is flagged diverged at
once. MuJoCo would otherwise take such input silently (a NaN state: the model's default pose, with
``diverged`` false).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import RobotSpec, joint_map
from quadinspect.sim import inputs, raycast
from quadinspect.sim.config import SimConfig, primitive_sim_config, site_sim_config, skill_sim_config
from quadinspect.sim.envgroup import OP_RESET, OP_STEP, OP_WORLDS, EnvGroup
from quadinspect.sim.inputs import (  # re-exported: the simulator's input contract
    FOOT_FRICTION_MAX,
    ROOT_ABS_MAX_M,
    ROOT_Z_RANGE_M,
    SimInputError,
    check_sim_config,
)
from quadinspect.sim.scene import FOOT_SENSOR_DIM, build_spec
from quadinspect.sim.sensors import SensorConfig
from quadinspect.sim.shared import SimArrays
from quadinspect.sim.workers import WorkerPool
from quadinspect.sim.world import World

__all__ = [
    "FOOT_FRICTION_MAX",
    "ROOT_ABS_MAX_M",
    "ROOT_Z_RANGE_M",
    "BatchedSim",
    "SimConfig",
    "SimInputError",
    "check_sim_config",
    "primitive_sim_config",
    "site_sim_config",
    "skill_sim_config",
]


class BatchedSim:
    """Step ``num_envs`` robots, each in its own world (model), with PD at 500 Hz and sensors.

    State is exposed as ``[num_envs, …]`` numpy views that stay valid for the simulator's life
    (zero-copy: wrap with ``torch.from_numpy``). Call :meth:`reset` before the first :meth:`step`.
    """

    def __init__(
        self,
        worlds: World | Sequence[World],
        cfg: SimConfig | None = None,
        sensors: SensorConfig | None = None,
        robot: RobotSpec | None = None,
    ):
        self._closed = False
        self.cfg = cfg = cfg or SimConfig()
        check_sim_config(cfg)
        self.robot = robot or go2_robot()
        n = cfg.num_envs
        worlds = [worlds] if isinstance(worlds, World) else list(worlds)
        if len(worlds) not in (1, n):
            raise ValueError(f"give one world or one per env ({n}), got {len(worlds)}")
        self.env_worlds: list[World] = worlds if len(worlds) == n else worlds * n
        """The world each env is in (the same object for envs sharing one)."""
        self.sensor_cfg = sensors if sensors and (sensors.height_map or sensors.depth or sensors.rays) else None
        if self.sensor_cfg is not None:
            raycast.warmup()  # compile once here; forked workers inherit the compiled kernels
        probe = build_spec(self.env_worlds[0], self.robot, physics=cfg.physics).compile()
        self.jmap = joint_map(probe, self.robot)
        self.nq, self.nv = probe.nq, probe.nv
        self.rng = np.random.default_rng(cfg.seed)
        self.arrays = self._allocate(probe.nu)
        """The shared state, inputs and read-outs of all envs (the views below are its fields)."""
        a = self.arrays
        self._foot_pos = a.foot_sensors[:, 5:].reshape(n, 4, 3)
        self._diverged_since_read = np.zeros(n, dtype=bool)
        self.ctrl_addr = self.jmap.actuator
        self.divergence_count = 0
        self.step_count = 0
        self._stand = np.asarray(self.robot.stand_pose)
        for i in range(n):  # default state before the first reset: standing at the world origin
            a.reset_qpos[i] = self.stand_qpos(self.env_worlds[i])
        a.ctrl[:, self.ctrl_addr] = self._stand
        workers = cfg.num_workers if cfg.num_workers >= 0 else (os.cpu_count() or 1)
        groups = np.array_split(np.arange(n), max(1, min(workers, n)))

        def make_group(ids: np.ndarray) -> EnvGroup:
            return EnvGroup(a, ids, self.env_worlds, self.robot, self.jmap, cfg, self.sensor_cfg)

        self._pool = WorkerPool(groups, make_group, cfg.num_workers)
        self._local = self._pool.local  # this process steps the first share itself

    def _allocate(self, nu: int) -> SimArrays:
        """The shared arrays for this config and sensor set (checks the depth rate divides the policy rate)."""
        cfg, sc = self.cfg, self.sensor_cfg
        hm = depth = rays = None
        if sc is not None:
            hm = sc.height_map.shape if sc.height_map is not None else None
            rays = sc.rays.num_rays if sc.rays is not None else None
            if sc.depth is not None:
                depth = (sc.depth.height, sc.depth.width)
                period = 1.0 / (cfg.physics.timestep_s * cfg.substeps) / sc.depth.rate_hz
                if abs(period - round(period)) > 1e-6 or round(period) < 1:
                    raise ValueError(f"depth rate {sc.depth.rate_hz} Hz must divide the policy rate")
                self._depth_period = int(round(period))
        return SimArrays.allocate(
            cfg.num_envs, self.nq, self.nv, nu, FOOT_SENSOR_DIM, height_map_shape=hm, depth_shape=depth, num_rays=rays
        )

    # --- views -----------------------------------------------------------------------------------------
    @property
    def num_envs(self) -> int:
        return self.cfg.num_envs

    @property
    def qpos(self) -> np.ndarray:
        """[N, nq] generalized positions (root pos, root quat wxyz, joints in model order)."""
        return self.arrays.qpos

    @property
    def qvel(self) -> np.ndarray:
        """[N, nv] generalized velocities (root linear world frame, root angular body frame, joints)."""
        return self.arrays.qvel

    @property
    def root_pos(self) -> np.ndarray:
        """[N, 3] root position, world frame (m)."""
        return self.qpos[:, self.jmap.root_pos_index]

    @property
    def root_quat(self) -> np.ndarray:
        """[N, 4] root orientation, wxyz."""
        return self.qpos[:, self.jmap.root_quat_index]

    @property
    def root_lin_vel(self) -> np.ndarray:
        """[N, 3] root linear velocity, world frame (m/s)."""
        return self.qvel[:, self.jmap.root_lin_vel_index]

    @property
    def root_ang_vel(self) -> np.ndarray:
        """[N, 3] root angular velocity, body frame (rad/s)."""
        return self.qvel[:, self.jmap.root_ang_vel_index]

    @property
    def joint_pos(self) -> np.ndarray:
        """[N, 12] joint angles in canonical order (rad). Go2's model order is canonical: a view."""
        return self.qpos[:, self.jmap.joint_qpos_index]

    @property
    def joint_vel(self) -> np.ndarray:
        """[N, 12] joint velocities in canonical order (rad/s)."""
        return self.qvel[:, self.jmap.joint_qvel_index]

    @property
    def foot_pos(self) -> np.ndarray:
        """[N, 4, 3] foot positions (FL, FR, RL, RR), world frame (m), one physics step (2 ms) old."""
        return self._foot_pos

    @property
    def foot_contact(self) -> np.ndarray:
        """[N, 4] whether each foot touches anything (1.0/0.0), one physics step (2 ms) old."""
        # MuJoCo's 'found' counts the contacts (a foot on two geoms reports 2): flags are min(count, 1)
        return np.minimum(self.arrays.foot_sensors[:, 1:5], 1.0)

    @property
    def trunk_contact(self) -> np.ndarray:
        """[N] whether the trunk touches anything (1.0/0.0), one physics step (2 ms) old: a fall, or a
        bar crept under too high."""
        return np.minimum(self.arrays.foot_sensors[:, 0], 1.0)

    @property
    def joint_torque(self) -> np.ndarray:
        """[N, 12] torque each actuator applied in the last physics step (N m), canonical joint order."""
        return self.arrays.actuator_force[:, self.ctrl_addr]

    def take_diverged(self) -> np.ndarray:
        """[N] envs that diverged in any step since the last call (the flag survives until read here;
        :attr:`diverged` is the last step's alone)."""
        out = self._diverged_since_read.copy()
        self._diverged_since_read[:] = False
        return out

    @property
    def diverged(self) -> np.ndarray:
        """[N] envs that diverged in the last step and were put back to their reset state."""
        return self.arrays.diverged

    @property
    def foot_friction(self) -> np.ndarray:
        """[N] foot friction of the current episode."""
        return self.arrays.foot_friction

    @property
    def height_map(self) -> np.ndarray:
        """[N, L, W] surface height minus root height (m), yaw-aligned (L along heading, W left→right);
        [N, 0, 0] when the height map is off."""
        return self._sensor_view("height_map", 3)

    @property
    def depth(self) -> np.ndarray:
        """[N, H, W] front depth image (m), refreshed at ``DepthConfig.rate_hz``; [N, 0, 0] when off."""
        return self._sensor_view("depth", 3)

    @property
    def ground_z(self) -> np.ndarray:
        """[N] terrain height (m, obstacles excluded) under each root, refreshed every step and reset
        (sensors on or off)."""
        return self.arrays.ground_z

    @property
    def rays(self) -> np.ndarray:
        """[N, R] horizontal ray distances (m), ray 0 straight ahead, counter-clockwise; [N, 0] when off."""
        return self._sensor_view("rays", 2)

    def _sensor_view(self, name: str, ndim: int) -> np.ndarray:
        arr = getattr(self.arrays, name)
        if arr is None:  # sensor off: an empty read-out keeps the [N, …] contract (torch.from_numpy works)
            return np.zeros((self.num_envs,) + (0,) * (ndim - 1), dtype=np.float32)
        return arr

    # --- control ---------------------------------------------------------------------------------------
    def stand_qpos(self, world: World, xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
        """qpos of the robot standing at ``xy`` with heading ``yaw`` on the world's ground."""
        q = np.zeros(self.nq)
        z = float(world.ground_height(np.array(xy[0]), np.array(xy[1])))
        q[self.jmap.root_pos_index] = (xy[0], xy[1], z + self.robot.stand_height + 0.01)
        q[self.jmap.root_quat_index] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        q[self.jmap.qpos] = self._stand
        return q

    def reset(
        self,
        env_ids: np.ndarray | Sequence[int] | None = None,
        qpos: np.ndarray | None = None,
        qvel: np.ndarray | None = None,
        foot_friction: np.ndarray | float | None = None,
    ) -> None:
        """Put ``env_ids`` (default all) into a state and refresh their read-outs and sensors.

        ``qpos``/``qvel`` are ``[len(env_ids), nq/nv]`` (default: standing at the env world's origin, at rest;
        linear velocity in the world frame, angular in the body frame, as MuJoCo's free joint);
        friction defaults to a fresh sample from ``SimConfig.foot_friction_range``. PD targets are
        set to the reset joint angles so the robot holds its pose.
        """
        self._check_open("reset")
        a = self.arrays
        ids = self._env_ids(env_ids)
        if ids.size == 0:
            return
        if qpos is not None:
            qpos = inputs.state_rows(qpos, ids, self.nq, "qpos")
            inputs.check_qpos(qpos, ids, self.jmap)
            a.reset_qpos[ids] = qpos
        else:
            a.reset_qpos[ids] = np.stack([self.stand_qpos(self.env_worlds[int(i)]) for i in ids])
        if qvel is None:
            a.reset_qvel[ids] = 0.0
        else:
            qvel = inputs.state_rows(qvel, ids, self.nv, "qvel")
            a.reset_qvel[ids] = qvel
        if foot_friction is None:
            lo, hi = self.cfg.foot_friction_range
            foot_friction = self.rng.uniform(lo, hi, size=len(ids))
        a.foot_friction[ids] = inputs.foot_friction(foot_friction, ids)
        a.ctrl[ids[:, None], self.ctrl_addr[None, :]] = a.reset_qpos[ids][:, self.jmap.qpos]
        a.reset_mask[:] = False
        a.reset_mask[ids] = True
        a.diverged[ids] = False
        self._pool.call(OP_RESET, self.sensor_cfg is not None)
        a.reset_mask[:] = False
        if qvel is not None:  # speeds beyond the divergence limits: flagged now (and again at each step)
            fast = ids[inputs.too_fast(a.reset_qvel[ids], self.jmap, self.cfg)]
            a.diverged[fast] = True
            self._diverged_since_read[fast] = True

    def step(self, joint_targets: np.ndarray) -> np.ndarray:
        """Advance one policy step (``substeps`` physics steps) with PD targets ``[N, 12]`` (canonical
        order, rad). Returns the ``diverged`` mask (those envs are already back in their reset state)."""
        self._check_open("step")
        a = self.arrays
        targets = np.asarray(joint_targets)
        if targets.shape != (self.num_envs, len(self.ctrl_addr)):
            raise SimInputError(
                f"joint targets must be [num_envs, {len(self.ctrl_addr)}] = {(self.num_envs, len(self.ctrl_addr))}, "
                f"got shape {targets.shape}"
            )
        a.ctrl[:, self.ctrl_addr] = targets  # NaN/Inf entries are flagged as divergences by the step
        sense = self.sensor_cfg is not None
        depth = sense and self.sensor_cfg.depth is not None and self.step_count % self._depth_period == 0
        self.divergence_count += self._pool.call(OP_STEP, sense, depth)
        self._diverged_since_read |= a.diverged
        self.step_count += 1
        return self.diverged

    @property
    def num_processes(self) -> int:
        """Processes stepping envs (this one included)."""
        return self._pool.num_processes

    def set_worlds(
        self,
        env_ids: np.ndarray | Sequence[int],
        worlds: Sequence[World],
        qpos: np.ndarray | None = None,
        foot_friction: np.ndarray | float | None = None,
    ) -> None:
        """Move ``env_ids`` into new worlds (e.g. a freshly sampled scenario per episode) and reset them.

        Each env gets a model compiled from its world (envs given the same World object share one
        compile). ``qpos`` defaults to standing at the world's origin.
        """
        self._check_open("set_worlds")
        ids = self._env_ids(env_ids)
        if len(ids) != len(worlds):
            raise ValueError(f"{len(ids)} env ids but {len(worlds)} worlds")
        for i, w in zip(ids, worlds, strict=True):
            self.env_worlds[int(i)] = w
        moved = dict(zip(ids.tolist(), worlds, strict=True))
        self._local.set_worlds({i: w for i, w in moved.items() if i < self._local.span.stop})
        edges = [self._local.span.stop, *self._pool.worker_stops]  # worker k owns [edges[k], edges[k + 1])
        payloads = [
            {i: w for i, w in moved.items() if lo <= i < hi} for lo, hi in zip(edges[:-1], edges[1:], strict=True)
        ]
        self._pool.call(OP_WORLDS, payloads=payloads)
        if qpos is None:
            qpos = np.stack([self.stand_qpos(w) for w in worlds])
        self.reset(ids, qpos=qpos, foot_friction=foot_friction)

    # --- input checks --------------------------------------------------------------------------------
    def _check_open(self, what: str) -> None:
        if getattr(self, "_closed", False):
            raise RuntimeError(f"BatchedSim.{what}() after close(): the simulator's workers are stopped")

    def _env_ids(self, env_ids: np.ndarray | Sequence[int] | None) -> np.ndarray:
        """``env_ids`` (default all) as checked int64 indices."""
        return np.arange(self.num_envs) if env_ids is None else inputs.env_ids(env_ids, self.num_envs)

    def close(self) -> None:
        """Stop the workers (also called on garbage collection); any later call raises."""
        self._closed = True
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.close()

    def __enter__(self) -> BatchedSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
