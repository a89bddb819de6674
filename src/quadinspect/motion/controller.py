"""A model-based locomotion controller that works for every expert robot (and Go2).

It is what makes the expert robots walk for the capture (paper Fig. 3) and what the mission
baselines of Table IV (rows A1, Laikago, MAX) drive toward waypoints. Nothing in it is tuned per
robot: every gain and timing is a formula of the robot's mass, inertia and stand height
(:func:`controller_config`).

Per control step (every ``decimation`` physics steps: 250 Hz by default; the PD runs at 500 Hz):

1. **Gait schedule.** Each leg has a phase ``(t / period + offset) mod 1``; stance while the phase is
   below ``duty``. Trot offsets (FL, FR, RL, RR) = (0, ½, ½, 0); period = 0.30 s · √(h0 / 0.3) so
   taller robots step proportionally slower (same Froude number).
2. **Reference.** A horizontal reference pose integrates the command (vx, vy, wz) in the yaw frame.
   Its lead over the measured pose is the integral of the velocity error (clamped), which removes
   the 15–45 % speed shortfall a pure velocity feed-forward leaves (facts.md). The trot's stance
   joint targets take only its fore-aft part: a diagonal pair is a line support, and shifting the
   feet sideways under it rolls the trunk instead of moving it (Laikago's run wound the lateral lead
   up and drifted 0.1 m/s sideways, at 0.94 of the speed); laterally the lead acts through the
   stance wrench and the landing points.
3. **Stance legs** hold their world foothold: their targets are the footholds seen from the
   *desired* base pose (reference xy and yaw, stand height above the local ground, level), so the
   joint PD pushes the body toward it, with desired joint velocities consistent with the commanded
   body motion. Feed-forward stance forces ``τ = −Jᵀ F``: F solves the body's desired wrench
   (gravity + height PD + velocity and attitude feedback) over the stance feet in least squares.
4. **Swing legs** follow a bell-shaped path from lift-off to a Raibert landing point: the hip's
   predicted position at mid-stance plus ``k (v − v_ref')``, with the footprint centred under the COM
   (without it MAX and Laikago pitch over). Both the prediction and the Raibert term use
   ``v_ref' = v_ref + (position_gain / velocity_gain) · lead``, the velocity the stance wrench
   steers to, so the integral term reaches the footholds too.
5. **Leg IK** by damped Newton steps on ``mj_jac`` of the foot in a scratch MjData whose base sits at
   the origin: no per-robot joint conventions anywhere (folded Spirit40 knees, MAX's −y axes).
6. **Output.** MuJoCo position actuators are the joint PD (kp, kd of the robot spec, run every
   physics step in C); feed-forward torque and desired velocity ride on the setpoint:
   ``ctrl = q_des + (τ_ff + kd · q̇_des) / kp``.

Jumping is event-driven (a phase-timed pronk fell on every robot): LAND (crouch to 0.88 h0, at
least 0.25 s, until all feet are down and the trunk is level) → PUSH (feed-forward thrust
``m (g + a)`` with ``a`` sized for a take-off speed √(2 g · 0.12 h0) over the crouch stroke, joint
targets following the body, total angular momentum damped) until the base is back at h0 or the feet
leave → FLIGHT (legs held, eased back to the nominal footprint plus a Raibert term) until two feet
touch → LAND. What made Laikago fall in the first sketch was not the push size alone: pushing to
full leg extension spun its knees up, and that leg angular momentum pitched the trunk at lift-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import GAITS
from quadinspect.robots.spec import JointMap, RobotSpec, joint_map

G = 9.81
TROT_OFFSETS: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)
"""Phase offsets of FL, FR, RL, RR in a trot (diagonal pairs together)."""
FAST_RUN_PERIOD = 0.8
"""Fast run: gait cycle as a fraction of the trot period (-)."""


@dataclass(kw_only=True)
class GaitCommand:
    """What the robot is asked to do."""

    gait: str = "walk"
    """One of :data:`GAITS`; selects the schedule (trot or hop) and its timing."""
    vx: float = 0.5
    """Forward velocity in the yaw frame (m/s)."""
    vy: float = 0.0
    """Lateral velocity, left positive (m/s)."""
    wz: float = 0.0
    """Yaw rate, counter-clockwise positive (rad/s)."""
    height: float = 1.0
    """Base height above the ground as a fraction of the stand height h0 (-); trot gaits only."""


def default_command(gait: str) -> GaitCommand:
    """The command each gait is captured with (issues 3 and 10): walk 0.5 m/s, run 1.5 m/s, backward
    −0.5 m/s, spin 1 rad/s in place, jump = repeated hops in place; crawl 0.4 m/s at 0.55 h0,
    fast run 2.5 m/s, turns 0.5 m/s at ±0.5 rad/s, side steps ±0.3 m/s."""
    table = {
        "walk": GaitCommand(gait="walk", vx=0.5),
        "run": GaitCommand(gait="run", vx=1.5),
        "backward": GaitCommand(gait="backward", vx=-0.5),
        "spin": GaitCommand(gait="spin", vx=0.0, wz=1.0),
        "jump": GaitCommand(gait="jump", vx=0.0),
        "crawl": GaitCommand(gait="crawl", vx=0.4, height=0.55),
        "fast_run": GaitCommand(gait="fast_run", vx=2.5),
        "turn_left": GaitCommand(gait="turn_left", vx=0.5, wz=0.5),
        "turn_right": GaitCommand(gait="turn_right", vx=0.5, wz=-0.5),
        "side_left": GaitCommand(gait="side_left", vx=0.0, vy=0.3),
        "side_right": GaitCommand(gait="side_right", vx=0.0, vy=-0.3),
    }
    if gait not in table:
        raise QuadinspectError(f"unknown gait {gait!r}; choose one of {', '.join(GAITS)}")
    return table[gait]


@dataclass(kw_only=True)
class GaitTiming:
    """Step timing of one gait."""

    period: float
    """Gait cycle (s)."""
    duty: float
    """Fraction of the cycle each foot is on the ground."""
    swing_height: float
    """Apex of the swing foot above the ground (m)."""


@dataclass(kw_only=True)
class ControllerConfig:
    """Gains and timing of :class:`LocomotionController`; :func:`controller_config` derives every
    field from the robot (mass m, rotational inertia, stand height h0)."""

    mass: float
    """Robot mass (kg)."""
    inertia: tuple[float, float, float]
    """Body-frame principal rotational inertia at the stand pose (kg m²)."""
    stand_height: float
    """Nominal base height above the ground (m), h0."""
    foot_radius: float
    """Foot sphere radius (m): the foot centre is this high when touching."""
    timings: dict[str, GaitTiming]
    """Per gait: period (s), duty, swing height (m)."""
    decimation: int = 2
    """Physics steps per control update: 2 = 250 Hz (the PD itself runs at 500 Hz inside MuJoCo).
    Measured on A1 walk, 8 s: decimation 1/2/4 took 4.7/2.6/1.8 s wall with identical speed
    tracking (0.502 m/s); 4 (125 Hz) also ran run, spin and jump on A1 and Laikago."""
    raibert_gain: float = 0.0
    """Landing-point correction per unit velocity error (s): √(h0 / g), the capture-point time."""
    height_freq: float = 8.0
    """Natural frequency of the base-height feedback (rad/s), damping ratio 1."""
    attitude_freq: float = 10.0
    """Natural frequency of the roll/pitch/yaw feedback (rad/s), damping ratio 1."""
    velocity_gain: float = 3.0
    """Horizontal acceleration per unit velocity error (1/s) in the stance force."""
    position_gain: float = 10.0
    """Horizontal acceleration per metre of reference lead (1/s²) in the stance force."""
    max_lead: float = 0.08
    """Clamp of the reference's horizontal lead over the body (m): the integral term's windup limit."""
    max_yaw_lead: float = 0.25
    """Clamp of the reference's yaw lead (rad)."""
    friction: float = 0.6
    """Friction coefficient assumed when limiting stance forces (-)."""
    ik_iterations: int = 2
    """Newton steps of the leg IK per control update (warm-started from the last solution)."""
    ik_damping: float = 1e-4
    """Levenberg damping of the IK normal equations (m²)."""
    hop_crouch: float = 0.88
    """Jump: base height while landing, as a fraction of h0."""
    hop_land_time: float = 0.25
    """Jump: least time crouched after touchdown before the next push (s)."""
    hop_max_tilt: float = 0.08
    """Jump: the next push waits until the trunk tilt (sine of roll/pitch) is below this (-)."""
    hop_push_time: float = 0.2
    """Jump: longest push (s); the push normally ends when the base reaches ``hop_takeoff``."""
    hop_takeoff: float = 1.0
    """Jump: base height (fraction of h0) at which the push stops and the legs are held: pushing to
    full extension spins the knees up (13 rad/s on Laikago) and their angular momentum, handed to
    the body at lift-off, pitched it over."""
    hop_takeoff_speed: float = 0.0
    """Jump: vertical take-off speed the push is sized for (m/s): √(2 g · 0.12 h0), an apex 12 % of
    the stand height above take-off; the thrust reaches it over the crouch-to-take-off stroke."""
    hop_retract: float = 0.95
    """Jump: foot depth below the base in flight as a fraction of its depth at take-off (tucked)."""


