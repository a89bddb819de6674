"""The anchor of a primitive fine-tune: states the shipped skills visit, with the action the primitive
they were trained on decodes there for the code they chose.

Why: imitating on inclined ground (``--task.incline-share``) with the codebook frozen still moved how
the decoder realises each code, and the shipped skills, which pick a code every 10 ms, fell from
74–84% to 24–28% on cubes and holes through it (``docs/skill_log.md``). DAgger with
``--dagger.anchor FILE`` adds a regression of the decoder onto these actions, so the codes keep the
meaning the skills learned where the skills go, while the imitation teaches the new ground.

File: a ``.npz`` with ``codes [S] int64``, ``proprio [S, P] float32`` (s^p, the imitation layout),
``actions [S, 12] float32`` and ``fingerprint`` (the primitive that decoded them).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.shipped_skills import shipped_skill_path
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.rl.eval_skill import load_skill_policy
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

ANCHOR_KEYS = ("codes", "proprio", "actions", "fingerprint")


def collect_anchor(
    scenarios: tuple[str, ...], steps: int, num_envs: int, seed: int = 0, primitive: str | None = None
) -> dict[str, np.ndarray]:
    """Drive each scenario's shipped skill (argmax codes) for ``steps`` policy steps in ``num_envs``
    training-distribution worlds and record every (code, s^p, decoded action) it produced."""
    if steps < 1 or num_envs < 1:
        raise QuadinspectError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    prim = load_primitive(primitive)
    codes, proprio, actions = [], [], []
    torch.set_num_threads(1)
    for k, scenario in enumerate(scenarios):
        task = dataclasses.replace(NavigationConfig(scenario=scenario), num_envs=num_envs, seed=seed + k)
        env = CodebookEnv(NavigationEnv(task), prim)
        try:
            obs = env.get_observations()
            model = load_skill_policy(obs, shipped_skill_path(scenario), "skill", prim, scenario)
            with torch.inference_mode():
                for _ in range(steps):
                    act = model(obs, stochastic_output=False)
                    c = act.reshape(-1).round().long().clamp(0, prim.num_codes - 1)
                    s = env.env.history.flat().clone()
                    codes.append(c)
                    proprio.append(s)
                    actions.append(prim.decode(c, s))
                    obs, _, done, ex = env.step(act)
                    if "done_ids" in ex:
                        model.reset(done)
        finally:
            env.close()
    return {
        "codes": torch.cat(codes).numpy(),
        "proprio": torch.cat(proprio).numpy().astype(np.float32),
        "actions": torch.cat(actions).numpy().astype(np.float32),
        "fingerprint": np.array(prim.fingerprint()),
    }


def read_anchor_arrays(path: str | Path, keys: tuple[str, ...], flag: str, kind: str) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of the ``.npz`` at ``path`` (given as ``flag``), or a clear error naming the
    file: missing, unreadable, or not a ``kind`` file (a key absent)."""
    p = Path(path)
    if not p.is_file():
        raise QuadinspectError(f"{flag} {p}: no such file")
    try:
        with np.load(p) as z:
            return {k: z[k] for k in keys}
    except (OSError, ValueError, KeyError) as e:
        raise QuadinspectError(f"{flag} {p}: not {kind} file ({keys}): {e}") from None


def load_anchor(path: str | Path, proprio_dim: int, num_codes: int) -> dict[str, torch.Tensor | str]:
    """The anchor file ``path`` as tensors, checked against the student's sizes (a clear error naming
    the file otherwise)."""
    p = Path(path)
    d = read_anchor_arrays(p, ANCHOR_KEYS, "--dagger.anchor", "an anchor")
    codes, prop, act = d["codes"], d["proprio"], d["actions"]
    n = len(codes)
    if n == 0 or prop.shape != (n, proprio_dim) or act.shape != (n, 12):
        raise QuadinspectError(
            f"--dagger.anchor {p}: expected codes [S], proprio [S, {proprio_dim}], actions [S, 12]; got "
            f"{codes.shape}, {prop.shape}, {act.shape}"
        )
    if codes.min() < 0 or codes.max() >= num_codes:
        raise QuadinspectError(f"--dagger.anchor {p}: code indices outside [0, {num_codes})")
    if not (np.isfinite(prop).all() and np.isfinite(act).all()):
        raise QuadinspectError(f"--dagger.anchor {p}: holds NaN or Inf values")
    return {
        "codes": torch.as_tensor(codes, dtype=torch.long),
        "proprio": torch.as_tensor(prop, dtype=torch.float32),
        "actions": torch.as_tensor(act, dtype=torch.float32),
        "fingerprint": str(d["fingerprint"]),
    }
