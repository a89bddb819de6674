"""Build a MuJoCo model from a :class:`~quadinspect.sim.world.World` and a robot.

The robot's own MjSpec is the starting point and the world is added to its worldbody: terrain as a
plane or an hfield geom, obstacles as box/capsule/cylinder geoms in geom group
:data:`OBSTACLE_GEOM_GROUP`. World geoms collide with the robot only (never with each other), which
keeps the broad phase small.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import WORLD_CONAFFINITY, WORLD_CONTYPE, RobotSpec
from quadinspect.sim.world import World

TERRAIN_GEOM_GROUP = 0
"""Geom group of the plane / heightfield."""
OBSTACLE_GEOM_GROUP = 1
"""Geom group of obstacles; the ray sensors cast against this group only (terrain is ray-marched)."""

_KINDS = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
}


@dataclass(kw_only=True)
class PhysicsConfig:
    """Physics options shared by every scene."""

    timestep_s: float = 0.002
    """Physics (and PD) step in seconds: 500 Hz as in the paper."""
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    """Friction cone; pyramidal measured ~13% faster than elliptic here with no loss of stability."""
    integrator: Literal["euler", "rk4", "implicit", "implicitfast"] = "implicitfast"
    """Implicit in velocity, so the PD damping term stays stable at 500 Hz."""
    iterations: int = 20
    """Constraint solver iterations; values below ~10 made the robot diverge (facts.md)."""
    ls_iterations: int = 10
    """Line-search iterations of the Newton solver."""
    contact_timeconst_s: float = 0.005
    """Contact stiffness as MuJoCo's solref time constant (s), on robot and world geoms. MuJoCo's
    default 0.02 let trotting Go2 feet sink 2.8 mm on average, 14.5 mm at peak; 0.005 (2.5 physics
    steps, above the 2-step stability bound) gives -0.6 / 3.4 mm at the same speed
    (tests/sim/test_batch.py::test_trotting_feet_barely_penetrate_the_ground)."""


def build_spec(
    world: World,
    robot: RobotSpec | None = None,
    *,
    foot_friction: float | None = None,
    physics: PhysicsConfig | None = None,
    foot_sensors: bool = False,
) -> mujoco.MjSpec:
    """World + robot as an (uncompiled) MjSpec; see :func:`build_model`."""
    robot = robot or go2_robot()
    physics = physics or PhysicsConfig()
    spec = robot.load_spec()
    spec.option.timestep = physics.timestep_s
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{physics.cone.upper()}")
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{physics.integrator.upper()}")
    spec.option.iterations = physics.iterations
    spec.option.ls_iterations = physics.ls_iterations
    spec.option.impratio = 1.0  # impratio only matters for elliptic cones
    for g in spec.geoms:  # the robot's colliding geoms
        if g.contype:
            g.solref = [physics.contact_timeconst_s, 1.0]
    _add_terrain(spec, world, physics.contact_timeconst_s)
    for i, ob in enumerate(world.obstacles):
        g = spec.worldbody.add_geom()
        g.name = f"obstacle_{i}"
        g.type = _KINDS[ob.kind]
        g.size = list(ob.size) + [0.0] * (3 - len(ob.size))
        g.pos = list(ob.pos)
        g.quat = list(ob.quat)
        g.rgba = list(ob.rgba)
        _world_geom(g, world.friction, OBSTACLE_GEOM_GROUP, physics.contact_timeconst_s)
    if foot_friction is not None:
        set_spec_foot_friction(spec, robot, foot_friction)
    if foot_sensors:
        add_foot_sensors(spec, robot)
    return spec


def add_foot_sensors(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    """Append a trunk contact sensor, then per foot a contact sensor ('found': 1 if the body touches
    anything) and a frame position sensor; :data:`FOOT_SENSOR_DIM` values at the end of ``sensordata``:
    trunk contact, 4 foot contacts, then 4 × xyz.

    MuJoCo evaluates sensors at the start of each physics step, so after ``mj_step`` they describe the
    state one physics step (2 ms) before ``qpos`` — read in one slice instead of a Python contact loop.
    """
    for name in (robot.root_body, *robot.foot_bodies):
        s = spec.add_sensor()
        s.name = f"{name}_contact"
        s.type = mujoco.mjtSensor.mjSENS_CONTACT
        s.objtype = mujoco.mjtObj.mjOBJ_BODY
        s.objname = name
        s.intprm = [1, 0, 1]  # data = found, no reduction, one contact
    for name in robot.foot_bodies:
        s = spec.add_sensor()
        s.name = f"{name}_pos"
        s.type = mujoco.mjtSensor.mjSENS_FRAMEPOS
        s.objtype = mujoco.mjtObj.mjOBJ_XBODY
        s.objname = name


FOOT_SENSOR_DIM = 17
"""Values appended by :func:`add_foot_sensors` (trunk contact flag + 4 foot contact flags + 4 positions)."""


def build_model(
    world: World,
    robot: RobotSpec | None = None,
    *,
    foot_friction: float | None = None,
    physics: PhysicsConfig | None = None,
) -> mujoco.MjModel:
    """Compile ``robot`` (default Go2) standing in ``world`` into an MjModel.

    ``foot_friction`` overrides the sliding friction of the foot geoms; feet get contact priority so
    their friction, not the ground's, governs foot contacts (MuJoCo otherwise takes the max of the pair).
    """
    return build_spec(world, robot, foot_friction=foot_friction, physics=physics).compile()


def _world_geom(g: mujoco.MjsGeom, friction: float, group: int, timeconst: float) -> None:
    g.contype, g.conaffinity = WORLD_CONTYPE, WORLD_CONAFFINITY
    g.group = group
    g.friction = [friction, 0.005, 0.0001]
    g.solref = [timeconst, 1.0]


def _add_terrain(spec: mujoco.MjSpec, world: World, timeconst: float) -> None:
    hf = world.heightfield
    g = spec.worldbody.add_geom()
    g.name = "terrain"
    g.rgba = [0.55, 0.52, 0.45, 1.0]
    _world_geom(g, world.friction, TERRAIN_GEOM_GROUP, timeconst)
    if hf is None:
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0.0, 0.0, 1.0]  # infinite plane
        return
    h = hf.heights
    ny, nx = h.shape
    lo, hi = float(h.min()), float(h.max())
    span = max(hi - lo, 1e-3)
    sx, sy = hf.size
    field = spec.add_hfield()
    field.name = "terrain"
    field.nrow, field.ncol = ny, nx
    # MuJoCo hfield: elevation = pos.z + data * size[2]; data row i lies at y = -size[1] + 2 i size[1]/(nrow-1).
    field.size = [sx / 2.0, sy / 2.0, span, 1.0]
    field.userdata = ((h - lo) / span).astype(np.float32).ravel().tolist()
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = "terrain"
    g.pos = [hf.origin[0] + sx / 2.0, hf.origin[1] + sy / 2.0, lo]


def foot_geom_ids(model: mujoco.MjModel, robot: RobotSpec, prefix: str = "") -> np.ndarray:
    """Ids of the collision geoms attached to the robot's foot bodies."""
    ids = []
    for name in robot.foot_bodies:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + name)
        ids += [g for g in range(model.ngeom) if model.geom_bodyid[g] == b and model.geom_contype[g]]
    return np.array(ids, dtype=np.int64)


def set_spec_foot_friction(spec: mujoco.MjSpec, robot: RobotSpec, mu: float) -> None:
    """Give the foot geoms sliding friction ``mu`` and contact priority over the ground."""
    feet = set(robot.foot_bodies)
    for g in spec.geoms:
        parent = g.parent
        if parent is not None and parent.name in feet and g.contype:
            g.friction = [mu, g.friction[1], g.friction[2]]
            g.priority = 1


def set_model_foot_friction(model: mujoco.MjModel, foot_geoms: np.ndarray, mu: float) -> None:
    """Per-episode friction change on a compiled model (the foot geoms must carry priority 1)."""
    model.geom_friction[foot_geoms, 0] = mu
    model.geom_priority[foot_geoms] = 1
