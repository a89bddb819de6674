import numpy as np
import pytest

from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig
from quadinspect.sim.world import Heightfield, Obstacle, World


def _step_world(height: float) -> World:
    h = np.zeros((41, 41))
    h[:, 20:] = height  # raised from x = 0 on (grid origin at -2)
    return World(heightfield=Heightfield(heights=h, resolution=0.1, origin=(-2.0, -2.0)), bounds=(-2, -2, 2, 2))


def test_state_readout_shapes_and_stand():
    with BatchedSim(World(), SimConfig(num_envs=3, num_workers=0)) as sim:
        sim.reset()
        for _ in range(50):
            sim.step(np.tile(sim.robot.stand_pose, (3, 1)))
        assert sim.root_pos.shape == (3, 3) and sim.root_quat.shape == (3, 4)
        assert sim.joint_pos.shape == (3, 12) and sim.joint_vel.shape == (3, 12)
        assert sim.foot_pos.shape == (3, 4, 3) and sim.foot_contact.shape == (3, 4)
        assert np.all(sim.foot_contact == 1.0)
        assert np.allclose(sim.foot_pos[:, :, 2], sim.robot.foot_radius, atol=5e-3)
        # Kp = 50 sags ~0.15 rad under the 15 kg body (calves carry ~8 N m): physically right, not a bug.
        assert np.allclose(sim.joint_pos, sim.robot.stand_pose, atol=0.2)
        assert np.all(sim.root_pos[:, 2] > 0.22)
        # Feet are on the correct sides: FL/RL left (y > 0), FL/FR front (x > 0).
        assert np.all(sim.foot_pos[:, [0, 2], 1] > 0) and np.all(sim.foot_pos[:, [0, 1], 0] > 0)


def test_each_env_has_its_own_world_and_friction():
    worlds = [World(bounds=(-2, -2, 2, 2)), _step_world(0.3)]
    with BatchedSim(worlds, SimConfig(num_envs=2, num_workers=0)) as sim:
        q = np.stack([sim.stand_qpos(worlds[0], (1.0, 0.0)), sim.stand_qpos(worlds[1], (1.0, 0.0))])
        sim.reset(qpos=q, foot_friction=np.array([0.2, 0.9]))
        for _ in range(30):
            sim.step(np.tile(sim.robot.stand_pose, (2, 1)))
        assert abs(sim.root_pos[1, 2] - sim.root_pos[0, 2] - 0.3) < 0.02
        assert np.allclose(sim.foot_friction, [0.2, 0.9])
        models = sim._local.models
        feet = sim._local.foot_geoms[0]
        assert np.allclose(models[0].geom_friction[feet, 0], 0.2)
        assert np.allclose(models[1].geom_friction[feet, 0], 0.9)


def test_friction_sampled_in_range_per_reset():
    with BatchedSim(World(), SimConfig(num_envs=16, num_workers=0, foot_friction_range=(0.2, 0.7))) as sim:
        sim.reset()
        first = sim.foot_friction.copy()
        sim.reset()
        assert np.all((first >= 0.2) & (first <= 0.7))
        assert not np.allclose(first, sim.foot_friction)


def test_reset_to_arbitrary_state_and_partial_reset():
    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=0)) as sim:
        sim.reset()
        q = sim.stand_qpos(World(), (3.0, -1.0), yaw=0.7)
        v = np.zeros(sim.nv)
        v[0] = 0.5
        before = sim.qpos[0].copy()
        sim.reset([1], qpos=q[None], qvel=v[None])
        assert np.allclose(sim.qpos[1], q) and np.allclose(sim.qvel[1], v)
        assert np.allclose(sim.qpos[0], before)  # untouched


def test_workers_match_in_process():
    targets = np.tile(np.array([0.0, 0.9, -1.8] * 4), (4, 1))
    targets[:, 1::3] += np.linspace(-0.2, 0.2, 4)[:, None]
    out = []
    for workers in (0, 2):
        with BatchedSim(_step_world(0.1), SimConfig(num_envs=4, num_workers=workers)) as sim:
            sim.reset(foot_friction=0.6)
            for _ in range(20):
                sim.step(targets)
            out.append(sim.qpos.copy())
    assert np.allclose(out[0], out[1], atol=1e-12)


