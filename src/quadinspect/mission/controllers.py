"""The controller interface of the mission runner and the registry of controllers by name.

A controller drives one robot toward a target point (paper Sec. II.C.2: the command is a target
position in the horizontal plane and a desired speed). Every 10 ms (one policy step) the runner hands
it an :class:`Observation` and a :class:`Command` and it returns 12 joint targets in canonical order
(FL, FR, RL, RR × hip, thigh, calf), written to the robot's PD position actuators and held for the
next policy step. The runner has no special case for any controller.

Registration is a plain dict, :data:`CONTROLLERS`, of name → factory; :func:`register_controller`
adds one (the learned Go2 policy registers itself there). A factory takes the ``--model`` path (or
None) and returns a fresh controller.

Model-based controllers (the experts) may read their own robot's simulator state through the
:class:`MissionSim` handle given to :meth:`Controller.reset` — that is proprioception plus foot
contacts, what their model-based law needs — but never the world's geometry: they are blind, as the
paper's baselines. Scripted test controllers also use the handle (to teleport or to break things).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.robots.spec import JointMap, RobotSpec
from quadinspect.rotations import yaw_of_quat
from quadinspect.sim.sensors import SensorConfig
from quadinspect.sim.world import World


@dataclass(kw_only=True)
class Command:
    """What the robot is asked to do (paper Sec. II.C.2)."""

    target_xy: np.ndarray
    """[2] target position in the world's horizontal plane (m)."""
    speed: float
    """Desired speed toward the target (m/s)."""


@dataclass(kw_only=True)
class Observation:
    """What a controller sees at one policy step; arrays are views the runner refreshes, copy to keep."""

    t: float
    """Simulated time (s)."""
    root_pos: np.ndarray
    """[3] base position, world frame (m)."""
    root_quat: np.ndarray
    """[4] base orientation, wxyz."""
    lin_vel: np.ndarray
    """[3] base linear velocity, world frame (m/s)."""
    ang_vel: np.ndarray
    """[3] base angular velocity, base frame (rad/s)."""
    joint_pos: np.ndarray
    """[12] joint angles, canonical order (rad)."""
    joint_vel: np.ndarray
    """[12] joint velocities, canonical order (rad/s)."""
    sensors: dict[str, np.ndarray] = field(default_factory=dict)
    """Exteroception the controller asked for (``height_map``, ``depth``, ``rays``); empty when blind."""


@dataclass
class MissionSim:
    """The simulator the runner owns, handed to :meth:`Controller.reset`."""

    model: mujoco.MjModel
    data: mujoco.MjData
    robot: RobotSpec
    jmap: JointMap
    world: World
    policy_dt_s: float
    """Duration of one policy step (s): one :meth:`Controller.act` call."""


@runtime_checkable
class Controller(Protocol):
    """What the mission runner drives. ``robot`` says which robot to build; ``sensors`` which
    exteroception to compute each step (None: blind)."""

    robot: RobotSpec
    sensors: SensorConfig | None

    def reset(self, sim: MissionSim) -> None:
        """Start over from the robot's current (respawned) state."""
        ...

    def act(self, obs: Observation, command: Command) -> np.ndarray:
        """[12] joint targets (canonical order, rad) for the next policy step."""
        ...


ControllerFactory = Callable[[Path | None], Controller]
"""Builds a controller; the argument is the ``--model`` path (a user URDF, a checkpoint) or None."""


@dataclass(kw_only=True)
class ExpertConfig:
    """The model-based expert as a mission controller (blind, as the paper's baselines)."""

    max_yaw_rate_radps: float = 1.0
    """Yaw-rate limit of the waypoint driver (rad/s)."""
    yaw_gain_per_s: float = 2.0
    """Yaw rate per radian of heading error (1/s)."""
    turn_in_place_rad: float = 0.9
    """Heading error (rad) above which the robot turns on the spot instead of walking."""
    slow_radius_m: float = 0.6
    """Distance (m) inside which the speed ramps down toward the target."""
    speed_limit_mps: float | None = None
    """Cap on the commanded speed (m/s); None passes the mission's speed command (paper: 2 m/s)."""


