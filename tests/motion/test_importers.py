"""Importers: known frames round-trip, joints reordered by leg name, Laikago's y-up root frame, bad files."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.motion.clip import Clip, load_clip
from quadinspect.motion.importers import (
    export_motion_imitation,
    export_tencent,
    guess_gait,
    load_motion_imitation,
    load_tencent,
    xyzw_to_wxyz,
)
from quadinspect.motion.kinematics import canonical_joint_pos, clip_keypoints, motion_summary
from quadinspect.robots.experts import get_robot, pybullet_data_dir
from quadinspect.robots.spec import joint_map
from quadinspect.robots.urdf import ActuatorConfig, load_urdf_spec
from quadinspect.rotations import quat_mul

MAX_DIR = Path(__file__).resolve().parents[3] / "shared" / "experts" / "max"
Q0_WXYZ = np.array([0.5, 0.5, 0.5, 0.5])  # Laikago's y-up root frame in the z-up frame


def _laikago_frames(n: int = 6, seed: int = 0) -> np.ndarray:
    """Known motion_imitation frames: y-up root orientation (a random tilt of q0), joints near stand."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, 0.6)
        q = quat_mul(np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis], Q0_WXYZ)
        joints = np.tile([0.0, 0.07, -0.59], 4) + rng.normal(scale=0.3, size=12)
        rows.append([*rng.normal(scale=0.3, size=2), 0.45, *q[1:], q[0], *joints])
    return np.array(rows)


def _write(path: Path, doc) -> Path:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


@pytest.fixture(scope="module")
def laikago():
    return get_robot("laikago")


