"""How far does the teacher's clip clock drift from the robot while someone else drives?

    .venv/bin/python benchmarks/skill/label_drift.py [--checkpoint FILE] [--envs 32] [--seed 3]
        [--scenario holes] [--json FILE]

DAgger labels every state with the motion-matching teacher's code, but the teacher is stateful: it
re-matches its clip phase to the robot's pose only when it switches clips, and otherwise its clock runs
on (:mod:`quadinspect.rl.motion_matching`). Here the skill (the shipped one of ``--scenario`` by
default) drives every env for one episode while the teacher (the holes runs' settings) follows along,
as in a student-driven DAgger turn. Each step records, binned by the time since the teacher's last phase match:

* ``pose_gap_rad``: RMS over the 12 joints between the teacher's current clip frame and the robot's pose;
* ``best_gap_rad``: the same for the frame a fresh match picks (what a teacher taking over would use);
* ``code_agreement``: how often the following teacher's code equals a fresh teacher's code on that state.

Run with ``--teacher-drives`` for the same numbers while the teacher drives itself (its clock is then the
robot's). A gap that grows with the time since the match means the labels of a long student turn are
codes for a phase the robot is not in.
"""

from __future__ import annotations

import argparse
import copy

import torch
from probe_cli import probe_policies, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

BINS_S = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 1e9)
"""Edges of the time-since-match bins (s)."""


def probe(args: argparse.Namespace) -> dict:
    """Run the episodes; returns per-bin means (see the module docstring)."""
    torch.set_num_threads(1)
    n = args.envs
    task = NavigationConfig(scenario=args.scenario, num_envs=n, seed=args.seed, world_refresh_prob=0.0)
    env = CodebookEnv(NavigationEnv(task), load_primitive(None))
    nb = len(BINS_S) - 1
    sums = {k: torch.zeros(nb, dtype=torch.float64) for k in ("pose_gap_rad", "best_gap_rad", "code_agreement")}
    count = torch.zeros(nb, dtype=torch.float64)
    try:
        e, obs = env.env, env.get_observations()
        model, teacher = probe_policies(env, obs, args.checkpoint, args.scenario)
        fresh = copy.deepcopy(teacher)  # resynced every step: the teacher that would take over now
        b = teacher.bank
        running = torch.ones(n, dtype=torch.bool)
        since = torch.zeros(n, dtype=torch.long)  # steps since the following teacher last matched its phase
        edges = torch.tensor(BINS_S[1:-1]) / e.dt
        with torch.inference_mode():
            for _ in range(e.max_episode_length + 1):
                label, _ = teacher.act_soft(obs, e, 0.1)
                since = torch.where(teacher.dwell == 1, 0, since + 1)  # dwell restarts at 0 on a match, then +1
                fresh.resync(torch.ones(n, dtype=torch.bool))
                fresh.level = teacher.level.clone()
                relabel, _ = fresh.act_soft(obs, e, 0.1)
                cur = b.start[teacher.clip] + (teacher.phase - 1).clamp(min=0)  # the frame just used
                best = b.start[fresh.clip] + (fresh.phase - 1).clamp(min=0)
                gap = (b.joint_pos[cur] - e.joint_pos).square().mean(-1).sqrt()
                bgap = (b.joint_pos[best] - e.joint_pos).square().mean(-1).sqrt()
                k = torch.bucketize(since.double(), edges.double())
                w = running.double()
                count.index_add_(0, k, w)
                sums["pose_gap_rad"].index_add_(0, k, gap.double() * w)
                sums["best_gap_rad"].index_add_(0, k, bgap.double() * w)
                sums["code_agreement"].index_add_(0, k, (label == relabel).double() * w)
                act = label if args.teacher_drives else model(obs).reshape(-1).long()
                obs, _, done, ex = env.step(act[:, None].float())
                if "done_ids" in ex:
                    running[ex["done_ids"]] = False
                    model.reset(done)
                    teacher.reset(ex["done_ids"])
                    fresh.reset(ex["done_ids"])
                if not running.any():
                    break
    finally:
        env.close()
    rows = []
    for i in range(nb):
        c = float(count[i])
        row = {"since_match_s": [BINS_S[i], BINS_S[i + 1] if i + 1 < nb else None], "steps": int(c)}
        row.update({k: float(v[i]) / c if c else None for k, v in sums.items()})
        rows.append(row)
    return {
        "scenario": args.scenario,
        "checkpoint": args.checkpoint or "shipped",
        "teacher_drives": args.teacher_drives,
        "envs": n,
        "bins": rows,
    }


def _options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="holes")
    ap.add_argument("--teacher-drives", action="store_true")


if __name__ == "__main__":
    run_probe(__doc__, probe, _options)
