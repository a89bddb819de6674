"""The encoder anchor's collection: what the teachers encode, recorded as they encoded it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_vqvae
from quadinspect.rl.encoder_anchor import collect_encoder_anchor, merge_encoder_anchors
from quadinspect.rl.motion_matching import MotionMatchingConfig


def test_the_recorded_latents_are_the_primitive_encoding_of_the_recorded_inputs():
    d = collect_encoder_anchor("flat", MotionMatchingConfig(), steps=6, num_envs=3, seed=4)
    assert d["proprio"].shape[0] == d["reference"].shape[0] == d["latents"].shape[0] == 18
    net, _ = load_vqvae(None)
    with torch.no_grad():
        z = net.encode(torch.as_tensor(d["proprio"]), torch.as_tensor(d["reference"]))
    np.testing.assert_allclose(z.numpy(), d["latents"], atol=1e-5)
    # the inputs vary over the steps: the reference is the teacher's, advanced every step
    assert np.abs(d["reference"][-3:] - d["reference"][:3]).max() > 1e-3
    with pytest.raises(QuadinspectError, match="steps and num_envs"):
        collect_encoder_anchor("flat", MotionMatchingConfig(), steps=0, num_envs=3)


def test_merging_concatenates_one_primitive_and_refuses_two():
    def part(n: int, fp: str) -> dict:
        return {
            "proprio": np.zeros((n, 2), np.float32),
            "reference": np.ones((n, 3), np.float32),
            "latents": np.full((n, 4), n, np.float32),
            "fingerprint": np.array(fp),
        }

    m = merge_encoder_anchors([part(2, "a"), part(3, "a")])
    assert m["latents"].shape == (5, 4) and m["latents"][:, 0].tolist() == [2, 2, 3, 3, 3]
    assert str(m["fingerprint"]) == "a"
    with pytest.raises(QuadinspectError, match="different primitives"):
        merge_encoder_anchors([part(2, "a"), part(2, "b")])


def test_a_spliced_primitive_encodes_as_one_and_decodes_as_the_other(tmp_path):
    """splice_encoder: encoder of A, codebook/decoder/fingerprint of B; a foreign codebook is refused."""
    from quadinspect.policies.primitive import load_primitive
    from quadinspect.rl.encoder_anchor import splice_encoder

    root = Path(__file__).resolve().parents[2] / "checkpoints" / "primitive"
    enc_from, rest_from = root / "v4_shipped" / "primitive.pt", root / "incline_v3" / "primitive.pt"
    out = tmp_path / "spliced.pt"
    torch.save(splice_encoder(enc_from, rest_from), out)
    (na, _), (nb, _), (ns, _) = load_vqvae(enc_from), load_vqvae(rest_from), load_vqvae(out)
    gen = torch.Generator().manual_seed(0)
    p, r = torch.randn(64, ns.proprio_dim, generator=gen), torch.randn(64, ns.reference_dim, generator=gen)
    codes = torch.randint(ns.cfg.num_codes, (64,), generator=gen)
    with torch.no_grad():
        assert torch.equal(ns.encode(p, r), na.encode(p, r))
        assert not torch.equal(nb.encode(p, r), na.encode(p, r))  # the two encoders differ: a real splice
    assert torch.equal(load_primitive(out).decode(codes, p), load_primitive(rest_from).decode(codes, p))
    assert load_primitive(out).code_fingerprints() == load_primitive(rest_from).code_fingerprints()
    old = root / "v3_shipped" / "primitive.pt"  # stage B: another codebook
    with pytest.raises(QuadinspectError, match="codebook"):
        splice_encoder(old, rest_from)
