"""What the skill probes share: their command line (``--checkpoint --envs --seed --json``, JSON to stdout)
and the skill and teacher they run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.rl.eval_skill import load_skill_policy
from quadinspect.rl.motion_matching import MotionMatchingConfig, MotionMatchingTeacher
from quadinspect.tasks import quat as Q
from quadinspect.tasks.navigation import NavigationEnv
from quadinspect.terrain.base import Scenario
from quadinspect.terrain.rough import RoughParams, generate
from quadinspect.terrain.scenario import make_scenario


def run_probe(
    doc: str, probe: Callable[[argparse.Namespace], dict], extra: Callable[[argparse.ArgumentParser], None]
) -> None:
    """Parse the shared options plus the probe's own (``extra`` adds them), run ``probe`` and print its
    result as JSON (also written to ``--json FILE`` when given)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--checkpoint", default="", help="skill checkpoint; empty = the shipped skill")
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--json", default="")
    extra(ap)
    args = ap.parse_args()
    out = probe(args)
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


def probe_policies(env: CodebookEnv, obs, checkpoint: str, scenario: str) -> tuple[object, MotionMatchingTeacher]:
    """(the skill of ``checkpoint`` — a prior's file, or a PPO ``skill.pt``; empty = the shipped skill of
    ``scenario`` —, the motion-matching teacher with the holes runs' settings: ramp 2 m/s², no walk
    before a crawl)."""
    ckpt = Path(checkpoint) if checkpoint else None
    kind = "prior" if ckpt and ckpt.name != "skill.pt" else "skill"
    model = load_skill_policy(obs, ckpt, kind, env.primitive, scenario)
    return model, teacher_for(env.env, None, MotionMatchingConfig(accel_mps2=2.0, crawl_slow_m=0.0))


def teacher_step(env: CodebookEnv, label, follower, teacher: MotionMatchingTeacher):
    """Step ``env`` with the teacher's codes ``label`` [N]; reset the following network's LSTM and the
    teacher where episodes ended. Returns the new observations."""
    obs, _, done, ex = env.step(label[:, None].float())
    follower.reset(done)
    if "done_ids" in ex:
        teacher.reset(ex["done_ids"])
    return obs


def heading_speed(e) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(distance to the target [N], yaw [N], forward speed in the heading frame [N]) of a navigation env."""
    d = (e.target_xy - e.root_pos[:, :2]).norm(dim=-1)
    yaw = Q.yaw_of(e.root_quat)
    return d, yaw, torch.cos(yaw) * e.lin_vel_world[:, 0] + torch.sin(yaw) * e.lin_vel_world[:, 1]


def drive_student(env: CodebookEnv, args, record: Callable, finish: Callable) -> None:
    """``args.steps`` steps with the student (``--checkpoint``'s most likely code) driving every env and
    the teacher labelling its states: ``record(label, code, teacher)`` before each step,
    ``finish(ex, teacher)`` after a step where episodes ended (``ex["done_ids"]``, the teacher not yet
    reset: its clips are those of the episodes' last step)."""
    e, obs = env.env, env.get_observations()
    model, teacher = probe_policies(env, obs, args.checkpoint, args.scenario)
    with torch.inference_mode():
        for _ in range(args.steps):
            label, _ = teacher.act_soft(obs, e, 0.1)
            code = model.logits(obs).argmax(-1)
            record(label, code, teacher)
            obs, _, done, ex = env.step(code[:, None].float())
            model.reset(done)
            teacher.resync(torch.ones(env.num_envs, dtype=torch.bool))  # the student moved the robot
            if "done_ids" in ex:
                finish(ex, teacher)
                teacher.reset(ex["done_ids"])


class _ListedWorlds(NavigationEnv):
    """A navigation env whose k-th world is ``_scenario(k)`` (no sampling)."""

    def _scenario(self, k: int) -> tuple[Scenario, int]:
        """(the k-th scenario, its seed)."""
        raise NotImplementedError

    def _new_instance(self, env: int):
        k = getattr(self, "_k", 0)
        self._k = k + 1
        sc, seed = self._scenario(k)
        self._last_params = {"seed": seed, **sc.params}
        return sc.world, (np.asarray(sc.start_pos), float(sc.start_yaw), np.asarray(sc.target))


class FixedRoughWorlds(_ListedWorlds):
    """The k-th world is the k-th of a fixed list of rough instances: set ``cases`` to (parameters,
    scenario seed) pairs before building it."""

    cases: list[tuple[RoughParams, int]] = []

    def _scenario(self, k: int) -> tuple[Scenario, int]:
        p, seed = self.cases[k % len(self.cases)]
        return generate(p, seed=seed), seed


class SeededWorlds(_ListedWorlds):
    """The k-th world is the scenario of its kind drawn with the k-th of ``seeds`` from the full space (as
    ``eval skill`` draws them: a trial record's ``params["seed"]``)."""

    seeds: list[int] = []

    def _scenario(self, k: int) -> tuple[Scenario, int]:
        seed = self.seeds[k % len(self.seeds)]
        return make_scenario(self.cfg.scenario, seed), seed
