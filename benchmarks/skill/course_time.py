"""Where does the time of a course go? Replays trials of an ``eval.json`` with the teacher and splits it.

    .venv/bin/python benchmarks/skill/course_time.py --eval EVAL.json [--teacher "--detour-from rays ..."]
        [--speed-lo 2.2] [--failed-only] [--max-cases 50] [--json FILE]

Each trial of ``--eval`` whose speed command lies in [``--speed-lo``, ``--speed-hi``] is rebuilt from its
scenario seed (the generators are deterministic in it) and run again by the motion-matching teacher with
the same speed command and foot friction, until its time limit (2·d₀/v* + 5 s). ``--teacher`` takes the
teacher's flags as ``quadinspect eval skill --teacher.*`` does, without the ``teacher.`` prefix. Per
trial it reports the outcome (arrived, fell, off_course: walked out of the course, or timeout) and how
its seconds split: turning on the spot, steering round an obstacle (the ray gap cue's straight line to
the target blocked), and the rest; with the mean forward speed (heading frame) in each, and the
teacher's speed level. That separates a course lost to spins from one lost to a slow ramp or to
detours. The replay reproduces an evaluation of the same teacher trial for trial at the same number
of trials (one env per trial); at another batch size the float rounding of the batched networks
differs, and a trial whose outcome is on a knife edge may turn out otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
from collections import Counter
from pathlib import Path

import numpy as np
import torch
import tyro
from probe_cli import SeededWorlds, heading_speed, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.rl.motion_matching import MotionMatchingConfig
from quadinspect.sim.config import skill_sim_config
from quadinspect.tasks.navigation import NavigationConfig


def probe(args: argparse.Namespace) -> dict:
    """Replay the selected trials with the teacher and split their time; see the module docstring."""
    torch.set_num_threads(1)
    doc = json.loads(Path(args.eval).read_text())
    trials = [
        t
        for t in doc["per_trial"]
        if args.speed_lo <= t["speed_cmd_mps"] <= args.speed_hi and not (args.failed_only and t["success"])
    ][: args.max_cases]
    if not trials:
        raise SystemExit(f"{args.eval}: no trial with a speed command in [{args.speed_lo}, {args.speed_hi}]")
    cfg = tyro.cli(MotionMatchingConfig, args=shlex.split(args.teacher))
    SeededWorlds.seeds = [int(t["params"]["seed"]) for t in trials]
    n = len(trials)
    friction = np.array([t["foot_friction"] for t in trials])
    sim = dataclasses.replace(skill_sim_config(n), foot_friction_range=(0.45, 0.45))
    task = NavigationConfig(scenario=doc["scenario"], num_envs=n, seed=1, world_refresh_prob=0.0, sim=sim)
    env = CodebookEnv(SeededWorlds(task), load_primitive(None))
    e = env.env
    e.v_cmd[:] = torch.tensor([t["speed_cmd_mps"] for t in trials])
    e.sim.reset(np.arange(n), qpos=e.sim.qpos.copy(), foot_friction=friction)  # at rest, as spawned
    limit = ((task.time_factor * e.d0 / e.v_cmd + task.time_extra_s) / e.dt).round().long()
    steps = int(limit.max())
    e.time_limit[:] = steps + 10
    obs = env.get_observations()
    teacher = teacher_for(e, None, cfg)
    spin = torch.tensor([c.startswith("spin") for c in teacher.bank.category])
    names = teacher.bank.names
    kinds = ("spin", "detour", "open")
    secs = {k: np.zeros(n) for k in kinds}
    dist = {k: np.zeros(n) for k in kinds}
    level_sum = np.zeros(n)
    clips: list[Counter] = [Counter() for _ in range(n)]
    outcome = ["timeout"] * n
    ended = torch.zeros(n, dtype=torch.bool)
    try:
        with torch.inference_mode():
            for step in range(steps):
                code = teacher.act(obs, e)
                blocked = teacher.gap.blocked.clone() if teacher.gap is not None else torch.zeros(n, dtype=torch.bool)
                spinning = spin[teacher.clip]
                level = teacher.level.clone()
                clip = teacher.clip.clone()
                obs, _, done, ex = env.step(code[:, None].float())
                _, _, fwd = heading_speed(e)
                live = ~ended & (step < limit)
                if "done_ids" in ex:
                    for j, i in enumerate(ex["done_ids"].tolist()):
                        if live[i]:
                            off = bool(ex["done_off_course"][j])
                            outcome[i] = "arrived" if bool(ex["done_success"][j]) else "off_course" if off else "fell"
                    ended[ex["done_ids"]] = True
                kind = {"spin": spinning, "detour": blocked & ~spinning, "open": ~blocked & ~spinning}
                for k, m in kind.items():
                    sel = (m & live).numpy()
                    secs[k][sel] += e.dt
                    dist[k][sel] += fwd.numpy()[sel] * e.dt
                for i in live.nonzero().flatten().tolist():
                    clips[i][names[int(clip[i])]] += 1
                level_sum[live.numpy()] += level.numpy()[live.numpy()]
                if bool((ended | (step >= limit)).all()):
                    break
    finally:
        env.close()
    rows = []
    for i, t in enumerate(trials):
        total = sum(secs[k][i] for k in kinds)
        rows.append(
            {
                "seed": int(t["params"]["seed"]),
                "speed_cmd_mps": round(t["speed_cmd_mps"], 2),
                "recorded": "arrived"
                if t["success"]
                else "off_course"
                if t.get("off_course")
                else "fell"
                if t["fell"]
                else "timeout",
                "replayed": outcome[i],
                "seconds": round(total, 1),
                **{f"{k}_s": round(float(secs[k][i]), 1) for k in kinds},
                **{f"{k}_mps": round(float(dist[k][i] / max(secs[k][i], 1e-6)), 2) for k in kinds},
                "mean_level_mps": round(float(level_sum[i] * e.dt / max(total, 1e-6)), 2),
                "clips": {c: round(s * e.dt, 1) for c, s in clips[i].most_common(4)},
            }
        )
    tot = {k: float(np.sum(secs[k])) for k in kinds}
    summary = {
        "cases": n,
        "arrived": sum(o == "arrived" for o in outcome),
        "fell": sum(o == "fell" for o in outcome),
        "off_course": sum(o == "off_course" for o in outcome),
        "share_of_time": {k: round(tot[k] / max(sum(tot.values()), 1e-6), 3) for k in kinds},
        "forward_mps": {k: round(float(np.sum(dist[k]) / max(tot[k], 1e-6)), 2) for k in kinds},
    }
    return {"eval": args.eval, "teacher": args.teacher, "summary": summary, "episodes": rows}


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--eval", required=True, help="an eval.json whose trials are replayed")
    ap.add_argument("--teacher", default="", help='teacher flags, e.g. "--detour-from rays --accel-mps2 2"')
    ap.add_argument("--speed-lo", type=float, default=0.0)
    ap.add_argument("--speed-hi", type=float, default=10.0)
    ap.add_argument("--failed-only", action="store_true")
    ap.add_argument("--max-cases", type=int, default=50)


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
