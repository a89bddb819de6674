"""Export a trained primitive to ONNX for deployment on a real Go2 (issue 7, item 8).

``quadinspect export primitive --out DIR`` writes

* ``primitive_policy.onnx`` — encoder + quantiser + decoder: inputs ``proprio [B, P]`` and
  ``reference [B, R]`` (raw, the observation normaliser is inside the graph), outputs
  ``actions [B, 12]`` and ``code [B]`` (int64 codebook index);
* ``primitive_decoder.onnx`` — the decoder alone: inputs ``code_vector [B, D]`` and ``proprio [B, P]``
  (raw), output ``actions [B, 12]``; code vectors are rows of ``codebook.npy`` (float32 ``[K, D]``);
* ``metadata.json`` — what a controller needs to run them (also stored as the ONNX files'
  ``metadata_props``, one JSON value per top-level key): joint names in policy order and the maps to
  the Unitree SDK's motor order, stand pose, PD gains and torque limits, action scale and base, rates,
  observation layout and normaliser, codebook size.

Deployment law: every 10 ms, ``q_target = q + action_scale · actions`` (q = current joint angles, policy
order), held by the PD law ``τ = clip(kp (q_target − q) − kd q̇, ±torque_limit)`` at 500 Hz.
"""

from __future__ import annotations

import contextlib
import importlib.resources
import io
import json
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import torch
import tyro

from quadinspect.config_keys import upgrade_keys
from quadinspect.errors import QuadinspectError
from quadinspect.fileio import atomic_path, save_npy, staged_dir, write_json
from quadinspect.policies.primitive import load_vqvae, shipped_primitive_path
from quadinspect.policies.vqvae import VQVAEPolicy
from quadinspect.robots.go2 import PDConfig, go2_robot, load_go2_spec
from quadinspect.robots.spec import SEGMENTS, joint_map
from quadinspect.sim.config import SimConfig
from quadinspect.sim.scene import PhysicsConfig

SDK_LEGS: tuple[str, ...] = ("FR", "FL", "RR", "RL")
"""Leg order of the Unitree SDK's motor indices (``unitree_legged_sdk`` / ``unitree_sdk2``: FR_0 … RL_2)."""
POLICY_FILE, DECODER_FILE, CODEBOOK_FILE, METADATA_FILE = (
    "primitive_policy.onnx",
    "primitive_decoder.onnx",
    "codebook.npy",
    "metadata.json",
)
FORMAT = "quadinspect.primitive.onnx/1"


MIN_OPSET = 18
"""Oldest ONNX opset torch's (torch.export-based) exporter writes."""


@dataclass(kw_only=True)
class ExportConfig:
    """``quadinspect export primitive`` settings."""

    opset: int = 18
    """ONNX opset version (≥ 18, the oldest torch's exporter writes)."""
    check_batch: int = 64
    """Random inputs on which onnxruntime is compared with torch after export (0 = skip the check)."""
    atol: float = 1e-4
    """Largest |onnxruntime − torch| action difference accepted by the post-export check."""
    seed: int = 0
    """Seed of the check's random inputs."""


_DEFAULTS = ExportConfig()


