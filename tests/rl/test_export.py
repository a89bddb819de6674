"""ONNX export of the primitive: onnxruntime matches torch, metadata maps joints to the SDK order."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from quadinspect.cli import main
from quadinspect.policies.primitive import PRIMITIVE_KIND, load_vqvae
from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy
from quadinspect.rl.checkpoint import save_checkpoint
from quadinspect.rl.export import (
    DECODER_FILE,
    METADATA_FILE,
    POLICY_FILE,
    ExportConfig,
    export_primitive,
    sdk_index_maps,
)
from quadinspect.robots.go2 import go2_robot
from quadinspect.tasks.imitation import ImitationConfig, observation_layout

ort = pytest.importorskip("onnxruntime")


def _checkpoint(path: Path) -> Path:
    """A primitive checkpoint in the shipped format with random weights and a non-trivial normaliser."""
    torch.manual_seed(3)
    task = ImitationConfig()
    layout = observation_layout(task)
    p = layout["proprio"][-1][2]
    r = layout["reference"][-1][2]
    net = VQVAEPolicy(VQVAEConfig(), p, r)
    with torch.no_grad():
        net.obs_mean.copy_(torch.randn(p + r))
        net.obs_std.copy_(torch.rand(p + r) * 2.0 + 0.1)
        x = net.obs_mean + net.obs_std * torch.randn(net.cfg.num_codes, p + r)
        net.codebook.copy_(net.encoder((x - net.obs_mean) / net.obs_std))  # codes where encodings fall
    robot = go2_robot()
    task_dict = json.loads(json.dumps(dataclasses.asdict(task))) | {"action_base": "current"}
    save_checkpoint(
        path,
        {
            "kind": PRIMITIVE_KIND,
            "student_state_dict": net.state_dict(),
            "vqvae": dataclasses.asdict(net.cfg),
            "task": task_dict,
            "obs_layout": layout,
            "proprio_dim": p,
            "reference_dim": r,
            "joint_names": list(robot.joint_names),
            "stand_pose": list(robot.stand_pose),
        },
    )
    return path


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("export")
    ckpt = _checkpoint(d / "primitive.pt")
    out = d / "onnx"
    doc = export_primitive(ckpt, out, ExportConfig(check_batch=0))
    return ckpt, out, doc


def _inputs(net: VQVAEPolicy, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    g = torch.Generator().manual_seed(seed)
    x = net.obs_mean + net.obs_std * torch.randn(n, net.proprio_dim + net.reference_dim, generator=g)
    return x[:, : net.proprio_dim].numpy().copy(), x[:, net.proprio_dim :].numpy().copy()


def test_full_policy_onnx_matches_torch(exported):
    ckpt, out, _ = exported
    net, _ = load_vqvae(ckpt)
    proprio, reference = _inputs(net, 37, seed=1)  # a batch size the export never saw
    sess = ort.InferenceSession(str(out / POLICY_FILE), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["proprio", "reference"]
    assert [o.name for o in sess.get_outputs()] == ["actions", "code"]
    actions, code = sess.run(None, {"proprio": proprio, "reference": reference})
    with torch.no_grad():
        ta, tidx, _ = net(torch.from_numpy(proprio), torch.from_numpy(reference))
    assert actions.shape == (37, 12)
    np.testing.assert_allclose(actions, ta.numpy(), atol=1e-5, rtol=0)
    np.testing.assert_array_equal(code, tidx.numpy())
    assert len(np.unique(code)) > 5  # the codebook is exercised, not one constant code
    # the normaliser is inside the graph: feeding pre-normalised inputs gives other actions
    normed = (np.concatenate([proprio, reference], 1) - net.obs_mean.numpy()) / net.obs_std.numpy()
    a2, _ = sess.run(
        None,
        {
            "proprio": normed[:, : net.proprio_dim].astype(np.float32),
            "reference": normed[:, net.proprio_dim :].astype(np.float32),
        },
    )
    assert np.abs(a2 - actions).max() > 1e-2


def test_decoder_onnx_matches_torch_and_codebook(exported):
    ckpt, out, _ = exported
    net, _ = load_vqvae(ckpt)
    proprio, _ = _inputs(net, 19, seed=2)
    codebook = np.load(out / "codebook.npy")
    np.testing.assert_array_equal(codebook, net.codebook.numpy())
    idx = np.random.default_rng(0).integers(0, codebook.shape[0], 19)
    sess = ort.InferenceSession(str(out / DECODER_FILE), providers=["CPUExecutionProvider"])
    (actions,) = sess.run(None, {"code_vector": codebook[idx], "proprio": proprio})
    with torch.no_grad():
        ref = net.decode(torch.from_numpy(codebook[idx]), torch.from_numpy(proprio))
    np.testing.assert_allclose(actions, ref.numpy(), atol=1e-5, rtol=0)


def test_full_policy_equals_decoder_of_its_code(exported):
    """The two files agree: decoder(codebook[code]) == full policy's actions."""
    ckpt, out, _ = exported
    net, _ = load_vqvae(ckpt)
    proprio, reference = _inputs(net, 11, seed=4)
    full = ort.InferenceSession(str(out / POLICY_FILE), providers=["CPUExecutionProvider"])
    dec = ort.InferenceSession(str(out / DECODER_FILE), providers=["CPUExecutionProvider"])
    actions, code = full.run(None, {"proprio": proprio, "reference": reference})
    (again,) = dec.run(None, {"code_vector": np.load(out / "codebook.npy")[code], "proprio": proprio})
    np.testing.assert_allclose(again, actions, atol=1e-5, rtol=0)


