"""A model-based locomotion controller that works for every expert robot (and Go2).

It is what makes the expert robots walk for the capture (paper Fig. 3) and what the mission
baselines of Table IV (rows A1, Laikago, MAX) drive toward waypoints (:mod:`quadinspect.mission.goto`).
Nothing in it is tuned per robot: every gain and timing is a formula of the robot's mass, inertia and
stand height (:func:`~quadinspect.motion.controller_config.controller_config`).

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
   (gravity + height PD + velocity and attitude feedback) over the stance feet in least squares
   (:func:`~quadinspect.motion.wrench.distribute_wrench`).
4. **Swing legs** follow a bell-shaped path from lift-off to a Raibert landing point: the hip's
   predicted position at mid-stance plus ``k (v − v_ref')``, with the footprint centred under the COM
   (without it MAX and Laikago pitch over). Both the prediction and the Raibert term use
   ``v_ref' = v_ref + (position_gain_per_s2 / velocity_gain_per_s) · lead``, the velocity the stance wrench
   steers to, so the integral term reaches the footholds too.
5. **Leg IK** (:mod:`quadinspect.motion.leg_ik`) by damped Newton steps on ``mj_jac`` of the foot in a
   scratch MjData whose base sits at the origin: no per-robot joint conventions anywhere (folded
   Spirit40 knees, MAX's −y axes).
6. **Output.** MuJoCo position actuators are the joint PD (kp, kd of the robot spec, run every
   physics step in C); feed-forward torque and desired velocity ride on the setpoint:
   ``ctrl = q_des + (τ_ff + kd · q̇_des) / kp``.

Jumping is event-driven (LAND → PUSH → FLIGHT → LAND): :mod:`quadinspect.motion.hop`. A leap is a
jump with a forward command: the push also accelerates the body to the command's speed, flight keeps
it (the feet placed for it, not for a stop), and the landing brakes to a stand before the next push.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import GAITS
from quadinspect.motion.controller_config import (
    HOP_GAITS,
    LEAP_GAITS,
    TROT_OFFSETS,
    ControllerConfig,
    G,
    GaitCommand,
    controller_config,
    nominal_footprint,
)
from quadinspect.motion.controller_state import BodyState, ControllerState, ControlPlan
from quadinspect.motion.foot_paths import flight_feet, landing_points, rotz, swing_path
from quadinspect.motion.hop import HopState, advance_hop, hop_support
from quadinspect.motion.leg_ik import LegKinematics, solve_leg_ik
from quadinspect.motion.readout import RobotReadout
from quadinspect.motion.wrench import distribute_wrench, rotation_error
from quadinspect.robots.spec import JointMap, RobotSpec, joint_map


def release_ctrl_limits(model: mujoco.MjModel, jmap: JointMap) -> None:
    """Let the robot's actuators take setpoints outside the joint range, as the controller needs.

    The setpoint carries feed-forward torque (``ctrl = q_des + τ / kp``), so it may leave the joint
    range; a control range (Go2's actuators have one) would clip the torque away. Call this on the
    model you step before building a :class:`LocomotionController` for it.
    """
    model.actuator_ctrllimited[jmap.actuator] = 0


class LocomotionController:
    """Drives one robot in one MjData. Call :meth:`update` before every ``mj_step`` (it recomputes the
    control every ``decimation`` calls and only copies otherwise).

    The model is read, never changed: its actuators must be PD position actuators without a control
    range on the legs (:func:`release_ctrl_limits`).
    """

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
        self.jm = jm = jmap or joint_map(model, robot, prefix)
        self.cfg = config or controller_config(robot, model, prefix)
        self._check_actuators()
        self._kp = model.actuator_gainprm[jm.actuator, 0].reshape(4, 3).copy()
        self._kd = -model.actuator_biasprm[jm.actuator, 2].reshape(4, 3).copy()
        rng = model.jnt_range[model.dof_jntid[jm.qvel]]
        lim = model.jnt_limited[model.dof_jntid[jm.qvel]].astype(bool)
        margin = 0.02
        self._qlo = np.where(lim, rng[:, 0] + margin, -np.inf).reshape(4, 3)
        self._qhi = np.where(lim, rng[:, 1] - margin, np.inf).reshape(4, 3)
        self._offset = np.asarray(robot.foot_offset, dtype=np.float64)
        self._fk = LegKinematics(model, jm, self._offset)
        self._io = RobotReadout(model, data, jm, self._offset)
        self._nominal = nominal_footprint(model, robot, jm, self._fk.data)
        self._inertia = np.asarray(self.cfg.inertia_kg_m2)
        self.command = GaitCommand()
        self._hop_cfg = self.cfg
        self.state = ControllerState()
        self._q_des = np.asarray(robot.stand_pose, dtype=np.float64).reshape(4, 3).copy()
        self._ctrl = np.zeros(12)
        self._calls = 0
        self.reset()

    def _check_actuators(self) -> None:
        m, jm, name = self.model, self.jm, self.robot.name
        if (jm.actuator < 0).any():
            raise QuadinspectError(f"robot {name}: every joint needs an actuator")
        if (m.actuator_gainprm[jm.actuator, 0] <= 0).any():
            raise QuadinspectError(f"robot {name}: the controller needs position (PD) actuators")
        if m.actuator_ctrllimited[jm.actuator].any():
            raise QuadinspectError(
                f"robot {name}: the leg actuators have a control range that would clip the feed-forward "
                "torque; call release_ctrl_limits(model, jmap) on the model first"
            )

    # ------------------------------------------------------------------ public API
    def set_command(self, command: GaitCommand) -> None:
        """Change the command; switching into or out of a hop gait (jump, leap) restarts the hop cycle."""
        if command.gait not in GAITS:
            raise QuadinspectError(f"unknown gait {command.gait!r}; choose one of {', '.join(GAITS)}")
        if (command.gait in HOP_GAITS) != (self.command.gait in HOP_GAITS):
            self.state.hop = HopState(mode="land", since=self.state.t)
            self._take_footholds(np.ones(4, dtype=bool))
        self.command = replace(command)
        self._hop_cfg = self.cfg.hop_shape(command.gait)

    def reset(self) -> None:
        """Take the current simulator state as the reference (call after setting qpos)."""
        d, jm = self.data, self.jm
        mujoco.mj_forward(self.model, d)
        self.state = ControllerState()
        self._p_ref = d.qpos[jm.root_qpos : jm.root_qpos + 2].copy()
        self._yaw_ref = self._io.yaw()
        self._foothold = self._io.feet_world()
        self._liftoff = self._foothold.copy()
        self._takeoff_b = self._nominal.copy()
        self._q_des = d.qpos[jm.qpos].reshape(4, 3).copy()
        self._ground = float(np.mean(self._foothold[:, 2])) - self.cfg.foot_radius_m
        self._calls = 0

    def update(self) -> None:
        """Write ``data.ctrl`` for the next physics step."""
        if self._calls % self.cfg.decimation == 0:
            self._compute()
        self._calls += 1
        self.data.ctrl[self.jm.actuator] = self._ctrl

    def _take_footholds(self, legs: np.ndarray) -> None:
        feet = self._io.feet_world()
        ground_feet = self._ground + self.cfg.foot_radius_m
        self._foothold[legs] = feet[legs]
        # A foot scheduled to stance while still in the air is pressed onto the ground estimate.
        self._foothold[legs, 2] = np.minimum(feet[legs, 2], ground_feet)

    # ------------------------------------------------------------------ control law
    def _compute(self) -> None:
        """One control update: steps 1–6 of the module docstring."""
        cfg = self.cfg
        dt = self.model.opt.timestep * cfg.decimation
        st = self.state
        st.t += dt
        st.contact = self._io.contacts()
        body = self._io.body()
        plan = self._plan(body, dt)  # steps 1 and 2
        targets_w, vel_w = self._foot_targets(body, plan)  # steps 3 and 4: where each foot goes
        qd_des, R_des = self._joint_targets(body, plan, targets_w, vel_w)  # step 5
        tau = self._stance_torques(body, plan, R_des)  # step 3: feed-forward stance forces
        self._ctrl = (self._q_des + (tau + self._kd * qd_des) / self._kp).ravel()  # step 6

    def _plan(self, body: BodyState, dt: float) -> ControlPlan:
        """Reference pose (step 2), gait schedule (step 1) and the desired base position."""
        cmd, st = self.command, self.state
        jumping = cmd.gait in HOP_GAITS
        # A hop turns nowhere; a leap takes its forward speed in the push and keeps it in flight, and the
        # landing brakes to a stand (a landing that kept it pulled A1 and Spirit40 over)
        v_cmd_b = np.array([cmd.vx, cmd.vy, 0.0])
        if jumping and st.hop.mode == "land":
            v_cmd_b[:] = 0.0
        wz_cmd = 0.0 if jumping else cmd.wz
        Rz_ref, v_ref, lead = self._advance_reference(body, v_cmd_b, wz_cmd, dt)
        if jumping:
            stance, swing_s, h_target, thrust = self._hop_schedule(st, body.p)
            timing = None
        else:
            timing = self.cfg.timings[cmd.gait]
            phase = (st.t / timing.period_s + np.asarray(TROT_OFFSETS)) % 1.0
            stance = phase < timing.duty
            swing_s = np.clip((phase - timing.duty) / (1.0 - timing.duty), 0.0, 1.0)
            h_target = self.cfg.stand_height_m * cmd.height
            thrust = 0.0
        self._track_contacts(stance)
        # Desired base pose and motion. In a trot the support is a diagonal pair, a line running
        # mostly fore-aft: a lateral shift of the joint targets pushes the feet sideways under the
        # COM and rolls the trunk about that line instead of moving it (on Laikago, tall and
        # narrow, the roll correction then pushed the body the other way: the lateral lead wound up
        # and the run drifted 0.1 m/s sideways). So the stance targets take only the fore-aft lead;
        # the lateral lead acts through the stance wrench, whose distribution accounts for the
        # line support, and through the landing points. The hop pushes on all four feet: full lead.
        p = body.p
        lead_pd = lead if jumping else Rz_ref[:2, 0] * float(Rz_ref[:2, 0] @ lead)
        if cmd.gait in LEAP_GAITS:
            lead_pd = np.zeros(2)  # the push's feed-forward alone sets the take-off speed (see _stance_torques)
        p_des = np.array([p[0] + lead_pd[0], p[1] + lead_pd[1], self._ground + h_target])
        return ControlPlan(
            stance=stance,
            swing_s=swing_s,
            timing=timing,
            thrust=thrust,
            lead=lead,
            Rz_ref=Rz_ref,
            v_ref=v_ref,
            wz_cmd=wz_cmd,
            p_des=p_des,
        )

    def _advance_reference(
        self, body: BodyState, v_cmd_b: np.ndarray, wz_cmd: float, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integrate the command into the reference pose; its (clamped) lead is the velocity-error
        integral. Returns the reference heading frame, the reference velocity and the lead."""
        cfg, p = self.cfg, body.p
        self._yaw_ref += wz_cmd * dt
        yaw_err = math.remainder(self._yaw_ref - body.yaw, math.tau)
        yaw_err = max(-cfg.max_yaw_lead_rad, min(cfg.max_yaw_lead_rad, yaw_err))
        self._yaw_ref = body.yaw + yaw_err
        Rz_ref = rotz(self._yaw_ref)
        v_ref = Rz_ref @ v_cmd_b
        self._p_ref += v_ref[:2] * dt
        lead = self._p_ref - p[:2]
        n = float(np.hypot(lead[0], lead[1]))
        if n > cfg.max_lead_m:
            lead *= cfg.max_lead_m / n
            self._p_ref = p[:2] + lead
        return Rz_ref, v_ref, lead

    def _track_contacts(self, stance: np.ndarray) -> None:
        """New footholds at touchdown, lift-off points at lift-off, the ground estimate from stance."""
        st = self.state
        touchdown = stance & ~st.stance
        liftoff = ~stance & st.stance
        if touchdown.any():
            self._take_footholds(touchdown)
        if liftoff.any():
            self._liftoff[liftoff] = self._io.feet_world()[liftoff]
        st.stance = stance
        if stance.any():
            self._ground = float(np.mean(self._foothold[stance, 2])) - self.cfg.foot_radius_m

    def _foot_targets(self, body: BodyState, plan: ControlPlan) -> tuple[np.ndarray, np.ndarray]:
        """World foot targets and desired foot velocities relative to the base: stance feet hold
        their footholds seen from the desired base (step 3), swing feet follow their path (step 4)."""
        cfg, stance, v = self.cfg, plan.stance, body.v
        targets_w = np.empty((4, 3))
        vel_w = np.empty((4, 3))  # desired foot velocity relative to the base, world frame
        w_ref = np.array([0.0, 0.0, plan.wz_cmd])
        targets_w[stance] = self._foothold[stance]
        rel = self._foothold[stance] - plan.p_des
        v_body = plan.v_ref.copy()
        if plan.thrust > 0.0:  # pushing: the base rises, so the joint damping must not resist the stroke
            v_body[2] = v[2]
        vel_w[stance] = -v_body - np.cross(w_ref, rel)
        sw = ~stance
        if sw.any():
            if plan.timing is None:
                # Landing points for the flight's own speed (Raibert on v − v_ref): placed for a stop,
                # a leap's landing braked Laikago into a backward bounce and over.
                self._flight_targets(sw, body.p, v - plan.v_ref, targets_w, vel_w)
            else:
                # The landing point aims at the same lead-corrected velocity as the stance wrench
                # (acc ∝ v_ref + (kp/kv)·lead − v): on a diagonal support, foot placement is the
                # only lateral actuator, so the integral term must reach it too.
                v_land = plan.v_ref.copy()
                v_land[:2] += (cfg.position_gain_per_s2 / cfg.velocity_gain_per_s) * plan.lead
                self._swing_targets(
                    sw, plan.swing_s, plan.timing, body.p, v, v_land, body.yaw, plan.wz_cmd, targets_w, vel_w
                )
        return targets_w, vel_w

    def _joint_targets(
        self, body: BodyState, plan: ControlPlan, targets_w: np.ndarray, vel_w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Foot targets into the base frame (stance from the desired pose, swing from the actual one),
        leg IK into ``_q_des``; returns the desired joint velocities and the desired orientation."""
        stance, sw, R_des, R = plan.stance, ~plan.stance, plan.Rz_ref, body.R
        tb = np.empty((4, 3))
        vb = np.empty((4, 3))
        if stance.any():
            tb[stance] = (targets_w[stance] - plan.p_des) @ R_des
            vb[stance] = vel_w[stance] @ R_des
        if sw.any():
            tb[sw] = (targets_w[sw] - body.p) @ R
            vb[sw] = vel_w[sw] @ R
        self._solve_ik(tb)
        qd_des = np.linalg.solve(self._fk.jac + 1e-6 * np.eye(3), vb[..., None])[..., 0]
        return qd_des, R_des

    def _stance_torques(self, body: BodyState, plan: ControlPlan, R_des: np.ndarray) -> np.ndarray:
        """Stance wrench (gravity + height PD + horizontal velocity/lead + attitude PD) distributed over
        the stance feet, as joint torques ``−Jᵀ F`` ``[4, 3]`` (zero on swing legs)."""
        cfg, stance, thrust = self.cfg, plan.stance, plan.thrust
        tau = np.zeros((4, 3))
        if not stance.any():
            return tau
        p, R, v = body.p, body.R, body.v
        wh, wa = cfg.height_freq_radps, cfg.attitude_freq_radps
        acc = np.empty(3)
        acc[:2] = cfg.velocity_gain_per_s * (plan.v_ref[:2] - v[:2]) + cfg.position_gain_per_s2 * plan.lead
        if thrust > 0.0:  # hop push: feed-forward thrust only, no height feedback
            acc[2] = thrust
            if self.command.gait in LEAP_GAITS:
                # Feed-forward only, as vertically: the horizontal take-off speed over the push's stroke
                # time (thrust / v_z reaches v_ref as the vertical acceleration reaches v_z). With the
                # velocity and lead feedback on top, A1 and Spirit40 flew at 1.37× the command.
                target = plan.v_ref[:2]  # the push stops adding speed once it is reached
                reached = float(v[:2] @ target) >= float(target @ target)
                acc[:2] = 0.0 if reached else target * (thrust / max(self._hop_cfg.hop_takeoff_speed_mps, 1e-3))
        else:
            acc[2] = wh * wh * (plan.p_des[2] - p[2]) - 2.0 * wh * v[2]
        force = cfg.mass_kg * (acc + np.array([0.0, 0.0, G]))
        rot_err = rotation_error(R_des, R)
        if thrust > 0.0:
            # Hop push: damp the whole robot's angular momentum, not just the trunk's rate —
            # momentum stored in the spinning legs is handed to the trunk at lift-off.
            mujoco.mj_subtreeVel(self.model, self.data)
            w_eff = R @ ((R.T @ self.data.subtree_angmom[self.jm.root_body]) / self._inertia)
        else:
            w_eff = body.w
        alpha = wa * wa * rot_err - 2.0 * wa * (w_eff - np.array([0.0, 0.0, plan.wz_cmd]))
        torque = R @ (self._inertia * (R.T @ alpha))
        f = self._distribute(stance, force, torque, p)
        jw = self._io.update_leg_jacobians(stance)
        tau[stance] = -np.einsum("lij,li->lj", jw[stance], f)
        return tau

    def _swing_targets(self, sw, s, timing, p, v, v_ref, yaw, wz, targets_w, vel_w) -> None:
        cfg = self.cfg
        t_stance = timing.period_s * timing.duty
        t_swing = timing.period_s * (1.0 - timing.duty)
        idx = np.flatnonzero(sw)
        s = s[idx]
        t_rem = (1.0 - s) * t_swing
        foot_z = self._ground + cfg.foot_radius_m
        land = landing_points(self._nominal[idx], t_rem, t_stance, p, v, v_ref, yaw, wz, cfg.raibert_gain_s, foot_z)
        pos, vel = swing_path(self._liftoff[idx], land, s, t_swing, timing.swing_height_m)
        targets_w[idx] = pos
        vel_w[idx] = vel - v[None, :]

    def _flight_targets(self, sw, p, v, targets_w, vel_w) -> None:
        ramp = min(1.0, (self.state.t - self.state.hop.since) / 0.1)
        cfg = self._hop_cfg
        targets_w[sw] = flight_feet(
            self._takeoff_b[sw], self._nominal[sw], p, v, self._io.yaw(), ramp, cfg.raibert_gain_s, cfg.hop_retract
        )
        vel_w[sw] = 0.0

    def _hop_schedule(self, st: ControllerState, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        height = float(p[2]) - self._ground
        if advance_hop(st.hop, st.t, self._hop_cfg, height, st.contact, self._settled):
            self._takeoff_b = (self._io.feet_world() - p) @ rotz(self._io.yaw())
        stance, h, thrust = hop_support(st.hop.mode, self._hop_cfg, height)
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
        """Stance foot forces (world) realising ``force`` and ``torque`` about the COM."""
        com = self.data.subtree_com[self.jm.root_body]
        feet = self._io.feet_world()[stance]
        fz_max = 4.0 * self.cfg.mass_kg * G
        return distribute_wrench(feet, com, force, torque, max_normal=fz_max, friction=self.cfg.friction)

    def _solve_ik(self, targets_b: np.ndarray) -> None:
        """Damped Newton steps from the previous solution toward the base-frame foot targets."""
        cfg = self.cfg
        self._q_des, _, _ = solve_leg_ik(
            self._fk,
            self._q_des,
            targets_b,
            iterations=cfg.ik_iterations,
            damping=cfg.ik_damping_m2,
            lower=self._qlo,
            upper=self._qhi,
        )
