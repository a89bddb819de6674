"""The last metres: does the student turn on the spot where the teacher would, or circle the target?

    .venv/bin/python benchmarks/skill/approach_probe.py [--scenario flat] [--checkpoint FILE]
        [--envs 30] [--seed 1] [--speed-range 0.5 0.9] [--steps 8000] [--json FILE]

The student (the shipped skill of ``--scenario`` by default, its most likely code) drives every env;
the motion-matching teacher (the holes runs' settings) labels each step on the student's states, as
on a student-driven DAgger turn. Every step within ``--near-m`` of the target is recorded with the
clip kind the teacher asks for there, whether the student's code is the teacher's, and what the robot
does: its forward speed (heading frame) and yaw rate. The steps are split by how the episode ended
(arrived / timed out / fell) and, within each, by the teacher's clip kind, so a student that walks on
where the teacher spins shows as forward speed ≫ 0 on the teacher's "spin" steps of the timed-out
episodes. Each ended episode also reports how near it came to the target (``closest_m``).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import torch
from probe_cli import drive_student, heading_speed, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

ENDINGS = ("arrived", "timed_out", "fell")


def probe(args: argparse.Namespace) -> dict:
    """Student-driven episodes; near-target steps grouped by episode ending and teacher clip kind."""
    torch.set_num_threads(1)
    n = args.envs
    task = NavigationConfig(
        scenario=args.scenario, num_envs=n, seed=args.seed, world_refresh_prob=1.0, speed_range=tuple(args.speed_range)
    )
    env = CodebookEnv(NavigationEnv(task), load_primitive(None))
    # per env, the near-target steps of its running episode: (kind index, agree, forward speed, yaw rate)
    pending: list[list[tuple[int, float, float, float]]] = [[] for _ in range(n)]
    sums: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0, 0.0, 0.0, 0.0, 0.0])
    episodes: dict[str, list[float]] = {k: [] for k in ENDINGS}
    e = env.env

    def record(label, code, teacher) -> None:
        d, _, fwd = heading_speed(e)
        yaw_rate, clip = e.ang_vel_body[:, 2], teacher.clip
        for i in (d < args.near_m).nonzero().flatten().tolist():
            pending[i].append((int(clip[i]), float(code[i] == label[i]), float(fwd[i]), float(yaw_rate[i])))

    def finish(ex, teacher) -> None:
        kinds = teacher.bank.category
        for j, i in enumerate(ex["done_ids"].tolist()):
            end = "arrived" if ex["done_success"][j] else "fell" if ex["done_fell"][j] else "timed_out"
            episodes[end].append(float(ex["done_closest_m"][j]))
            for c, agree, f, w in pending[i]:
                s = sums[(end, kinds[c].split("_")[0])]
                s[0] += 1
                s[1] += agree
                s[2] += f
                s[3] += abs(w)
            pending[i] = []

    try:
        drive_student(env, args, record, finish)
    finally:
        env.close()
    rows = [
        {
            "ending": end,
            "teacher_clip_kind": kind,
            "steps": int(s[0]),
            "agreement": round(s[1] / s[0], 3),
            "forward_speed_mps": round(s[2] / s[0], 3),
            "abs_yaw_rate_radps": round(s[3] / s[0], 3),
        }
        for (end, kind), s in sorted(sums.items())
    ]
    return {
        "scenario": args.scenario,
        "checkpoint": args.checkpoint or "shipped",
        "speed_range_mps": args.speed_range,
        "near_m": args.near_m,
        "episodes": {k: len(v) for k, v in episodes.items()},
        "closest_m_of_timed_out": sorted(round(c, 2) for c in episodes["timed_out"]),
        "near_target_steps": rows,
    }


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="flat")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--near-m", type=float, default=1.5, help="record the steps this close to the target (m)")
    ap.add_argument("--speed-range", type=float, nargs=2, default=[0.5, 0.9])


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
