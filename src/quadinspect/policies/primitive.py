"""The frozen primitive: the one door later levels use to turn codebook indices into joint targets.

``load_primitive()`` reads the shipped primitive (``quadinspect/pretrained/primitive/primitive.pt``)
or a given checkpoint and returns a :class:`FrozenPrimitive`: codebook + decoder, parameters without
gradient, decode under ``torch.inference_mode``. The codebook is handed out as a copy, so a caller
cannot change the vocabulary it decodes with.

Action meaning (reference-free): PD target = current joint position + ``action_scale`` · action,
joints in canonical order (FL, FR, RL, RR × hip, thigh, calf).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import torch

from quadinspect.config_keys import flat_config_from_record
from quadinspect.errors import QuadinspectError
from quadinspect.policies.checkpoint import load_checkpoint
from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy

PRIMITIVE_KIND = "quadinspect.primitive"


def shipped_primitive_path() -> Path:
    """Path of the pretrained primitive inside the installed package."""
    return Path(str(importlib.resources.files("quadinspect").joinpath("pretrained", "primitive", "primitive.pt")))


def load_vqvae(path: str | Path | None = None) -> tuple[VQVAEPolicy, dict]:
    """The full VQ-VAE (encoder too) in eval mode and its checkpoint dict; default = the shipped one."""
    path = Path(path) if path is not None else shipped_primitive_path()
    if not path.is_file() and path == shipped_primitive_path():
        raise QuadinspectError(
            f"{path}: the shipped primitive is missing; train one with 'quadinspect train primitive'"
        )
    d = load_checkpoint(path, ("student_state_dict",))
    if d.get("kind") != PRIMITIVE_KIND:
        raise QuadinspectError(f"{path}: not a primitive checkpoint (kind {d.get('kind')!r})")
    if not isinstance(d.get("vqvae"), dict):
        raise QuadinspectError(f"{path}: records no VQ-VAE config ('vqvae'); not a primitive checkpoint")
    try:
        cfg = flat_config_from_record(VQVAEConfig, d["vqvae"])
    except (QuadinspectError, TypeError) as e:
        raise QuadinspectError(f"{path}: its network record is not a VQ-VAE config ({e})") from e
    net = VQVAEPolicy(cfg, int(d["proprio_dim"]), int(d["reference_dim"]))
    try:
        net.load_state_dict(d["student_state_dict"])
    except RuntimeError as e:
        raise QuadinspectError(f"{path}: weights do not match the recorded network sizes ({e})") from e
    net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net, d


def primitive_fingerprint(net: VQVAEPolicy) -> str:
    """16 hex digits of the SHA-256 of the codebook and decoder parameters (float32 bytes, state-dict order)."""
    import hashlib

    h = hashlib.sha256()
    for k, v in net.state_dict().items():
        if k == "codebook" or k.startswith("decoder."):
            h.update(k.encode())
            h.update(v.detach().float().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


CODE_LINEAGE_KEY = "code_lineage"
"""A primitive fine-tuned with a frozen codebook and its decoder anchored to its init's on the states
the shipped skills visit (``--dagger.freeze-codebook --dagger.anchor FILE`` from ``--student-init``)
records here the fingerprints of the primitives it descends from: its code vectors are theirs, bit for
bit, and its decoder was held to realise them as they did, so a skill trained on one of them may decode
through it (how well it then does is measured, not assumed: ``quadinspect eval skill … --primitive``)."""


def code_fingerprints(net: VQVAEPolicy, meta: dict) -> tuple[str, ...]:
    """The fingerprints whose skills may decode through this primitive: its own, then its lineage's."""
    return (primitive_fingerprint(net), *[str(f) for f in meta.get(CODE_LINEAGE_KEY, ())])


class FrozenPrimitive:
    """Codebook + decoder of a trained primitive, frozen."""

    def __init__(self, net: VQVAEPolicy, meta: dict):
        self._net = net
        self.meta = {k: v for k, v in meta.items() if k not in ("student_state_dict",)}
        self.action_scale: float = float(meta["task"]["action_scale"])
        self.joint_names: tuple[str, ...] = tuple(meta["joint_names"])
        self.stand_pose = torch.tensor(meta["stand_pose"], dtype=torch.float32)
        self.obs_layout: dict = meta["obs_layout"]

    def fingerprint(self) -> str:
        """Short hash of the codebook and decoder weights: what a code index means. A skill trained on one
        primitive picks indices that mean other motions under another, so skill checkpoints record it."""
        return primitive_fingerprint(self._net)

    def code_fingerprints(self) -> tuple[str, ...]:
        """:func:`code_fingerprints`: this primitive's fingerprint and those of the primitives whose
        codebook it kept (:data:`CODE_LINEAGE_KEY`)."""
        return code_fingerprints(self._net, self.meta)

    @property
    def num_codes(self) -> int:
        return self._net.cfg.num_codes

    @property
    def code_dim(self) -> int:
        return self._net.cfg.code_dim

    @property
    def proprio_dim(self) -> int:
        return self._net.proprio_dim

    @property
    def codebook(self) -> torch.Tensor:
        """[K, D] a copy of the code vectors."""
        return self._net.codebook.detach().clone()

    def decode(self, codes: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, 12]`` from code indices ``[B]`` (long) or code vectors ``[B, D]`` and raw
        proprioception ``[B, proprio_dim]`` (the imitation task's ``proprio`` layout)."""
        if proprio.shape[-1] != self.proprio_dim:
            raise ValueError(f"proprio has {proprio.shape[-1]} values, the primitive expects {self.proprio_dim}")
        with torch.inference_mode():
            if codes.dtype in (torch.int64, torch.int32):
                if codes.numel() and (int(codes.min()) < 0 or int(codes.max()) >= self.num_codes):
                    raise ValueError(f"code indices must be in [0, {self.num_codes})")
                z = self._net.codebook[codes.long()]
            else:
                if codes.shape[-1] != self.code_dim:
                    raise ValueError(f"code vectors have {codes.shape[-1]} values, expected {self.code_dim}")
                z = codes.float()
            return self._net.decode(z, proprio.float()).clone()

    def joint_targets(self, codes: torch.Tensor, proprio: torch.Tensor, joint_pos: torch.Tensor) -> torch.Tensor:
        """PD targets ``[B, 12]`` (rad): current joint position + action_scale · decode(codes, proprio)."""
        return joint_pos + self.action_scale * self.decode(codes, proprio)


def load_primitive(path: str | Path | None = None) -> FrozenPrimitive:
    """The frozen primitive of ``path`` (default: the shipped one)."""
    net, meta = load_vqvae(path)
    return FrozenPrimitive(net, meta)
