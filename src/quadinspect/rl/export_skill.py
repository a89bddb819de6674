"""Export a trained skill (skill network + frozen primitive decoder) to ONNX for a real Go2 (issue 11, item 6).

``quadinspect export skill --checkpoint SKILL.pt --out DIR`` writes

* ``skill_policy.onnx`` — one policy step: inputs ``proprio [B, P]``, ``command [B, 3]``,
  ``height_map [B, Hm]``, ``depth [B, Dp]``, ``rays [B, R]`` (raw; the skill network's observation
  normaliser and the decoder's are inside the graph) and the LSTM state ``h``, ``c`` ``[1, B, 32]``
  (zeros at an episode start); outputs ``code [B]`` (int64, the most likely code), ``logits [B, K]``
  (to sample instead), ``actions [B, 12]`` (the frozen primitive's decoder on that code's vector and
  s^p) and the next ``h_out``, ``c_out``;
* ``codebook.npy`` — the primitive's code vectors ``[K, D]`` (float32), for a controller that samples;
* ``metadata.json`` — the primitive's deployment facts (joint names and SDK maps, stand pose, PD gains
  and torque limits, action law, rates; :func:`quadinspect.rl.export.export_metadata`) with the skill's
  own observation: layout of every input, the sensors' configuration, command semantics and the
  recurrent state (also stored as the ONNX file's ``metadata_props``).

Deployment law as for the primitive: every 10 ms ``q_target = q + action_scale · actions``, held by the
PD law at 500 Hz. The torch exporter's TorchScript path is used (the LSTM with an explicit state does not
go through ``torch.export``); the batch dimension is dynamic.
"""

from __future__ import annotations

import contextlib
import io
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import torch
import tyro

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import atomic_path, save_npy, staged_dir, write_json
from quadinspect.policies.checkpoint import load_checkpoint
from quadinspect.policies.primitive import (
    PRIMITIVE_KIND,
    code_fingerprints,
    load_vqvae,
    shipped_primitive_path,
)
from quadinspect.policies.skill import PROXIMITY_SCALE_M, SkillModel
from quadinspect.policies.vqvae import VQVAEPolicy
from quadinspect.rl.codebook_env import ACTOR_GROUPS, check_primitive, make_skill_model
from quadinspect.rl.export import display_path, export_metadata

POLICY_FILE, CODEBOOK_FILE, METADATA_FILE = "skill_policy.onnx", "codebook.npy", "metadata.json"
FORMAT = "quadinspect.skill.onnx/1"
INPUTS: tuple[str, ...] = (*ACTOR_GROUPS, "h", "c")
OUTPUTS: tuple[str, ...] = ("code", "logits", "actions", "h_out", "c_out")


@dataclass(kw_only=True)
class SkillExportConfig:
    """``quadinspect export skill`` settings."""

    opset: int = 17
    """ONNX opset version of the TorchScript exporter."""
    check_steps: int = 20
    """Steps of a recurrent rollout on random inputs on which onnxruntime is compared with torch (0 = skip)."""
    check_batch: int = 8
    atol: float = 1e-4
    """Largest |onnxruntime − torch| action difference, and logit difference relative to the largest
    logit (≥ 1), accepted by the check (a sharpened policy's logits run to tens)."""
    seed: int = 0


_DEFAULTS = SkillExportConfig()


class _Step(torch.nn.Module):
    """One step of the skill policy as ONNX sees it (see the module docstring)."""

    def __init__(self, model: SkillModel, net: VQVAEPolicy):
        super().__init__()
        self.model, self.net = model, net
        self.register_buffer("codebook", net.codebook.detach().clone())

    def forward(self, proprio, command, height_map, depth, rays, h, c):
        obs = {"proprio": proprio, "command": command, "height_map": height_map, "depth": depth, "rays": rays}
        out, (h2, c2) = self.model.rnn.rnn(self.model._features(obs).unsqueeze(0), (h, c))
        logits = self.model.head(out.squeeze(0))
        code = logits.argmax(dim=-1)
        return code, logits, self.net.decode(self.codebook[code], proprio), h2, c2