def test_metadata_sdk_map_round_trips_joint_names(exported):
    _, out, doc = exported
    meta = json.loads((out / METADATA_FILE).read_text())
    names = meta["joint_names"]
    assert names == list(go2_robot().joint_names)
    sdk = meta["sdk_joint_names"]
    assert [n.split("_")[0] for n in sdk[::3]] == ["FR", "FL", "RR", "RL"]
    assert [names[i] for i in meta["sdk_from_policy"]] == sdk
    assert [sdk[j] for j in meta["policy_from_sdk"]] == names
    assert meta["sdk_from_policy"] == [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]
    # policy -> SDK -> policy is the identity on an array of joint values
    q = np.arange(12.0)
    assert np.array_equal(q[meta["sdk_from_policy"]][meta["policy_from_sdk"]], q)


def test_sdk_map_is_computed_from_names_not_positions():
    names = [
        "RR_calf_joint",
        "FL_hip_joint",
        "RL_thigh_joint",
        "FR_thigh_joint",
        "FL_calf_joint",
        "RR_hip_joint",
        "FR_hip_joint",
        "RL_calf_joint",
        "FL_thigh_joint",
        "RR_thigh_joint",
        "FR_calf_joint",
        "RL_hip_joint",
    ]
    m = sdk_index_maps(names)
    assert m["sdk_joint_names"][:3] == ["FR_hip_joint", "FR_thigh_joint", "FR_calf_joint"]
    assert [names[i] for i in m["sdk_from_policy"]] == m["sdk_joint_names"]
    assert [m["sdk_joint_names"][j] for j in m["policy_from_sdk"]] == names


def test_metadata_content_and_onnx_props(exported):
    import onnx

    ckpt, out, doc = exported
    net, _ = load_vqvae(ckpt)
    meta = json.loads((out / METADATA_FILE).read_text())
    assert meta["pd"]["kp"] == 50.0 and meta["pd"]["kd"] == 0.5
    lim = meta["pd"]["torque_limit"]
    assert lim[0] == lim[1] == 23.7 and lim[2] > 40.0  # hip/thigh 23.7 (paper), calf = the model's limit
    assert meta["policy_rate_hz"] == pytest.approx(100.0)
    assert meta["action"]["scale"] == 0.25 and meta["action"]["base"] == "current"
    assert meta["stand_pose"] == list(go2_robot().stand_pose)
    assert meta["codebook"]["size"] == net.cfg.num_codes
    norm = meta["observation"]["normalizer"]
    np.testing.assert_allclose(norm["proprio_mean"] + norm["reference_mean"], net.obs_mean.numpy(), rtol=1e-6)
    np.testing.assert_allclose(norm["proprio_std"] + norm["reference_std"], net.obs_std.numpy(), rtol=1e-6)
    layout = meta["observation"]["layout"]
    assert layout["proprio"][-1][2] == net.proprio_dim and layout["reference"][-1][2] == net.reference_dim
    for f in (POLICY_FILE, DECODER_FILE):
        model = onnx.load(str(out / f))
        props = {p.key: json.loads(p.value) for p in model.metadata_props}
        assert props["sdk_from_policy"] == meta["sdk_from_policy"]
        assert props["observation"]["normalizer"] == norm
        assert model.opset_import[0].version == 18


def test_export_command_runs_the_parity_check(tmp_path, capsys):
    ckpt = _checkpoint(tmp_path / "p.pt")
    assert main(["export", "primitive", "--checkpoint", str(ckpt), "--out", str(tmp_path / "o")]) == 0
    meta = json.loads((tmp_path / "o" / METADATA_FILE).read_text())
    assert meta["check"]["policy_max_abs_diff"] < 1e-5 and meta["check"]["code_agreement"] == 1.0
    assert not list((tmp_path / "o").glob(".*tmp*"))  # no temporary files left behind


@pytest.mark.parametrize("content", [None, b"not a checkpoint at all"])
def test_bad_checkpoint_is_one_line_error_naming_the_file(tmp_path, capsys, content):
    bad = tmp_path / "broken.pt"
    if content is not None:
        bad.write_bytes(content)
    assert main(["export", "primitive", "--checkpoint", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("error: ") and str(bad) in err
    assert not (tmp_path / "o" / POLICY_FILE).exists()


def test_checkpoint_of_another_stage_is_rejected(tmp_path, capsys):
    other = tmp_path / "teacher.pt"
    save_checkpoint(other, {"kind": "something.else", "student_state_dict": {}})
    assert main(["export", "primitive", "--checkpoint", str(other), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(other) in err
