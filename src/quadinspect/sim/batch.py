"""N Go2 environments stepped together on all cores.

Each env owns a persistent ``MjData`` and its own ``MjModel`` (its own scenario instance and foot
friction). The envs are split into contiguous shares: this process steps the first, forked worker
processes the others, all reading and writing numpy arrays in anonymous shared memory. A policy
step is one ``mj_step(model, data, nstep=substeps)`` per env — MuJoCo's C loop runs the 500 Hz PD
(position actuators) — followed by the sensors, so sensing runs in parallel too. ``quadinspect
bench sim`` measures this against ``mujoco.rollout`` on the same model in the same run.

A diverging env (NaN/Inf in state or action, one of MuJoCo's instability resets, or velocities
beyond physical limits) is put back to its last reset state and flagged in
:attr:`BatchedSim.diverged`; the caller ends that episode. Divergences are counted, never raised.
"""

from __future__ import annotations

import math
import mmap
import multiprocessing as mp
import os
import signal
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from quadinspect.robots.go2 import PDConfig, go2_robot
from quadinspect.robots.spec import RobotSpec, joint_map
from quadinspect.sim import raycast
from quadinspect.sim.scene import (
    FOOT_SENSOR_DIM,
    PhysicsConfig,
    build_spec,
    foot_geom_ids,
    set_model_foot_friction,
)
from quadinspect.sim.sensors import SensorConfig, SensorSuite, SurfaceRaster, surface_raster
from quadinspect.sim.world import World


@dataclass(kw_only=True)
class SimConfig:
    """Batched simulator settings (paper Sec. III: PD 500 Hz, policy 100 Hz)."""

    num_envs: int = 64
    """Number of environments."""
    substeps: int = 5
    """Physics steps per policy step: 5 × 2 ms = 100 Hz policy."""
    num_workers: int = -1
    """Processes that step envs, this one included: -1 = one per CPU core; 0 or 1 = all in this process."""
    foot_friction_range: tuple[float, float] = (0.4, 1.0)
    """Foot friction sampled per episode, U(lo, hi): 0.4–1.0 primitive, 0.2–0.7 skill, 0.7 site."""
    max_joint_vel: float = 60.0
    """Joint speed (rad/s) beyond which an env counts as diverged (Go2 motors top out near 30)."""
    max_root_vel: float = 20.0
    """Root linear speed (m/s) beyond which an env counts as diverged."""
    seed: int = 0
    """Seed of the friction sampling."""
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    pd: PDConfig = field(default_factory=PDConfig)


def primitive_sim_config(num_envs: int = 64) -> SimConfig:
    """Primitive level (paper Sec. III): foot friction U(0.4, 1.0) per episode, plane ground."""
    return SimConfig(num_envs=num_envs, foot_friction_range=(0.4, 1.0))


def skill_sim_config(num_envs: int = 64) -> SimConfig:
    """Skill level (Sec. III.A): friction sampled from 0.2–0.7 in the modular scenarios."""
    return SimConfig(num_envs=num_envs, foot_friction_range=(0.2, 0.7))


def site_sim_config(num_envs: int = 1) -> SimConfig:
    """Inspection on the highway site (Sec. III.A): friction 0.7."""
    return SimConfig(num_envs=num_envs, foot_friction_range=(0.7, 0.7))


class _Shared:
    """Named numpy views over one anonymous shared mapping (inherited by forked workers)."""

    def __init__(self, layout: dict[str, tuple[tuple[int, ...], type]]):
        sizes = {k: int(np.prod(s)) * np.dtype(t).itemsize for k, (s, t) in layout.items()}
        offsets, total = {}, 0
        for k, n in sizes.items():
            offsets[k] = total
            total += (n + 63) // 64 * 64
        self._buf = mmap.mmap(-1, max(total, 64))
        self.arrays = {k: np.ndarray(s, dtype=t, buffer=self._buf, offset=offsets[k]) for k, (s, t) in layout.items()}