def load_skill_network(checkpoint: Path) -> tuple[SkillModel, dict]:
    """The actor of a skill checkpoint (PPO's ``actor_state_dict`` or a prior's ``student_state_dict``),
    frozen, in eval mode, and the checkpoint dict."""
    d = load_checkpoint(checkpoint, ("config", "obs_layout"))
    if d.get("kind") == PRIMITIVE_KIND:
        raise QuadinspectError(f"{checkpoint}: a primitive checkpoint, not a skill checkpoint (use 'export primitive')")
    weights = d.get("actor_state_dict", d.get("student_state_dict"))
    if weights is None:
        raise QuadinspectError(f"{checkpoint}: not a skill checkpoint (no actor_state_dict or student_state_dict)")
    layout = d["obs_layout"]
    try:
        dims = {g: int(layout[g][-1][2]) for g in ACTOR_GROUPS}
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise QuadinspectError(f"{checkpoint}: obs_layout lacks the groups {', '.join(ACTOR_GROUPS)} ({e})") from e
    model = make_skill_model({g: torch.zeros(1, n) for g, n in dims.items()})
    try:
        model.load_state_dict(weights)
    except (RuntimeError, KeyError, TypeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise QuadinspectError(f"{checkpoint}: weights do not fit the skill network ({first[:200]})") from e
    return model.eval().requires_grad_(False), d


def skill_metadata(model: SkillModel, net: VQVAEPolicy, prim_meta: dict, d: dict, checkpoint: Path, prim: Path):
    """Deployment facts: the primitive's (PD, joints, action law, rates) and the skill's observation."""
    doc = export_metadata(net, prim_meta, prim)
    task = (d.get("config") or {}).get("task") or {}
    hidden = model.rnn.rnn.hidden_size
    doc.update(
        {
            "format": FORMAT,
            "checkpoint": display_path(checkpoint),
            "primitive_checkpoint": display_path(prim),
            "scenario": d.get("scenario", task.get("scenario")),
            "files": {"policy": POLICY_FILE, "codebook": CODEBOOK_FILE},
            "observation": {
                "inputs": list(ACTOR_GROUPS),
                "layout": {g: d["obs_layout"][g] for g in ACTOR_GROUPS},
                "sensors": task.get("sensors"),
                "history": task.get("history"),
                "notes": "rows are [name, start, stop]; proprio exactly as the primitive's (newest frame "
                "first); command = target (x, y) in the heading frame (m) and the speed command (m/s); "
                "height_map is surface − root (m), depth and rays are distances (m)",
                "normalizer": {"applied_inside_onnx": True},
                "target_features": (
                    f"inside the ONNX graph: (x, y) / d and exp(-d / {PROXIMITY_SCALE_M} m) of the command's target"
                    if model.target_fc is not None
                    else None
                ),
            },
            "recurrent_state": {
                "inputs": ["h", "c"],
                "outputs": ["h_out", "c_out"],
                "shape": [1, "batch", hidden],
                "reset": "zeros at an episode start (a respawn)",
            },
            "outputs": {
                "code": "int64 [B], most likely code",
                "logits": f"[B, {net.cfg.num_codes}] over the codebook (sample to explore)",
                "actions": "[B, 12] decoder output on the chosen code; q_target = q + scale * actions",
            },
        }
    )
    return doc


def _export(step: _Step, dims: dict[str, int], hidden: int, path: Path, opset: int, metadata: dict) -> None:
    import onnx

    example = tuple(torch.zeros(2, dims[g]) for g in ACTOR_GROUPS) + (torch.zeros(1, 2, hidden),) * 2
    axes = {g: {0: "batch"} for g in ACTOR_GROUPS} | {k: {1: "batch"} for k in ("h", "c", "h_out", "c_out")}
    axes |= {k: {0: "batch"} for k in ("code", "logits", "actions")}
    buf = io.BytesIO()
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            step.eval(),
            example,
            buf,
            input_names=list(INPUTS),
            output_names=list(OUTPUTS),
            dynamic_axes=axes,
            opset_version=opset,
            dynamo=False,
        )
    model = onnx.load_from_string(buf.getvalue())
    onnx.checker.check_model(model)
    for k, v in metadata.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, json.dumps(v)
    model.producer_name = "quadinspect"
    atomic_path(path, lambda tmp: onnx.save(model, str(tmp)))


