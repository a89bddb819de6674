"""VQ-VAE primitive: quantiser, straight-through gradient, EMA codebook, dead-code re-seeding."""

from __future__ import annotations

import torch

from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy, code_usage, nearest_code


def _net(**kw) -> VQVAEPolicy:
    torch.manual_seed(0)
    return VQVAEPolicy(VQVAEConfig(**kw), proprio_dim=10, reference_dim=6)


def test_paper_network_sizes():
    net = VQVAEPolicy(VQVAEConfig(), proprio_dim=138, reference_dim=54)
    enc = [m.out_features for m in net.encoder if isinstance(m, torch.nn.Linear)]
    dec = [m.out_features for m in net.decoder if isinstance(m, torch.nn.Linear)]
    assert enc == [256, 256, 32] and dec == [128, 256, 256, 12]
    assert net.codebook.shape == (256, 32)
    assert net.decoder[0].in_features == 32 + 138  # decoder reads z_q and proprioception


def test_quantiser_picks_the_nearest_code():
    codebook = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    z = torch.tensor([[0.9, 0.1], [0.1, 1.4], [-0.2, 0.2], [0.6, 0.0]])
    assert nearest_code(z, codebook).tolist() == [1, 2, 0, 1]
    brute = torch.cdist(z, codebook).argmin(-1)
    assert torch.equal(nearest_code(z, codebook), brute)


def test_straight_through_gradient_reaches_the_encoder():
    net = _net(code_dim=4, num_codes=8)
    p, r = torch.randn(5, 10), torch.randn(5, 6)
    action, idx, z_e = net(p, r)
    assert torch.allclose(net.quantize(z_e)[0], net.codebook[idx])  # forward value is the code
    action.square().sum().backward()
    g = net.encoder[0].weight.grad
    assert g is not None and g.abs().sum() > 0


def test_ema_moves_used_codes_toward_their_encoder_outputs():
    net = _net(code_dim=2, num_codes=4, ema_decay=0.5)
    net.codebook.copy_(torch.tensor([[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0], [5.0, -5.0]]))
    net.ema_sum.copy_(net.codebook)
    target = torch.tensor([[1.0, 1.0]]).expand(64, -1)
    for _ in range(30):
        net.ema_update(target, torch.zeros(64, dtype=torch.long))
    assert torch.allclose(net.codebook[0], torch.tensor([1.0, 1.0]), atol=0.05)
    assert torch.allclose(net.codebook[1], torch.tensor([5.0, 5.0]), atol=0.1)  # unused codes stay put


def test_dead_codes_are_reseeded_from_encoder_outputs():
    net = _net(code_dim=2, num_codes=4, ema_decay=0.5, dead_code_count=0.03)
    z = torch.randn(64, 2) + 10.0
    for _ in range(10):  # only code 0 is ever chosen: the others' counts decay below the threshold
        net.ema_update(z, torch.zeros(64, dtype=torch.long))
    n = net.reseed_dead_codes(z, torch.Generator().manual_seed(0))
    assert n == 3 and int(net.reseeded) == 3
    rows = net.codebook[1:]
    assert all(any(torch.allclose(c, zz) for zz in z) for c in rows)  # each re-seeded code is an encoder output


def test_code_usage_counts_and_perplexity():
    used, ppl = code_usage(torch.tensor([0, 0, 1, 1]), 8)
    assert used == 2 and abs(ppl - 2.0) < 1e-5
    used, ppl = code_usage(torch.arange(8), 8)
    assert used == 8 and abs(ppl - 8.0) < 1e-4
