"""Where and how do the rough failures stop? Replays failed trials of a rough ``eval.json`` and traces them.

    .venv/bin/python benchmarks/skill/rough_stall.py --eval EVAL.json [--policy teacher|skill]
        [--checkpoint FILE] [--min-slope 8] [--min-margin 0] [--max-cases 12] [--friction 0.45] [--json FILE]

Each failed trial of ``--eval`` on an incline of at least ``--min-slope`` degrees is rebuilt from its
recorded parameters (the scenario generator is deterministic in them and the seed) and run again with
the same speed command and foot friction (``--friction`` for records from before the trials kept theirs). Per
episode it reports where the robot ended relative to the hill (m along the course from the foot of the
climb; the rough courses' failures end about 0.2 m before it, `pretrained/skills/rough/eval.json`),
and over its last 3 s: the forward speed, the trunk pitch against the ground's, how often each foot is
in contact and how far the front feet stand past the foot of the climb, the trunk's contacts and the
teacher's clip. That separates a gait that cannot step onto the incline from one that slides back.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from probe_cli import FixedRoughWorlds, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.rl.eval_skill import load_skill_policy
from quadinspect.sim.batch import skill_sim_config
from quadinspect.tasks import quat as Q
from quadinspect.tasks.navigation import NavigationConfig
from quadinspect.terrain.base import LEAD_IN, Course
from quadinspect.terrain.rough import RoughParams, friction_margin

_COURSE_KEYS = ("distance_m", "corridor_width_m", "body_friction")


def params_from_record(rec: dict) -> tuple[RoughParams, int]:
    """(RoughParams, seed) of a trial record's ``params`` (``Scenario.params`` plus the seed)."""
    rec = dict(rec)
    seed = int(rec.pop("seed"))
    course = Course(**{k: rec.pop(k) for k in _COURSE_KEYS})
    return RoughParams(course=course, **rec), seed


