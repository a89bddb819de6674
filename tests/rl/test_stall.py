"""The stall watch behind DAgger's teacher hand-over."""

from __future__ import annotations

import pytest
import torch

from quadinspect.rl.stall import StallWatch


def test_an_env_stalls_once_it_made_too_little_progress_over_a_full_window():
    watch = StallWatch(num_envs=3, window=4, progress_m=0.2)
    d = torch.tensor([10.0, 10.0, 10.0])
    for age in range(1, 10):
        d = d - torch.tensor([0.1, 0.01, 0.1])  # env 0 on pace (0.4 m per window), env 1 nearly still
        out = watch.update(d, torch.full((3,), age) if age < 7 else torch.tensor([age, age, 0]))
        assert not out[0]
        assert bool(out[1]) == (age > 4)  # only once a whole window of its episode is recorded
        assert not out[2]  # env 2 is reset at age 7: a young episode never stalls
    with pytest.raises(ValueError, match="window"):
        StallWatch(2, 0, 0.2)