class _EnvGroup:
    """The envs of one worker: models, data, sensors; reads and writes the shared arrays."""

    def __init__(self, sim: BatchedSim, ids: np.ndarray):
        self.ids = ids
        self.span = slice(int(ids[0]), int(ids[-1]) + 1)  # groups are contiguous: slices, not fancy copies
        self.a = sim._shm.arrays
        self.robot, self.physics, self.pd, self.sensor_cfg = sim.robot, sim.cfg.physics, sim.cfg.pd, sim.sensor_cfg
        self.substeps = sim.cfg.substeps
        self.max_joint_vel = sim.cfg.max_joint_vel
        self.max_root_vel = sim.cfg.max_root_vel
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
            self._build_env(k, sim.env_worlds[i], cache)
        self.half_dt = 0.5 * self.models[0].opt.timestep

    def _build_env(self, k: int, world: World, cache: dict) -> None:
        """(Re)build env ``k`` in ``world``: its own model copy, data, sensors and array views."""
        key = id(world)
        if key not in cache:
            spec = build_spec(world, self.robot, foot_friction=1.0, physics=self.physics, foot_sensors=True)
            _apply_pd(spec, self.pd)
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
            a["ctrl"][i],
            d.ctrl,
            (a["qpos"][i], d.qpos),
            (a["qvel"][i], d.qvel),
            (a["foot_sensors"][i], feet),
            (a["actuator_force"][i], d.actuator_force),
        )

    def set_worlds(self, worlds: dict[int, World]) -> None:
        """Move the given envs (global ids) into new worlds; they must be reset afterwards."""
        cache: dict = {}
        for i, world in worlds.items():
            self._build_env(int(i) - self.span.start, world, cache)

    # The per-env loop below runs once per policy step, not per physics substep.
    def reset(self) -> None:
        a = self.a
        for k, i in enumerate(self.ids):
            if not a["reset_mask"][i]:
                continue
            set_model_foot_friction(self.models[k], self.foot_geoms[k], float(a["foot_friction"][i]))
            self._restore(k, a["reset_qpos"][i], a["reset_qvel"][i], a["ctrl"][i])
            self.reset_state[k] = np.concatenate([a["reset_qpos"][i], a["reset_qvel"][i], a["ctrl"][i]])

    def step(self, sense: bool, depth: bool) -> int:
        a = self.a
        span, nstep, half_dt = self.span, self.substeps, self.half_dt
        # A non-finite target would make MuJoCo reset the data behind our back (BADCTRL): catch it first.
        flagged = set(np.flatnonzero(~np.isfinite(a["ctrl"][span]).all(axis=1)).tolist())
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
        # Vectorised sanity check over the whole group, then a Python loop over the bad ones only.
        qpos, qvel = a["qpos"][span], a["qvel"][span]
        bad = ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))
        bad |= np.abs(qvel[:, 6:]).max(axis=1) > self.max_joint_vel
        bad |= np.einsum("ij,ij->i", qvel[:, :3], qvel[:, :3]) > self.max_root_vel**2
        if flagged:
            bad[list(flagged)] = True
        a["diverged"][span] = bad
        nq, nv = self.models[0].nq, self.models[0].nv
        for k in np.flatnonzero(bad):
            st = self.reset_state[k]
            self._restore(k, st[:nq], st[nq : nq + nv], st[nq + nv :])
        if sense:
            self.sense(depth)
        return int(bad.sum())

    def _restore(self, k: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
        """Put env ``k`` into a state from scratch (clean MjData, no warm start) and publish it."""
        m, d = self.models[k], self.datas[k]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)  # also evaluates the foot sensors for this state
        self._read(k)

    def _read(self, k: int) -> None:
        for dst, src in self.rows[k][4:]:
            dst[:] = src

    def sense(self, depth: bool) -> None:
        a = self.a
        for k, i in enumerate(self.ids):
            s = self.sensors[k]
            if s is None:
                continue
            d = self.datas[k]
            pos = d.qpos[0:3]
            a["ground_z"][i] = float(self.worlds[k].ground_height(pos[0], pos[1]))
            q = d.qpos[3:7]
            yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]))
            if s.cfg.height_map is not None:
                s.height_map(pos, yaw, a["height_map"][i])
            if s.cfg.rays is not None:
                s.rays(pos, yaw, a["rays"][i])
            if depth and s.cfg.depth is not None:
                s.depth(pos, d.xmat[1].reshape(3, 3), a["depth"][i])

    def run(self, op: int, sense: bool, depth: bool, payload: object = None) -> int:
        """Execute one command; returns the number of diverged envs (steps) or 0."""
        if op == _OP_WORLDS:
            self.set_worlds(payload)  # type: ignore[arg-type]
            return 0
        if op == _OP_STEP:
            return self.step(sense, depth)
        if op == _OP_RESET:
            self.reset()
            if sense:
                self.sense(True)
        return 0