class _FullPolicy(torch.nn.Module):
    def __init__(self, net: VQVAEPolicy):
        super().__init__()
        self.net = net

    def forward(self, proprio: torch.Tensor, reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        actions, idx, _ = self.net(proprio, reference)
        return actions, idx


class _Decoder(torch.nn.Module):
    def __init__(self, net: VQVAEPolicy):
        super().__init__()
        self.net = net

    def forward(self, code_vector: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        return self.net.decode(code_vector, proprio)


def sdk_joint_names(joint_names: tuple[str, ...] | list[str]) -> list[str]:
    """The policy's joint names rearranged into Unitree SDK motor order (legs FR, FL, RR, RL)."""
    by_leg = {leg: [n for n in joint_names if n.startswith(f"{leg}_")] for leg in SDK_LEGS}
    out = []
    for leg in SDK_LEGS:
        for seg in SEGMENTS:
            found = [n for n in by_leg[leg] if n.split("_")[1] == seg]
            if len(found) != 1:
                raise QuadinspectError(f"joint names {list(joint_names)}: no unique {leg} {seg} joint")
            out.append(found[0])
    return out


def sdk_index_maps(joint_names: tuple[str, ...] | list[str]) -> dict[str, list]:
    """Index maps between policy order and SDK order, computed from names.

    ``sdk_from_policy[i]`` = policy index of SDK motor ``i`` (``sdk = policy[sdk_from_policy]``);
    ``policy_from_sdk[j]`` = SDK motor index of policy joint ``j`` (``policy = sdk[policy_from_sdk]``).
    """
    names = list(joint_names)
    sdk = sdk_joint_names(names)
    sdk_from_policy = [names.index(n) for n in sdk]
    policy_from_sdk = [sdk.index(n) for n in names]
    return {"sdk_joint_names": sdk, "sdk_from_policy": sdk_from_policy, "policy_from_sdk": policy_from_sdk}


def torque_limits(pd: dict, joint_names: list[str]) -> list[float]:
    """Per-joint torque clamp (N m, policy order) of the Go2 model built with the checkpoint's PD config."""
    cfg = PDConfig(**pd)
    robot = go2_robot()
    if tuple(joint_names) != robot.joint_names:
        raise QuadinspectError(f"checkpoint joint names {joint_names} differ from the Go2 model's {robot.joint_names}")
    model = load_go2_spec(cfg).compile()
    jm = joint_map(model, robot)
    return [float(model.actuator_forcerange[a, 1]) for a in jm.actuator]


def display_path(path: str | Path) -> str:
    """``path`` as metadata records it: inside the installed package ``quadinspect/…`` (the same on every
    machine), else as given."""
    pkg = Path(str(importlib.resources.files("quadinspect")))
    try:
        return str(Path("quadinspect") / Path(path).resolve().relative_to(pkg.resolve()))
    except ValueError:
        return str(path)


def export_metadata(net: VQVAEPolicy, meta: dict, checkpoint: Path) -> dict[str, Any]:
    """The deployment facts of a primitive checkpoint as JSON-able data."""
    task = meta["task"]
    sim = upgrade_keys(task.get("sim", {}), SimConfig)  # checkpoints before the unit renames say "timestep", "kp"
    pd = sim.get("pd", {})
    pd_full = {**PDConfig().__dict__, **pd}
    timestep = float(sim.get("physics", {}).get("timestep_s", PhysicsConfig().timestep_s))
    substeps = int(sim.get("substeps", 5))
    joint_names = list(meta["joint_names"])
    layout = meta["obs_layout"]
    p, r = net.proprio_dim, net.reference_dim
    for group, dim in (("proprio", p), ("reference", r)):
        stop = max((row[2] for row in layout.get(group, [])), default=0)
        if stop != dim:
            raise QuadinspectError(f"{checkpoint}: obs_layout[{group!r}] covers {stop} values, the network takes {dim}")
    mean = net.obs_mean.tolist()
    std = net.obs_std.tolist()
    return {
        "format": FORMAT,
        "checkpoint": display_path(checkpoint),
        "files": {"policy": POLICY_FILE, "decoder": DECODER_FILE, "codebook": CODEBOOK_FILE},
        "joint_names": joint_names,
        "joint_order": "canonical: legs FL, FR, RL, RR × (hip, thigh, calf); every per-joint array uses it",
        **sdk_index_maps(joint_names),
        "stand_pose": [float(x) for x in meta["stand_pose"]],
        "pd": {
            "kp": float(pd_full["kp_nm_per_rad"]),
            "kd": float(pd_full["kd_nm_s_per_rad"]),
            "torque_limit": torque_limits(pd_full, joint_names),
            "rate_hz": 1.0 / timestep,
            "law": "tau = clip(kp * (q_target - q) - kd * qdot, -torque_limit, torque_limit)",
        },
        "action": {
            "scale": float(task["action_scale"]),
            "base": task.get("action_base", "current"),
            "law": "q_target = q + scale * actions  (q = current joint positions, policy order)",
        },
        "policy_rate_hz": 1.0 / (timestep * substeps),
        "observation": {
            "proprio_dim": p,
            "reference_dim": r,
            "layout": {g: layout[g] for g in ("proprio", "reference")},
            "notes": "rows are [name, start, stop]; proprio is the last frames newest first (t-0 first); "
            "joint arrays in policy order; reference poses in the robot's current heading frame",
            "normalizer": {
                "applied_inside_onnx": True,
                "proprio_mean": mean[:p],
                "proprio_std": std[:p],
                "reference_mean": mean[p:],
                "reference_std": std[p:],
            },
        },
        "codebook": {"size": net.cfg.num_codes, "dim": net.cfg.code_dim, "file": CODEBOOK_FILE},
        "decoder_sees_proprio": bool(net.cfg.decoder_sees_proprio),
    }


def _export_onnx(
    module: torch.nn.Module, args: tuple, path: Path, inputs: list[str], outputs: list[str], opset: int, metadata: dict
) -> None:
    """torch.onnx.export (the torch.export-based exporter) + metadata_props, written atomically."""
    import onnx

    batch = torch.export.Dim("batch", min=1)
    module = module.eval()
    log = logging.getLogger("torch.onnx")
    level = log.level
    try:
        # the exporter prints progress and warns about things that do not apply here (torchvision ops,
        # deprecations inside torch); errors still raise
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log.setLevel(logging.ERROR)
            program = torch.onnx.export(
                module,
                args,
                dynamic_shapes=tuple({0: batch} for _ in args),
                input_names=inputs,
                output_names=outputs,
                opset_version=opset,
                dynamo=True,
                verbose=False,
            )
            log.setLevel(level)
        model = program.model_proto
        got = next((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), None)
        if got != opset:  # the exporter falls back to its own opset when it cannot convert: say so
            raise QuadinspectError(f"--opset {opset}: the exporter could only write opset {got} for {path.name}")
        onnx.checker.check_model(model)
        del model.metadata_props[:]
        for k, v in metadata.items():
            entry = model.metadata_props.add()
            entry.key, entry.value = k, json.dumps(v)
        model.producer_name = "quadinspect"
        atomic_path(path, lambda tmp: onnx.save(model, str(tmp)))
    finally:
        log.setLevel(level)


def check_parity(net: VQVAEPolicy, out: Path, batch: int, seed: int = 0) -> dict[str, float]:
    """Max |onnxruntime − torch| of both files on random inputs around the normaliser's statistics,
    and the share of code indices that agree."""
    import onnxruntime as ort

    g = torch.Generator().manual_seed(seed)
    p, r = net.proprio_dim, net.reference_dim
    x = net.obs_mean + net.obs_std * torch.randn(batch, p + r, generator=g)
    proprio, reference = x[:, :p].contiguous(), x[:, p:].contiguous()
    with torch.no_grad():
        actions, idx, _ = net(proprio, reference)
        z = net.codebook[torch.randint(net.cfg.num_codes, (batch,), generator=g)]
        dec = net.decode(z, proprio)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    full = ort.InferenceSession(str(out / POLICY_FILE), opts, providers=["CPUExecutionProvider"])
    a, c = full.run(None, {"proprio": proprio.numpy(), "reference": reference.numpy()})
    decoder = ort.InferenceSession(str(out / DECODER_FILE), opts, providers=["CPUExecutionProvider"])
    (d,) = decoder.run(None, {"code_vector": z.numpy(), "proprio": proprio.numpy()})
    return {
        "policy_max_abs_diff": float(np.abs(a - actions.numpy()).max()),
        "code_agreement": float((c == idx.numpy()).mean()),
        "decoder_max_abs_diff": float(np.abs(d - dec.numpy()).max()),
    }


def export_primitive(checkpoint: Path | None, out: Path, cfg: ExportConfig | None = None) -> dict[str, Any]:
    """Write the two ONNX files, the codebook and metadata.json into ``out``; returns the metadata
    (with the parity check's numbers under ``check`` when it ran)."""
    import onnx

    cfg = cfg or ExportConfig()
    newest = onnx.defs.onnx_opset_version()
    if not MIN_OPSET <= cfg.opset <= newest:
        raise QuadinspectError(f"--opset must be in [{MIN_OPSET}, {newest}] (torch's exporter, onnx), got {cfg.opset}")
    ckpt = Path(checkpoint) if checkpoint is not None else shipped_primitive_path()
    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")
    net, meta = load_vqvae(ckpt)
    for key in ("task", "joint_names", "stand_pose", "obs_layout"):
        if key not in meta:
            raise QuadinspectError(f"{ckpt}: primitive checkpoint lacks {key!r}")
    doc = export_metadata(net, meta, ckpt)
    # The four files are one deployment: built in a fresh folder and swapped in when the parity check passed.
    with staged_dir(out, "--out") as stage:
        net = net.float().eval()
        p, r, d = net.proprio_dim, net.reference_dim, net.cfg.code_dim
        _export_onnx(
            _FullPolicy(net),
            (torch.zeros(2, p), torch.zeros(2, r)),
            stage / POLICY_FILE,
            ["proprio", "reference"],
            ["actions", "code"],
            cfg.opset,
            doc,
        )
        _export_onnx(
            _Decoder(net),
            (torch.zeros(2, d), torch.zeros(2, p)),
            stage / DECODER_FILE,
            ["code_vector", "proprio"],
            ["actions"],
            cfg.opset,
            doc,
        )
        codebook = net.codebook.detach().float().numpy()
        save_npy(stage / CODEBOOK_FILE, codebook)
        if cfg.check_batch > 0:
            check = check_parity(net, stage, cfg.check_batch, cfg.seed)
            worst = max(check["policy_max_abs_diff"], check["decoder_max_abs_diff"])
            if worst > cfg.atol:
                raise QuadinspectError(f"{out}: onnxruntime differs from torch by {worst:.2e} (> atol {cfg.atol:g})")
            doc = {**doc, "check": check}
        write_json(stage / METADATA_FILE, doc)
    return doc


def export_primitive_command(
    out: Path,
    checkpoint: Path | None = None,
    cfg: Annotated[ExportConfig, tyro.conf.arg(name="")] = _DEFAULTS,
) -> int:
    """Export a primitive to ONNX (full policy + decoder alone) with deployment metadata.

    Args:
        out: Output directory (primitive_policy.onnx, primitive_decoder.onnx, codebook.npy, metadata.json).
        checkpoint: Primitive checkpoint (default: the shipped primitive).
        cfg: Export settings.
    """
    torch.set_num_threads(1)
    doc = export_primitive(checkpoint, out, cfg)
    for name in (POLICY_FILE, DECODER_FILE, CODEBOOK_FILE, METADATA_FILE):
        print(f"wrote {out / name}")
    if "check" in doc:
        print("onnxruntime vs torch: " + json.dumps(doc["check"]))
    return 0
