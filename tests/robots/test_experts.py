"""Expert robot specs: joint maps by name, facts checked against the compiled models."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.robots.experts import EXPERT_FACTS, EXPERT_ROBOTS, get_robot
from quadinspect.robots.spec import joint_map, keypoint_positions
from quadinspect.robots.urdf import _sanitize_urdf
from quadinspect.sim.scene import build_model
from quadinspect.sim.world import World

MAX_URDF = Path(__file__).resolve().parents[3] / "shared" / "experts" / "max" / "max.urdf"  # ../shared beside the repo
ALL = [*EXPERT_ROBOTS, "max"]


def _robot(name: str):
    if name == "max" and not MAX_URDF.is_file():
        pytest.skip("MAX URDF (../shared/experts/max) not available")
    return get_robot(name, MAX_URDF if name == "max" else None)


@pytest.mark.parametrize("name", ALL)
def test_compiles_with_free_base_and_12_mapped_actuated_joints(name: str) -> None:
    robot = _robot(name)
    model = robot.compile()
    jm = joint_map(model, robot)
    assert model.nq == 19 and model.nv == 18 and model.nu == 12
    assert model.jnt_type[model.body_jntadr[jm.root_body]] == mujoco.mjtJoint.mjJNT_FREE
    assert sorted(jm.qpos.tolist()) == list(range(7, 19))  # a permutation: every joint mapped once
    assert (jm.actuator >= 0).all() and len(set(jm.actuator.tolist())) == 12
    # Robot geoms collide with the world only, never with each other.
    assert (model.geom_contype & model.geom_conaffinity == 0).all()
    assert abs(model.body_subtreemass[jm.root_body] - EXPERT_FACTS[name].mass) < 0.01


@pytest.mark.parametrize("name", ALL)
def test_axes_limits_and_link_lengths_match_facts(name: str) -> None:
    robot = _robot(name)
    facts = EXPERT_FACTS[name]
    model = robot.compile()
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    data.qpos[3] = 1.0
    mujoco.mj_kinematics(model, data)
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    np.testing.assert_allclose(data.xaxis[jids], np.array(facts.axes), atol=1e-4)
    np.testing.assert_allclose(model.jnt_range[jids], np.array(facts.joint_ranges), atol=1e-6)
    assert model.jnt_limited[jids].all()
    anchors = data.xanchor[jids].reshape(4, 3, 3)
    feet = data.xpos[jm.foot_body]
    np.testing.assert_allclose(np.linalg.norm(anchors[:, 2] - anchors[:, 1], axis=1), facts.thigh_length, atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(feet - anchors[:, 2], axis=1), facts.calf_length, atol=2e-3)
    hips = data.xpos[jm.hip_body]
    np.testing.assert_allclose(hips[:, 0], [facts.hip_x[0]] * 2 + [facts.hip_x[1]] * 2, atol=1e-3)
    np.testing.assert_allclose(hips[:, 1], [facts.hip_y, -facts.hip_y] * 2, atol=1e-3)
    # Canonical leg order by name: FL is front-left (x > 0, y > 0), RR rear-right.
    assert hips[0, 0] > 0 < hips[0, 1] and hips[3, 0] < 0 > hips[3, 1]


@pytest.mark.parametrize("name", ALL)
def test_stand_pose_puts_feet_on_the_ground_and_holds(name: str) -> None:
    robot = _robot(name)
    model = build_model(World(), robot=robot)
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    data.qpos[jm.root_qpos : jm.root_qpos + 7] = [0, 0, robot.stand_height, 1, 0, 0, 0]
    data.qpos[jm.qpos] = robot.stand_pose
    data.ctrl[jm.actuator] = robot.stand_pose
    mujoco.mj_forward(model, data)
    lo = np.array([r[0] for r in EXPERT_FACTS[name].joint_ranges])
    hi = np.array([r[1] for r in EXPERT_FACTS[name].joint_ranges])
    assert ((np.array(robot.stand_pose) >= lo) & (np.array(robot.stand_pose) <= hi)).all()
    feet = keypoint_positions(model, data, robot, jm)[:4]
    np.testing.assert_allclose(feet[:, 2], robot.foot_radius, atol=3e-3)
    # Feet lie under the hips (within 6 cm: Laikago's rest pose puts them 5 cm behind).
    assert np.abs(feet[:, 0] - data.xpos[jm.hip_body][:, 0]).max() < 0.06
    for _ in range(500):  # 1 s of PD alone: sags a little under gravity but stays up and level
        mujoco.mj_step(model, data)
    assert robot.stand_height - 0.03 < data.qpos[jm.root_qpos + 2] < robot.stand_height + 0.005
    assert abs(data.qpos[jm.root_qpos + 3]) > 0.999


def test_registry_errors_name_the_problem() -> None:
    with pytest.raises(QuadinspectError, match="unknown robot 'b2'"):
        get_robot("b2")
    with pytest.raises(QuadinspectError, match="max.urdf"):
        get_robot("max")
    with pytest.raises(QuadinspectError, match="not found"):
        get_robot("max", "/nonexistent/max.urdf")
    assert get_robot("go2").name == "go2"
    assert get_robot("A1").name == "a1"


def test_repeated_axis_is_dropped_and_broken_urdf_reported(tmp_path: Path) -> None:
    text = '<robot name="r"><joint name="j" type="revolute"><axis xyz="0 1 0"/><axis xyz="0 1 0"/></joint></robot>'
    fixed = _sanitize_urdf(text, tmp_path / "r.urdf")
    assert fixed is not None and fixed.count("<axis") == 1
    assert _sanitize_urdf('<robot name="r"/>', tmp_path / "r.urdf") is None
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='r'><link name=")
    with pytest.raises(QuadinspectError, match="bad.urdf"):
        from quadinspect.robots.urdf import ActuatorConfig, load_urdf_spec

        load_urdf_spec(bad, joints=(), actuator=ActuatorConfig(kp=1.0, kd=0.1))