def check_parity(step: _Step, dims: dict[str, int], hidden: int, path: Path, cfg: SkillExportConfig) -> dict:
    """A recurrent rollout of ``check_steps`` steps on random inputs in torch and in onnxruntime, each
    feeding its own LSTM state back: max |Δlogits|, max |Δactions| and the share of equal codes."""
    import onnxruntime as ort

    g = torch.Generator().manual_seed(cfg.seed)
    b = cfg.check_batch
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    h = c = torch.zeros(1, b, hidden)
    hn, cn = h.numpy(), c.numpy()
    worst_logit = worst_action = scale = 0.0
    same = 0
    with torch.no_grad():
        for _ in range(cfg.check_steps):
            x = [torch.randn(b, dims[k], generator=g) for k in ACTOR_GROUPS]
            code, logits, actions, h, c = step(*x, h, c)
            o = sess.run(None, {**{k: v.numpy() for k, v in zip(ACTOR_GROUPS, x, strict=True)}, "h": hn, "c": cn})
            hn, cn = o[3], o[4]
            worst_logit = max(worst_logit, float(np.abs(o[1] - logits.numpy()).max()))
            scale = max(scale, float(np.abs(logits.numpy()).max()))
            worst_action = max(worst_action, float(np.abs(o[2] - actions.numpy()).max()))
            same += int((o[0] == code.numpy()).sum())
    return {
        "steps": cfg.check_steps,
        "batch": b,
        "logits_max_abs_diff": worst_logit,
        "logits_max_rel_diff": worst_logit / max(scale, 1.0),
        "actions_max_abs_diff": worst_action,
        "code_agreement": same / max(cfg.check_steps * b, 1),
    }


def export_skill(
    checkpoint: Path, out: Path, primitive: Path | None = None, cfg: SkillExportConfig | None = None
) -> dict[str, Any]:
    """Write ``skill_policy.onnx``, ``codebook.npy`` and ``metadata.json`` into ``out``; returns the
    metadata (with the parity check under ``check`` when it ran). The primitive defaults to the one the
    checkpoint was trained with."""
    cfg = cfg or SkillExportConfig()
    checkpoint = Path(checkpoint)
    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")
    model, d = load_skill_network(checkpoint)
    prim = primitive or ((d.get("config") or {}).get("primitive") or None)
    net, prim_meta = load_vqvae(prim)
    prim_path = Path(prim) if prim else shipped_primitive_path()
    for key in ("task", "joint_names", "stand_pose", "obs_layout"):
        if key not in prim_meta:
            raise QuadinspectError(f"{prim_path}: primitive checkpoint lacks {key!r}")
    check_primitive(d, code_fingerprints(net, prim_meta), checkpoint)
    if net.proprio_dim != model.obs_dim - 3:  # s^p + command are the network's vector inputs
        raise QuadinspectError(f"{checkpoint}: its s^p differs from the primitive's ({net.proprio_dim} values)")
    dims = {g: int(d["obs_layout"][g][-1][2]) for g in ACTOR_GROUPS}
    hidden = model.rnn.rnn.hidden_size
    doc = skill_metadata(model, net, prim_meta, d, checkpoint, prim_path)
    step = _Step(model, net.float().eval())
    with staged_dir(out, "--out") as stage:  # the files are one deployment: swapped in after the check
        _export(step, dims, hidden, stage / POLICY_FILE, cfg.opset, doc)
        save_npy(stage / CODEBOOK_FILE, net.codebook.detach().float().numpy())
        if cfg.check_steps > 0:
            check = check_parity(step, dims, hidden, stage / POLICY_FILE, cfg)
            worst = max(check["logits_max_rel_diff"], check["actions_max_abs_diff"])
            if worst > cfg.atol:
                raise QuadinspectError(f"{out}: onnxruntime differs from torch by {worst:.2e} (> atol {cfg.atol:g})")
            doc = {**doc, "check": check}
        write_json(stage / METADATA_FILE, doc)
    return doc


def export_skill_command(
    checkpoint: Path,
    out: Path,
    primitive: Path | None = None,
    cfg: Annotated[SkillExportConfig, tyro.conf.arg(name="")] = _DEFAULTS,
) -> int:
    """Export a skill (skill network + frozen primitive decoder, one ONNX step) with deployment metadata.

    Args:
        checkpoint: Skill checkpoint (PPO's skill.pt / model_N.pt, or a prior's prior.pt).
        out: Output directory (skill_policy.onnx, codebook.npy, metadata.json).
        primitive: Primitive checkpoint (default: the one the skill was trained with).
        cfg: Export settings.
    """
    torch.set_num_threads(1)
    doc = export_skill(checkpoint, out, primitive, cfg)
    for name in (POLICY_FILE, CODEBOOK_FILE, METADATA_FILE):
        print(f"wrote {out / name}")
    if "check" in doc:
        print("onnxruntime vs torch: " + json.dumps(doc["check"]))
    return 0
