import json

from quadinspect.cli import main


def test_bench_sim_writes_the_json_schema(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--num-envs", "2", "--steps", "3", "--repeats", "1", "--sim.num-workers", "1", "--json", str(out)]
    rc = main(["bench", "sim", *args])
    assert rc == 0
    doc = json.loads(out.read_text())
    runs = doc["runs"]
    assert doc["config"]["num_envs"] == [2] and doc["config"]["sim"]["num_workers"] == 1
    sim = doc["config"]["sim"]
    assert sim["foot_friction_range"] == [0.7, 0.7] and sim["pd"]["kp_nm_per_rad"] == 50.0
    assert [(r["num_envs"], r["sensors"]) for r in runs] == [(2, False), (2, True)]
    for r in runs:
        assert r["policy_steps_per_s"] > 0 and r["raw_physics_steps_per_s"] > 0
        assert abs(r["ratio"] - r["policy_steps_per_s"] * 5 / r["raw_physics_steps_per_s"]) < 1e-2
        assert r["divergences"] == 0


def test_bench_sim_rejects_bad_arguments(capsys):
    assert main(["bench", "sim", "--num-envs", "0"]) == 2
    assert capsys.readouterr().err.startswith("error:")
