"""The envs one process steps: their models, data and sensors, reading and writing the shared arrays."""

from __future__ import annotations

import mujoco
import numpy as np

from quadinspect.robots.go2 import PDConfig
from quadinspect.robots.spec import JointMap, RobotSpec
from quadinspect.rotations import yaw_of_quat
from quadinspect.sim.config import SimConfig
from quadinspect.sim.scene import FOOT_SENSOR_DIM, build_spec, foot_geom_ids, set_model_foot_friction
from quadinspect.sim.sensors import SensorConfig, SensorSuite, SurfaceRaster, surface_raster
from quadinspect.sim.shared import SimArrays
from quadinspect.sim.world import World

OP_STEP, OP_RESET, OP_CLOSE, OP_WORLDS = 1, 2, 3, 4
"""Commands a group runs (:meth:`EnvGroup.run`); the worker transport carries them across processes."""


def apply_pd(spec: mujoco.MjSpec, pd: PDConfig) -> None:
    """Re-apply PD gains (the robot spec builds with defaults; the sim config may override them)."""
    for act in spec.actuators:
        lim = abs(act.forcerange[1])
        act.set_to_position(kp=pd.kp_nm_per_rad, kv=pd.kd_nm_s_per_rad)
        act.forcelimited = True
        act.forcerange = (-lim, lim)


