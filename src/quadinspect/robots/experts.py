"""The expert robots whose gaits the Go2 imitates (paper Sec. II.A.1, Fig. 3).

A1 and Laikago are the paper's experts; their URDFs ship in the ``pybullet`` wheel
(``pybullet_data``). The paper's third expert, Tencent MAX, is MIT-licensed but on no package
registry, so it is supported as a user-supplied URDF (:func:`max_robot`) and Ghost Robotics Spirit40
(``pybullet_data/quadruped/spirit40newer.urdf``) ships in its place.

Each file orders and names its joints differently (A1 FR, FL, RR, RL; MAX FR, FL, HR, HL with
``joint_FR1``…), so every spec maps its joints into the canonical order FL, FR, RL, RR × (hip, thigh,
calf) by name. The facts of each robot (:class:`ExpertFacts`) are asserted against the compiled model
in ``tests/robots/test_experts.py``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import mujoco

from quadinspect.errors import QuadinspectError
from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import LEGS, RobotSpec
from quadinspect.robots.urdf import ActuatorConfig, load_urdf_spec, urdf_joint_ranges, urdf_total_mass

EXPERT_ROBOTS: tuple[str, ...] = ("a1", "laikago", "spirit40")
"""The experts shipped by default (model files from registry packages)."""
ROBOT_NAMES: tuple[str, ...] = ("go2", "a1", "laikago", "spirit40", "max")
"""Every name :func:`get_robot` knows; ``max`` needs a user-supplied URDF."""

KP_PER_KG = 6.0
"""Joint PD stiffness per kg of robot mass (N m / rad / kg): kp = 6 m held every expert's stance in
the sketch of facts.md; the stance load is carried by the controller's feed-forward torque."""
KD_PER_KG = 0.12
"""Joint PD damping per kg of robot mass (N m s / rad / kg)."""


@dataclass(frozen=True, kw_only=True)
class ExpertFacts:
    """Facts about an expert robot's model file, checked against the compiled model by the tests."""

    mass: float
    """Total mass (kg)."""
    file_leg_order: tuple[str, ...]
    """Leg order of the joints in the file, in the file's own leg names."""
    axes: tuple[tuple[float, float, float], ...]
    """12 joint axes in the base frame at the zero pose, canonical order."""
    joint_ranges: tuple[tuple[float, float], ...]
    """12 joint limits (rad), canonical order."""
    thigh_length: float
    """Hip-flexion axis to knee axis (m)."""
    calf_length: float
    """Knee axis to foot centre (m)."""
    hip_x: tuple[float, float]
    """Base-frame x (m) of the front and rear hip (abduction) joints."""
    hip_y: float
    """Base-frame |y| (m) of the hip joints."""
    zero_pose: str
    """What the legs look like with every joint at 0 (why stand poses differ)."""


def pybullet_data_dir() -> Path:
    """Folder of the model files shipped with the ``pybullet`` wheel (no download)."""
    try:
        import pybullet_data
    except ModuleNotFoundError as e:  # pragma: no cover - pybullet is a hard dependency
        raise QuadinspectError("the pybullet package is not installed; run scripts/setup.sh") from e
    return Path(pybullet_data.getDataPath())


def _load(path: Path, joints: tuple[str, ...], ranges: dict[str, tuple[float, float]] | None = None) -> mujoco.MjSpec:
    """URDF → MjSpec with PD gains scaled by the robot's mass (see :data:`KP_PER_KG`)."""
    mass = urdf_total_mass(path)
    act = ActuatorConfig(kp=KP_PER_KG * mass, kd=KD_PER_KG * mass)
    return load_urdf_spec(path, joints=joints, actuator=act, joint_ranges=ranges)


def _ax(*v: float) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


X, Y, NX, NY = _ax(1, 0, 0), _ax(0, 1, 0), _ax(-1, 0, 0), _ax(0, -1, 0)

# --- Unitree A1 (pybullet_data/a1/a1.urdf) -------------------------------------------------------

_A1_JOINTS = tuple(f"{leg}_{seg}_joint" for leg in LEGS for seg in ("hip", "upper", "lower"))
A1_FACTS = ExpertFacts(
    mass=12.458,
    file_leg_order=("FR", "FL", "RR", "RL"),
    axes=(X, Y, Y) * 4,
    joint_ranges=((-0.802851455917, 0.802851455917), (-1.0471975512, 4.18879020479), (-2.69653369433, -0.916297857297))
    * 4,
    thigh_length=0.2,
    calf_length=0.2,
    hip_x=(0.183, -0.183),
    hip_y=0.047,
    zero_pose="legs straight down",
)


