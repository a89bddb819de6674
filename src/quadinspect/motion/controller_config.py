"""What the model-based locomotion controller is told (:class:`GaitCommand`) and tuned with
(:class:`ControllerConfig`): every gain and timing a formula of the robot's mass, inertia and stand
height (:func:`controller_config`), nothing tuned per robot. The controller itself:
:mod:`quadinspect.motion.controller`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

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
HOP_GAITS: tuple[str, ...] = ("jump", "leap", "high_leap")
"""Gaits on the event-driven hop cycle (:mod:`quadinspect.motion.hop`) instead of the trot schedule."""
LEAP_GAITS: tuple[str, ...] = ("leap", "high_leap")
"""Hop gaits with a forward take-off."""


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
    fast run 2.5 m/s, turns 0.5 m/s at ±0.5 rad/s, side steps ±0.3 m/s; spin_cw −1 rad/s in place (the
    skill teacher's clockwise turn: a mirrored spin is a motion the primitive never learned); high_step a
    0.6 m/s walk with the swing apex at 0.6 h0 (over the hurdles' bars); flying_trot the fast run's
    schedule at 2.0 m/s, between run and fast run (the primitive tracks it where it does not track the
    fast runs, so the skill teacher can run at it); fast_crawl a crawl at 0.8 m/s at 0.5 h0 on a shorter,
    half-duty cycle (the holes' rails at twice the crawl's pace: three rails crawled at 0.4 m/s do not fit
    the time limit at v* ≥ 1.5); leap = repeated forward hops taking off at 0.7 m/s (for the hurdles:
    the jump hops in place), high_leap the same at 1.0 m/s and apex 1.0 h0 (over the taller bars)."""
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
        "spin_cw": GaitCommand(gait="spin_cw", vx=0.0, wz=-1.0),
        "high_step": GaitCommand(gait="high_step", vx=0.6),
        "flying_trot": GaitCommand(gait="flying_trot", vx=2.0),
        "fast_crawl": GaitCommand(gait="fast_crawl", vx=0.8, height=0.5),
        "leap": GaitCommand(gait="leap", vx=0.7),
        "high_leap": GaitCommand(gait="high_leap", vx=1.0),
    }
    if gait not in table:
        raise QuadinspectError(f"unknown gait {gait!r}; choose one of {', '.join(GAITS)}")
    return table[gait]


@dataclass(kw_only=True)
class GaitTiming:
    """Step timing of one gait."""

    period_s: float
    """Gait cycle (s)."""
    duty: float
    """Fraction of the cycle each foot is on the ground."""
    swing_height_m: float
    """Apex of the swing foot above the ground (m)."""
    hop_apex: float = 0.0
    """Hop gaits (jump, leap): apex above take-off as a fraction of h0 (-)."""
    hop_crouch: float = 0.0
    """Hop gaits: base height while landing and before the push, as a fraction of h0 (-)."""
    hop_retract: float = 0.0
    """Hop gaits: foot depth below the base in flight as a fraction of its depth at take-off (-)."""


