"""The registry of modular scenarios: name → (parameter space, sampler, generator, passability check).

``make_scenario(kind, seed)`` is what training calls each episode: sample c from the space with the
seed, then generate the geometry (paper Sec. II.C.1: "the system randomly samples c from space C to
dynamically generate scenarios").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.terrain import cubes, holes, hurdles, rough
from quadinspect.terrain.base import GO2, Passability, RobotEnvelope, Scenario

__all__ = ["GO2", "SCENARIOS", "Passability", "RobotEnvelope", "Scenario", "ScenarioType", "make_scenario"]


@dataclass(frozen=True, kw_only=True)
class ScenarioType:
    """One scenario family."""

    name: str
    params: type
    """The parameter-vector dataclass c."""
    space: type
    """The dataclass of sampling ranges C (its defaults are the ranges used)."""
    sample: Callable[..., Any]
    """``sample(rng, space=None) -> params``."""
    generate: Callable[..., Scenario]
    """``generate(params, seed) -> Scenario``."""
    passability: Callable[[Scenario], Passability]
    """Geometric check that the scenario can be crossed by the Go2 and demands its skill."""


SCENARIOS: dict[str, ScenarioType] = {
    m.__name__.rsplit(".", 1)[1]: ScenarioType(
        name=m.__name__.rsplit(".", 1)[1],
        params=p,
        space=s,
        sample=m.sample,
        generate=m.generate,
        passability=m.passability,
    )
    for m, p, s in (
        (holes, holes.HolesParams, holes.HolesSpace),
        (hurdles, hurdles.HurdlesParams, hurdles.HurdlesSpace),
        (rough, rough.RoughParams, rough.RoughSpace),
        (cubes, cubes.CubesParams, cubes.CubesSpace),
    )
}


def scenario_type(kind: str) -> ScenarioType:
    """The registry entry for ``kind``, or a QuadinspectError listing the known kinds."""
    if kind not in SCENARIOS:
        raise QuadinspectError(f"unknown scenario kind {kind!r}; choose one of {', '.join(SCENARIOS)}")
    return SCENARIOS[kind]


def make_scenario(kind: str, seed: int, space: Any = None) -> Scenario:
    """Sample c from the kind's space (``space``, e.g. a curriculum level's; default the full one) with
    ``seed`` and generate the scenario (deterministic)."""
    st = scenario_type(kind)
    params = st.sample(np.random.default_rng([seed, 0x1000]), space)
    return st.generate(params, seed)


def passability(scenario: Scenario) -> Passability:
    """Run the passability check of the scenario's kind."""
    return scenario_type(scenario.kind).passability(scenario)
