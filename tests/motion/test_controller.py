"""Expert controller: configuration formulas, leg IK, gait schedule, waypoint driver."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.mission.goto import GoToConfig, go_to
from quadinspect.motion.capture import CaptureConfig, run_capture
from quadinspect.motion.clip import GAITS
from quadinspect.motion.controller import LocomotionController, release_ctrl_limits
from quadinspect.motion.controller_config import GaitCommand, controller_config, default_command
from quadinspect.motion.leg_ik import solve_leg_ik
from quadinspect.motion.wrench import distribute_wrench
from quadinspect.robots.experts import EXPERT_ROBOTS, get_robot
from quadinspect.robots.spec import joint_map
from quadinspect.rotations import yaw_of_quat
from quadinspect.sim.scene import build_model
from quadinspect.sim.world import World


def _standing(name: str):
    robot = get_robot(name)
    model = build_model(World(), robot=robot)
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    data.qpos[jm.root_qpos : jm.root_qpos + 7] = [0, 0, robot.stand_height, 1, 0, 0, 0]
    data.qpos[jm.qpos] = robot.stand_pose
    release_ctrl_limits(model, jm)
    return robot, model, data, jm


def test_config_is_derived_from_the_robot() -> None:
    cfgs = {n: controller_config(get_robot(n)) for n in EXPERT_ROBOTS}
    for name, cfg in cfgs.items():
        robot = get_robot(name)
        assert cfg.mass_kg == pytest.approx(robot.compile().body_subtreemass[1], rel=1e-9)
        assert cfg.timings["walk"].period_s == pytest.approx(0.30 * math.sqrt(robot.stand_height / 0.3))
        assert cfg.raibert_gain_s == pytest.approx(math.sqrt(robot.stand_height / 9.81))
        assert all(i > 0 for i in cfg.inertia_kg_m2)
    # Laikago is about twice as heavy and tall as A1: slower steps, more inertia.
    assert cfgs["laikago"].timings["walk"].period_s > 1.3 * cfgs["a1"].timings["walk"].period_s
    assert cfgs["laikago"].inertia_kg_m2[1] > 2 * cfgs["a1"].inertia_kg_m2[1]


@pytest.mark.parametrize("name", EXPERT_ROBOTS)
def test_leg_ik_reaches_targets_for_every_joint_convention(name: str) -> None:
    robot, model, data, jm = _standing(name)
    ctrl = LocomotionController(model, data, robot)
    ctrl.cfg.ik_iterations = 6
    nominal = ctrl._nominal.copy()
    rng = np.random.default_rng(1)
    for _ in range(3):
        target = nominal + rng.uniform(-0.04, 0.04, size=(4, 3))
        target[:, 2] = nominal[:, 2] + rng.uniform(0.0, 0.06, size=4)  # shorter legs: reachable
        for _ in range(4):  # warm-started calls, as in the control loop
            ctrl._solve_ik(target)
        np.testing.assert_allclose(ctrl._fk.pos, target, atol=1e-3)
        assert (ctrl._q_des >= ctrl._qlo).all() and (ctrl._q_des <= ctrl._qhi).all()


def test_trot_schedule_alternates_diagonal_pairs() -> None:
    robot, model, data, _ = _standing("a1")
    ctrl = LocomotionController(model, data, robot)
    ctrl.set_command(default_command("walk"))
    seen = []
    for _ in range(int(ctrl.cfg.timings["walk"].period_s / model.opt.timestep)):
        ctrl.update()
        mujoco.mj_step(model, data)
        seen.append(ctrl.state.stance.copy())
    seen = np.array(seen)
    np.testing.assert_array_equal(seen[:, 0], seen[:, 3])  # FL with RR
    np.testing.assert_array_equal(seen[:, 1], seen[:, 2])  # FR with RL
    assert 0.55 < seen[:, 0].mean() < 0.65  # duty 0.6
    assert not (seen[:, 0] & seen[:, 1]).all()


def test_default_commands_and_bad_gait() -> None:
    assert {default_command(g).gait for g in GAITS} == set(GAITS)
    assert default_command("run").vx >= 1.5
    assert default_command("backward").vx < 0
    assert default_command("spin").wz == pytest.approx(1.0) and default_command("spin").vx == 0
    with pytest.raises(QuadinspectError, match="gallop"):
        default_command("gallop")
    robot, model, data, _ = _standing("a1")
    with pytest.raises(QuadinspectError, match="gallop"):
        LocomotionController(model, data, robot).set_command(GaitCommand(gait="gallop"))


def test_go_to_turns_then_walks_then_stops() -> None:
    cfg = GoToConfig()
    cmd, done = go_to(np.zeros(2), 0.0, np.array([5.0, 0.0]), cfg)
    assert not done and cmd.vx == pytest.approx(cfg.max_speed_mps) and cmd.wz == pytest.approx(0.0)
    cmd, done = go_to(np.zeros(2), 0.0, np.array([0.0, 5.0]), cfg)  # target to the left: turn on the spot
    assert cmd.gait == "spin" and cmd.vx == 0.0 and cmd.wz == pytest.approx(cfg.max_yaw_rate_radps)
    cmd, _ = go_to(np.zeros(2), 0.0, np.array([5.0, -1.0]), cfg)  # slightly right: walk, turning right
    assert cmd.vx > 0 and cmd.wz < 0
    cmd, done = go_to(np.zeros(2), 1.0, np.array([0.3, 0.2]), cfg)
    assert done and cmd.vx == 0.0 and cmd.wz == 0.0


def test_go_to_drives_the_controller_to_a_waypoint() -> None:
    robot, model, data, jm = _standing("a1")
    ctrl = LocomotionController(model, data, robot)
    target = np.array([1.5, 0.8])
    reached = False
    for i in range(int(8.0 / model.opt.timestep)):
        if i % 50 == 0:  # new command at 10 Hz, as a mission runner would send
            p = data.qpos[jm.root_qpos : jm.root_qpos + 2]
            yaw = yaw_of_quat(data.qpos[jm.root_quat_index])
            cmd, reached = go_to(p, yaw, target)
            if reached:
                break
            ctrl.set_command(cmd)
        ctrl.update()
        mujoco.mj_step(model, data)
    assert reached
    assert data.xmat[jm.root_body, 8] > 0.9  # upright


def test_laikago_runs_straight_at_the_commanded_speed() -> None:
    # Tall and narrow, Laikago is where a lateral lead pushed through the stance joint targets rolls
    # the trunk about the diagonal support and winds up: it ran at 1.40 m/s drifting +0.10 m/s
    # sideways (3 s: vx 1.40, vy +0.099) until the lateral lead acted only on the wrench and the
    # landing points (3 s: 1.50, −0.02).
    r = run_capture(get_robot("laikago"), "run", CaptureConfig(duration_s=3.0), progress=False).report
    assert r["fell"] is False
    assert r["ratio"] > 0.97, r
    assert abs(r["mean_vy_mps"]) < 0.05, r


def test_constructor_leaves_the_model_alone_and_refuses_clipping_actuators() -> None:
    robot = get_robot("go2")
    model = build_model(World(), robot=robot)
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    before = model.actuator_ctrllimited.copy()
    assert before[jm.actuator].all()  # Go2's actuators carry a control range
    with pytest.raises(QuadinspectError, match="release_ctrl_limits"):
        LocomotionController(model, data, robot, jmap=jm)
    np.testing.assert_array_equal(model.actuator_ctrllimited, before)
    release_ctrl_limits(model, jm)
    LocomotionController(model, data, robot, jmap=jm)
    assert not model.actuator_ctrllimited[jm.actuator].any()


def test_wrench_distribution_realises_force_and_moment_within_friction_cones() -> None:
    feet = np.array([[0.2, 0.1, 0.0], [0.2, -0.1, 0.0], [-0.2, 0.1, 0.0], [-0.2, -0.1, 0.0]])
    com = np.array([0.0, 0.0, 0.3])
    force, torque = np.array([5.0, 0.0, 120.0]), np.array([0.0, 1.0, 0.0])
    f = distribute_wrench(feet, com, force, torque, max_normal=1000.0, friction=0.6)
    np.testing.assert_allclose(f.sum(axis=0), force, atol=0.1)
    np.testing.assert_allclose(np.cross(feet - com, f).sum(axis=0), torque, atol=0.05)
    # A pull the cones cannot carry is clipped: no foot pulls the ground, none slides.
    f = distribute_wrench(feet, com, np.array([200.0, 0.0, 50.0]), np.zeros(3), max_normal=30.0, friction=0.5)
    assert (f[:, 2] >= 0).all() and (f[:, 2] <= 30.0).all()
    assert (np.hypot(f[:, 0], f[:, 1]) <= 0.5 * f[:, 2] + 1e-9).all()


def test_leg_ik_solves_a_planar_two_link_leg() -> None:
    # Each "leg": hip pitch q1 and knee q2 in the x-z plane, links 0.2 m; abduction does nothing.
    def fk(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b = q[:, 1], q[:, 1] + q[:, 2]
        pos = np.stack([0.2 * np.sin(a) + 0.2 * np.sin(b), np.zeros(4), -0.2 * np.cos(a) - 0.2 * np.cos(b)], 1)
        jac = np.zeros((4, 3, 3))
        jac[:, 0, 1], jac[:, 0, 2] = 0.2 * np.cos(a) + 0.2 * np.cos(b), 0.2 * np.cos(b)
        jac[:, 2, 1], jac[:, 2, 2] = 0.2 * np.sin(a) + 0.2 * np.sin(b), 0.2 * np.sin(b)
        jac[:, 1, 0] = 1.0  # a dummy abduction axis keeps the normal equations regular
        return pos, jac

    q0 = np.tile([0.0, 0.6, -1.2], (4, 1))
    target = fk(np.tile([0.0, 0.8, -1.4], (4, 1)))[0]
    lo, hi = np.full((4, 3), -np.pi), np.full((4, 3), np.pi)
    q, pos, _ = solve_leg_ik(fk, q0, target, iterations=20, damping=1e-6, lower=lo, upper=hi)
    np.testing.assert_allclose(pos, target, atol=1e-6)
    np.testing.assert_allclose(fk(q)[0], pos)
    q1, _, _ = solve_leg_ik(fk, q0, target, iterations=1, damping=1e-6, lower=q0 - 0.05, upper=q0 + 0.05)
    assert (np.abs(q1 - q0) <= 0.05 + 1e-12).all()  # steps clipped to the joint limits


def test_a1_leaps_forward_where_the_jump_hops_in_place() -> None:
    # The leap is the jump's hop cycle with a forward take-off: the push accelerates to the command
    # (feed-forward only: with the lead and velocity feedback on top A1 flew at 1.37× it), flight keeps
    # it, the landing brakes to a stand. The jump (no forward command) stays where it is.
    cfg = CaptureConfig(duration_s=3.0)
    leap = run_capture(get_robot("a1"), "leap", cfg, progress=False)
    jump = run_capture(get_robot("a1"), "jump", cfg, progress=False)
    r, j = leap.report, jump.report
    assert not r["fell"] and r["within_tolerance"], r
    assert r["primary"] == "flight_speed_mps" and r["measured"] == pytest.approx(0.7, rel=0.15)
    assert r["hops"] >= 4 and r["mean_vx_mps"] > 0.3
    assert abs(j["mean_vx_mps"]) < 0.05 and j["hops"] >= 4
    # Higher than the jump: every foot leaves the ground by more than a trot's swing (0.06 m on A1).
    lowest = leap.clip.keypoints[:, :4, 2].min(axis=1)
    assert lowest.max() > 0.12 > jump.clip.keypoints[:, :4, 2].min(axis=1).max()


def test_the_leap_report_judges_the_speed_in_flight() -> None:
    from quadinspect.motion.capture_report import capture_report

    n, dt = 1000, 0.002
    qpos = np.zeros((n, 19))
    qpos[:, 3] = 1.0
    vel = np.zeros((n, 6))
    contact = np.ones((n, 4), dtype=bool)
    for k in range(4):  # four flights of 0.2 s at 0.9 m/s, stands in between
        contact[100 + 250 * k : 200 + 250 * k] = False
        vel[100 + 250 * k : 200 + 250 * k, 0] = 0.9
    robot = get_robot("a1")
    report = capture_report(robot, "leap", default_command("leap"), qpos, vel, contact, dt, None, CaptureConfig())
    assert report["takeoffs"] == 4 and report["flight_speed_mps"] == pytest.approx(0.9)
    assert report["ratio"] == pytest.approx(0.9 / 0.7) and not report["within_tolerance"]  # 29 % over
    vel[:, 0] *= 0.7 / 0.9
    report = capture_report(robot, "leap", default_command("leap"), qpos, vel, contact, dt, None, CaptureConfig())
    assert report["within_tolerance"]