def _inertia_and_feet(model: mujoco.MjModel, robot: RobotSpec, jm: JointMap) -> tuple[np.ndarray, np.ndarray]:
    """Rotational composite inertia about the base (diag, kg m²) and stand-pose feet in the base frame."""
    d = mujoco.MjData(model)
    d.qpos[jm.root_qpos : jm.root_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[jm.qpos] = robot.stand_pose
    mujoco.mj_forward(model, d)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, full)
    r = jm.root_qvel + 3
    inertia = np.diag(full[r : r + 3, r : r + 3]).copy()
    feet = d.xpos[jm.foot_body] + d.xmat[jm.foot_body].reshape(4, 3, 3) @ np.asarray(robot.foot_offset)
    return inertia, feet


def controller_config(robot: RobotSpec, model: mujoco.MjModel | None = None, prefix: str = "") -> ControllerConfig:
    """Default configuration for ``robot``: every field a formula of its mass, inertia and h0
    (``prefix``: name prefix of the robot inside a larger ``model``)."""
    model = model if model is not None else robot.compile()
    jm = joint_map(model, robot, prefix)
    inertia, _ = _inertia_and_feet(model, robot, jm)
    h0 = robot.stand_height
    scale = math.sqrt(h0 / 0.3)  # equal Froude number: period ∝ √(leg length)
    trot = 0.30 * scale
    return ControllerConfig(
        mass=float(model.body_subtreemass[jm.root_body]),
        inertia=(float(inertia[0]), float(inertia[1]), float(inertia[2])),
        stand_height=h0,
        foot_radius=robot.foot_radius,
        timings={
            "walk": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "run": GaitTiming(period=trot, duty=0.5, swing_height=0.25 * h0),
            "backward": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "spin": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "jump": GaitTiming(period=0.0, duty=1.0, swing_height=0.0),  # event-driven, see hop_*
            "crawl": GaitTiming(period=trot, duty=0.6, swing_height=0.15 * h0),
            "fast_run": GaitTiming(period=FAST_RUN_PERIOD * trot, duty=0.45, swing_height=0.25 * h0),
            "turn_left": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "turn_right": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "side_left": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
            "side_right": GaitTiming(period=trot, duty=0.6, swing_height=0.2 * h0),
        },
        raibert_gain=math.sqrt(h0 / G),
        hop_takeoff_speed=math.sqrt(2.0 * G * 0.12 * h0),
    )


