"""The last seconds of the student's episodes that pass the target and walk off the course.

    .venv/bin/python benchmarks/skill/miss_trace.py [--scenario holes] [--checkpoint FILE] [--envs 30]
        [--seed 3] [--steps 5000] [--last-s 3] [--json FILE]

The student (argmax) drives; the motion-matching teacher (the holes runs' settings) labels along, as
in :mod:`approach_probe`. For every episode that ends off the course with its nearest pass within
``--near-m`` of the target, the last ``--last-s`` seconds are printed every 0.1 s: distance and bearing
to the target, forward speed, yaw rate, and the clip kind the teacher asks for.
"""

from __future__ import annotations

import argparse
import math

import torch
from probe_cli import drive_student, heading_speed, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv


def probe(args: argparse.Namespace) -> dict:
    """Student-driven episodes; the traces of the near misses."""
    torch.set_num_threads(1)
    n = args.envs
    task = NavigationConfig(scenario=args.scenario, num_envs=n, seed=args.seed, world_refresh_prob=1.0)
    env = CodebookEnv(NavigationEnv(task), load_primitive(None))
    keep = int(round(args.last_s / 0.01))
    hist: list[list[tuple]] = [[] for _ in range(n)]
    misses = []
    e = env.env

    def record(label, code, teacher) -> None:
        d, yaw, fwd = heading_speed(e)
        to = e.target_xy - e.root_pos[:, :2]
        bearing = torch.atan2(to[:, 1], to[:, 0]) - yaw
        bearing = torch.atan2(torch.sin(bearing), torch.cos(bearing))
        kinds = teacher.bank.category
        for i in range(n):
            h = hist[i]
            h.append(
                (
                    float(d[i]),
                    float(bearing[i]),
                    float(fwd[i]),
                    float(e.ang_vel_body[i, 2]),
                    kinds[int(teacher.clip[i])],
                )
            )
            if len(h) > keep:
                h.pop(0)

    def finish(ex, teacher) -> None:
        for j, i in enumerate(ex["done_ids"].tolist()):
            if bool(ex["done_off_course"][j]) and float(ex["done_closest_m"][j]) < args.near_m:
                misses.append(
                    {
                        "closest_m": round(float(ex["done_closest_m"][j]), 2),
                        "v_cmd": round(float(ex["done_v_cmd"][j]), 2),
                        "trace": [
                            f"d {r[0]:.2f} brg {math.degrees(r[1]):+.0f} v {r[2]:.2f} w {r[3]:+.2f} {r[4]}"
                            for r in hist[i][::10]
                        ],
                    }
                )
            hist[i] = []

    try:
        drive_student(env, args, record, finish)
    finally:
        env.close()
    return {"scenario": args.scenario, "checkpoint": args.checkpoint or "shipped", "misses": misses}


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="holes")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--last-s", type=float, default=3.0)
    ap.add_argument("--near-m", type=float, default=1.0)


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