def probe(args: argparse.Namespace) -> dict:
    """Replay and trace the failed steep trials; see the module docstring."""
    torch.set_num_threads(1)
    trials = json.loads(Path(args.eval).read_text())["per_trial"]

    def margin(t: dict) -> float:
        return float(friction_margin(t.get("foot_friction", args.friction), t["params"]["slope_deg"]))

    steep = [t for t in trials if t["params"]["slope_deg"] >= args.min_slope and margin(t) >= args.min_margin]
    failed = [t for t in steep if not t["success"]][: args.max_cases]
    if not failed:
        raise SystemExit(f"{args.eval}: no failed trial on an incline of {args.min_slope}° or more")
    FixedRoughWorlds.cases = [params_from_record(t["params"]) for t in failed]
    n = len(failed)
    sim = dataclasses.replace(skill_sim_config(n), foot_friction_range=(args.friction, args.friction))
    task = NavigationConfig(scenario="rough", num_envs=n, seed=1, world_refresh_prob=0.0, sim=sim)
    env = CodebookEnv(FixedRoughWorlds(task), load_primitive(None))
    e = env.env
    e.v_cmd[:] = torch.tensor([t["speed_cmd_mps"] for t in failed])
    friction = np.array([t.get("foot_friction", args.friction) for t in failed])
    e.sim.reset(np.arange(n), qpos=e.sim.qpos.copy(), foot_friction=friction)  # at rest, as spawned
    start_xy = e.root_pos[:, :2].clone()
    heading = (e.target_xy - start_xy) / (e.target_xy - start_xy).norm(dim=-1, keepdim=True)
    steps = int(args.seconds / e.dt)
    e.time_limit[:] = steps + 10
    obs = env.get_observations()
    teacher = teacher_for(e, None)
    model = None
    if args.policy == "skill":
        ckpt = Path(args.checkpoint) if args.checkpoint else None
        kind = "prior" if ckpt and ckpt.name != "skill.pt" else "skill"  # a DAgger prior's file, or a skill.pt
        model = load_skill_policy(obs, ckpt, kind, env.primitive, "rough")
    keys = ("alive", "along", "vx", "pitch", "heading_err", "contact", "front_past", "trunk", "clip", "slope")
    rec: dict[str, list] = {k: [] for k in keys}
    ended = torch.zeros(n, dtype=torch.bool)
    outcome = ["running"] * n
    try:
        with torch.inference_mode():
            for _ in range(steps):
                code = teacher.act(obs, e)
                act = code[:, None].float() if model is None else model(obs)
                obs, _, done, ex = env.step(act)
                if model is not None:
                    model.reset(done)
                if "done_ids" in ex:
                    for j, i in enumerate(ex["done_ids"].tolist()):
                        if not ended[i]:
                            outcome[i] = "arrived" if bool(ex["done_success"][j]) else "fell"
                    ended[ex["done_ids"]] = True
                s = e.sim
                rec["alive"].append((~ended).numpy().copy())
                along = ((e.root_pos[:, :2] - start_xy) * heading).sum(-1) - LEAD_IN
                feet = torch.from_numpy(np.asarray(s.foot_pos, dtype=np.float32))
                feet_along = ((feet[:, :, :2] - start_xy[:, None]) * heading[:, None]).sum(-1) - LEAD_IN
                rec["along"].append(along.numpy().copy())
                rec["vx"].append((e.lin_vel_world[:, :2] * heading).sum(-1).numpy().copy())
                # nose-up positive: gravity's body-x component is −sin(pitch) when the nose points up
                rec["pitch"].append(-torch.asin(Q.projected_gravity(e.root_quat)[:, 0].clamp(-1, 1)).numpy().copy())
                course_yaw = torch.atan2(heading[:, 1], heading[:, 0])
                err = torch.remainder(Q.yaw_of(e.root_quat) - course_yaw + math.pi, 2 * math.pi) - math.pi
                rec["heading_err"].append(err.numpy().copy())
                rec["contact"].append(np.asarray(s.foot_contact).copy())
                rec["front_past"].append(feet_along[:, :2].numpy().copy())  # FL, FR: canonical foot order
                rec["trunk"].append(np.asarray(s.trunk_contact).copy())
                rec["clip"].append(teacher.clip.numpy().copy())
                rec["slope"].append(teacher.slope.numpy().copy())
                if bool(ended.all()):
                    break
    finally:
        env.close()
    arr = {k: np.stack(v) for k, v in rec.items()}
    tail = int(3.0 / e.dt)
    names = teacher.bank.names
    rows = []
    for i, t in enumerate(failed):
        alive = np.flatnonzero(arr["alive"][:, i])
        last = alive[-tail:] if len(alive) else alive
        p = t["params"]
        rows.append(
            {
                "slope_deg": round(p["slope_deg"], 1),
                "body_friction": round(p["body_friction"], 2),
                "amplitude_m": round(p["amplitude_m"], 3),
                "speed_cmd_mps": round(t["speed_cmd_mps"], 2),
                "foot_friction": round(float(friction[i]), 2),
                "recorded": "fell" if t["fell"] else "timeout",
                "replayed": outcome[i],
                "farthest_up_m": round(float(arr["along"][alive, i].max()), 2),
                "ended_at_m": round(float(arr["along"][last[-1], i]), 2),
                "tail_vx_mps": round(float(arr["vx"][last, i].mean()), 2),
                "tail_pitch_deg": round(float(np.degrees(arr["pitch"][last, i]).mean()), 1),
                "tail_heading_vs_course_deg": round(float(np.degrees(np.abs(arr["heading_err"][last, i])).mean()), 0),
                "rearmost_m": round(float(np.min(arr["along"][alive, i])), 2),
                "tail_teacher_slope_deg": round(float(np.degrees(np.arctan(arr["slope"][last, i])).mean()), 1),
                "tail_contact_share_FL_FR_RL_RR": [round(float(x), 2) for x in arr["contact"][last, i].mean(0)],
                "tail_front_feet_past_foot_m": [round(float(x), 2) for x in arr["front_past"][last, i].mean(0)],
                "tail_trunk_contact_share": round(float(arr["trunk"][last, i].mean()), 2),
                "tail_clips": dict(Counter(names[c] for c in arr["clip"][last, i]).most_common(3)),
            }
        )
    return {"eval": args.eval, "policy": args.policy, "episodes": rows}


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--eval", required=True, help="a rough eval.json whose failed trials are replayed")
    ap.add_argument("--policy", choices=("teacher", "skill"), default="teacher")
    ap.add_argument("--min-slope", type=float, default=8.0)
    ap.add_argument("--max-cases", type=int, default=12)
    ap.add_argument("--min-margin", type=float, default=0.0, help="least foot friction / tan(incline) of a case")
    ap.add_argument("--friction", type=float, default=0.45, help="foot friction where the record has none")
    ap.add_argument("--seconds", type=float, default=30.0)


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
