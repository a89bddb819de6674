"""The skills shipped in the package: each folder is one consistent artefact (weights on the shipped
primitive, its held-out evaluation, an ONNX export of the same weights), and the commands that take a
skill fall back to it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive
from quadinspect.policies.shipped_skills import MISSION_SKILL, shipped_skill_path, shipped_skills, shipped_skills_dir
from quadinspect.rl.codebook_env import ACTOR_GROUPS, PRIMITIVE_KEY
from quadinspect.rl.eval_skill import SkillEvalConfig, evaluate_skill
from quadinspect.rl.export_skill import METADATA_FILE, POLICY_FILE, load_skill_network
from quadinspect.tasks.navigation import NavigationConfig

SHIPPED = shipped_skills()
EVAL_KEYS = {"scenario", "trials", "success_rate", "avg_speed_mps", "speed_cmd_mps", "falls", "timeouts", "per_trial"}


def test_the_mission_skill_is_shipped() -> None:
    assert MISSION_SKILL in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_folder_is_one_consistent_artefact(name: str) -> None:
    folder = shipped_skills_dir() / name
    d = torch.load(folder / "skill.pt", weights_only=False)
    # trained on the shipped primitive, or on one whose codes it kept (its code lineage)
    assert d[PRIMITIVE_KEY] in load_primitive().code_fingerprints(), "reship the skill after changing the primitive"
    assert d["config"]["task"]["scenario"] == name
    doc = json.loads((folder / "eval.json").read_text())
    assert EVAL_KEYS <= set(doc) and doc["scenario"] == name
    assert doc["trials"] == len(doc["per_trial"]) >= 200, "the issue's evaluation is 200 held-out trials"
    assert doc["checkpoint"] == f"shipped: quadinspect/pretrained/skills/{name}/skill.pt"
    successes = sum(t["success"] for t in doc["per_trial"])
    assert doc["success_rate"] == pytest.approx(successes / doc["trials"])
    assert f"{doc['success_rate']:.1%}" in (folder / "README.md").read_text()
    assert (folder / "config.yaml").is_file()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_onnx_holds_the_shipped_weights(name: str) -> None:
    """The ONNX step and skill.pt give the same codes on the same inputs: a stale export fails."""
    import onnxruntime as ort

    folder = shipped_skills_dir() / name
    model, d = load_skill_network(folder / "skill.pt")
    meta = json.loads((folder / "onnx" / METADATA_FILE).read_text())
    assert meta["primitive_checkpoint"] == "quadinspect/pretrained/primitive/primitive.pt"
    sess = ort.InferenceSession(str(folder / "onnx" / POLICY_FILE), providers=["CPUExecutionProvider"])
    dims = {g: int(d["obs_layout"][g][-1][2]) for g in ACTOR_GROUPS}
    g = torch.Generator().manual_seed(0)
    obs = {k: torch.randn(4, n, generator=g) for k, n in dims.items()}
    with torch.inference_mode():
        want = model.logits(obs).argmax(-1).numpy()
    h = c = np.zeros((1, 4, model.rnn.rnn.hidden_size), dtype=np.float32)
    code = sess.run(None, {k: v.numpy() for k, v in obs.items()} | {"h": h, "c": c})[0]
    np.testing.assert_array_equal(code, want)


def test_missing_shipped_skill_names_the_shipped_ones() -> None:
    with pytest.raises(QuadinspectError, match=f"no shipped skill 'nope'.*{MISSION_SKILL}"):
        shipped_skill_path("nope")


def test_eval_without_checkpoint_runs_the_shipped_skill() -> None:
    doc, _ = evaluate_skill(NavigationConfig(scenario=MISSION_SKILL), SkillEvalConfig(trials=2), None, None, "skill")
    assert doc["trials"] == 2 and doc["policy"] == "skill"
    slow, _ = evaluate_skill(
        NavigationConfig(scenario=MISSION_SKILL), SkillEvalConfig(trials=3, speed_range=(2.8, 3.0)), None, None, "skill"
    )
    assert slow["speed_range_mps"] == [2.8, 3.0] and doc["speed_range_mps"] == [0.5, 3.0]
    assert all(2.8 <= t["speed_cmd_mps"] <= 3.0 for t in slow["per_trial"])
    with pytest.raises(QuadinspectError, match="--policy prior needs --checkpoint"):
        evaluate_skill(NavigationConfig(scenario=MISSION_SKILL), SkillEvalConfig(trials=2), None, None, "prior")


def test_go2_skill_controller_defaults_to_the_shipped_skill() -> None:
    from quadinspect.mission.controllers import make_controller

    assert Path(make_controller("go2-skill").checkpoint) == shipped_skill_path(MISSION_SKILL)