class EnvGroup:
    """A contiguous share of the envs (global ids ``ids``), stepped by one process."""

    def __init__(
        self,
        arrays: SimArrays,
        ids: np.ndarray,
        worlds: list[World],
        robot: RobotSpec,
        jmap: JointMap,
        cfg: SimConfig,
        sensor_cfg: SensorConfig | None,
    ):
        self.ids = ids
        self.span = slice(int(ids[0]), int(ids[-1]) + 1)  # groups are contiguous: slices, not fancy copies
        self.a = arrays
        self.robot, self.jm, self.physics, self.pd, self.sensor_cfg = robot, jmap, cfg.physics, cfg.pd, sensor_cfg
        self.substeps = cfg.substeps
        self.max_joint_vel_radps = cfg.max_joint_vel_radps
        self.max_root_vel_mps = cfg.max_root_vel_mps
        self._root_pos, self._root_quat = jmap.root_pos_index, jmap.root_quat_index
        self._root_lin_vel, self._joint_vel = jmap.root_lin_vel_index, jmap.joint_qvel_index
        n = len(ids)
        self.models: list[mujoco.MjModel] = [None] * n  # type: ignore[list-item]
        self.datas: list[mujoco.MjData] = [None] * n  # type: ignore[list-item]
        self.sensors: list[SensorSuite | None] = [None] * n
        self.worlds: list[World] = [None] * n  # type: ignore[list-item]
        self.foot_geoms: list[np.ndarray] = [np.zeros(0, np.int64)] * n
        self.rows: list[tuple] = [()] * n
        self.reset_state = [np.zeros(0)] * n
        cache: dict[int, tuple[mujoco.MjModel, SurfaceRaster | None]] = {}
        for k, i in enumerate(ids):
            self._build_env(k, worlds[i], cache)
        self._group_terrain()
        self.half_dt = 0.5 * self.models[0].opt.timestep

    def _group_terrain(self) -> None:
        """Envs by the heightfield world they stand in (one vectorised ground look-up each); the rest on planes."""
        groups: dict[int, tuple[World, list[int]]] = {}
        for k, w in enumerate(self.worlds):
            if w.heightfield is not None:
                groups.setdefault(id(w), (w, []))[1].append(k)
        self._terrain = [(w, np.array(ks)) for w, ks in groups.values()]
        self._plane_rows = self.span.start + np.array(
            [k for k, w in enumerate(self.worlds) if w.heightfield is None], dtype=np.int64
        )

    def update_ground(self) -> None:
        """Terrain height (obstacles excluded) under each root into ``ground_z``: 0 m on a plane."""
        a, span = self.a, self.span
        a.ground_z[self._plane_rows] = 0.0
        if self._terrain:
            pos = a.qpos[span][:, self._root_pos]
            for world, ks in self._terrain:
                a.ground_z[span.start + ks] = world.ground_height(pos[ks, 0], pos[ks, 1])

    def _build_env(self, k: int, world: World, cache: dict) -> None:
        """(Re)build env ``k`` in ``world``: its own model copy, data, sensors and array views."""
        key = id(world)
        if key not in cache:
            spec = build_spec(world, self.robot, foot_friction=1.0, physics=self.physics, foot_sensors=True)
            apply_pd(spec, self.pd)
            base = spec.compile()
            cache[key] = (base, surface_raster(world) if self.sensor_cfg is not None else None)
        base, raster = cache[key]
        m = base.__copy__()  # own copy: per-env friction without touching the others
        d = mujoco.MjData(m)
        i = int(self.ids[k])
        a = self.a
        self.models[k], self.datas[k] = m, d
        self.worlds[k] = world
        self.foot_geoms[k] = foot_geom_ids(m, self.robot)
        self.sensors[k] = SensorSuite(self.sensor_cfg, world, raster) if self.sensor_cfg is not None else None
        feet = d.sensordata[m.nsensordata - FOOT_SENSOR_DIM :]
        # Views made once: per-env rows of the shared arrays and of the MjData, so the hot loop does
        # only copies (each MjData attribute access would otherwise build a new numpy wrapper).
        self.rows[k] = (
            m,
            d,
            a.ctrl[i],
            d.ctrl,
            (a.qpos[i], d.qpos),
            (a.qvel[i], d.qvel),
            (a.foot_sensors[i], feet),
            (a.actuator_force[i], d.actuator_force),
        )

    def set_worlds(self, worlds: dict[int, World]) -> None:
        """Move the given envs (global ids) into new worlds; they must be reset afterwards."""
        cache: dict = {}
        for i, world in worlds.items():
            self._build_env(int(i) - self.span.start, world, cache)
        self._group_terrain()

    # The per-env loops below run once per policy step, not per physics substep.
    def reset(self) -> None:
        """Put the envs flagged in ``reset_mask`` into their ``reset_*`` state with their episode friction."""
        a = self.a
        for k, i in enumerate(self.ids):
            if not a.reset_mask[i]:
                continue
            set_model_foot_friction(self.models[k], self.foot_geoms[k], float(a.foot_friction[i]))
            self._restore(k, a.reset_qpos[i], a.reset_qvel[i], a.ctrl[i])
            self.reset_state[k] = np.concatenate([a.reset_qpos[i], a.reset_qvel[i], a.ctrl[i]])

    def step(self, sense: bool, depth: bool) -> int:
        """One policy step of every env; diverged envs go back to their reset state. Returns their count."""
        a = self.a
        span, nstep, half_dt = self.span, self.substeps, self.half_dt
        # A non-finite target would make MuJoCo reset the data behind our back (BADCTRL): catch it first.
        flagged = set(np.flatnonzero(~np.isfinite(a.ctrl[span]).all(axis=1)).tolist())
        for k, (m, d, ctrl_row, d_ctrl, *outputs) in enumerate(self.rows):
            if k in flagged:
                continue
            d_ctrl[:] = ctrl_row
            t_before = d.time
            mujoco.mj_step(m, d, nstep=nstep)
            # MuJoCo answers its instability warnings (BADQACC, BADQPOS, BADQVEL) with mj_resetData,
            # which zeroes the clock: a clock that went back is a divergence.
            if d.time < t_before + half_dt:
                flagged.add(k)
            for shared, own in outputs:  # qpos, qvel, foot sensors
                shared[:] = own
        bad = self._diverged(a.qpos[span], a.qvel[span])
        if flagged:
            bad[list(flagged)] = True
        a.diverged[span] = bad
        nq, nv = self.models[0].nq, self.models[0].nv
        for k in np.flatnonzero(bad):
            st = self.reset_state[k]
            self._restore(k, st[:nq], st[nq : nq + nv], st[nq + nv :])
        self.update_ground()
        if sense:
            self.sense(depth)
        return int(bad.sum())

    def _diverged(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Vectorised sanity check over the whole group: non-finite state or speeds beyond physical."""
        bad = ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))
        bad |= np.abs(qvel[:, self._joint_vel]).max(axis=1) > self.max_joint_vel_radps
        v = qvel[:, self._root_lin_vel]
        bad |= np.einsum("ij,ij->i", v, v) > self.max_root_vel_mps**2
        return bad

    def _restore(self, k: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
        """Put env ``k`` into a state from scratch (clean MjData, no warm start) and publish it."""
        m, d = self.models[k], self.datas[k]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)  # also evaluates the foot sensors for this state
        for dst, src in self.rows[k][4:]:
            dst[:] = src

    def sense(self, depth: bool) -> None:
        """Refresh the sensor read-outs (height map, rays, depth when ``depth``)."""
        a = self.a
        for k, i in enumerate(self.ids):
            s = self.sensors[k]
            if s is None:
                continue
            d = self.datas[k]
            pos = d.qpos[self._root_pos]
            yaw = yaw_of_quat(d.qpos[self._root_quat])
            if s.cfg.height_map is not None:
                s.height_map(pos, yaw, a.height_map[i])  # type: ignore[index]
            if s.cfg.rays is not None:
                s.rays(pos, yaw, a.rays[i])  # type: ignore[index]
            if depth and s.cfg.depth is not None:
                s.depth(pos, d.xmat[self.jm.root_body].reshape(3, 3), a.depth[i])  # type: ignore[index]

    def run(self, op: int, sense: bool, depth: bool, payload: object = None) -> int:
        """Execute one command; returns the number of diverged envs (steps) or 0."""
        if op == OP_WORLDS:
            self.set_worlds(payload)  # type: ignore[arg-type]
            return 0
        if op == OP_STEP:
            return self.step(sense, depth)
        if op == OP_RESET:
            self.reset()
            self.update_ground()
            if sense:
                self.sense(True)
        return 0
