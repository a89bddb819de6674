"""``quadinspect bench train --level skill``: how much of the simulator's speed survives into skill PPO.

Measured in one run on the same navigation envs (sensors on, as in training):

(a) ``physics_policy_steps_per_s`` — ``BatchedSim.step`` alone (physics and the sensors it runs), the
    robots holding their stand pose, no observation, reward, network or decoder work;
(b) ``train_env_steps_per_s`` — skill PPO iterations end to end (rollout + update, the skill network
    over the frozen primitive's codebook), the time split into simulator (physics + sensors), task
    (the primitive's decoding, observation, reward, resets), inference (actor + critic forward) and the
    PPO update (:func:`quadinspect.rl.bench.timed_ppo_iterations`).

``ratio = (b) / (a)``. (a) and (b) alternate ``repeats`` times, best of each kept.
"""

from __future__ import annotations

import dataclasses
import time

import torch

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.bench import timed_ppo_iterations
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.rl.runlog import ROLLOUT_THREADS
from quadinspect.rl.skill_config import SkillPPOConfig
from quadinspect.rl.skill_ppo import make_skill_ppo
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv


class _TimedSim:
    """Wraps ``BatchedSim.step`` to add its wall time to ``seconds`` (the rest of the sim is untouched)."""

    def __init__(self, sim) -> None:
        self.sim, self.seconds = sim, 0.0
        self._step = sim.step

    def step(self, targets):
        t0 = time.perf_counter()
        out = self._step(targets)
        self.seconds += time.perf_counter() - t0
        return out


def _physics_only(env: NavigationEnv, steps: int) -> float:
    stand = env.stand.double().numpy()[None].repeat(env.num_envs, 0)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.sim.step(stand)
    return env.num_envs * steps / (time.perf_counter() - t0)


def bench_train_skill(
    num_envs: int, iterations: int, repeats: int, ppo: SkillPPOConfig, task: NavigationConfig
) -> dict:
    """Measure (a) and (b) of the module docstring for one batch size."""
    nav = NavigationEnv(dataclasses.replace(task, num_envs=num_envs))
    env = CodebookEnv(nav, load_primitive(None))
    try:
        timer = _TimedSim(nav.sim)
        nav.sim.step = timer.step  # instance attribute: only this env's simulator is timed
        torch.manual_seed(0)
        alg = make_skill_ppo(env, ppo)
        best_a, best_b = 0.0, None
        torch.set_num_threads(ROLLOUT_THREADS)
        for _ in range(repeats):
            best_a = max(best_a, _physics_only(nav, ppo.num_steps_per_env * iterations))
            nav.reset()
            b = timed_ppo_iterations(
                env.step,
                lambda: timer.seconds,
                alg,
                env.get_observations(),
                num_envs,
                iterations,
                ppo.num_steps_per_env,
            )
            if best_b is None or b["env_steps_per_s"] > best_b["env_steps_per_s"]:
                best_b = b
        assert best_b is not None
        wall = best_b["wall_s"]
        return {
            "level": "skill",
            "scenario": task.scenario,
            "num_envs": num_envs,
            "physics_policy_steps_per_s": round(best_a, 1),
            "train_env_steps_per_s": round(best_b["env_steps_per_s"], 1),
            "ratio": round(best_b["env_steps_per_s"] / best_a, 3),
            "time_split": {k: round(best_b[k] / wall, 3) for k in ("simulator", "task", "inference", "update")},
            "iterations": iterations,
        }
    finally:
        env.close()
