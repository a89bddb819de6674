"""Where does a holes skill get stuck, and can the teacher get it out?

    .venv/bin/python benchmarks/skill/holes_stalls.py [--checkpoint FILE] [--envs 32] [--seed 3]
        [--speed-lo 0.5 --speed-hi 3.0] [--handover] [--json FILE]

Each env runs one episode of the skill (the shipped holes skill by default) on a freshly sampled holes
course; the motion-matching teacher (the holes settings: ramp 2 m/s², no walk before a crawl) follows
along on the student's states, as in DAgger. An env **stalls** when its trunk is crouched (height below
``--crouch-m``) and it got less than 0.2 m nearer the target over the last 3 s. Reported per outcome
(success / fall / time-out): how many stalled, where (inside a crawl zone by the teacher's cue or
outside it), and how far they crept back while crouched (the student's own steps). With
``--handover`` a stalled env is driven by the teacher from then on: the share of handed-over episodes
that still arrive says whether the teacher's labels on those states lead out of them (DAgger can only
teach what its labels show).
"""

from __future__ import annotations

import argparse

import torch
from probe_cli import probe_policies, run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

WINDOW_S = 3.0
"""A stall: less than ``PROGRESS_M`` nearer the target over this long while crouched."""
PROGRESS_M = 0.2


def probe(args: argparse.Namespace) -> dict:
    """Run the episodes; returns the tallies described in the module docstring."""
    torch.set_num_threads(1)
    n = args.envs
    task = NavigationConfig(
        scenario="holes", num_envs=n, seed=args.seed, speed_range=(args.speed_lo, args.speed_hi), world_refresh_prob=0.0
    )
    env = CodebookEnv(NavigationEnv(task), load_primitive(None))
    try:
        e, obs = env.env, env.get_observations()
        model, teacher = probe_policies(env, obs, args.checkpoint, "holes")
        window = int(round(WINDOW_S / e.dt))
        dist = torch.zeros(window, n)  # ring of distances to the target
        running = torch.ones(n, dtype=torch.bool)
        stalled = torch.zeros(n, dtype=torch.bool)
        stall_in_zone = torch.zeros(n, dtype=torch.bool)
        crouched_back_m = torch.zeros(n)
        outcome = [""] * n
        prev_d = None
        with torch.inference_mode():
            for step in range(e.max_episode_length + 1):
                label, _ = teacher.act_soft(obs, e, 0.1)
                cue = teacher.obstacle_cues(e, obs["command"][:, 2])
                code = model(obs).reshape(-1).long()
                act = torch.where(stalled & args.handover, label, code)
                d = (e.target_xy - e.root_pos[:, :2]).norm(dim=-1)
                crouched = e.root_pos[:, 2] < args.crouch_m
                if prev_d is not None:
                    crouched_back_m += (d - prev_d).clamp(min=0) * (
                        crouched & running & ~(stalled & args.handover)
                    ).float()
                prev_d = d.clone()
                dist[step % window] = d
                if step >= window:
                    progress = dist[(step + 1) % window] - d  # nearer over the last WINDOW_S
                    new = running & ~stalled & crouched & (progress < PROGRESS_M)
                    stall_in_zone |= new & (cue >= 0 if cue is not None else torch.zeros_like(new))
                    stalled |= new
                obs, _, done, ex = env.step(act[:, None].float())
                if "done_ids" in ex:
                    for j, i in enumerate(ex["done_ids"].tolist()):
                        if running[i]:
                            ok, fell = bool(ex["done_success"][j]), bool(ex["done_fell"][j])
                            outcome[i] = "success" if ok else "fall" if fell else "timeout"
                    running[ex["done_ids"]] = False
                    model.reset(done)
                    teacher.reset(ex["done_ids"])
                if not running.any():
                    break
    finally:
        env.close()
    rows = {}
    for kind in ("success", "fall", "timeout"):
        ids = [i for i in range(n) if outcome[i] == kind]
        st = [i for i in ids if stalled[i]]
        rows[kind] = {
            "episodes": len(ids),
            "stalled": len(st),
            "stalled_in_crawl_zone": sum(bool(stall_in_zone[i]) for i in st),
            "mean_crept_back_crouched_m": float(crouched_back_m[st].mean()) if st else 0.0,
        }
    return {"checkpoint": args.checkpoint or "shipped", "handover": args.handover, "envs": n, **rows}


def _options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--speed-lo", type=float, default=0.5)
    ap.add_argument("--speed-hi", type=float, default=3.0)
    ap.add_argument("--crouch-m", type=float, default=0.22, help="trunk height below which the robot crouches")
    ap.add_argument("--handover", action="store_true")


if __name__ == "__main__":
    run_probe(__doc__, probe, _options)
