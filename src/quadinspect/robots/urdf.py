"""Load a quadruped URDF into MuJoCo as a floating-base robot (the recipe of ../shared/facts.md).

MuJoCo's URDF importer gets four things wrong for the expert robots, fixed here in one place:
it welds the root link to the world (we add a free joint), it fuses links on fixed joints into their
parents (``fusestatic = False`` keeps the toe bodies that are the foot keypoints), it rejects
zero-mass/zero-inertia links (``boundmass``/``boundinertia``, ``balanceinertia``), and it creates no
actuators (we add one PD position actuator per joint). Robot geoms collide with the world only: with
self-collision on, Laikago's leg meshes intersect its chassis and it is thrown into the air.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco

from quadinspect.errors import QuadinspectError
from quadinspect.robots.spec import ROBOT_CONAFFINITY, ROBOT_CONTYPE, ROBOT_GEOM_GROUP


@dataclass(kw_only=True)
class ActuatorConfig:
    """Joint PD law of an imported robot, run by MuJoCo position actuators at every physics step.

    The actuators have no control range: a controller adds a feed-forward torque ``tau`` by sending
    ``ctrl = q_des + tau / kp`` (force = kp (ctrl - q) - kd qdot, clamped to the motor limit).
    """

    kp: float
    """Proportional gain (N m / rad)."""
    kd: float
    """Derivative gain (N m s / rad)."""
    armature: float = 0.01
    """Reflected rotor inertia added to every leg joint (kg m²); URDFs carry none, and without it
    the lightest links (toes, 0.06 kg) make the PD loop stiff at 500 Hz."""
    default_effort: float = 20.0
    """Torque limit (N m) for joints whose URDF gives no ``effort``."""


def _sanitize_urdf(text: str, path: Path) -> str | None:
    """Return a repaired URDF text, or None when nothing needs repair.

    Repairs: repeated ``<axis>`` inside a ``<joint>`` (``spirit40newer.urdf``) — MuJoCo rejects it;
    the first one is kept (all copies agree in the shipped files).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise QuadinspectError(f"{path}: not a readable URDF ({e})") from e
    changed = False
    for joint in root.iter("joint"):
        axes = joint.findall("axis")
        for extra in axes[1:]:
            joint.remove(extra)
            changed = True
    return ET.tostring(root, encoding="unicode") if changed else None


def load_urdf_spec(
    path: str | Path,
    *,
    joints: Sequence[str],
    actuator: ActuatorConfig,
    joint_ranges: Mapping[str, tuple[float, float]] | None = None,
) -> mujoco.MjSpec:
    """A URDF as an MjSpec: free joint on the root link, one PD actuator per name in ``joints``
    (in that order), collision geoms only, robot geoms colliding with the world but not themselves.

    ``joint_ranges`` overrides (or adds) joint limits by joint name (rad).
    """
    path = Path(path)
    spec = _parse(path)
    root = spec.worldbody.first_body()
    if root is None:
        raise QuadinspectError(f"{path}: URDF has no links")
    root.add_freejoint()
    _keep_collision_geoms(spec)
    by_name = _joints_by_name(spec, path, joints, joint_ranges or {})
    for name in joints:
        _add_pd_actuator(spec, by_name[name], actuator)
    return spec


def _parse(path: Path) -> mujoco.MjSpec:
    """The URDF (repaired if needed) as an MjSpec with the compiler settings that fix MuJoCo's URDF
    import (see the module docstring) and mesh files resolved against the URDF's folder."""
    if not path.is_file():
        raise QuadinspectError(f"{path}: URDF file not found")
    text = path.read_text()
    repaired = _sanitize_urdf(text, path)
    try:
        spec = mujoco.MjSpec.from_string(repaired) if repaired is not None else mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise QuadinspectError(f"{path}: MuJoCo cannot parse this URDF ({e})") from e
    c = spec.compiler
    c.fusestatic = False
    c.balanceinertia = True
    c.boundmass = 1e-3
    c.boundinertia = 1e-6
    c.discardvisual = True
    for mesh in spec.meshes:  # resolve against the URDF's folder whatever the working directory
        if mesh.file and not Path(mesh.file).is_absolute():
            mesh.file = str(path.parent / mesh.file)
    return spec


def _keep_collision_geoms(spec: mujoco.MjSpec) -> None:
    """Drop visual-only geoms and the meshes nothing uses; robot geoms collide with the world only."""
    for geom in list(spec.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:  # visual-only
            spec.delete(geom)
    used = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
        geom.group = ROBOT_GEOM_GROUP


def _joints_by_name(
    spec: mujoco.MjSpec, path: Path, joints: Sequence[str], joint_ranges: Mapping[str, tuple[float, float]]
) -> dict[str, mujoco.MjsJoint]:
    """The spec's named joints, after checking ``joints`` exist and applying ``joint_ranges`` (rad)."""
    by_name = {j.name: j for j in spec.joints if j.name}
    missing = [n for n in joints if n not in by_name]
    if missing:
        raise QuadinspectError(f"{path}: joints {missing} not found (file has {sorted(by_name)})")
    for name, (lo, hi) in joint_ranges.items():
        if name not in by_name:
            raise QuadinspectError(f"{path}: joint range given for unknown joint {name!r}")
        by_name[name].range = [lo, hi]
        by_name[name].limited = mujoco.mjtLimited.mjLIMITED_TRUE
    return by_name


def _add_pd_actuator(spec: mujoco.MjSpec, j: mujoco.MjsJoint, actuator: ActuatorConfig) -> None:
    """A position actuator on joint ``j`` with ``actuator``'s gains, clamped to the URDF effort."""
    j.armature = actuator.armature
    effort = float(j.actfrcrange[1]) if j.actfrcrange[1] > 0 else actuator.default_effort
    act = spec.add_actuator()
    act.name = j.name
    act.target = j.name
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_position(kp=actuator.kp, kv=actuator.kd)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-effort, effort]
    j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE  # the actuator clamps; avoid a second clamp


def urdf_total_mass(path: str | Path) -> float:
    """Sum of the ``<inertial><mass>`` values of a URDF (kg), read without compiling it."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise QuadinspectError(f"{path}: not a readable URDF ({e})") from e
    total = 0.0
    for m in root.iter("mass"):
        try:
            total += float(m.get("value", "0"))
        except ValueError as e:
            raise QuadinspectError(f"{path}: bad <mass value={m.get('value')!r}>") from e
    return total


def urdf_joint_ranges(path: str | Path, joints: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Joint limits (rad) of the named joints as written in a URDF's ``<limit lower upper>``."""
    path = Path(path)
    root = ET.parse(path).getroot()
    out: dict[str, tuple[float, float]] = {}
    for joint in root.iter("joint"):
        name = joint.get("name")
        lim = joint.find("limit")
        if name in joints and lim is not None and lim.get("lower") is not None:
            out[name] = (float(lim.get("lower")), float(lim.get("upper")))
    missing = [n for n in joints if n not in out]
    if missing:
        raise QuadinspectError(f"{path}: no <limit lower/upper> for joints {missing}")
    return out
