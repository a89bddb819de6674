import mujoco
import numpy as np

from quadinspect.robots.go2 import PDConfig, go2_robot, load_go2_spec
from quadinspect.robots.spec import ROBOT_CONAFFINITY, ROBOT_CONTYPE, joint_map, keypoint_positions
from quadinspect.sim.scene import build_model
from quadinspect.sim.world import World


def test_joint_order_by_name_and_limits():
    robot = go2_robot()
    m = robot.compile()
    jm = joint_map(m, robot)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[a])) for a in jm.qvel]
    assert names == [f"{leg}_{seg}_joint" for leg in ("FL", "FR", "RL", "RR") for seg in ("hip", "thigh", "calf")]
    # Each actuator drives the joint of the same canonical slot.
    assert [int(m.actuator_trnid[a, 0]) for a in jm.actuator] == [int(m.dof_jntid[a]) for a in jm.qvel]
    lim = np.abs(m.actuator_forcerange[jm.actuator, 1])
    assert np.allclose(lim.reshape(4, 3)[:, :2], 23.7)
    assert np.allclose(lim.reshape(4, 3)[:, 2], 45.43)
    assert np.allclose(m.jnt_range[m.dof_jntid[jm.qvel[2]]], [-2.7227, -0.83776])
    assert abs(m.body_subtreemass[jm.root_body] - 15.2) < 0.2


def test_visual_meshes_dropped_and_self_collision_off():
    m = load_go2_spec().compile()
    assert m.nmesh == 0
    assert not np.any(m.geom_contype & m.geom_conaffinity)  # robot geoms never collide with each other
    colliding = {
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_contype[g]
    }
    assert colliding == {"base"} | {f"{leg}_{part}" for leg in ("FL", "FR", "RL", "RR") for part in ("calf", "foot")}
    assert np.all(m.geom_contype[m.geom_contype > 0] == ROBOT_CONTYPE)
    assert np.all(m.geom_conaffinity[m.geom_contype > 0] == ROBOT_CONAFFINITY)
    full = load_go2_spec(collision="all").compile()
    assert np.all(full.geom_contype == ROBOT_CONTYPE)


def test_position_actuator_is_the_pd_law_with_clamp():
    robot = go2_robot()
    m = build_model(World(), robot)
    d = mujoco.MjData(m)
    jm = joint_map(m, robot)
    d.qpos[2] = 1.0
    d.qpos[3] = 1.0
    d.qpos[jm.qpos] = robot.stand_pose
    d.qvel[jm.qvel] = 0.4
    target = np.asarray(robot.stand_pose) + 0.1
    target[2] = robot.stand_pose[2] + 2.0  # large calf error: must clamp at 45.43
    target = np.clip(target, m.actuator_ctrlrange[jm.actuator, 0], m.actuator_ctrlrange[jm.actuator, 1])
    d.ctrl[jm.actuator] = target
    mujoco.mj_forward(m, d)
    pd = PDConfig()
    expected = pd.kp_nm_per_rad * (target - d.qpos[jm.qpos]) - pd.kd_nm_s_per_rad * d.qvel[jm.qvel]
    lim = np.abs(m.actuator_forcerange[jm.actuator, 1])
    assert np.allclose(d.actuator_force[jm.actuator], np.clip(expected, -lim, lim), atol=1e-9)
    assert abs(d.actuator_force[jm.actuator[2]]) == 45.43


def test_stand_pose_feet_on_ground():
    robot = go2_robot()
    m = build_model(World(), robot)
    d = mujoco.MjData(m)
    jm = joint_map(m, robot)
    d.qpos[:3] = (0, 0, robot.stand_height)
    d.qpos[3] = 1
    d.qpos[jm.qpos] = robot.stand_pose
    mujoco.mj_kinematics(m, d)
    assert np.allclose(keypoint_positions(m, d, robot, jm)[:4, 2], robot.foot_radius, atol=1e-3)
    d.ctrl[jm.actuator] = robot.stand_pose
    mujoco.mj_step(m, d, nstep=500)  # 1 s holding the stand
    kp = keypoint_positions(m, d, robot, jm)
    assert np.allclose(kp[:4, 2], robot.foot_radius, atol=5e-3)
    # Kp 50 lets the 15 kg body sag ~3 cm below the kinematic stand height: the paper's gains, not a bug.
    assert 0.0 < robot.stand_height - d.qpos[2] < 0.05
