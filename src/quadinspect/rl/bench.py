"""``quadinspect bench train``: how much of the simulator's speed survives into training (the
primitive's teacher here; ``--level skill`` in :mod:`quadinspect.rl.bench_skill`).

Measured in one run on the same world (the imitation task's plane) and the same envs:

(a) ``physics_policy_steps_per_s`` — ``BatchedSim.step`` alone, PD targets read from the reference
    table, no observation, reward or network work;
(b) ``train_env_steps_per_s`` — the teacher's PPO iterations end to end (rollout + update), with
    the time split (:func:`timed_ppo_iterations`) into simulator (physics), task (observations +
    reward, the task's own torch code), policy inference (actor + critic forward during the rollout)
    and the PPO update. (``benchmarks/bench_train.json`` predates the rename: "physics" there.)

``ratio = (b) / (a)``. (a) and (b) alternate ``repeats`` times, best of each kept.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import torch

from quadinspect.errors import QuadinspectError
from quadinspect.rl.primitive import PPOConfig, make_teacher
from quadinspect.rl.runlog import ROLLOUT_THREADS, UPDATE_THREADS
from quadinspect.tasks.imitation import ImitationConfig, ImitationEnv


def _physics_only(env: ImitationEnv, steps: int) -> float:
    r = env.ref
    frame = env.frame.clone()
    t0 = time.perf_counter()
    for k in range(steps):
        row = r.start[env.clip] + torch.minimum(frame + k + 1, r.length[env.clip] - 1)
        env.sim.step(r.joint_pos[row].double().numpy())
    return env.num_envs * steps / (time.perf_counter() - t0)


def timed_ppo_iterations(
    step: Callable, sim_seconds: Callable[[], float], alg, obs, num_envs: int, iterations: int, n_steps: int
) -> dict[str, float]:
    """PPO iterations end to end with their wall time split: ``simulator`` (``sim_seconds()``'s growth),
    ``task`` (the rest of ``step(actions)``), ``inference`` (actor + critic in the rollout) and ``update``."""
    split = {"simulator": 0.0, "task": 0.0, "inference": 0.0, "update": 0.0}
    t_start = time.perf_counter()
    for _ in range(iterations):
        torch.set_num_threads(ROLLOUT_THREADS)
        with torch.inference_mode():
            for _ in range(n_steps):
                t0 = time.perf_counter()
                actions = alg.act(obs)
                t1 = time.perf_counter()
                s0 = sim_seconds()
                obs, rew, done, extras = step(actions)
                t2 = time.perf_counter()
                alg.process_env_step(obs, rew, done, extras)
                t3 = time.perf_counter()
                sim = sim_seconds() - s0
                split["inference"] += (t1 - t0) + (t3 - t2)
                split["simulator"] += sim
                split["task"] += (t2 - t1) - sim
            t0 = time.perf_counter()
            alg.compute_returns(obs)
            split["inference"] += time.perf_counter() - t0
        torch.set_num_threads(UPDATE_THREADS)
        t0 = time.perf_counter()
        alg.update()
        split["update"] += time.perf_counter() - t0
    wall = time.perf_counter() - t_start
    return {"env_steps_per_s": num_envs * n_steps * iterations / wall, "wall_s": wall, **split}


def best_of(repeats: int, physics: Callable[[], float], train: Callable[[], dict[str, float]]) -> dict:
    """Alternate (a) ``physics()`` (steps/s) and (b) ``train()`` (:func:`timed_ppo_iterations`) ``repeats``
    times; the best of each as the benchmark's fields (rates, ratio, time split as shares of the wall)."""
    best_a, best_b = 0.0, None
    for _ in range(repeats):
        best_a = max(best_a, physics())
        b = train()
        if best_b is None or b["env_steps_per_s"] > best_b["env_steps_per_s"]:
            best_b = b
    assert best_b is not None
    wall = best_b["wall_s"]
    return {
        "physics_policy_steps_per_s": round(best_a, 1),
        "train_env_steps_per_s": round(best_b["env_steps_per_s"], 1),
        "ratio": round(best_b["env_steps_per_s"] / best_a, 3),
        "time_split": {k: round(best_b[k] / wall, 3) for k in ("simulator", "task", "inference", "update")},
    }


def bench_train(num_envs: int, iterations: int, repeats: int, ppo: PPOConfig, task: ImitationConfig) -> dict:
    """Measure (a) and (b) of the module docstring for one batch size."""
    env = ImitationEnv(dataclasses.replace(task, num_envs=num_envs, action_base="reference"))
    try:
        torch.manual_seed(0)
        alg = make_teacher(env, ppo)
        torch.set_num_threads(ROLLOUT_THREADS)

        def physics() -> float:
            rate = _physics_only(env, ppo.num_steps_per_env * iterations)
            env.load_state_dict(env.state_dict())  # fresh, consistent states after the open-loop run
            return rate

        def train() -> dict[str, float]:
            obs = env.get_observations()
            return timed_ppo_iterations(
                env.step, lambda: env.physics_s, alg, obs, env.num_envs, iterations, ppo.num_steps_per_env
            )

        return {"num_envs": num_envs, **best_of(repeats, physics, train), "iterations": iterations}
    finally:
        env.close()


def bench_train_command(
    num_envs: list[int] = [256],  # noqa: B006 - tyro reads the default
    iterations: int = 5,
    repeats: int = 2,
    json: Path | None = None,
    level: Literal["primitive", "skill"] = "primitive",
    scenario: str = "flat",
) -> int:
    """Benchmark training throughput against the simulator alone: the primitive's teacher PPO on the
    imitation task, or (``--level skill``) skill PPO over the codebook in a navigation scenario, sensors on.

    Args:
        num_envs: Batch sizes to measure.
        iterations: PPO iterations timed per repeat (24 steps each).
        repeats: Alternating repeats of (a) physics-only and (b) end-to-end; best of each kept.
        json: Where to write the JSON (default: print only).
        level: Which training to measure.
        scenario: Scenario of ``--level skill`` (flat, holes, hurdles, rough, cubes).
    """
    if any(n < 1 for n in num_envs) or iterations < 1 or repeats < 1:
        raise QuadinspectError("--num-envs, --iterations and --repeats must be >= 1")
    if level == "skill":
        from quadinspect.rl.bench_skill import bench_train_skill
        from quadinspect.rl.skill_config import SkillPPOConfig
        from quadinspect.tasks.navigation import SCENARIO_KINDS, NavigationConfig

        if scenario not in SCENARIO_KINDS:
            raise QuadinspectError(f"--scenario must be one of {', '.join(SCENARIO_KINDS)}, got {scenario!r}")
        ppo, task = SkillPPOConfig(), NavigationConfig(scenario=scenario)
        bench = lambda n: bench_train_skill(n, iterations, repeats, ppo, task)  # noqa: E731
    else:
        ppo, task = PPOConfig(), ImitationConfig()
        bench = lambda n: bench_train(n, iterations, repeats, ppo, task)  # noqa: E731
    runs = []
    for n in num_envs:
        r = bench(n)
        runs.append(r)
        split = " ".join(f"{k} {v:.2f}" for k, v in r["time_split"].items())
        print(
            f"envs {n:4d}  physics {r['physics_policy_steps_per_s']:7.0f} steps/s  "
            f"train {r['train_env_steps_per_s']:7.0f} env steps/s  ratio {r['ratio']:.3f}  split {split}"
        )
    out = {
        "level": level,
        "runs": runs,
        "ppo": dataclasses.asdict(ppo),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "threads": {"rollout": ROLLOUT_THREADS, "update": UPDATE_THREADS},
    }
    if json is not None:
        from quadinspect.fileio import write_json

        write_json(json, out, indent=2)
        print(f"wrote {json}")
    return 0