def test_motion_imitation_reorders_joints_by_leg_and_converts_root(tmp_path, laikago):
    frames = _laikago_frames()
    path = _write(tmp_path / "dog_pace.txt", {"LoopMode": "Wrap", "FrameDuration": 1 / 30, "Frames": frames.tolist()})
    clip = load_motion_imitation(path, laikago)
    assert clip.robot == "laikago" and clip.gait == "walk" and clip.fps == pytest.approx(30.0)
    assert clip.joint_names == laikago.joint_names
    # File legs FR, FL, RR, RL -> canonical FL, FR, RL, RR: FL is the file's second leg, RR its third.
    np.testing.assert_allclose(clip.joint_pos[:, 0:3], frames[:, 10:13])
    np.testing.assert_allclose(clip.joint_pos[:, 3:6], frames[:, 7:10])
    np.testing.assert_allclose(clip.joint_pos[:, 6:9], frames[:, 16:19])
    np.testing.assert_allclose(clip.joint_pos[:, 9:12], frames[:, 13:16])
    np.testing.assert_allclose(clip.root_pos, frames[:, :3])
    # q_zup = q_clip ⊗ q0⁻¹ (wxyz): a clip orientation equal to q0 is the identity in the z-up model.
    expected = quat_mul(xyzw_to_wxyz(frames[:, 3:7]), Q0_WXYZ * [1, -1, -1, -1])
    dots = np.abs(np.sum(clip.root_quat * expected, axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)


def test_motion_imitation_round_trip(tmp_path, laikago):
    frames = _laikago_frames()
    path = _write(tmp_path / "a.txt", {"LoopMode": "Clamp", "FrameDuration": 0.025, "Frames": frames.tolist()})
    clip = load_motion_imitation(path, laikago)
    back = json.loads(export_motion_imitation(clip, tmp_path / "b.txt", loop_mode="Clamp").read_text())
    assert back["LoopMode"] == "Clamp" and back["FrameDuration"] == pytest.approx(0.025)
    got = np.array(back["Frames"])
    np.testing.assert_allclose(got[:, :3], frames[:, :3], atol=1e-12)
    np.testing.assert_allclose(got[:, 7:], frames[:, 7:], atol=1e-12)
    sign = np.sign(np.sum(got[:, 3:7] * frames[:, 3:7], axis=1, keepdims=True))  # q and −q are one rotation
    np.testing.assert_allclose(sign * got[:, 3:7], frames[:, 3:7], atol=1e-12)
    # .npz round trip keeps everything.
    again = load_clip(clip.save(tmp_path / "a.npz"))
    np.testing.assert_allclose(again.joint_pos, clip.joint_pos)
    assert str(again.extra["loop_mode"]) == "Clamp"


def test_imported_laikago_toes_match_the_y_up_model(tmp_path, laikago):
    """The root-frame convention, checked on compiled models: pose the y-up URDF as PyBullet does
    (base position = chassis centre of mass, at (0, 0.03, 0.043794) in the y-up link frame) with the
    raw file values, and the z-up model with the imported clip; the toes must coincide."""
    frames = _laikago_frames(n=5, seed=3)
    path = _write(tmp_path / "x.txt", {"LoopMode": "Wrap", "FrameDuration": 1 / 30, "Frames": frames.tolist()})
    kp = clip_keypoints(load_motion_imitation(path, laikago), laikago)
    yup = load_urdf_spec(
        pybullet_data_dir() / "laikago" / "laikago_toes.urdf",
        joints=laikago.joint_names,
        actuator=ActuatorConfig(kp=1.0, kd=0.0),
    ).compile()
    data = mujoco.MjData(yup)
    jm = joint_map(yup, laikago)
    file_names = [n.replace(n[:2], leg, 1) for leg in ("FR", "FL", "RR", "RL") for n in laikago.joint_names[:3]]
    adr = [yup.jnt_qposadr[mujoco.mj_name2id(yup, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in file_names]
    for i, row in enumerate(frames):
        q = xyzw_to_wxyz(row[3:7])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q)
        data.qpos[jm.root_qpos : jm.root_qpos + 3] = row[:3] - rot.reshape(3, 3) @ [0.0, 0.03, 0.043794]
        data.qpos[jm.root_qpos + 3 : jm.root_qpos + 7] = q
        data.qpos[adr] = row[7:]
        mujoco.mj_kinematics(yup, data)
        np.testing.assert_allclose(data.xpos[jm.foot_body], kp[i, :4], atol=2e-5)
    # Without the correction the toes would be far off (the check above is not vacuous).
    raw = clip_keypoints(load_motion_imitation(path, laikago, y_up_root=False), laikago)
    assert np.abs(raw[:, :4] - kp[:, :4]).max() > 0.1


def test_tencent_round_trip_with_hind_leg_names(tmp_path):
    go2 = get_robot("go2")
    rng = np.random.default_rng(1)
    n = 7
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    root = np.array([0.0, 0.0, 0.3]) + 0.01 * rng.normal(size=(n, 3))  # a physical root path (≤ 30 m/s)
    frames = np.concatenate([root, quat, rng.normal(size=(n, 12))], axis=1)
    doc = {"FrameDuration": 1 / 120, "LegOrder": ["FR", "FL", "HR", "HL"], "Frames": frames.tolist()}
    clip = load_tencent(_write(tmp_path / "dog_fast_run_ret.txt", doc), go2)
    assert clip.gait == "run" and clip.fps == pytest.approx(120.0)
    np.testing.assert_allclose(clip.joint_pos[:, 0:3], frames[:, 10:13])  # FL is the file's 2nd leg
    np.testing.assert_allclose(clip.joint_pos[:, 6:9], frames[:, 16:19])  # RL = HL, the 4th
    np.testing.assert_allclose(clip.joint_pos[:, 9:12], frames[:, 13:16])  # RR = HR, the 3rd
    back = np.array(json.loads(export_tencent(clip, tmp_path / "b.txt").read_text())["Frames"])
    sign = np.sign(np.sum(back[:, 3:7] * frames[:, 3:7], axis=1, keepdims=True))
    np.testing.assert_allclose(sign * back[:, 3:7], frames[:, 3:7], atol=1e-12)
    np.testing.assert_allclose(back[:, 7:], frames[:, 7:], atol=1e-12)


def test_joints_are_mapped_by_name_not_position():
    go2 = get_robot("go2")
    clip = Clip(
        fps=50.0,
        root_pos=np.zeros((2, 3)),
        root_quat=np.tile([1.0, 0, 0, 0], (2, 1)),
        joint_pos=np.tile(0.1 * np.arange(12.0)[::-1], (2, 1)),  # distinct angles within ±2π
        joint_names=go2.joint_names[::-1],
        robot="go2",
        gait="walk",
    )
    np.testing.assert_allclose(canonical_joint_pos(clip, go2)[0], 0.1 * np.arange(12.0))
    clip.joint_names = tuple(n.replace("FL", "XX") for n in clip.joint_names)
    with pytest.raises(QuadinspectError, match="joint names"):
        canonical_joint_pos(clip, go2)


GOOD = {"LoopMode": "Wrap", "FrameDuration": 1 / 30, "Frames": [[0.0] * 6 + [1.0] + [0.0] * 12] * 3}


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ('{"LoopMode": "Wrap", "FrameDuration": 0.03, "Frames": [[0, 0', "not valid JSON"),  # truncated
        ("[1, 2, 3]", "JSON object"),
        ({**GOOD, "Frames": [[0.0] * 18] * 3}, "frame 0 has 18 values"),
        ({**GOOD, "Frames": GOOD["Frames"] + [[0.0] * 19 + [1.0]]}, "frame 3 has 20 values"),
        (
            '{"LoopMode": "Wrap", "FrameDuration": 0.03, "Frames": ['
            + ",".join(["[" + ",".join(["0"] * 6 + ["1"] + ["0"] * 11 + ["NaN"]) + "]"] * 2)
            + "]}",
            "NaN",
        ),  # noqa: E501
        ({"LoopMode": "Wrap", "Frames": GOOD["Frames"]}, "missing key"),
        ({**GOOD, "Frames": []}, "zero frames"),
        ({**GOOD, "Frames": GOOD["Frames"][:1]}, "at least 2 frames"),
        ({**GOOD, "FrameDuration": 0}, "FrameDuration"),
        ({**GOOD, "FrameDuration": "fast"}, "FrameDuration"),
        ({**GOOD, "LoopMode": "Bounce"}, "LoopMode"),
        ({**GOOD, "Frames": [[0.0] * 19] * 3}, "zero root quaternion"),
        ({**GOOD, "Frames": [["a"] * 19] * 3}, "non-numeric"),
    ],
)
def test_malformed_motion_imitation_files_name_the_file(tmp_path, laikago, content, problem):
    path = _write(tmp_path / "broken_clip.txt", content)
    with pytest.raises(QuadinspectError, match=problem) as info:
        load_motion_imitation(path, laikago)
    assert "broken_clip.txt" in str(info.value)


