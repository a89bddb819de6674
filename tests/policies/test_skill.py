"""Skill network: Sec. III.B shapes, circular ray convolution, categorical over the codebook."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from quadinspect.policies.skill import (
    CategoricalDistribution,
    CircularConv1d,
    PerceptionEncoder,
    SkillModel,
    action_mode_code,
    latent_mean_code,
    target_features,
)

GROUPS = {"actor": ["proprio", "command", "height_map", "depth", "rays"]}


def _obs(n: int = 3) -> TensorDict:
    g = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            "proprio": torch.randn(n, 138, generator=g),
            "command": torch.randn(n, 3, generator=g),
            "height_map": torch.randn(n, 17 * 11, generator=g),
            "depth": torch.rand(n, 12 * 16, generator=g),
            "rays": torch.rand(n, 72, generator=g),
        },
        batch_size=[n],
    )


def test_perception_sizes_follow_the_paper():
    enc = PerceptionEncoder((17, 11), (12, 16), 72)
    # 17×11 → 1×1 → 4×4 → 2×2 → 2×2 (1 channel): 12×6; depth 12×16 → 7×11; rays 72 → 72 → 69 → 66 → 63
    assert enc.out_dim == 12 * 6 + 7 * 11 + 63
    kernels = [m.kernel_size for m in enc.height if isinstance(m, torch.nn.Conv2d)]
    chans = [m.out_channels for m in enc.height if isinstance(m, torch.nn.Conv2d)]
    assert kernels == [(1, 1), (4, 4), (2, 2), (2, 2)] and chans == [4, 4, 4, 1]


def test_circular_conv_commutes_with_rotating_the_ray_ring():
    torch.manual_seed(0)
    conv = CircularConv1d(1, 4, 4)
    x = torch.rand(2, 1, 72)
    y = conv(x)
    y_rot = conv(torch.roll(x, 1, dims=-1))
    assert y.shape == (2, 4, 72)
    assert torch.allclose(torch.roll(y, 1, dims=-1), y_rot, atol=1e-6)
    plain = torch.nn.Conv1d(1, 4, 4, padding=2)  # zero padding would break the symmetry at the seam
    plain.load_state_dict(conv.state_dict())
    assert not torch.allclose(torch.roll(plain(x)[..., :72], 1, -1), plain(torch.roll(x, 1, -1))[..., :72], atol=1e-4)


def test_skill_model_samples_code_indices_and_keeps_lstm_state_per_env():
    obs = _obs()
    groups = {"actor": ["proprio", "command", "height_map", "depth", "rays"]}
    m = SkillModel(obs, groups, "actor", 1, distribution_cfg={"class_name": CategoricalDistribution, "num_codes": 256})
    a = m(obs, stochastic_output=True)
    assert a.shape == (3, 1) and a.dtype == torch.float32
    assert ((a >= 0) & (a < 256) & (a == a.round())).all()
    lp = m.get_output_log_prob(a)
    assert lp.shape == (3,) and (lp <= 0).all()
    assert torch.allclose(m.output_entropy, torch.full((3,), torch.log(torch.tensor(256.0)).item()), atol=0.05)
    h, c = m.get_hidden_state()
    assert h.shape == (1, 3, 32) and h.abs().sum() > 0
    m.reset(torch.tensor([0, 1, 0]))
    h2, c2 = m.get_hidden_state()
    assert (h2[0, 1] == 0).all() and (c2[0, 1] == 0).all() and (h2[0, 0] != 0).any()


def test_categorical_kl_and_log_prob_are_consistent():
    d = CategoricalDistribution(1, num_codes=4)
    logits = torch.tensor([[0.0, 1.0, 2.0, 3.0]])
    d.update(logits)
    p = torch.softmax(logits, -1)
    assert torch.allclose(d.log_prob(torch.tensor([[2.0]])), p[:, 2].log())
    assert torch.allclose(d.kl_divergence(d.params, d.params), torch.zeros(1), atol=1e-7)
    d2 = CategoricalDistribution(1, num_codes=4)
    d2.update(torch.zeros(1, 4))
    kl = (p * (p.log() - torch.full_like(p, 0.25).log())).sum(-1)
    assert torch.allclose(d.kl_divergence(d.params, d2.params), kl, atol=1e-6)


def test_sharpening_divides_the_logits_and_keeps_the_most_likely_code():
    import pytest

    from quadinspect.policies.skill import sharpen_

    obs = _obs()
    groups = {"actor": ["proprio", "command", "height_map", "depth", "rays"]}
    m = SkillModel(obs, groups, "actor", 1, distribution_cfg={"class_name": CategoricalDistribution, "num_codes": 256})
    torch.nn.init.normal_(m.head.weight, std=0.5)
    before = m.logits(obs, hidden_state=None)
    m.reset()
    sharpen_(m, 0.25)
    after = m.logits(obs)
    assert torch.allclose(after, before / 0.25, atol=1e-4)
    assert torch.equal(after.argmax(-1), before.argmax(-1))
    ent = lambda x: -(x.log_softmax(-1).exp() * x.log_softmax(-1)).sum(-1)  # noqa: E731
    assert (ent(after) < ent(before)).all()
    with pytest.raises(ValueError):
        sharpen_(m, 0.0)


def test_latent_mean_code_follows_the_probability_mass_not_the_single_most_likely_code():
    # code 0 alone holds 0.31; codes 1-3 sit together far from it and hold 0.23 each
    codebook = torch.tensor([[5.0, 0.0], [0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-5.0, -5.0]])
    p = torch.tensor([[0.31, 0.23, 0.23, 0.23, 0.0]])
    logits = p.clamp(min=1e-9).log()
    assert int(logits.argmax()) == 0
    assert int(latent_mean_code(logits, codebook)[0]) in (1, 2, 3)


def test_latent_mean_code_recovers_the_centre_of_soft_labels():
    gen = torch.Generator().manual_seed(0)
    codebook = torch.randn(256, 32, generator=gen)
    z = codebook[:16] + 0.3 * torch.randn(16, 32, generator=gen)  # latents near codes 0..15
    d = torch.cdist(z, codebook).square()
    tau = 0.1 * d.min(-1).values.mean()
    logits = -d / tau  # the prior's soft labels, as logits
    assert torch.equal(latent_mean_code(logits, codebook), d.argmin(-1))
    one_hot = torch.full((3, 256), -1e4)
    one_hot[torch.arange(3), torch.tensor([7, 100, 255])] = 0.0
    assert latent_mean_code(one_hot, codebook).tolist() == [7, 100, 255]


def test_action_mode_code_picks_the_code_in_the_densest_group_of_decoded_actions():
    # code 0 alone holds 0.31 and decodes far away; codes 1-3 decode to nearly one action and hold 0.23 each
    table = torch.tensor([[5.0, 0.0], [0.0, 0.0], [0.05, 0.0], [0.0, 0.05], [-5.0, -5.0]])

    def decode(codes: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        return table[codes] + proprio[:, :2]  # the state shifts every action alike

    p = torch.tensor([[0.31, 0.23, 0.23, 0.23, 0.0], [0.31, 0.23, 0.23, 0.23, 0.0]])
    logits = p.clamp(min=1e-9).log()
    proprio = torch.randn(2, 4)
    assert action_mode_code(logits, decode, proprio, top=5, sigma=0.5).tolist()[0] in (1, 2, 3)
    # a kernel far narrower than the group's spread falls back to the most likely code
    assert action_mode_code(logits, decode, proprio, top=5, sigma=1e-3).tolist() == [0, 0]


def test_target_features_are_the_bearing_unit_vector_and_a_proximity():
    cmd = torch.tensor([[3.0, 4.0, 1.0], [0.0, -0.5, 2.0], [-2.0, 0.0, 0.5]])
    f = target_features(cmd)
    assert torch.allclose(f[:, :2], torch.tensor([[0.6, 0.8], [0.0, -1.0], [-1.0, 0.0]]))
    assert torch.allclose(f[:, 2], torch.exp(-torch.tensor([5.0, 0.5, 2.0])))
    assert torch.isfinite(target_features(torch.zeros(1, 3))).all()  # at the target itself


def _categorical(obs, **kw) -> SkillModel:
    dist = {"class_name": CategoricalDistribution, "num_codes": 256}
    return SkillModel(obs, GROUPS, "actor", 1, distribution_cfg=dist, **kw)


def test_target_feature_columns_start_at_zero_and_load_both_ways():
    torch.manual_seed(0)
    obs = _obs()
    old = _categorical(obs)
    for p in old.parameters():  # a trained-looking network: non-trivial logits
        p.data.normal_(0, 0.1)
    new = _categorical(obs, target_features=True)
    new.load_state_dict(old.state_dict())  # warm start: the columns stay zero, the logits are the old ones
    assert torch.equal(new.target_fc.weight, torch.zeros(256, 3))
    old.eval(), new.eval()
    assert torch.allclose(old.logits(obs), new.logits(obs), atol=1e-6)
    new.reset(), old.reset()
    new.target_fc.weight.data.normal_(0, 1.0)  # once they learn, the bearing moves the logits
    flipped = obs.clone()
    flipped["command"][:, 1] *= -1
    assert not torch.allclose(new.logits(obs), new.logits(flipped), atol=1e-3)
    plain = _categorical(obs)  # a checkpoint with the columns turns them on where it is loaded
    plain.load_state_dict(new.state_dict())
    assert plain.target_fc is not None and torch.equal(plain.target_fc.weight, new.target_fc.weight)
    plain.eval(), new.reset(), plain.reset()
    assert torch.allclose(plain.logits(obs), new.logits(obs), atol=1e-6)