@pytest.mark.parametrize("workers", [0, 2])
def test_nan_action_is_flagged_and_env_reset_cleanly(workers):
    with BatchedSim(World(), SimConfig(num_envs=3, num_workers=workers)) as sim:
        sim.reset()
        start = sim.qpos.copy()
        targets = np.tile(sim.robot.stand_pose, (3, 1))
        sim.step(targets)
        bad = targets.copy()
        bad[1] = np.nan
        div = sim.step(bad)
        assert div.tolist() == [False, True, False]
        assert sim.divergence_count == 1
        assert np.allclose(sim.qpos[1], start[1])
        assert np.all(np.isfinite(sim.qpos))
        assert not sim.step(targets).any()


def test_exploding_velocity_is_flagged():
    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=0, max_root_vel_mps=5.0)) as sim:
        sim.reset()
        q = sim.qpos.copy()
        v = np.zeros((2, sim.nv))
        v[0, 2] = 40.0  # launched upwards at 40 m/s
        sim.reset(qpos=q, qvel=v)
        div = sim.step(np.tile(sim.robot.stand_pose, (2, 1)))
        assert div[0] and not div[1]


def test_bad_arguments():
    with pytest.raises(ValueError):
        BatchedSim([World(), World()], SimConfig(num_envs=3, num_workers=0))
    with BatchedSim(World(), SimConfig(num_envs=1, num_workers=0)) as sim:
        with pytest.raises(ValueError):
            sim.reset(qpos=np.full((1, sim.nq), np.nan))


def test_obstacle_blocks_robot():
    wall = Obstacle(kind="box", pos=(0.6, 0.0, 0.5), size=(0.05, 1.0, 0.5))
    with BatchedSim(World(obstacles=[wall], bounds=(-2, -2, 2, 2)), SimConfig(num_envs=1, num_workers=0)) as sim:
        q = sim.stand_qpos(World())
        v = np.zeros((1, sim.nv))
        v[0, 0] = 2.0  # thrown at the wall
        sim.reset(qpos=q[None], qvel=v)
        for _ in range(100):
            sim.step(np.tile(sim.robot.stand_pose, (1, 1)))
        assert sim.root_pos[0, 0] < 0.55 - 0.1  # trunk front (0.33 m ahead of the root) stops at the wall


@pytest.mark.parametrize("workers", [0, 2])
def test_set_worlds_moves_envs_into_new_scenarios(workers):
    from quadinspect.sim.sensors import RayRingConfig, SensorConfig

    flat = World(bounds=(-2, -2, 2, 2))
    walled = World(obstacles=[Obstacle(kind="box", pos=(1.0, 0.0, 0.5), size=(0.05, 2.0, 0.5))], bounds=(-2, -2, 2, 2))
    sens = SensorConfig(rays=RayRingConfig(num_rays=4))
    with BatchedSim(flat, SimConfig(num_envs=4, num_workers=workers), sensors=sens) as sim:
        sim.reset()
        assert np.all(sim.rays[:, 0] == 5.0)
        step = _step_world(0.3)
        sim.set_worlds(
            [1, 3], [step, walled], qpos=np.stack([sim.stand_qpos(step, (1.0, 0.0)), sim.stand_qpos(walled)])
        )
        assert sim.env_worlds[1] is not sim.env_worlds[0]
        for _ in range(30):
            sim.step(np.tile(sim.robot.stand_pose, (4, 1)))
        assert abs(sim.root_pos[1, 2] - sim.root_pos[0, 2] - 0.3) < 0.02  # env 1 now stands on the step
        assert sim.rays[3, 0] == pytest.approx(0.95 - sim.root_pos[3, 0], abs=0.01)  # env 3 now sees the wall
        assert sim.rays[2, 0] == 5.0 and sim.divergence_count == 0


