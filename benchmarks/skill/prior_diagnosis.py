"""Does a skill network pick codes that decode to the motion-matching teacher's action?

    .venv/bin/python benchmarks/skill/prior_diagnosis.py CHECKPOINT [--envs 32] [--steps 150] [--json FILE]

The teacher drives every env on flat ground (so the states are the walking states the prior must
reproduce); each step the network's most likely code and the teacher's code are both decoded by the
frozen primitive *in the same state*, with every other code of the codebook for scale. Reported (means
over envs and steps; action distances in the primitive's action units, ‖Δa‖₂ over the 12 joints):

* ``agreement``: share of steps where the network's code is the teacher's;
* ``action_error_argmax``: ‖a(network's code) − a(teacher's code)‖;
* ``action_error_expected``: the same, expected under the network's categorical;
* ``action_error_random_code`` / ``action_error_nearest_other_code``: a uniformly drawn code / the code
  whose action is nearest the teacher's, other than the teacher's own (how distinct codes are);
* ``argmax_rank``: how many codes decode nearer the teacher's action than the network's choice (0 best).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from probe_cli import teacher_step

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.checkpoint import load_checkpoint
from quadinspect.rl.codebook_env import CodebookEnv, make_skill_model, teacher_for
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv


def diagnose(checkpoint: Path, envs: int, steps: int, seed: int) -> dict:
    """Run the teacher-driven episodes and return the averaged measures above."""
    torch.set_num_threads(1)
    prim = load_primitive(None)
    env = CodebookEnv(NavigationEnv(NavigationConfig(scenario="flat", num_envs=envs, seed=seed)), prim)
    try:
        obs = env.get_observations()
        teacher = teacher_for(env.env, None)
        net = make_skill_model(obs)
        d = load_checkpoint(checkpoint, ())
        net.load_state_dict(d.get("student_state_dict") or d["actor_state_dict"])
        net.eval()
        k = prim.num_codes
        book = prim.codebook
        rows = torch.arange(envs)
        acc = dict.fromkeys(
            (
                "agreement",
                "action_error_argmax",
                "action_error_expected",
                "action_error_random_code",
                "action_error_nearest_other_code",
                "argmax_rank",
            ),
            0.0,
        )
        with torch.inference_mode():
            for _ in range(steps):
                label = teacher.act(obs, env.env)
                logits = net.logits(obs)
                pick = logits.argmax(-1)
                proprio = env.env.history.flat()
                acts = prim.decode(book.repeat(envs, 1), proprio.repeat_interleave(k, 0)).reshape(envs, k, -1)
                dist = (acts - acts[rows, label][:, None]).norm(dim=-1)
                others = dist.clone()
                others[rows, label] = float("inf")
                acc["agreement"] += float((pick == label).float().mean())
                acc["action_error_argmax"] += float(dist[rows, pick].mean())
                acc["action_error_expected"] += float((torch.softmax(logits, -1) * dist).sum(-1).mean())
                acc["action_error_random_code"] += float(dist.mean())
                acc["action_error_nearest_other_code"] += float(others.min(-1).values.mean())
                acc["argmax_rank"] += float((dist < dist[rows, pick][:, None]).sum(-1).float().mean())
                obs = teacher_step(env, label, net, teacher)
    finally:
        env.close()
    return {
        "checkpoint": str(checkpoint),
        "envs": envs,
        "steps": steps,
        "seed": seed,
        **{key: round(v / steps, 4) for key, v in acc.items()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    result = diagnose(a.checkpoint, a.envs, a.steps, a.seed)
    print(json.dumps(result, indent=1))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
