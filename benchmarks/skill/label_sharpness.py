"""How much action blur do DAgger's soft labels carry, by label temperature?

    .venv/bin/python benchmarks/skill/label_sharpness.py [--scenario holes] [--envs 32] [--seed 3]
        [--steps 400] [--factors 0.1 0.03 0.01 0.003] [--json FILE]

The teacher (the holes runs' settings) drives every env. At each step its soft label
q_k ∝ exp(−‖z_e − e_k‖² / τ), τ = factor × the batch's mean nearest-code distance
(:meth:`~quadinspect.rl.motion_matching.MotionMatchingTeacher.act_soft`), is recomputed for each
``factor``, and every code is decoded by the frozen primitive on the same proprioception. Reported per
factor: the label's entropy (nats), the mass on the teacher's own code, and the label-weighted mean
distance of the decoded actions from the teacher's action (decoder units: what a student that matched
the label exactly would still get wrong, on average, if it sampled from it).
"""

from __future__ import annotations

import argparse

import torch
from probe_cli import probe_policies, run_probe, teacher_step

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.rl.motion_matching import soft_labels
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv


def probe(args: argparse.Namespace) -> dict:
    """Teacher-driven steps; per temperature factor the label statistics above."""
    torch.set_num_threads(1)
    task = NavigationConfig(scenario=args.scenario, num_envs=args.envs, seed=args.seed, world_refresh_prob=1.0)
    prim = load_primitive(None)
    env = CodebookEnv(NavigationEnv(task), prim)
    stats = {f: {"entropy": 0.0, "own_code_mass": 0.0, "action_blur": 0.0} for f in args.factors}
    codes = torch.arange(prim.codebook.shape[0])
    steps = 0
    try:
        e, obs = env.env, env.get_observations()
        model, teacher = probe_policies(env, obs, args.checkpoint, args.scenario)
        with torch.inference_mode():
            for t in range(args.steps):
                label, _ = teacher.act_soft(obs, e, 0.1)  # advances the teacher by one step
                if t % args.every == 0:
                    z_e = teacher.last_latent
                    proprio = obs["proprio"][:, : prim.proprio_dim]
                    n, k = len(z_e), len(codes)
                    # every code decoded on every env's proprioception: [N, K, A]
                    acts = prim.decode(codes.repeat(n), proprio.repeat_interleave(k, 0)).view(n, k, -1)
                    own = acts[torch.arange(n), label]
                    dist = (acts - own[:, None]).norm(dim=-1)
                    for f in args.factors:
                        q = soft_labels(z_e, prim.codebook, f)
                        s = stats[f]
                        s["entropy"] += float(-(q * q.clamp(min=1e-12).log()).sum(-1).mean())
                        s["own_code_mass"] += float(q[torch.arange(n), label].mean())
                        s["action_blur"] += float((q * dist).sum(-1).mean())
                    steps += 1
                obs = teacher_step(env, label, model, teacher)
    finally:
        env.close()
    return {
        "scenario": args.scenario,
        "envs": args.envs,
        "steps": args.steps,
        "seed": args.seed,
        "by_factor": [{"factor": f, **{k: round(v / steps, 4) for k, v in stats[f].items()}} for f in args.factors],
    }


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="holes")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--every", type=int, default=10, help="measure every this many steps")
    ap.add_argument("--factors", type=float, nargs="+", default=[0.1, 0.03, 0.01, 0.003])


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
