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
from quadinspect.rl.bench import best_of, timed_ppo_iterations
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
        torch.set_num_threads(ROLLOUT_THREADS)

        def physics() -> float:
            rate = _physics_only(nav, ppo.num_steps_per_env * iterations)
            nav.reset()
            return rate

        def train() -> dict[str, float]:
            obs = env.get_observations()
            return timed_ppo_iterations(
                env.step, lambda: timer.seconds, alg, obs, num_envs, iterations, ppo.num_steps_per_env
            )

        fields = best_of(repeats, physics, train)
        return {"level": "skill", "scenario": task.scenario, "num_envs": num_envs, **fields, "iterations": iterations}
    finally:
        env.close()