@dataclass(kw_only=True)
class ControllerConfig:
    """Gains and timing of :class:`LocomotionController`; :func:`controller_config` derives every
    field from the robot (mass m, rotational inertia, stand height h0)."""

    mass_kg: float
    """Robot mass (kg)."""
    inertia_kg_m2: tuple[float, float, float]
    """Body-frame principal rotational inertia at the stand pose (kg m²)."""
    stand_height_m: float
    """Nominal base height above the ground (m), h0."""
    foot_radius_m: float
    """Foot sphere radius (m): the foot centre is this high when touching."""
    timings: dict[str, GaitTiming]
    """Per gait: period (s), duty, swing height (m)."""
    decimation: int = 2
    """Physics steps per control update: 2 = 250 Hz (the PD itself runs at 500 Hz inside MuJoCo).
    Measured on A1 walk, 8 s: decimation 1/2/4 took 4.7/2.6/1.8 s wall with identical speed
    tracking (0.502 m/s); 4 (125 Hz) also ran run, spin and jump on A1 and Laikago."""
    raibert_gain_s: float = 0.0
    """Landing-point correction per unit velocity error (s): √(h0 / g), the capture-point time."""
    height_freq_radps: float = 8.0
    """Natural frequency of the base-height feedback (rad/s), damping ratio 1."""
    attitude_freq_radps: float = 10.0
    """Natural frequency of the roll/pitch/yaw feedback (rad/s), damping ratio 1."""
    velocity_gain_per_s: float = 3.0
    """Horizontal acceleration per unit velocity error (1/s) in the stance force."""
    position_gain_per_s2: float = 10.0
    """Horizontal acceleration per metre of reference lead (1/s²) in the stance force."""
    max_lead_m: float = 0.08
    """Clamp of the reference's horizontal lead over the body (m): the integral term's windup limit."""
    max_yaw_lead_rad: float = 0.25
    """Clamp of the reference's yaw lead (rad)."""
    friction: float = 0.6
    """Friction coefficient assumed when limiting stance forces (-)."""
    ik_iterations: int = 2
    """Newton steps of the leg IK per control update (warm-started from the last solution)."""
    ik_damping_m2: float = 1e-4
    """Levenberg damping of the IK normal equations (m²)."""
    hop_crouch: float = 0.88
    """Hop in progress: base height while landing, as a fraction of h0 (set per gait from its timing by
    :meth:`hop_shape`; here the jump's)."""
    hop_land_time_s: float = 0.25
    """Jump: least time crouched after touchdown before the next push (s)."""
    hop_max_tilt: float = 0.08
    """Jump: the next push waits until the trunk tilt (sine of roll/pitch) is below this (-)."""
    hop_push_time_s: float = 0.2
    """Jump: longest push (s); the push normally ends when the base reaches ``hop_takeoff``."""
    hop_takeoff: float = 1.0
    """Jump: base height (fraction of h0) at which the push stops and the legs are held: pushing to
    full extension spins the knees up (13 rad/s on Laikago) and their angular momentum, handed to
    the body at lift-off, pitched it over."""
    hop_takeoff_speed_mps: float = 0.0
    """Jump: vertical take-off speed the push is sized for (m/s): √(2 g · 0.12 h0), an apex 12 % of
    the stand height above take-off; the thrust reaches it over the crouch-to-take-off stroke."""
    hop_retract: float = 0.95
    """Jump: foot depth below the base in flight as a fraction of its depth at take-off (tucked)."""

    def hop_shape(self, gait: str) -> ControllerConfig:
        """This config with the hop shape of ``gait``'s timing (``jump`` or ``leap``: apex, crouch, tuck)
        in the ``hop_*`` fields the hop cycle reads; itself for the trot gaits."""
        t = self.timings.get(gait)
        if gait not in HOP_GAITS or t is None:
            return self
        speed = math.sqrt(2.0 * G * t.hop_apex * self.stand_height_m)
        return replace(self, hop_crouch=t.hop_crouch, hop_takeoff_speed_mps=speed, hop_retract=t.hop_retract)


def inertia_and_feet(model: mujoco.MjModel, robot: RobotSpec, jm: JointMap) -> tuple[np.ndarray, np.ndarray]:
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


def nominal_footprint(model: mujoco.MjModel, robot: RobotSpec, jm: JointMap, scratch: mujoco.MjData) -> np.ndarray:
    """[4, 3] nominal feet (base frame): the stand-pose footprint, widths kept, centred under the COM.

    ``scratch`` is a MjData of ``model`` whose base sits at the origin (the leg-IK data); it is left at
    the stand pose."""
    _, feet = inertia_and_feet(model, robot, jm)
    mujoco.mj_forward(model, scratch)
    scratch.qpos[jm.qpos] = robot.stand_pose
    mujoco.mj_kinematics(model, scratch)
    mujoco.mj_comPos(model, scratch)
    com_b = scratch.subtree_com[jm.root_body].copy()
    nominal = feet.copy()
    nominal[:, :2] += com_b[:2] - feet[:, :2].mean(axis=0)
    return nominal


