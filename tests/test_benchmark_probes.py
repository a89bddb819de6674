"""The skill probes' fixed-world navigation envs (``benchmarks/skill/probe_cli.py``) build the worlds
they are given: they override ``NavigationEnv._new_instance``, so a change of its signature breaks them
(it once did: ``rough_stall.py`` and ``ramp_climb.py`` raised TypeError)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from quadinspect.sim.config import SimConfig
from quadinspect.tasks.navigation import NavigationConfig
from quadinspect.terrain.rough import RoughParams
from quadinspect.terrain.scenario import make_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "skill"))
probe_cli = pytest.importorskip("probe_cli")


def _cfg(scenario: str) -> NavigationConfig:
    return NavigationConfig(scenario=scenario, num_envs=2, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))


def test_seeded_worlds_are_the_scenarios_of_their_seeds():
    class Worlds(probe_cli.SeededWorlds):
        seeds = [11, 5]

    env = Worlds(_cfg("cubes"))
    try:
        assert [p["seed"] for p in env.scenario_params] == [11, 5]
        for i, seed in enumerate((11, 5)):
            sc = make_scenario("cubes", seed)
            assert env.scenario_params[i]["positions"] == sc.params["positions"]
            np.testing.assert_allclose(env.episode_geo.target[i], np.asarray(sc.target)[:2], atol=1e-6)
    finally:
        env.close()


def test_fixed_rough_worlds_use_the_given_parameters():
    class Worlds(probe_cli.FixedRoughWorlds):
        cases = [(RoughParams(slope_deg=3.0), 7), (RoughParams(slope_deg=12.0), 8)]

    env = Worlds(_cfg("rough"))
    try:
        assert [p["seed"] for p in env.scenario_params] == [7, 8]
        assert [p["slope_deg"] for p in env.scenario_params] == [3.0, 12.0]
    finally:
        env.close()