class ExpertController:
    """:class:`~quadinspect.motion.controller.LocomotionController` steered by
    :func:`~quadinspect.mission.goto.go_to`, both run once per policy step (100 Hz)."""

    sensors: SensorConfig | None = None

    def __init__(self, robot: RobotSpec, config: ExpertConfig | None = None) -> None:
        self.robot = robot
        self.cfg = config or ExpertConfig()
        self._loco = None
        self._sim: MissionSim | None = None

    def reset(self, sim: MissionSim) -> None:
        from quadinspect.motion.controller import LocomotionController, release_ctrl_limits
        from quadinspect.motion.controller_config import controller_config

        self._sim = sim
        substeps = max(1, int(round(sim.policy_dt_s / sim.model.opt.timestep)))
        if self._loco is None:
            cfg = controller_config(self.robot, sim.model)
            # One control update per policy step: walked Go2 and A1 to a waypoint as well as 250 Hz
            # did (flat, 1.5 m/s) at 2.3x the speed; the PD itself still runs every physics step.
            cfg.decimation = substeps
            release_ctrl_limits(sim.model, sim.jmap)  # this controller's sim: its setpoints carry torque
            self._loco = LocomotionController(sim.model, sim.data, self.robot, cfg, jmap=sim.jmap)
        else:
            self._loco.reset()
        self._substeps = substeps

    def act(self, obs: Observation, command: Command) -> np.ndarray:
        from quadinspect.mission.goto import GoToConfig, go_to

        assert self._loco is not None and self._sim is not None, "reset() before act()"
        c = self.cfg
        speed = command.speed if c.speed_limit_mps is None else min(command.speed, c.speed_limit_mps)
        goto = GoToConfig(
            max_speed_mps=speed,
            max_yaw_rate_radps=c.max_yaw_rate_radps,
            yaw_gain_per_s=c.yaw_gain_per_s,
            turn_in_place_rad=c.turn_in_place_rad,
            slow_radius_m=c.slow_radius_m,
            reached_radius_m=0.0,  # the runner decides what "reached" is; keep walking until it does
        )
        cmd, _ = go_to(obs.root_pos[:2], yaw_of_quat(obs.root_quat), command.target_xy, goto)
        self._loco.set_command(cmd)
        # The controller recomputes on the first of every `decimation` updates and copies after:
        # calling it once per physics step of the policy step keeps its counter aligned.
        for _ in range(self._substeps):
            self._loco.update()
        return self._sim.data.ctrl[self._sim.jmap.actuator].copy()


def _expert(name: str) -> ControllerFactory:
    def make(model_path: Path | None) -> Controller:
        from quadinspect.robots.experts import get_robot

        return ExpertController(get_robot(name, model_path))

    return make


def _skill(model_path: Path | None) -> Controller:
    from quadinspect.mission.learned import make_skill_controller  # torch only when asked for

    return make_skill_controller(model_path)


CONTROLLERS: dict[str, ControllerFactory] = {
    "a1": _expert("a1"),
    "laikago": _expert("laikago"),
    "spirit40": _expert("spirit40"),
    "max": _expert("max"),  # user-supplied URDF: --model path/to/max.urdf
    "go2-expert": _expert("go2"),
    "go2-skill": _skill,  # the learned Go2 skill policy: --model SKILL.pt (mission/learned.py)
}
"""Controller name → factory. Extend with :func:`register_controller`."""

TAKES_MODEL: set[str] = {"max", "go2-skill"}
"""Controllers whose factory reads ``--model`` (the others refuse one)."""


def register_controller(
    name: str, factory: ControllerFactory, *, replace: bool = False, takes_model: bool = False
) -> None:
    """Make ``factory`` available as ``--controller NAME`` (``takes_model``: it reads ``--model``)."""
    if name in CONTROLLERS and not replace:
        raise QuadinspectError(f"controller {name!r} is already registered")
    CONTROLLERS[name] = factory
    if takes_model:
        TAKES_MODEL.add(name)
    else:
        TAKES_MODEL.discard(name)


def make_controller(name: str, model_path: Path | None = None) -> Controller:
    """A fresh controller registered as ``name``."""
    if name not in CONTROLLERS:
        raise QuadinspectError(f"--controller: unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](model_path)
