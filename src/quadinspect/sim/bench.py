"""Throughput of the batched simulator against MuJoCo's own batched rollout, measured in one run.

``policy_steps_per_s`` is what training sees (physics + PD + read-out + optional sensors, across
worker processes); ``raw_physics_steps_per_s`` is ``mujoco.rollout`` stepping the very same model
with the same open-loop controls and zero Python work, on as many threads as the simulator has
workers. ``ratio = policy_steps_per_s × substeps / raw_physics_steps_per_s``. The two are timed
alternately, best of ``repeats``, so a busy machine penalises both alike.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import mujoco
import numpy as np
import tyro
from mujoco import rollout

from quadinspect.errors import QuadinspectError
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig, site_sim_config
from quadinspect.sim.sensors import SensorConfig
from quadinspect.sim.world import Heightfield, Obstacle, World


def bench_world(terrain: Literal["plane", "hfield"] = "hfield", seed: int = 0) -> World:
    """A 12 m × 12 m test world: gentle bumps on a 0.1 m heightfield (or a plane) and a few boxes."""
    rng = np.random.default_rng(seed)
    obstacles = [
        Obstacle(kind="box", pos=(float(x), float(y), 0.2), size=(0.25, 0.25, 0.2), component="cube")
        for x, y in rng.uniform(-5, 5, size=(12, 2))
        if math.hypot(x, y) > 1.5
    ]
    hf = None
    if terrain == "hfield":
        n = 121
        x = np.linspace(0, 2 * math.pi * 3, n)
        h = 0.04 * np.sin(x)[None, :] * np.cos(x * 0.7)[:, None] + 0.01 * rng.standard_normal((n, n))
        hf = Heightfield(heights=h, resolution=0.1, origin=(-6.0, -6.0))
    return World(heightfield=hf, obstacles=obstacles, bounds=(-6.0, -6.0, 6.0, 6.0))


def trot_targets(stand: np.ndarray, num_envs: int, steps: int) -> np.ndarray:
    """[steps, N, 12] open-loop trot-like PD targets around the stand pose (keeps contacts changing)."""
    t = np.arange(steps)[:, None, None] * 0.01
    phase = np.array([0.0, math.pi, math.pi, 0.0]).repeat(3)[None, None, :]
    amp = np.tile([0.0, 0.25, 0.35], 4)[None, None, :]
    offset = np.random.default_rng(0).uniform(0, 2 * math.pi, size=(1, num_envs, 1))
    return stand[None, None, :] + amp * np.sin(2 * math.pi * 2.0 * t + phase + offset)


@dataclass(kw_only=True)
class BenchConfig:
    """What ``quadinspect bench sim`` measures: every batch size × sensor setting, one simulator config."""

    num_envs: tuple[int, ...] = (64, 256)
    """Batch sizes to measure (each replaces ``sim.num_envs``)."""
    sensors: tuple[Literal["off", "on"], ...] = ("off", "on")
    """"off", or "on" = height map + 72 rays every policy step and the depth map at 20 Hz."""
    terrain: Literal["plane", "hfield"] = "hfield"
    """Bench world: a 0.1 m heightfield with boxes, or a plane with boxes."""
    steps: int = 100
    """Policy steps timed per repeat."""
    repeats: int = 3
    """Alternating repeats; the best of each is kept."""
    collision: Literal["locomotion", "all"] = "locomotion"
    """Go2 geoms colliding with the world: trunk + calves + feet, or all 31."""
    sim: SimConfig = field(default_factory=site_sim_config)
    """The simulator (site settings: foot friction 0.7); ``--sim.num-workers`` sets the processes (-1: one
    per core); its ``num_envs`` is replaced by each of ``num_envs``."""


@dataclass(kw_only=True)
class BenchResult:
    num_envs: int
    sensors: bool
    terrain: str
    collision: str
    workers: int
    policy_steps_per_s: float
    raw_physics_steps_per_s: float
    ratio: float
    divergences: int


def bench_one(num_envs: int, sensors: bool, cfg: BenchConfig) -> BenchResult:
    """Measure one batch size and sensor setting (see the module docstring)."""
    steps, repeats = cfg.steps, cfg.repeats
    world = bench_world(cfg.terrain)
    sim_cfg = replace(cfg.sim, num_envs=num_envs)
    robot = go2_robot(cfg.collision)
    sim = BatchedSim(world, sim_cfg, sensors=SensorConfig.all() if sensors else None, robot=robot)
    try:
        sim.reset()
        targets = trot_targets(np.asarray(sim.robot.stand_pose), num_envs, steps)
        # Raw rollout on identical models and controls (ctrl order = actuator order = canonical for Go2).
        model = sim._local.models[0]  # the very model env 0 steps, built in this process
        nthread = sim.num_processes
        datas = [mujoco.MjData(model) for _ in range(nthread)]
        d0 = mujoco.MjData(model)
        d0.qpos[:] = sim.qpos[0]
        mujoco.mj_forward(model, d0)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.zeros(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, d0, state, spec)
        init = np.tile(state, (num_envs, 1))
        ctrl = np.repeat(targets.transpose(1, 0, 2), sim_cfg.substeps, axis=1)
        models = [model] * num_envs
        best_policy, best_raw = 0.0, 0.0
        for _ in range(repeats):
            sim.reset()
            t0 = time.perf_counter()
            for k in range(steps):
                sim.step(targets[k])
            best_policy = max(best_policy, num_envs * steps / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            rollout.rollout(models, datas, init, ctrl, persistent_pool=True)
            best_raw = max(best_raw, num_envs * steps * sim_cfg.substeps / (time.perf_counter() - t0))
        return BenchResult(
            num_envs=num_envs,
            sensors=sensors,
            terrain=cfg.terrain,
            collision=cfg.collision,
            workers=nthread,
            policy_steps_per_s=round(best_policy, 1),
            raw_physics_steps_per_s=round(best_raw, 1),
            ratio=round(best_policy * sim_cfg.substeps / best_raw, 3),
            divergences=sim.divergence_count,
        )
    finally:
        sim.close()


def bench_sim_command(
    cfg: Annotated[BenchConfig, tyro.conf.arg(name="")] = BenchConfig(),  # noqa: B008 - tyro reads the default
    json: Path | None = None,
) -> int:
    """Benchmark the batched simulator against raw ``mujoco.rollout`` on the same model.

    Args:
        cfg: What to measure (batch sizes, sensors, world) and the simulator config (``--sim.*``).
        json: Where to write the JSON (default: print only); it records the resolved config.
    """
    if any(n < 1 for n in cfg.num_envs) or cfg.steps < 1 or cfg.repeats < 1:
        raise QuadinspectError("--num-envs, --steps and --repeats must be >= 1")
    runs = []
    for n in cfg.num_envs:
        for s in cfg.sensors:
            r = bench_one(n, s == "on", cfg)
            runs.append(asdict(r))
            print(
                f"envs {n:4d}  sensors {s:3s}  policy {r.policy_steps_per_s:8.0f} steps/s  "
                f"raw physics {r.raw_physics_steps_per_s:8.0f} steps/s  ratio {r.ratio:.3f}"
            )
    out = {
        "runs": runs,
        "cpu_count": os.cpu_count(),
        "mujoco": mujoco.__version__,
        "terrain": cfg.terrain,
        "collision": cfg.collision,
        "config": asdict(cfg),
    }
    if json is not None:
        from quadinspect.fileio import write_json

        write_json(json, out, indent=2)
        print(f"wrote {json}")
    return 0
