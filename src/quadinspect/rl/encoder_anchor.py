"""The encoder anchor of a primitive fine-tune: (s^p, reference) inputs the skill teachers feed the
primitive's encoder, with the latent the primitive they were written for encodes there.

Why: the skill teachers (:mod:`quadinspect.rl.motion_matching`) pick their codes through the encoder,
on references the imitation never shows it (clips entered mid-way, re-anchored at the robot, steered).
The stage-D incline fine-tune retrained the encoder (relative weight change 0.7–0.85) and the teachers
lost their fast gaits (holes teacher 90% → 64% of 50 trials; flat teacher at v* 2–3 m/s 20 → 11 of
20), while the stage-C encoder in front of the stage-D decoder had them back (88%, 20 of 20) but
imitated 10° planes at 0.42 completion against 0.82 (``docs/skill_log.md``). DAgger with
``--dagger.encoder-anchor FILE`` lets the encoder learn the new ground while it keeps its old latents
where the teachers go.

File: a ``.npz`` with ``proprio [S, P] float32``, ``reference [S, R] float32``, ``latents [S, D]
float32`` and ``fingerprint`` (the primitive that encoded them; its codes must be kept by the fine-tune's
``--student-init``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.checkpoint import load_checkpoint
from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv, teacher_for
from quadinspect.rl.decoder_anchor import read_anchor_arrays
from quadinspect.rl.motion_matching import MotionMatchingConfig
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

ENCODER_ANCHOR_KEYS = ("proprio", "reference", "latents", "fingerprint")


def collect_encoder_anchor(
    scenario: str,
    teacher: MotionMatchingConfig,
    steps: int,
    num_envs: int,
    seed: int = 0,
    primitive: str | None = None,
    speed_range: tuple[float, float] | None = None,
) -> dict[str, np.ndarray]:
    """Drive the motion-matching teacher (rules ``teacher``) through ``primitive`` for ``steps`` policy
    steps in ``num_envs`` training-distribution worlds of ``scenario`` (speed commands ``speed_range``,
    default the task's) and record every (s^p, reference, latent) it encoded."""
    if steps < 1 or num_envs < 1:
        raise QuadinspectError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    prim = load_primitive(primitive)
    task = dataclasses.replace(NavigationConfig(scenario=scenario), num_envs=num_envs, seed=seed)
    if speed_range is not None:
        task = dataclasses.replace(task, speed_range=tuple(speed_range))
    proprio, reference, latents = [], [], []
    torch.set_num_threads(1)
    env = CodebookEnv(NavigationEnv(task), prim)
    try:
        mm = teacher_for(env.env, primitive, teacher)
        obs = env.get_observations()
        with torch.inference_mode():
            for _ in range(steps):
                codes = mm.act(obs, env.env)
                proprio.append(obs["proprio"].clone())
                reference.append(mm.last_reference.clone())
                latents.append(mm.last_latent.clone())
                obs, _, _, ex = env.step(codes[:, None].float())
                if "done_ids" in ex:
                    mm.reset(ex["done_ids"])
    finally:
        env.close()
    return {
        "proprio": torch.cat(proprio).numpy().astype(np.float32),
        "reference": torch.cat(reference).numpy().astype(np.float32),
        "latents": torch.cat(latents).numpy().astype(np.float32),
        "fingerprint": np.array(prim.fingerprint()),
    }


def merge_encoder_anchors(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One anchor from several collections of the same primitive (a clear error if they differ)."""
    if not parts:
        raise QuadinspectError("no encoder-anchor parts to merge")
    fps = {str(p["fingerprint"]) for p in parts}
    if len(fps) > 1:
        raise QuadinspectError(f"encoder-anchor parts were encoded by different primitives: {sorted(fps)}")
    out = {k: np.concatenate([p[k] for p in parts]) for k in ENCODER_ANCHOR_KEYS[:3]}
    return out | {"fingerprint": parts[0]["fingerprint"]}


def read_encoder_anchor(path: str | Path) -> dict[str, np.ndarray]:
    """The raw arrays of the encoder-anchor file ``path`` (a clear error naming it otherwise)."""
    return read_anchor_arrays(path, ENCODER_ANCHOR_KEYS, "--dagger.encoder-anchor", "an encoder-anchor")


def load_encoder_anchor(
    path: str | Path, proprio_dim: int, reference_dim: int, code_dim: int
) -> dict[str, torch.Tensor | str]:
    """The encoder-anchor file ``path`` as tensors, checked against the student's sizes."""
    d = read_encoder_anchor(path)
    prop, ref, lat = d["proprio"], d["reference"], d["latents"]
    n = len(prop)
    if n == 0 or prop.shape != (n, proprio_dim) or ref.shape != (n, reference_dim) or lat.shape != (n, code_dim):
        raise QuadinspectError(
            f"--dagger.encoder-anchor {path}: expected proprio [S, {proprio_dim}], reference [S, {reference_dim}], "
            f"latents [S, {code_dim}]; got {prop.shape}, {ref.shape}, {lat.shape}"
        )
    if not (np.isfinite(prop).all() and np.isfinite(ref).all() and np.isfinite(lat).all()):
        raise QuadinspectError(f"--dagger.encoder-anchor {path}: holds NaN or Inf values")
    return {
        "proprio": torch.as_tensor(prop, dtype=torch.float32),
        "reference": torch.as_tensor(ref, dtype=torch.float32),
        "latents": torch.as_tensor(lat, dtype=torch.float32),
        "fingerprint": str(d["fingerprint"]),
    }


def splice_encoder(encoder_from: str | Path, rest_from: str | Path) -> dict:
    """The primitive checkpoint ``rest_from`` with the encoder weights of ``encoder_from``: codebook,
    decoder, normaliser and metadata (fingerprint and code lineage) stay ``rest_from``'s, so every skill
    decodes through it exactly as through ``rest_from``, while the teachers pick their codes as through
    ``encoder_from``. Both must share the codebook and the normaliser (a clear error otherwise)."""
    src = load_checkpoint(encoder_from, ("student_state_dict",))["student_state_dict"]
    out = dict(load_checkpoint(rest_from, ("student_state_dict",)))
    state = dict(out["student_state_dict"])
    for key in ("codebook", "obs_mean", "obs_std"):
        if key not in src or src[key].shape != state[key].shape or not torch.equal(src[key], state[key]):
            raise QuadinspectError(
                f"{encoder_from} and {rest_from} differ in their {key}: the encoder would read other inputs or codes"
            )
    enc = [k for k in state if k.startswith("encoder.")]
    if not enc or any(k not in src or src[k].shape != state[k].shape for k in enc):
        raise QuadinspectError(f"{encoder_from}: its encoder does not fit {rest_from}'s")
    state.update({k: src[k].clone() for k in enc})
    out["student_state_dict"] = state
    return out