def _apply_pd(spec: mujoco.MjSpec, pd: PDConfig) -> None:
    """Re-apply PD gains (the robot spec builds with defaults; the sim config may override them)."""
    for act in spec.actuators:
        lim = abs(act.forcerange[1])
        act.set_to_position(kp=pd.kp, kv=pd.kd)
        act.forcelimited = True
        act.forcerange = (-lim, lim)


_OP_STEP, _OP_RESET, _OP_CLOSE, _OP_WORLDS = 1, 2, 3, 4


def _worker_main(sim: BatchedSim, ids: np.ndarray, w: int, conn, cmd_r: int, done_w: int) -> None:
    """Worker process: build its envs, then serve commands until told to close (or the parent dies).

    Commands travel through shared memory (``sync[w, 0]`` is bumped, ``cmd`` holds op and flags) with
    one byte on a pipe to wake the worker; completion is ``sync[w, 1]`` catching up, which the parent
    polls: waking a blocked process cost ~0.9 ms per step on this kind of VM, polling costs nothing,
    and the worker's own wake-up hides behind the parent's share of the envs.
    """
    os.environ["OMP_NUM_THREADS"] = "1"
    # Ctrl-C reaches the whole process group and `kill`/`pkill` may hit workers too: the parent decides
    # when to stop (a training run stops at its next checkpoint) and a worker ends when its pipe closes.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    a = sim._shm.arrays
    sync, cmd, result = a["sync"], a["cmd"], a["result"]
    try:
        group = _EnvGroup(sim, ids)
    except Exception as e:  # report construction errors to the parent instead of hanging it
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send("ready")
    seen = 0
    while True:
        if not os.read(cmd_r, 1):
            return  # parent closed the pipe: it is gone
        seen = int(sync[w, 0])
        op, sense, depth = (int(x) for x in cmd)
        try:
            payload = conn.recv() if op == _OP_WORLDS else None
            result[w] = group.run(op, bool(sense), bool(depth), payload)
        except Exception as e:
            conn.send(("error", f"{type(e).__name__}: {e}"))
            result[w] = -1
        sync[w, 1] = seen
        os.write(done_w, b"x")
        if op == _OP_CLOSE:
            return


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
        self.cfg = cfg = cfg or SimConfig()
        self.robot = robot or go2_robot()
        n = cfg.num_envs
        if n < 1:
            raise ValueError(f"num_envs must be >= 1, got {n}")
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
        layout: dict[str, tuple[tuple[int, ...], type]] = {
            "ctrl": ((n, probe.nu), np.float64),
            "qpos": ((n, self.nq), np.float64),
            "qvel": ((n, self.nv), np.float64),
            "foot_sensors": ((n, FOOT_SENSOR_DIM), np.float64),
            "actuator_force": ((n, probe.nu), np.float64),
            "diverged": ((n,), np.bool_),
            "reset_mask": ((n,), np.bool_),
            "reset_qpos": ((n, self.nq), np.float64),
            "reset_qvel": ((n, self.nv), np.float64),
            "foot_friction": ((n,), np.float64),
            "sync": ((max(1, os.cpu_count() or 1, cfg.num_workers), 2), np.int64),
            "cmd": ((3,), np.int64),
            "result": ((max(1, os.cpu_count() or 1, cfg.num_workers),), np.int64),
        }
        sc = self.sensor_cfg
        if sc is not None:
            if sc.height_map is not None:
                layout["height_map"] = ((n, *sc.height_map.shape), np.float32)
            if sc.depth is not None:
                layout["depth"] = ((n, sc.depth.height, sc.depth.width), np.float32)
                period = 1.0 / (cfg.physics.timestep * cfg.substeps) / sc.depth.rate_hz
                if abs(period - round(period)) > 1e-6 or round(period) < 1:
                    raise ValueError(f"depth rate {sc.depth.rate_hz} Hz must divide the policy rate")
                self._depth_period = int(round(period))
            if sc.rays is not None:
                layout["rays"] = ((n, sc.rays.num_rays), np.float32)
            layout["ground_z"] = ((n,), np.float64)
        self._shm = _Shared(layout)
        a = self._shm.arrays
        self._foot_pos = a["foot_sensors"][:, 5:].reshape(n, 4, 3)
        self._diverged_since_read = np.zeros(n, dtype=bool)
        self.ctrl_addr = self.jmap.actuator
        self.divergence_count = 0
        self.step_count = 0
        self._stand = np.asarray(self.robot.stand_pose)
        for i in range(n):  # default state before the first reset: standing at the world origin
            a["reset_qpos"][i] = self.stand_qpos(self.env_worlds[i])
        a["ctrl"][:, self.ctrl_addr] = self._stand
        workers = cfg.num_workers if cfg.num_workers >= 0 else (os.cpu_count() or 1)
        groups = np.array_split(np.arange(n), max(1, min(workers, n)))
        self._conns: list = []
        self._procs: list = []
        self._pipes: list[tuple[int, int]] = []  # per worker: (write end of its command pipe, read end of done)
        self._local = _EnvGroup(self, groups[0])  # this process steps the first share itself
        self._worker_stops = [int(g[-1]) + 1 for g in groups[1:]]
        ctx = mp.get_context("fork")
        for w, ids in enumerate(groups[1:]):
            parent, child = ctx.Pipe()
            cmd_r, cmd_w = os.pipe()
            done_r, done_w = os.pipe()
            p = ctx.Process(target=_worker_main, args=(self, ids, w, child, cmd_r, done_w), daemon=True)
            p.start()
            os.close(cmd_r)
            os.close(done_w)
            self._conns.append(parent)
            self._procs.append(p)
            self._pipes.append((cmd_w, done_r))
        for c in self._conns:
            msg = c.recv()
            if msg != "ready":
                self.close()
                raise RuntimeError(f"simulation worker failed to start: {msg[1]}")

    # --- views -----------------------------------------------------------------------------------------
    @property
    def num_envs(self) -> int:
        return self.cfg.num_envs

    @property
    def qpos(self) -> np.ndarray:
        """[N, nq] generalized positions (root pos, root quat wxyz, joints in model order)."""
        return self._shm.arrays["qpos"]

    @property
    def qvel(self) -> np.ndarray:
        """[N, nv] generalized velocities (root linear world frame, root angular body frame, joints)."""
        return self._shm.arrays["qvel"]

    @property
    def root_pos(self) -> np.ndarray:
        """[N, 3] root position, world frame (m)."""
        return self.qpos[:, 0:3]

    @property
    def root_quat(self) -> np.ndarray:
        """[N, 4] root orientation, wxyz."""
        return self.qpos[:, 3:7]

    @property
    def root_lin_vel(self) -> np.ndarray:
        """[N, 3] root linear velocity, world frame (m/s)."""
        return self.qvel[:, 0:3]

    @property
    def root_ang_vel(self) -> np.ndarray:
        """[N, 3] root angular velocity, body frame (rad/s)."""
        return self.qvel[:, 3:6]

    @property
    def joint_pos(self) -> np.ndarray:
        """[N, 12] joint angles in canonical order (rad). Go2's model order is canonical: a view."""
        return self.qpos[:, self.jmap.qpos] if not _contiguous(self.jmap.qpos, 7) else self.qpos[:, 7:19]

    @property
    def joint_vel(self) -> np.ndarray:
        """[N, 12] joint velocities in canonical order (rad/s)."""
        return self.qvel[:, self.jmap.qvel] if not _contiguous(self.jmap.qvel, 6) else self.qvel[:, 6:18]

    @property
    def foot_pos(self) -> np.ndarray:
        """[N, 4, 3] foot positions (FL, FR, RL, RR), world frame (m), one physics step (2 ms) old."""
        return self._foot_pos

    @property
    def foot_contact(self) -> np.ndarray:
        """[N, 4] whether each foot touches anything (1.0/0.0), one physics step (2 ms) old."""
        # MuJoCo's 'found' counts the contacts (a foot on two geoms reports 2): flags are min(count, 1)
        return np.minimum(self._shm.arrays["foot_sensors"][:, 1:5], 1.0)

    @property
    def trunk_contact(self) -> np.ndarray:
        """[N] whether the trunk touches anything (1.0/0.0), one physics step (2 ms) old: a fall, or a
        bar crept under too high."""
        return np.minimum(self._shm.arrays["foot_sensors"][:, 0], 1.0)

    @property
    def joint_torque(self) -> np.ndarray:
        """[N, 12] torque each actuator applied in the last physics step (N m), canonical joint order."""
        return self._shm.arrays["actuator_force"][:, self.ctrl_addr]

    def take_diverged(self) -> np.ndarray:
        """[N] envs that diverged in any step since the last call (the flag survives until read here;
        :attr:`diverged` is the last step's alone)."""
        out = self._diverged_since_read.copy()
        self._diverged_since_read[:] = False
        return out

    @property
    def diverged(self) -> np.ndarray:
        """[N] envs that diverged in the last step and were put back to their reset state."""
        return self._shm.arrays["diverged"]

    @property
    def foot_friction(self) -> np.ndarray:
        """[N] foot friction of the current episode."""
        return self._shm.arrays["foot_friction"]

    @property
    def height_map(self) -> np.ndarray:
        """[N, L, W] surface height minus root height (m), yaw-aligned (L along heading, W left→right)."""
        return self._shm.arrays["height_map"]

    @property
    def depth(self) -> np.ndarray:
        """[N, H, W] front depth image (m), refreshed at ``DepthConfig.rate_hz``."""
        return self._shm.arrays["depth"]

    @property
    def ground_z(self) -> np.ndarray:
        """[N] terrain height (m, obstacles excluded) under each root, refreshed with the sensors."""
        return self._shm.arrays["ground_z"]

    @property
    def rays(self) -> np.ndarray:
        """[N, R] horizontal ray distances (m), ray 0 straight ahead, counter-clockwise."""
        return self._shm.arrays["rays"]

    # --- control ---------------------------------------------------------------------------------------
    def stand_qpos(self, world: World, xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
        """qpos of the robot standing at ``xy`` with heading ``yaw`` on the world's ground."""
        q = np.zeros(self.nq)
        z = float(world.ground_height(np.array(xy[0]), np.array(xy[1])))
        q[0:3] = (xy[0], xy[1], z + self.robot.stand_height + 0.01)
        q[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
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
        a = self._shm.arrays
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        if ids.size == 0:
            return
        if qpos is not None:
            qpos = np.asarray(qpos, dtype=np.float64).reshape(len(ids), self.nq)
            if not np.isfinite(qpos).all():
                raise ValueError("reset qpos contains NaN or Inf")
            a["reset_qpos"][ids] = qpos
        else:
            a["reset_qpos"][ids] = np.stack([self.stand_qpos(self.env_worlds[int(i)]) for i in ids])
        a["reset_qvel"][ids] = 0.0 if qvel is None else np.asarray(qvel).reshape(len(ids), self.nv)
        if foot_friction is None:
            lo, hi = self.cfg.foot_friction_range
            foot_friction = self.rng.uniform(lo, hi, size=len(ids))
        a["foot_friction"][ids] = foot_friction
        a["ctrl"][ids[:, None], self.ctrl_addr[None, :]] = a["reset_qpos"][ids][:, self.jmap.qpos]
        a["reset_mask"][:] = False
        a["reset_mask"][ids] = True
        a["diverged"][ids] = False
        self._call(_OP_RESET, self.sensor_cfg is not None)
        a["reset_mask"][:] = False

    def step(self, joint_targets: np.ndarray) -> np.ndarray:
        """Advance one policy step (``substeps`` physics steps) with PD targets ``[N, 12]`` (canonical
        order, rad). Returns the ``diverged`` mask (those envs are already back in their reset state)."""
        a = self._shm.arrays
        a["ctrl"][:, self.ctrl_addr] = joint_targets
        sense = self.sensor_cfg is not None
        depth = sense and self.sensor_cfg.depth is not None and self.step_count % self._depth_period == 0
        self.divergence_count += self._call(_OP_STEP, sense, depth)
        self._diverged_since_read |= a["diverged"]
        self.step_count += 1
        return self.diverged

    @property
    def num_processes(self) -> int:
        """Processes stepping envs (this one included)."""
        return 1 + len(self._procs)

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
        ids = np.asarray(env_ids, dtype=np.int64)
        if len(ids) != len(worlds):
            raise ValueError(f"{len(ids)} env ids but {len(worlds)} worlds")
        for i, w in zip(ids, worlds, strict=True):
            self.env_worlds[int(i)] = w
        moved = dict(zip(ids.tolist(), worlds, strict=True))
        self._local.set_worlds({i: w for i, w in moved.items() if i < self._local.span.stop})
        edges = [self._local.span.stop, *self._worker_stops]  # worker k owns [edges[k], edges[k + 1])
        payloads = [
            {i: w for i, w in moved.items() if lo <= i < hi} for lo, hi in zip(edges[:-1], edges[1:], strict=True)
        ]
        self._call(_OP_WORLDS, payloads=payloads)
        if qpos is None:
            qpos = np.stack([self.stand_qpos(w) for w in worlds])
        self.reset(ids, qpos=qpos, foot_friction=foot_friction)

    def _call(self, op: int, sense: bool = False, depth: bool = False, payloads: list | None = None) -> int:
        a = self._shm.arrays
        sync = a["sync"]
        if self._procs:
            a["cmd"][:] = (op, sense, depth)
            for w, (cmd_w, _) in enumerate(self._pipes):
                if payloads is not None:
                    self._conns[w].send(payloads[w])
                sync[w, 0] += 1
                try:
                    os.write(cmd_w, b"x")
                except BrokenPipeError as e:
                    code = self._procs[w].exitcode
                    raise RuntimeError(f"simulation worker {w} died (exit code {code})") from e
        total = 0 if op == _OP_WORLDS else self._local.run(op, sense, depth)
        for w, (_, done_r) in enumerate(self._pipes):
            polls = 0
            while sync[w, 1] != sync[w, 0]:  # poll; yielding keeps an oversubscribed machine fair
                os.sched_yield()
                polls += 1
                if polls % 4096 == 0 and not self._procs[w].is_alive():
                    raise RuntimeError(f"simulation worker {w} died (exit code {self._procs[w].exitcode})")
            os.read(done_r, 1)
            r = int(a["result"][w])
            if r < 0:
                raise RuntimeError(f"simulation worker failed: {self._conns[w].recv()[1]}")
            total += r
        return total

    def close(self) -> None:
        """Stop the workers (also called on garbage collection)."""
        if self._procs:
            try:
                self._call(_OP_CLOSE)
            except (RuntimeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=2)
            if p.is_alive():
                p.kill()
        for fds in self._pipes:
            for fd in fds:
                os.close(fd)
        self._conns, self._procs, self._pipes = [], [], []

    def __enter__(self) -> BatchedSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _contiguous(idx: np.ndarray, start: int) -> bool:
    return bool(np.array_equal(idx, np.arange(start, start + len(idx))))
