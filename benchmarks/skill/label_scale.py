"""How far the batch statistic behind the soft labels' τ is blown up by envs far from every code.

    .venv/bin/python benchmarks/skill/label_scale.py [--scenario hurdles] [--primitive FILE] [--envs 32]
        [--seed 3] [--steps 600] [--leap] [--json FILE]

The motion-matching teacher drives every env (``--leap``: the hurdles runs' timed leap, lookahead 1.2 m,
clips tracked in ≥ 80% of their primitive episodes; hurdles then run with the terrain curriculum, levels
uniform in [0, 1], as those runs train). At every step the squared distance of each env's latent to its
nearest code is recorded, and the labels ``soft_labels`` gives at temperature 0.1 are built both ways,
τ from the batch's mean and from its median. Reported: the distances' quantiles, the per-step ratio
mean / median (how much the outliers raise the mean's τ), and per scale the label entropy (nats; uniform
over 256 codes is 5.55) and the mass on the top code, each the median over envs, averaged over steps.
Only the teacher runs (the shared ``--checkpoint`` option is unused).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import torch
from probe_cli import run_probe

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.rl.motion_matching import LABEL_SCALES, MotionMatchingConfig, soft_labels
from quadinspect.tasks.navigation import CurriculumConfig, NavigationConfig, NavigationEnv

TEMPERATURE = 0.1
"""The label temperature of every shipped skill's DAgger run."""


def probe(args: argparse.Namespace) -> dict:
    """Teacher-driven steps; the nearest-code distances and the labels under each scale."""
    torch.set_num_threads(1)
    task = NavigationConfig(scenario=args.scenario, num_envs=args.envs, seed=args.seed)
    teacher_cfg = MotionMatchingConfig()
    if args.leap:
        teacher_cfg = MotionMatchingConfig(leap_lookahead_m=1.2, leap_timing=True, min_primitive_success=0.8)
        if args.scenario == "hurdles":
            task = dataclasses.replace(task, curriculum=CurriculumConfig(enabled=True, init_max_level=1.0, step=0.1))
    primitive = args.primitive or None
    env = CodebookEnv(NavigationEnv(task), load_primitive(primitive))
    nearest: list[np.ndarray] = []
    labels = {s: {"entropy": [], "top_mass": []} for s in LABEL_SCALES}
    try:
        teacher = teacher_for(env.env, primitive, teacher_cfg)
        codebook = teacher.net.codebook
        obs = env.get_observations()
        with torch.inference_mode():
            for _ in range(args.steps):
                code, _ = teacher.act_soft(obs, env.env, TEMPERATURE)
                z = teacher.last_latent
                nearest.append(torch.cdist(z, codebook).square().min(-1).values.numpy())
                for s in LABEL_SCALES:
                    q = soft_labels(z, codebook, TEMPERATURE, s)
                    entropy = -(q * q.clamp(min=1e-12).log()).sum(-1)
                    labels[s]["entropy"].append(float(entropy.median()))
                    labels[s]["top_mass"].append(float(q.max(-1).values.median()))
                obs, _, _, ex = env.step(code[:, None].float())
                if "done_ids" in ex:
                    teacher.reset(ex["done_ids"])
    finally:
        env.close()
    d = np.stack(nearest)  # [steps, envs]
    ratio = d.mean(1) / np.maximum(np.median(d, 1), 1e-9)
    return {
        "scenario": args.scenario,
        "primitive": args.primitive or "shipped",
        "leap_teacher": bool(args.leap),
        "envs": args.envs,
        "steps": args.steps,
        "seed": args.seed,
        "nearest_sq_dist": _quantiles(d, {"median": 50, "p95": 95, "p99": 99, "max": 100}, 3)
        | {"mean": round(float(d.mean()), 3)},
        "mean_over_median_per_step": _quantiles(ratio, {"median": 50, "p90": 90, "max": 100}, 2),
        "labels": {s: {k: round(float(np.mean(v)), 3) for k, v in labels[s].items()} for s in LABEL_SCALES},
    }


def _quantiles(x: np.ndarray, at: dict[str, float], digits: int) -> dict[str, float]:
    """{name: the ``at[name]`` percentile of ``x``}, rounded."""
    return {k: round(float(np.percentile(x, p)), digits) for k, p in at.items()}


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="hurdles")
    ap.add_argument("--primitive", default="", help="primitive (eval.json beside it); empty = the shipped one")
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--leap", action="store_true", help="the hurdles runs' timed-leap teacher")


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