def a1_robot() -> RobotSpec:
    """Unitree A1 from ``pybullet_data/a1/a1.urdf`` (floating base; the file alone welds it)."""
    path = pybullet_data_dir() / "a1" / "a1.urdf"
    return RobotSpec(
        name="a1",
        load_spec=functools.partial(_load, path, _A1_JOINTS),
        root_body="trunk",
        joint_names=_A1_JOINTS,
        foot_bodies=tuple(f"{leg}_toe" for leg in LEGS),
        hip_bodies=tuple(f"{leg}_hip" for leg in LEGS),
        stand_pose=(0.0, 0.9, -1.8) * 4,
        stand_height=0.269,  # feet straight under the hips: 2 · 0.2 cos(0.9) + toe radius 0.02
        foot_radius=0.02,
        source="pybullet: pybullet_data/a1/a1.urdf",
    )


# --- Laikago (pybullet_data/laikago/laikago_toes_zup.urdf) ---------------------------------------

_LAIKAGO_JOINTS = tuple(
    f"{leg}_{seg}"
    for leg in LEGS
    for seg in ("hip_motor_2_chassis_joint", "upper_leg_2_hip_motor_joint", "lower_leg_2_upper_leg_joint")
)
_LAIKAGO_RANGES = ((-0.873, 1.0472), (-1.3, 3.4), (-2.164, 0.0))
LAIKAGO_FACTS = ExpertFacts(
    mass=25.567,
    file_leg_order=("FR", "FL", "RR", "RL"),
    # Abduction axes are mirrored: +x on the left legs, −x on the right (same angle = same side out).
    axes=(X, Y, Y, NX, Y, Y, X, Y, Y, NX, Y, Y),
    joint_ranges=_LAIKAGO_RANGES * 4,
    thigh_length=0.253,
    calf_length=0.251,
    hip_x=(0.199095, -0.238195),
    hip_y=0.0817145,
    zero_pose="legs pre-bent (knee forward of the hip-foot line by the link geometry)",
)


def _laikago_spec() -> mujoco.MjSpec:
    # The z-up file has the real inertias but 'continuous' joints; the limits file has the limits but
    # zero inertias and a y-up chassis. Same joint names and angle zeros: take the limits from it.
    folder = pybullet_data_dir() / "laikago"
    ranges = urdf_joint_ranges(folder / "laikago_toes_limits.urdf", _LAIKAGO_JOINTS)
    return _load(folder / "laikago_toes_zup.urdf", _LAIKAGO_JOINTS, ranges)


def laikago_robot() -> RobotSpec:
    """Unitree Laikago from ``pybullet_data/laikago/laikago_toes_zup.urdf`` with the joint limits of
    ``laikago_toes_limits.urdf`` (motion_imitation's rest pose as stand pose)."""
    return RobotSpec(
        name="laikago",
        load_spec=_laikago_spec,
        root_body="chassis",
        joint_names=_LAIKAGO_JOINTS,
        foot_bodies=tuple(f"toe{leg}" for leg in LEGS),
        hip_bodies=tuple(f"{leg}_hip_motor" for leg in LEGS),
        # motion_imitation's INIT_MOTOR_ANGLES (0, 0.67, −1.25) plus its JOINT_OFFSETS (0, −0.6, 0.66).
        stand_pose=(0.0, 0.07, -0.59) * 4,
        stand_height=0.486,  # toe centres 0.456 below the chassis origin + toe radius 0.03
        foot_radius=0.03,
        source="pybullet: pybullet_data/laikago/laikago_toes_zup.urdf (+ limits of laikago_toes_limits.urdf)",
    )


# --- Ghost Robotics Spirit40 (pybullet_data/quadruped/spirit40newer.urdf) ------------------------

_SPIRIT_JOINTS = tuple(f"{leg}_{seg}_joint" for leg in LEGS for seg in ("hip", "upper", "lower"))
SPIRIT40_FACTS = ExpertFacts(
    mass=12.366,
    file_leg_order=("FR", "FL", "RR", "RL"),
    axes=(X, Y, Y) * 4,
    joint_ranges=((-0.707, 0.707), (-6.28318530718, 6.28318530718), (0.0, 3.14159265359)) * 4,
    thigh_length=0.206,
    calf_length=0.206,
    hip_x=(0.2263, -0.2263),
    hip_y=0.07,
    zero_pose="legs folded flat: thigh points backward, calf forward (knee angle 0…π)",
)


