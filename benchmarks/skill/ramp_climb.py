"""Can the vocabulary climb a ramp? The teacher on smooth hills of one incline each.

    .venv/bin/python benchmarks/skill/ramp_climb.py [--slopes 0 3 5 7 10 13] [--speeds 0.5 1.0 2.0]
        [--friction 0.7] [--seconds 45] [--primitive FILE] [--json FILE]

One env per (slope, speed): the rough scenario's trapezoid hill (2 m lead-in, 4 m climb, 2 m plateau,
4 m descent) with no noise on it, foot friction ``--friction`` (the skills train on 0.2–0.7), the
target 18 m ahead, the motion-matching teacher (the rough runs' settings: reference tilted onto the
slope) driving. Reports, per env, whether it arrived or fell, how far up the climb it got (m along
the course from the foot of the ramp, its farthest point) and where it was when it arrived, fell or
ran out of time. With the rough skill's failures all on inclines above ≈ 5°
(`pretrained/skills/rough/eval.json`), this separates the gait's reach from the perception's.
``--primitive`` swaps in another primitive checkpoint (default: the shipped one), e.g. one imitated
on inclined ground (``quadinspect train primitive --task.incline-share …``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import torch
from probe_cli import FixedRoughWorlds, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.sim.batch import skill_sim_config
from quadinspect.tasks.navigation import NavigationConfig
from quadinspect.terrain.base import LEAD_IN, Course
from quadinspect.terrain.rough import RoughParams


def probe(args: argparse.Namespace) -> dict:
    """Run one episode per (slope, speed); see the module docstring."""
    torch.set_num_threads(1)
    cases = list(itertools.product(args.slopes, args.speeds))
    course = Course(distance_m=18.0, corridor_width_m=5.0)
    FixedRoughWorlds.cases = [
        (RoughParams(course=course, amplitude_m=0.0, slope_deg=s, slope_length_m=4.0, plateau_m=2.0), k)
        for k, (s, _) in enumerate(cases)
    ]
    n = len(cases)
    sim = dataclasses.replace(skill_sim_config(n), foot_friction_range=(args.friction, args.friction))
    task = NavigationConfig(scenario="rough", num_envs=n, seed=1, world_refresh_prob=0.0, sim=sim)
    env = CodebookEnv(FixedRoughWorlds(task), load_primitive(args.primitive))
    e = env.env
    e.v_cmd[:] = torch.tensor([v for _, v in cases])
    d0 = (e.target_xy - e.root_pos[:, :2]).norm(dim=-1)
    e.time_limit[:] = (args.seconds / e.dt) + 1
    obs = env.get_observations()
    teacher = teacher_for(e, None)
    ended = torch.zeros(n, dtype=torch.bool)
    arrived = torch.zeros(n, dtype=torch.bool)
    fell = torch.zeros(n, dtype=torch.bool)
    best = torch.zeros(n)
    last = torch.zeros(n)  # along the course at the last step before the episode ended
    try:
        with torch.inference_mode():
            for _ in range(int(args.seconds / e.dt)):
                obs, _, _, ex = env.step(teacher.act(obs, e)[:, None].float())
                if "done_ids" in ex:  # those envs were reset: their state is the next episode's start
                    ids = ex["done_ids"]
                    arrived[ids] |= ex["done_success"] & ~ended[ids]
                    fell[ids] |= ex["done_fell"] & ~ended[ids]
                    ended[ids] = True
                along = d0 - (e.target_xy - e.root_pos[:, :2]).norm(dim=-1) - LEAD_IN
                last = torch.where(ended, last, along)
                best = torch.where(ended, best, torch.maximum(best, along))
                if bool(ended.all()):
                    break
    finally:
        env.close()
    rows = [
        {
            "slope_deg": s,
            "speed_cmd_mps": v,
            "arrived": bool(arrived[i]),
            "fell": bool(fell[i]),
            "farthest_up_m": round(float(best[i]), 2),
            "ended_at_m": round(float(last[i]), 2),
        }
        for i, (s, v) in enumerate(cases)
    ]
    return {
        "friction": args.friction,
        "climb_m": 4.0,
        "seconds": args.seconds,
        "primitive": args.primitive or "shipped",
        "episodes": rows,
    }


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--slopes", type=float, nargs="+", default=[0.0, 3.0, 5.0, 7.0, 10.0, 13.0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--friction", type=float, default=0.7)
    ap.add_argument("--seconds", type=float, default=45.0)
    ap.add_argument("--primitive", default=None, help="primitive checkpoint (default: the shipped one)")


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