def test_stage_configs_carry_the_paper_frictions():
    from quadinspect.sim.config import primitive_sim_config, site_sim_config, skill_sim_config

    assert primitive_sim_config().foot_friction_range == (0.4, 1.0)
    assert skill_sim_config().foot_friction_range == (0.2, 0.7)
    assert site_sim_config().foot_friction_range == (0.7, 0.7)
    cfg = primitive_sim_config()
    assert (cfg.substeps, cfg.physics.timestep_s, cfg.pd.kp_nm_per_rad, cfg.pd.kd_nm_s_per_rad) == (5, 0.002, 50.0, 0.5)


def test_trotting_feet_barely_penetrate_the_ground():
    from quadinspect.sim.bench import trot_targets

    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=0, foot_friction_range=(0.7, 0.7))) as sim:
        sim.reset()
        targets = trot_targets(np.asarray(sim.robot.stand_pose), 2, 400)
        depth = []
        for k in range(400):
            sim.step(targets[k])
            on = sim.foot_contact > 0
            depth.append((sim.robot.foot_radius - sim.foot_pos[..., 2])[on])
        depth = np.concatenate(depth)
        # MuJoCo's default contact time constant (0.02 s) gives a 14.5 mm peak, 2.8 mm mean here; 0.005: 3.4 / -0.6.
        assert depth.max() < 0.006 and depth.mean() < 0.0015


def test_a_dead_worker_is_a_clear_error_not_a_hang():
    sim = BatchedSim(World(), SimConfig(num_envs=4, num_workers=2))
    sim.reset()
    sim._pool.processes[0].kill()
    sim._pool.processes[0].join()
    with pytest.raises(RuntimeError, match="died"):
        for _ in range(3):
            sim.step(np.tile(sim.robot.stand_pose, (4, 1)))
    sim.close()


def test_trunk_contact_torques_and_a_divergence_flag_that_waits_to_be_read():
    import math

    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=0)) as sim:
        q = np.stack([sim.stand_qpos(World()), sim.stand_qpos(World())])
        q[1, 2] = 0.15
        q[1, 3:7] = [0.0, 1.0, 0.0, 0.0]  # upside down, trunk on the floor
        sim.reset(qpos=q)
        targets = np.tile(sim.robot.stand_pose, (2, 1))
        for _ in range(20):
            sim.step(targets)
        assert sim.trunk_contact[0] == 0.0 and sim.trunk_contact[1] == 1.0
        # PD law on the last physics step: τ = clip(Kp (q* − q) − Kd q̇) (state one substep back, so loose)
        tau = sim.joint_torque[0]
        assert np.all(np.abs(tau) <= 45.43 + 1e-6) and np.abs(tau).max() > 1.0
        bad = targets.copy()
        bad[0, 0] = math.nan
        sim.step(bad)
        sim.step(targets)  # a clean step: `diverged` forgets, take_diverged() does not
        assert not sim.diverged.any()
        assert sim.take_diverged().tolist() == [True, False]
        assert not sim.take_diverged().any()


def test_reset_without_a_state_stands_the_robot_at_the_world_origin():
    with BatchedSim(World(), SimConfig(num_envs=1, num_workers=0)) as sim:
        q = sim.stand_qpos(World(), (2.0, 1.0), yaw=1.0)
        sim.reset(qpos=q[None])
        assert np.allclose(sim.root_pos[0, :2], [2.0, 1.0])
        sim.reset()
        assert np.allclose(sim.root_pos[0, :2], [0.0, 0.0]) and np.allclose(sim.root_quat[0], [1, 0, 0, 0])


def test_workers_ignore_interrupts_so_the_parent_can_stop_cleanly():
    import os
    import signal

    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=2)) as sim:
        sim.reset()
        for p in sim._pool.processes:
            os.kill(p.pid, signal.SIGTERM)
            os.kill(p.pid, signal.SIGINT)
        targets = np.tile(sim.robot.stand_pose, (2, 1))
        for _ in range(3):
            sim.step(targets)  # would raise "simulation worker died" if a signal had killed it
        assert all(p.is_alive() for p in sim._pool.processes)