def spirit40_robot() -> RobotSpec:
    """Ghost Robotics Spirit40 from ``pybullet_data/quadruped/spirit40newer.urdf`` (the shipped third
    expert, in place of MAX; its repeated ``<axis>`` element is dropped on load)."""
    path = pybullet_data_dir() / "quadruped" / "spirit40newer.urdf"
    return RobotSpec(
        name="spirit40",
        load_spec=functools.partial(_load, path, _SPIRIT_JOINTS),
        root_body="trunk",
        joint_names=_SPIRIT_JOINTS,
        foot_bodies=tuple(f"{leg}_toe" for leg in LEGS),
        hip_bodies=tuple(f"{leg}_hip" for leg in LEGS),
        stand_pose=(0.0, -0.7, 1.4) * 4,
        stand_height=0.285,  # feet under the hips: 2 · 0.206 sin(0.7) + toe radius 0.02
        foot_radius=0.02,
        source="pybullet: pybullet_data/quadruped/spirit40newer.urdf",
    )


# --- Tencent MAX (user-supplied URDF) ------------------------------------------------------------

_MAX_LEG = {"FL": "FL", "FR": "FR", "RL": "HL", "RR": "HR"}
_MAX_JOINTS = tuple(f"joint_{_MAX_LEG[leg]}{k}" for leg in LEGS for k in (1, 2, 3))
MAX_FACTS = ExpertFacts(
    mass=13.004,
    file_leg_order=("FR", "FL", "HR", "HL"),
    axes=(X, NY, NY) * 4,
    joint_ranges=(
        (-0.697, 0.872),
        (-4.3633, 1.2217),
        (-2.4496, 2.544),
        (-0.872, 0.697),
        (-4.3633, 1.2217),
        (-2.4496, 2.544),
        (-0.697, 0.872),
        (-4.3633, 1.2217),
        (-2.3995, 2.5855),
        (-0.872, 0.697),
        (-4.3633, 1.2217),
        (-2.3995, 2.5855),
    ),
    thigh_length=0.2115,
    calf_length=0.24,
    hip_x=(0.195, -0.195),
    hip_y=0.06,
    zero_pose="legs straight down",
)


def max_robot(urdf_path: str | Path) -> RobotSpec:
    """Tencent MAX from a user-supplied ``max.urdf`` (MIT; not on any registry, never shipped).

    Knee wheels sit on fixed joints and stay inert; the referenced visual meshes are not needed.
    """
    path = Path(urdf_path).expanduser()
    if not path.is_file():
        raise QuadinspectError(f"{path}: MAX URDF not found (pass the path to max.urdf with --model)")
    return RobotSpec(
        name="max",
        load_spec=functools.partial(_load, path, _MAX_JOINTS),
        root_body="body",
        joint_names=_MAX_JOINTS,
        foot_bodies=tuple(f"link_{_MAX_LEG[leg]}4" for leg in LEGS),
        hip_bodies=tuple(f"link_{_MAX_LEG[leg]}1" for leg in LEGS),
        # Feet straight under the hips at 0.30 m (2-link IK with thigh 0.2115, calf 0.24; axes are −y).
        stand_pose=(0.0, -0.92, 1.69) * 4,
        stand_height=0.325,
        foot_radius=0.025,
        source=f"user-supplied: {path}",
    )


EXPERT_FACTS: dict[str, ExpertFacts] = {
    "a1": A1_FACTS,
    "laikago": LAIKAGO_FACTS,
    "spirit40": SPIRIT40_FACTS,
    "max": MAX_FACTS,
}


def check_model_flag(robot: str, model_path: str | Path | None) -> None:
    """For commands about one robot: a ``--model`` given for a shipped robot would be ignored silently."""
    if model_path is not None and robot.strip().lower() != "max":
        raise QuadinspectError(
            f"--model {model_path}: only the user-supplied robot max takes a model file; {robot!r} is shipped"
        )


def get_robot(name: str, model_path: str | Path | None = None) -> RobotSpec:
    """The robot spec called ``name`` (one of :data:`ROBOT_NAMES`).

    ``model_path`` is the URDF for robots that are not shipped (``max``); it is ignored otherwise.
    """
    key = name.strip().lower()
    if model_path is not None and not Path(model_path).is_file():
        raise QuadinspectError(f"--model {model_path}: model file not found")
    if key == "max":
        if model_path is None:
            raise QuadinspectError("robot 'max' is user-supplied: pass the path to its max.urdf (--model)")
        return max_robot(model_path)
    factories = {"go2": go2_robot, "a1": a1_robot, "laikago": laikago_robot, "spirit40": spirit40_robot}
    if key not in factories:
        raise QuadinspectError(f"unknown robot {name!r}; choose one of {', '.join(ROBOT_NAMES)}")
    return factories[key]()
