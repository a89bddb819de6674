"""Settings of the batched simulator and the one factory per training stage.

Follow a setting from here to the ``MjModel``: ``foot_friction_range`` is sampled per episode in
:meth:`~quadinspect.sim.batch.BatchedSim.reset`, travels through
:attr:`~quadinspect.sim.shared.SimArrays.foot_friction` and is written onto each env's own model by
:meth:`~quadinspect.sim.envgroup.EnvGroup.reset` (``set_model_foot_friction``); ``pd`` and ``physics``
are applied when :class:`~quadinspect.sim.envgroup.EnvGroup` compiles an env's model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quadinspect.robots.go2 import PDConfig
from quadinspect.sim.scene import PhysicsConfig
from quadinspect.sim.world import SITE_FRICTION

__all__ = [
    "PRIMITIVE_FRICTION_RANGE",
    "SITE_FRICTION",
    "SKILL_FRICTION_RANGE",
    "SimConfig",
    "primitive_sim_config",
    "site_sim_config",
    "skill_sim_config",
]

PRIMITIVE_FRICTION_RANGE: tuple[float, float] = (0.4, 1.0)
"""Foot friction sampled per episode at the primitive level (paper Sec. III)."""
SKILL_FRICTION_RANGE: tuple[float, float] = (0.2, 0.7)
"""Foot friction sampled per episode in the modular scenarios (paper Sec. III.A)."""


@dataclass(kw_only=True)
class SimConfig:
    """Batched simulator settings (paper Sec. III: PD 500 Hz, policy 100 Hz)."""

    num_envs: int = 64
    """Number of environments."""
    substeps: int = 5
    """Physics steps per policy step: 5 × 2 ms = 100 Hz policy."""
    num_workers: int = -1
    """Processes that step envs, this one included: -1 = one per CPU core; 0 or 1 = all in this process."""
    foot_friction_range: tuple[float, float] = PRIMITIVE_FRICTION_RANGE
    """Foot friction sampled per episode, U(lo, hi): 0.4–1.0 primitive, 0.2–0.7 skill, 0.7 site."""
    max_joint_vel_radps: float = 60.0
    """Joint speed (rad/s) beyond which an env counts as diverged (Go2 motors top out near 30)."""
    max_root_vel_mps: float = 20.0
    """Root linear speed (m/s) beyond which an env counts as diverged."""
    seed: int = 0
    """Seed of the friction sampling."""
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    pd: PDConfig = field(default_factory=PDConfig)


def primitive_sim_config(num_envs: int = 64) -> SimConfig:
    """Primitive level (paper Sec. III): foot friction U(0.4, 1.0) per episode, plane ground."""
    return SimConfig(num_envs=num_envs, foot_friction_range=PRIMITIVE_FRICTION_RANGE)


def skill_sim_config(num_envs: int = 64) -> SimConfig:
    """Skill level (Sec. III.A): friction sampled from 0.2–0.7 in the modular scenarios."""
    return SimConfig(num_envs=num_envs, foot_friction_range=SKILL_FRICTION_RANGE)


def site_sim_config(num_envs: int = 1) -> SimConfig:
    """Inspection on the highway site (Sec. III.A): friction 0.7."""
    return SimConfig(num_envs=num_envs, foot_friction_range=(SITE_FRICTION, SITE_FRICTION))
