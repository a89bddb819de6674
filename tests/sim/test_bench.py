import json

from quadinspect.cli import main


def test_bench_sim_writes_the_json_schema(tmp_path):
    out = tmp_path / "bench.json"
    rc = main(
        ["bench", "sim", "--num-envs", "2", "--steps", "3", "--repeats", "1", "--workers", "1", "--json", str(out)]
    )
    assert rc == 0
    runs = json.loads(out.read_text())["runs"]
    assert [(r["num_envs"], r["sensors"]) for r in runs] == [(2, False), (2, True)]
    for r in runs:
        assert r["policy_steps_per_s"] > 0 and r["raw_physics_steps_per_s"] > 0
        assert abs(r["ratio"] - r["policy_steps_per_s"] * 5 / r["raw_physics_steps_per_s"]) < 1e-2
        assert r["divergences"] == 0


def test_bench_sim_rejects_bad_arguments(capsys):
    assert main(["bench", "sim", "--num-envs", "0"]) == 2
    assert capsys.readouterr().err.startswith("error:")
