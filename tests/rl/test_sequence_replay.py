"""The DAgger replay keeps the last rollouts, window by window, with their initial LSTM state."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from quadinspect.rl.sequence_replay import SequenceReplay


def _rollout(value: float, steps: int = 3, n: int = 2):
    obs = [
        TensorDict({"a": torch.full((n, 4), value + t), "b": torch.full((n, 2, 2), -value)}, batch_size=[n])
        for t in range(steps)
    ]
    label = [torch.full((n,), int(value) + t) for t in range(steps)]
    done = [torch.tensor([t == 1, False]) for t in range(steps)]
    h0 = (torch.full((1, n, 5), value), torch.full((1, n, 5), 2 * value))
    return obs, label, done, h0


def test_windows_come_back_as_stored_with_their_lstm_state():
    rb = SequenceReplay(capacity=3)
    rb.add(*_rollout(10.0), hidden_shape=(1, 5))
    rb.add(*_rollout(20.0), hidden_shape=(1, 5))
    assert rb.windows == 4
    obs, label, done, h0 = rb.batch(torch.tensor([3, 0]))  # env 1 of rollout 2, env 0 of rollout 1
    assert torch.equal(obs["a"][2, :, 0], torch.tensor([22.0, 12.0]))
    assert torch.equal(obs["b"][0, 0], torch.full((2, 2), -20.0))
    assert torch.equal(label[1], torch.tensor([21, 11]))
    assert done[1].tolist() == [False, True]
    assert torch.equal(h0[0][0, :, 0], torch.tensor([20.0, 10.0])) and torch.equal(
        h0[1][0, :, 0], torch.tensor([40.0, 20.0])
    )


def test_the_oldest_rollout_is_overwritten_when_full():
    rb = SequenceReplay(capacity=2)
    for v in (10.0, 20.0, 30.0):
        rb.add(*_rollout(v), hidden_shape=(1, 5))
    assert rb.windows == 4
    firsts = sorted(float(rb.batch(torch.tensor([i]))[0]["a"][0, 0, 0]) for i in range(rb.windows))
    assert firsts == [20.0, 20.0, 30.0, 30.0]


def test_a_missing_initial_state_is_stored_as_zeros_and_sampling_stays_in_range():
    rb = SequenceReplay(capacity=4)
    obs, label, done, _ = _rollout(1.0)
    rb.add(obs, label, done, None, hidden_shape=(1, 5))
    assert torch.count_nonzero(rb.batch(torch.tensor([0, 1]))[3][0]) == 0
    idx = rb.sample(10, torch.Generator().manual_seed(0))
    assert sorted(idx.tolist()) == [0, 1]


def test_a_rollout_of_another_shape_is_refused():
    rb = SequenceReplay(capacity=2)
    rb.add(*_rollout(1.0), hidden_shape=(1, 5))
    with pytest.raises(ValueError, match="rollout of 4 steps"):
        rb.add(*_rollout(1.0, steps=4), hidden_shape=(1, 5))
    with pytest.raises(ValueError):
        SequenceReplay(capacity=0)


def test_batched_sequence_loss_equals_a_step_by_step_replay_with_resets():
    from quadinspect.rl.codebook_env import make_skill_model
    from quadinspect.rl.skill_prior import _sequence_loss

    torch.manual_seed(0)
    steps, b = 5, 3
    shapes = {"proprio": 138, "command": 3, "height_map": 17 * 11, "depth": 12 * 16, "rays": 72}
    obs = {k: torch.randn(steps, b, d) for k, d in shapes.items()}
    model = make_skill_model(TensorDict({k: v[0] for k, v in obs.items()}, batch_size=[b]))
    label = torch.randint(0, 256, (steps, b))
    done = torch.zeros(steps, b, dtype=torch.bool)
    done[1, 0] = done[3, 2] = True
    h0 = (torch.randn(1, b, 32), torch.randn(1, b, 32))
    h, want = h0, torch.zeros(())
    for t in range(steps):
        out, h = model.rnn.rnn(model._features({k: v[t] for k, v in obs.items()}).unsqueeze(0), h)
        want = want + torch.nn.functional.cross_entropy(model.head(out[0]), label[t]) / steps
        h = tuple(x * (~done[t]).float()[None, :, None] for x in h)
    got = _sequence_loss(model, obs, label, done, h0)
    assert torch.allclose(got, want, atol=1e-6)
    done[:] = False  # without the resets the loss differs: the masks matter
    assert not torch.allclose(_sequence_loss(model, obs, label, done, h0), want, atol=1e-6)