@dataclass
class _HopState:
    mode: str = "land"
    """'land', 'push' or 'flight'."""
    since: float = 0.0
    """Time the mode was entered (s)."""
    hops: int = 0
    """Completed take-offs."""


@dataclass
class ControllerState:
    """What the controller remembers between updates (exposed for logging and tests)."""

    t: float = 0.0
    """Controller time since reset (s)."""
    stance: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    """[4] scheduled stance flags, canonical leg order."""
    contact: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    """[4] measured foot contacts."""
    hop: _HopState = field(default_factory=_HopState)


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _smooth(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smoothstep 3s² − 2s³ and its derivative."""
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class LocomotionController:
    """Drives one robot in one MjData. Call :meth:`update` before every ``mj_step`` (it recomputes the
    control every ``decimation`` calls and only copies otherwise)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        robot: RobotSpec,
        config: ControllerConfig | None = None,
        *,
        jmap: JointMap | None = None,
        prefix: str = "",
    ) -> None:
        self.model, self.data, self.robot = model, data, robot
        self.jm = jmap or joint_map(model, robot, prefix)
        self.cfg = config or controller_config(robot, model, prefix)
        jm = self.jm
        self._vadr = jm.qvel.reshape(4, 3)
        if (jm.actuator < 0).any():
            raise QuadinspectError(f"robot {robot.name}: every joint needs an actuator")
        self._kp = model.actuator_gainprm[jm.actuator, 0].reshape(4, 3).copy()
        self._kd = -model.actuator_biasprm[jm.actuator, 2].reshape(4, 3).copy()
        if (self._kp <= 0).any():
            raise QuadinspectError(f"robot {robot.name}: the controller needs position (PD) actuators")
        # The setpoint carries feed-forward torque (ctrl = q_des + tau / kp), so it may leave the
        # joint range; a control range (Go2's actuators have one) would clip the torque away.
        model.actuator_ctrllimited[jm.actuator] = 0
        rng = model.jnt_range[model.dof_jntid[jm.qvel]]
        lim = model.jnt_limited[model.dof_jntid[jm.qvel]].astype(bool)
        margin = 0.02
        self._qlo = np.where(lim, rng[:, 0] + margin, -np.inf).reshape(4, 3)
        self._qhi = np.where(lim, rng[:, 1] - margin, np.inf).reshape(4, 3)
        self._offset = np.asarray(robot.foot_offset, dtype=np.float64)

        self._ik = mujoco.MjData(model)  # scratch: base at the origin, legs at the IK guess
        self._ik.qpos[jm.root_qpos : jm.root_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        self._jacp = np.zeros((3, model.nv))
        self._jw = np.zeros((4, 3, 3))  # world-frame leg Jacobians on the real data
        self._jb = np.zeros((4, 3, 3))  # base-frame leg Jacobians at the IK solution
        self._pb = np.zeros((4, 3))  # IK feet positions (base frame)

        _, feet = _inertia_and_feet(model, robot, self.jm)
        mujoco.mj_forward(model, self._ik)
        self._ik.qpos[self.jm.qpos] = robot.stand_pose
        mujoco.mj_kinematics(model, self._ik)
        mujoco.mj_comPos(model, self._ik)
        com_b = self._ik.subtree_com[self.jm.root_body].copy()
        # Footprint centred under the COM, stand-pose widths kept: the nominal feet (base frame).
        self._nominal = feet.copy()
        self._nominal[:, :2] += com_b[:2] - feet[:, :2].mean(axis=0)
        self._inertia = np.asarray(self.cfg.inertia)
        self.command = GaitCommand()
        self.state = ControllerState()
        self._q_des = np.asarray(robot.stand_pose, dtype=np.float64).reshape(4, 3).copy()
        self._ctrl = np.zeros(12)
        self._calls = 0
        self.reset()

    # ------------------------------------------------------------------ public API
    def set_command(self, command: GaitCommand) -> None:
        """Change the command; switching into or out of ``jump`` restarts the hop cycle."""
        if command.gait not in GAITS:
            raise QuadinspectError(f"unknown gait {command.gait!r}; choose one of {', '.join(GAITS)}")
        if (command.gait == "jump") != (self.command.gait == "jump"):
            self.state.hop = _HopState(mode="land", since=self.state.t)
            self._take_footholds(np.ones(4, dtype=bool))
        self.command = replace(command)

    def reset(self) -> None:
        """Take the current simulator state as the reference (call after setting qpos)."""
        d, jm = self.data, self.jm
        mujoco.mj_forward(self.model, d)
        self.state = ControllerState()
        self._p_ref = d.qpos[jm.root_qpos : jm.root_qpos + 2].copy()
        self._yaw_ref = self._yaw()
        self._foothold = self._feet_world()
        self._liftoff = self._foothold.copy()
        self._takeoff_b = self._nominal.copy()
        self._q_des = d.qpos[jm.qpos].reshape(4, 3).copy()
        self._ground = float(np.mean(self._foothold[:, 2])) - self.cfg.foot_radius
        self._calls = 0

    def update(self) -> None:
        """Write ``data.ctrl`` for the next physics step."""
        if self._calls % self.cfg.decimation == 0:
            self._compute()
        self._calls += 1
        self.data.ctrl[self.jm.actuator] = self._ctrl

    # ------------------------------------------------------------------ measurements
    def _yaw(self) -> float:
        w, x, y, z = self.data.qpos[self.jm.root_qpos + 3 : self.jm.root_qpos + 7]
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _feet_world(self) -> np.ndarray:
        d, fb = self.data, self.jm.foot_body
        return d.xpos[fb] + d.xmat[fb].reshape(4, 3, 3) @ self._offset

    def _contacts(self) -> np.ndarray:
        d = self.data
        n = d.ncon
        if n == 0:
            return np.zeros(4, dtype=bool)
        bodies = self.model.geom_bodyid[d.contact.geom[:n]]
        return np.isin(self.jm.foot_body, bodies)

    def _take_footholds(self, legs: np.ndarray) -> None:
        feet = self._feet_world()
        ground_feet = self._ground + self.cfg.foot_radius
        self._foothold[legs] = feet[legs]
        # A foot scheduled to stance while still in the air is pressed onto the ground estimate.
        self._foothold[legs, 2] = np.minimum(feet[legs, 2], ground_feet)

    # ------------------------------------------------------------------ control law
    def _compute(self) -> None:
        cfg, d, jm = self.cfg, self.data, self.jm
        dt = self.model.opt.timestep * cfg.decimation
        st = self.state
        st.t += dt
        cmd = self.command
        st.contact = self._contacts()

        p = d.qpos[jm.root_qpos : jm.root_qpos + 3]
        R = d.xmat[jm.root_body].reshape(3, 3)
        v = d.qvel[jm.root_qvel : jm.root_qvel + 3]  # world frame linear velocity of the free joint
        w_b = d.qvel[jm.root_qvel + 3 : jm.root_qvel + 6]  # body frame angular velocity
        w = R @ w_b
        yaw = self._yaw()

        jumping = cmd.gait == "jump"
        if jumping:
            v_cmd_b = np.zeros(3)
            wz_cmd = 0.0
        else:
            v_cmd_b = np.array([cmd.vx, cmd.vy, 0.0])
            wz_cmd = cmd.wz

        # Reference pose: integrate the command; its (clamped) lead is the velocity-error integral.
        self._yaw_ref += wz_cmd * dt
        yaw_err = math.remainder(self._yaw_ref - yaw, math.tau)
        yaw_err = max(-cfg.max_yaw_lead, min(cfg.max_yaw_lead, yaw_err))
        self._yaw_ref = yaw + yaw_err
        Rz_ref = _rotz(self._yaw_ref)
        v_ref = Rz_ref @ v_cmd_b
        self._p_ref += v_ref[:2] * dt
        lead = self._p_ref - p[:2]
        n = float(np.hypot(lead[0], lead[1]))
        if n > cfg.max_lead:
            lead *= cfg.max_lead / n
            self._p_ref = p[:2] + lead

        # Schedule.
        if jumping:
            stance, swing_s, h_target, thrust = self._hop_schedule(st, p)
            timing = None
        else:
            timing = cfg.timings[cmd.gait]
            phase = (st.t / timing.period + np.asarray(TROT_OFFSETS)) % 1.0
            stance = phase < timing.duty
            swing_s = np.clip((phase - timing.duty) / (1.0 - timing.duty), 0.0, 1.0)
            h_target = cfg.stand_height * cmd.height
            thrust = 0.0
        touchdown = stance & ~st.stance
        liftoff = ~stance & st.stance
        if touchdown.any():
            self._take_footholds(touchdown)
        if liftoff.any():
            self._liftoff[liftoff] = self._feet_world()[liftoff]
        st.stance = stance
        if stance.any():
            self._ground = float(np.mean(self._foothold[stance, 2])) - cfg.foot_radius

        # Desired base pose and motion. In a trot the support is a diagonal pair, a line running
        # mostly fore-aft: a lateral shift of the joint targets pushes the feet sideways under the
        # COM and rolls the trunk about that line instead of moving it (on Laikago, tall and
        # narrow, the roll correction then pushed the body the other way: the lateral lead wound up
        # and the run drifted 0.1 m/s sideways). So the stance targets take only the fore-aft lead;
        # the lateral lead acts through the stance wrench, whose distribution accounts for the
        # line support, and through the landing points. The hop pushes on all four feet: full lead.
        lead_pd = lead if jumping else Rz_ref[:2, 0] * float(Rz_ref[:2, 0] @ lead)
        p_des = np.array([p[0] + lead_pd[0], p[1] + lead_pd[1], self._ground + h_target])
        R_des = Rz_ref
        w_ref = np.array([0.0, 0.0, wz_cmd])

        targets_w = np.empty((4, 3))
        vel_w = np.empty((4, 3))  # desired foot velocity relative to the base, world frame
        base_ref_frame = np.zeros(4, dtype=bool)  # True: target seen from the desired base pose
        # Stance feet: fixed footholds seen from the desired base.
        targets_w[stance] = self._foothold[stance]
        rel = self._foothold[stance] - p_des
        v_body = v_ref.copy()
        if thrust > 0.0:  # pushing: the base rises, so the joint damping must not resist the stroke
            v_body[2] = v[2]
        vel_w[stance] = -v_body - np.cross(w_ref, rel)
        base_ref_frame[stance] = True
        sw = ~stance
        if sw.any():
            if jumping:
                self._flight_targets(sw, p, v, targets_w, vel_w)
            else:
                # The landing point aims at the same lead-corrected velocity as the stance wrench
                # (acc ∝ v_ref + (kp/kv)·lead − v): on a diagonal support, foot placement is the
                # only lateral actuator, so the integral term must reach it too.
                v_land = v_ref.copy()
                v_land[:2] += (cfg.position_gain / cfg.velocity_gain) * lead
                self._swing_targets(sw, swing_s, timing, p, v, v_land, yaw, wz_cmd, targets_w, vel_w)

        # Targets into the base frame: stance from the desired pose, swing from the actual one.
        tb = np.empty((4, 3))
        vb = np.empty((4, 3))
        if stance.any():
            tb[stance] = (targets_w[stance] - p_des) @ R_des
            vb[stance] = vel_w[stance] @ R_des
        if sw.any():
            tb[sw] = (targets_w[sw] - p) @ R
            vb[sw] = vel_w[sw] @ R
        self._solve_ik(tb)
        qd_des = np.linalg.solve(self._jb + 1e-6 * np.eye(3), vb[..., None])[..., 0]

        # Stance wrench: gravity + height PD + horizontal velocity/lead + attitude PD.
        tau = np.zeros((4, 3))
        if stance.any():
            wh, wa = cfg.height_freq, cfg.attitude_freq
            acc = np.empty(3)
            acc[:2] = cfg.velocity_gain * (v_ref[:2] - v[:2]) + cfg.position_gain * lead
            if thrust > 0.0:  # hop push: feed-forward thrust only, no height feedback
                acc[2] = thrust
            else:
                acc[2] = wh * wh * (p_des[2] - p[2]) - 2.0 * wh * v[2]
            force = cfg.mass * (acc + np.array([0.0, 0.0, G]))
            # Orientation error R_des vs R as a rotation vector (world frame), small-angle form.
            e = R_des @ R.T
            rot_err = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
            if thrust > 0.0:
                # Hop push: damp the whole robot's angular momentum, not just the trunk's rate —
                # momentum stored in the spinning legs is handed to the trunk at lift-off.
                mujoco.mj_subtreeVel(self.model, d)
                w_eff = R @ ((R.T @ d.subtree_angmom[jm.root_body]) / self._inertia)
            else:
                w_eff = w
            alpha = wa * wa * rot_err - 2.0 * wa * (w_eff - w_ref)
            torque = R @ (self._inertia * (R.T @ alpha))
            f = self._distribute(stance, force, torque, p)
            self._world_jacobians(stance)
            tau[stance] = -np.einsum("lij,li->lj", self._jw[stance], f)
        self._ctrl = (self._q_des + (tau + self._kd * qd_des) / self._kp).ravel()

    def _swing_targets(self, sw, s, timing, p, v, v_ref, yaw, wz, targets_w, vel_w) -> None:
        cfg = self.cfg
        t_stance = timing.period * timing.duty
        t_swing = timing.period * (1.0 - timing.duty)
        idx = np.flatnonzero(sw)
        s = s[idx]
        t_rem = (1.0 - s) * t_swing
        out = np.empty((len(idx), 3))
        for k, leg in enumerate(idx):
            # Base pose at touchdown, then the hip's place at mid-stance (Raibert).
            yaw_mid = yaw + wz * (t_rem[k] + 0.5 * t_stance)
            base_xy = p[:2] + v_ref[:2] * (t_rem[k] + 0.5 * t_stance)
            nom = _rotz(yaw_mid) @ self._nominal[leg]
            out[k, :2] = base_xy + nom[:2] + cfg.raibert_gain * (v[:2] - v_ref[:2])
        out[:, 2] = self._ground + cfg.foot_radius
        lo = self._liftoff[idx]
        a, da = _smooth(s)
        pos = lo + (out - lo) * a[:, None]
        bell = np.sin(np.pi * s)
        pos[:, 2] += timing.swing_height * bell
        vel = (out - lo) * (da / t_swing)[:, None]
        vel[:, 2] += timing.swing_height * np.pi * np.cos(np.pi * s) / t_swing
        targets_w[idx] = pos
        vel_w[idx] = vel - v[None, :]

    def _flight_targets(self, sw, p, v, targets_w, vel_w) -> None:
        # Feet start from their take-off place under the body and are eased (over 0.1 s) to the
        # nominal footprint plus a Raibert term, while tucking up a little. Swinging legs in the air
        # spins the trunk (angular momentum is conserved; every knee bends the same way), so the
        # motion is small and smooth; without the re-centring the footprint drifts hop after hop.
        yaw = self._yaw()
        Rl = _rotz(yaw)
        ramp = min(1.0, (self.state.t - self.state.hop.since) / 0.1)
        goal = self._nominal[sw].copy()
        goal[:, :2] += self.cfg.raibert_gain * (v[:2] @ Rl[:2, :2])
        goal[:, 2] = self._takeoff_b[sw, 2] * self.cfg.hop_retract
        tuck = self._takeoff_b[sw] + (goal - self._takeoff_b[sw]) * ramp
        targets_w[sw] = p + tuck @ Rl.T
        vel_w[sw] = 0.0

    def _hop_schedule(self, st: ControllerState, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        cfg, hop = self.cfg, st.hop
        age = st.t - hop.since
        thrust = 0.0
        if hop.mode == "land" and age >= cfg.hop_land_time and self._settled():
            hop.mode, hop.since = "push", st.t
        elif hop.mode == "push" and (
            age >= cfg.hop_push_time
            or p[2] - self._ground >= cfg.hop_takeoff * cfg.stand_height
            or (age > 0.02 and not st.contact.any())
        ):
            # Stop pushing at the take-off height or when the feet leave: legs extending in the air
            # spin the body.
            hop.mode, hop.since = "flight", st.t
            self._takeoff_b = (self._feet_world() - p) @ _rotz(self._yaw())
            hop.hops += 1
        elif hop.mode == "flight" and age > 0.05 and st.contact.sum() >= 2:
            hop.mode, hop.since = "land", st.t
        if hop.mode == "land":
            stance = np.ones(4, dtype=bool)
            h = cfg.hop_crouch * cfg.stand_height
        elif hop.mode == "push":
            stance = np.ones(4, dtype=bool)
            # The thrust alone lifts the body: the joint targets follow it (no spring adding to it).
            h = float(p[2]) - self._ground
            # Constant extra acceleration reaching the take-off speed over the push stroke.
            stroke = max((cfg.hop_takeoff - cfg.hop_crouch) * cfg.stand_height, 1e-3)
            thrust = cfg.hop_takeoff_speed**2 / (2.0 * stroke)
        else:
            stance = np.zeros(4, dtype=bool)
            h = cfg.stand_height
        return stance, np.zeros(4), h, thrust

    def _settled(self) -> bool:
        """Ready to push off: all feet down, trunk level and not rotating (a push from a tilted
        stance on two feet is how Laikago went over)."""
        d, jm = self.data, self.jm
        R = d.xmat[jm.root_body].reshape(3, 3)
        w = d.qvel[jm.root_qvel + 3 : jm.root_qvel + 6]
        tilt = math.hypot(R[2, 0], R[2, 1])
        return bool(self.state.contact.all() and tilt < self.cfg.hop_max_tilt and np.abs(w[:2]).max() < 0.5)

    def _distribute(self, stance: np.ndarray, force: np.ndarray, torque: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Stance foot forces (world) whose sum is ``force`` and whose moment about the COM is
        ``torque``, in damped least squares, then clipped to unilateral friction cones."""
        d = self.data
        com = d.subtree_com[self.jm.root_body]
        feet = self._feet_world()[stance]
        k = len(feet)
        A = np.zeros((6, 3 * k))
        for i in range(k):
            r = feet[i] - com
            A[:3, 3 * i : 3 * i + 3] = np.eye(3)
            A[3:, 3 * i : 3 * i + 3] = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        b = np.concatenate([force, torque])
        W = np.diag([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])  # moments matter more per unit (1 N m ~ 10 N)
        Aw = W @ A
        f = np.linalg.solve(Aw.T @ Aw + 1e-3 * np.eye(3 * k), Aw.T @ (W @ b)).reshape(k, 3)
        fz_max = 4.0 * self.cfg.mass * G
        f[:, 2] = np.clip(f[:, 2], 0.0, fz_max)
        fxy = np.hypot(f[:, 0], f[:, 1])
        lim = self.cfg.friction * f[:, 2]
        scale = np.where(fxy > lim, lim / np.maximum(fxy, 1e-9), 1.0)
        f[:, :2] *= scale[:, None]
        return f

    def _world_jacobians(self, legs: np.ndarray) -> None:
        d, jm = self.data, self.jm
        feet = self._feet_world()
        for leg in np.flatnonzero(legs):
            mujoco.mj_jac(self.model, d, self._jacp, None, feet[leg], int(jm.foot_body[leg]))
            self._jw[leg] = self._jacp[:, self._vadr[leg]]

    def _solve_ik(self, targets_b: np.ndarray) -> None:
        """Damped Newton steps from the previous solution toward the base-frame foot targets."""
        m, ik, jm = self.model, self._ik, self.jm
        q = self._q_des
        lam = self.cfg.ik_damping * np.eye(3)
        for it in range(self.cfg.ik_iterations + 1):
            ik.qpos[jm.qpos] = q.ravel()
            mujoco.mj_kinematics(m, ik)
            mujoco.mj_comPos(m, ik)
            fb = jm.foot_body
            self._pb[:] = ik.xpos[fb] + ik.xmat[fb].reshape(4, 3, 3) @ self._offset
            for leg in range(4):
                mujoco.mj_jac(m, ik, self._jacp, None, self._pb[leg], int(fb[leg]))
                self._jb[leg] = self._jacp[:, self._vadr[leg]]
            if it == self.cfg.ik_iterations:
                break  # last pass only refreshes the Jacobians at the solution
            err = targets_b - self._pb
            jt = np.transpose(self._jb, (0, 2, 1))
            dq = np.linalg.solve(jt @ self._jb + lam, (jt @ err[..., None]))[..., 0]
            q = np.clip(q + np.clip(dq, -0.3, 0.3), self._qlo, self._qhi)
        self._q_des = q


@dataclass(kw_only=True)
class GoToConfig:
    """Turning a waypoint into a velocity command (the mission baselines' expert driver)."""

    max_speed: float = 0.5
    """Forward speed far from the target (m/s)."""
    max_yaw_rate: float = 1.0
    """Yaw-rate limit (rad/s)."""
    yaw_gain: float = 2.0
    """Yaw rate per radian of heading error (1/s)."""
    turn_in_place: float = 0.9
    """Heading error (rad) above which the robot turns on the spot instead of walking."""
    slow_radius: float = 0.6
    """Distance (m) inside which the speed ramps down linearly toward the target."""
    reached_radius: float = 0.5
    """Distance (m) at which the target counts as reached (paper: 0.5 m) and the command is zero."""


def go_to(
    position: np.ndarray, yaw: float, target: np.ndarray, config: GoToConfig | None = None
) -> tuple[GaitCommand, bool]:
    """Velocity command steering a robot at ``position`` (x, y, world m) with heading ``yaw`` (rad)
    toward ``target`` (x, y); returns the command and whether the target is reached."""
    cfg = config or GoToConfig()
    delta = np.asarray(target[:2], dtype=np.float64) - np.asarray(position[:2], dtype=np.float64)
    dist = float(np.hypot(delta[0], delta[1]))
    if dist < cfg.reached_radius:
        return GaitCommand(gait="walk", vx=0.0, vy=0.0, wz=0.0), True
    err = math.remainder(math.atan2(delta[1], delta[0]) - yaw, math.tau)
    wz = max(-cfg.max_yaw_rate, min(cfg.max_yaw_rate, cfg.yaw_gain * err))
    if abs(err) > cfg.turn_in_place:
        return GaitCommand(gait="spin", vx=0.0, wz=wz), False
    speed = cfg.max_speed * min(1.0, dist / cfg.slow_radius) * math.cos(err)
    return GaitCommand(gait="walk", vx=speed, wz=wz), False