def test_malformed_tencent_files_name_the_file(tmp_path):
    go2 = get_robot("go2")
    frames = GOOD["Frames"]
    for doc, problem in [
        ({"FrameDuration": 1 / 120, "Frames": frames}, "missing key"),
        ({"FrameDuration": 1 / 120, "LegOrder": ["FR", "FL", "HR"], "Frames": frames}, "LegOrder"),
        ({"FrameDuration": 1 / 120, "LegOrder": ["FR", "FL", "HR", "XX"], "Frames": frames}, "LegOrder"),
        ({"FrameDuration": -1, "LegOrder": ["FR", "FL", "HR", "HL"], "Frames": frames}, "FrameDuration"),
    ]:
        with pytest.raises(QuadinspectError, match=problem) as info:
            load_tencent(_write(tmp_path / "bad_ret.txt", doc), go2)
        assert "bad_ret.txt" in str(info.value)
    with pytest.raises(QuadinspectError, match="no such clip file"):
        load_tencent(tmp_path / "absent_ret.txt", go2)


def test_gait_guess_from_file_names():
    names = {"dog_pace": "walk", "dog_trot": "run", "dog_backwards_trot": "backward", "dog_spin": "spin"}
    names |= {"hopturn": "jump", "dog_fast_run_02_004_ret": "run", "dog_zig_walk_001_ret": "walk", "x": "other"}
    assert {n: guess_gait(n + ".txt") for n in names} == names


@pytest.mark.skipif(not MAX_DIR.is_dir(), reason="../shared/experts/max is absent")
def test_max_clips_import():
    robot = get_robot("max", model_path=MAX_DIR / "max.urdf")
    speeds = {}
    for path in sorted((MAX_DIR / "clips").glob("*_ret.txt")):
        clip = load_tencent(path, robot)
        assert clip.fps == pytest.approx(120.0) and clip.num_frames > 500
        kp = clip_keypoints(clip, robot)
        feet_z = kp[:, :4, 2]
        # The lowest foot of each frame is on the ground (within 2 cm of the foot radius) except in flight.
        on_ground = np.abs(feet_z.min(axis=1) - robot.foot_radius) < 0.02
        assert on_ground.mean() > 0.6, path.name
        speeds[path.name] = motion_summary(clip)["mean_speed_mps"]  # along the heading
    assert speeds["dog_back_001_ret.txt"] < -0.3  # backward
    assert speeds["dog_fast_run_02_004_ret.txt"] > 1.0  # run
    assert 0.2 < speeds["dog_zig_walk_001_ret.txt"] < 0.6  # walk
