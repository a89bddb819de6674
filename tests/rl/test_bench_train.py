"""`bench train`: both levels run end to end and account for their wall time (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

from quadinspect.cli import main


@pytest.mark.parametrize("level", ["primitive", "skill"])
def test_bench_train_reports_a_complete_time_split(level, tmp_path, capsys):
    out = tmp_path / "bench.json"
    argv = ["bench", "train", "--level", level, "--num-envs", "4", "--iterations", "1", "--repeats", "1"]
    assert main([*argv, "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["level"] == level
    (run,) = doc["runs"]
    assert run["num_envs"] == 4 and run["physics_policy_steps_per_s"] > 0 and run["train_env_steps_per_s"] > 0
    split = run["time_split"]
    assert set(split) == {"simulator", "task", "inference", "update"}
    assert all(v >= 0 for v in split.values()) and 0.9 <= sum(split.values()) <= 1.0 + 1e-3


def test_bench_train_refuses_an_unknown_scenario(capsys):
    assert main(["bench", "train", "--level", "skill", "--scenario", "moon"]) != 0
    assert "--scenario" in capsys.readouterr().err
