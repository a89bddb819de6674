"""`export skill`: one ONNX step (skill network + frozen decoder) that drives Go2 as training did."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from quadinspect.cli import main
from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive, shipped_primitive_path
from quadinspect.rl.codebook_env import ACTOR_GROUPS, CodebookEnv
from quadinspect.rl.export_skill import METADATA_FILE, POLICY_FILE, export_skill, load_skill_network
from quadinspect.sim.config import SimConfig
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

PRIOR = Path(__file__).resolve().parents[2] / "checkpoints" / "skill" / "flat_v4" / "prior" / "prior.pt"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("skill_onnx")
    assert main(["export", "skill", "--checkpoint", str(PRIOR), "--out", str(out)]) == 0
    return out


def test_metadata_names_every_input_and_the_check_passed(exported: Path):
    doc = json.loads((exported / METADATA_FILE).read_text())
    assert doc["format"] == "quadinspect.skill.onnx/1"
    assert doc["observation"]["inputs"] == list(ACTOR_GROUPS)
    assert doc["recurrent_state"]["shape"][2] == 32  # LSTM 32 (Sec. III.B)
    assert doc["check"]["code_agreement"] == 1.0 and doc["check"]["actions_max_abs_diff"] < 1e-4
    assert len(doc["pd"]["torque_limit"]) == 12 and doc["policy_rate_hz"] == pytest.approx(100.0)


def test_onnx_step_gives_the_targets_training_decodes(exported: Path):
    """Independent of the exported module: the skill network + CodebookEnv.decode on a real observation
    sequence, against the ONNX file fed back its own LSTM state."""
    import onnxruntime as ort

    model, _ = load_skill_network(PRIOR)
    env = CodebookEnv(
        NavigationEnv(NavigationConfig(num_envs=2, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))),
        load_primitive(shipped_primitive_path()),
    )
    try:
        sess = ort.InferenceSession(str(exported / POLICY_FILE), providers=["CPUExecutionProvider"])
        h = c = np.zeros((1, 2, 32), dtype=np.float32)
        scale = env.primitive.action_scale
        obs = env.get_observations()
        with torch.inference_mode():
            for _ in range(15):
                codes = model.logits(obs).argmax(-1)
                want = env.decode(codes)
                feed = {g: obs[g].numpy() for g in ACTOR_GROUPS} | {"h": h, "c": c}
                code, _, actions, h, c = sess.run(None, feed)
                np.testing.assert_array_equal(code, codes.numpy())
                got = env.env.joint_pos.numpy() + scale * actions
                np.testing.assert_allclose(got, want.numpy(), atol=1e-4)
                obs, _, _, _ = env.step(codes[:, None].float())
    finally:
        env.close()


def test_refuses_what_is_not_a_skill_checkpoint(tmp_path: Path):
    with pytest.raises(QuadinspectError, match="a primitive checkpoint, not a skill"):
        export_skill(shipped_primitive_path(), tmp_path / "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(QuadinspectError, match="not a directory"):
        export_skill(PRIOR, tmp_path / "file")


def test_a_network_with_target_features_exports_them_inside_the_graph(tmp_path: Path):
    """The target-feature columns (bearing, proximity) are part of the exported step: the parity check
    passes with them far from zero, and the metadata says the features are computed inside."""
    from quadinspect.policies.skill import TARGET_FEATURE_KEY

    d = torch.load(PRIOR, weights_only=False)
    state = dict(d["student_state_dict"])
    state[TARGET_FEATURE_KEY] = torch.randn(256, 3, generator=torch.Generator().manual_seed(0))
    d["student_state_dict"] = state
    ckpt = tmp_path / "tf.pt"
    torch.save(d, ckpt)
    out = tmp_path / "onnx"
    export_skill(ckpt, out)
    export_skill(PRIOR, tmp_path / "onnx_plain")
    doc = json.loads((out / METADATA_FILE).read_text())
    assert doc["check"]["code_agreement"] == 1.0 and doc["check"]["actions_max_abs_diff"] < 1e-4
    assert "exp(-d / 1.0 m)" in doc["observation"]["target_features"]
    assert load_skill_network(ckpt)[0].target_fc is not None and load_skill_network(PRIOR)[0].target_fc is None
    assert json.loads((tmp_path / "onnx_plain" / METADATA_FILE).read_text())["observation"]["target_features"] is None