def controller_config(robot: RobotSpec, model: mujoco.MjModel | None = None, prefix: str = "") -> ControllerConfig:
    """Default configuration for ``robot``: every field a formula of its mass, inertia and h0
    (``prefix``: name prefix of the robot inside a larger ``model``)."""
    model = model if model is not None else robot.compile()
    jm = joint_map(model, robot, prefix)
    inertia, _ = inertia_and_feet(model, robot, jm)
    h0 = robot.stand_height
    scale = math.sqrt(h0 / 0.3)  # equal Froude number: period ∝ √(leg length)
    trot = 0.30 * scale
    return ControllerConfig(
        mass_kg=float(model.body_subtreemass[jm.root_body]),
        inertia_kg_m2=(float(inertia[0]), float(inertia[1]), float(inertia[2])),
        stand_height_m=h0,
        foot_radius_m=robot.foot_radius,
        timings={
            "walk": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "run": GaitTiming(period_s=trot, duty=0.5, swing_height_m=0.25 * h0),
            "backward": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "spin": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            # event-driven (see hop_*): a hop in place, apex 0.12 h0
            "jump": GaitTiming(
                period_s=0.0, duty=1.0, swing_height_m=0.0, hop_apex=0.12, hop_crouch=0.88, hop_retract=0.95
            ),
            # Laikago sets the leap's envelope (benchmarks/motion/leap_envelope.py, 10 s each, seed 0): at
            # apex 0.6 it fell at every take-off speed tried (0.5, 0.7, 1.0 m/s), where A1 and Spirit40 held
            # 0.6 at all three; at 0.3 with crouch 0.8 all three hold 0.7 m/s at seeds 0, 1 and 2 (1.0 m/s
            # fells A1 and Laikago); the feet tucked higher than the jump's
            "leap": GaitTiming(
                period_s=0.0, duty=1.0, swing_height_m=0.0, hop_apex=0.3, hop_crouch=0.8, hop_retract=0.8
            ),
            # the hurdles' wider ditches and taller bars: 1.0 m/s at apex 1.0, crouch 0.75, held by A1 and
            # Spirit40 at seeds 0, 1, 2 (every foot up to 0.28-0.32 m on the expert); at apex 0.6 the Go2
            # clips' feet cleared 0.2 m bars over 5-6 cm only, at 1.0 over 12 cm (A1) and 26 cm (Spirit40;
            # benchmarks/motion/hurdle_windows.py). 1.2 m/s fell A1 at apex 0.8 and 1.0, 1.5 and 2.0 m/s
            # both at their first landing; Laikago fell at apex 0.6 at every speed (leap_envelope)
            "high_leap": GaitTiming(
                period_s=0.0, duty=1.0, swing_height_m=0.0, hop_apex=1.0, hop_crouch=0.75, hop_retract=0.8
            ),
            "crawl": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.15 * h0),
            "fast_run": GaitTiming(period_s=FAST_RUN_PERIOD * trot, duty=0.45, swing_height_m=0.25 * h0),
            "turn_left": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "turn_right": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "side_left": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "side_right": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            "spin_cw": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.2 * h0),
            # 0.6 h0 (A1 → Go2: ≈ 0.17 m); at 0.8 h0 A1 and Laikago fell within 1.3 s and Spirit40 wound a
            # knee past 2π
            "high_step": GaitTiming(period_s=trot, duty=0.6, swing_height_m=0.6 * h0),
            "flying_trot": GaitTiming(period_s=FAST_RUN_PERIOD * trot, duty=0.45, swing_height_m=0.25 * h0),
            # A1 at 0.8 m/s: duty 0.5 and 0.8 of the trot period ran straight (vy 0.01 m/s); 0.48 h0 fell
            # (period 0.8) or slid sideways (period 1.0); duty 0.55 peaked at 0.254 m on Go2, 0.5 at 0.232
            "fast_crawl": GaitTiming(period_s=0.8 * trot, duty=0.5, swing_height_m=0.08 * h0),
        },
        raibert_gain_s=math.sqrt(h0 / G),
        hop_takeoff_speed_mps=math.sqrt(2.0 * G * 0.12 * h0),  # the jump's (hop_shape sets each hop gait's)
    )
