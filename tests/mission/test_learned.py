"""The learned Go2 skill policy as a mission controller (``go2-skill``): it loads the committed skill
checkpoint, builds exactly the navigation task's observation for the same simulator state, and walks
a short mission on a 30 m highway site."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.mission.controllers import CONTROLLERS, Command, MissionSim, Observation, make_controller
from quadinspect.rotations import yaw_of_quat

CHECKPOINT = Path(__file__).resolve().parents[2] / "checkpoints/skill/flat/ppo/checkpoints/model_175.pt"
pytestmark = pytest.mark.skipif(not CHECKPOINT.is_file(), reason="committed skill checkpoint missing")


@pytest.fixture(scope="module")
def controller():
    return make_controller("go2-skill", CHECKPOINT)


def test_go2_skill_is_registered_and_refuses_bad_models(tmp_path) -> None:
    assert "go2-skill" in CONTROLLERS
    with pytest.raises(QuadinspectError, match="no such skill checkpoint"):
        make_controller("go2-skill", tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(QuadinspectError, match="--model"):
        make_controller("go2-skill", bad)
    other = tmp_path / "other.pt"
    torch.save({"student_state_dict": {}}, other)
    with pytest.raises(QuadinspectError, match="lacks"):
        make_controller("go2-skill", other)


def test_torch_and_onnx_backends_give_the_same_targets(controller) -> None:
    from quadinspect.mission.learned import SkillController

    ref = SkillController(CHECKPOINT, backend="torch")
    assert controller.backend == "onnx"
    rng = np.random.default_rng(0)
    stand = np.asarray(controller.robot.stand_pose)
    world = _plane()
    for c in (controller, ref):
        c.reset(MissionSim(model=None, data=None, robot=c.robot, jmap=None, world=world, policy_dt_s=0.01))
    for k in range(20):
        ob = Observation(
            t=0.01 * k,
            root_pos=np.array([0.1 * k, 0.0, 0.3]),
            root_quat=np.array([1.0, 0.0, 0.0, 0.0]),
            lin_vel=rng.normal(0, 0.3, 3),
            ang_vel=rng.normal(0, 0.3, 3),
            joint_pos=stand + rng.normal(0, 0.05, 12),
            joint_vel=rng.normal(0, 1.0, 12),
            sensors={
                "height_map": rng.normal(-0.3, 0.02, (17, 11)).astype(np.float32),
                "depth": rng.uniform(0.5, 3.0, (12, 16)).astype(np.float32),
                "rays": rng.uniform(1.0, 5.0, 72).astype(np.float32),
            },
        )
        cmd = Command(target_xy=np.array([5.0, 2.0]), speed=2.0)
        a, b = controller.act(ob, cmd), ref.act(ob, cmd)
        assert controller.last_code == ref.last_code, k
        np.testing.assert_allclose(a, b, atol=1e-5)
    with pytest.raises(QuadinspectError, match="backend"):
        SkillController(CHECKPOINT, backend="tensorrt")


def _plane():
    from quadinspect.sim.world import World

    return World(bounds=(-10.0, -10.0, 10.0, 10.0))


def test_loads_the_checkpoint_with_its_own_sensors(controller) -> None:
    s = controller.sensors
    assert s.height_map.shape == (17, 11) and (s.depth.height, s.depth.width) == (12, 16) and s.rays.num_rays == 72
    assert s.depth.rate_hz == 20.0
    assert controller.primitive.proprio_dim == 3 * 46
    assert controller.robot.name == "go2"


@pytest.mark.parametrize("scenario", ["flat", "rough"])
def test_observation_equals_the_navigation_tasks_for_the_same_state(controller, scenario: str) -> None:
    """Drive a NavigationEnv with the controller's own targets; at every step the controller's
    observation, built from the env's simulator state through the mission interface, equals the env's."""
    from quadinspect.rl.codebook_env import ACTOR_GROUPS, CodebookEnv
    from quadinspect.sim.config import skill_sim_config
    from quadinspect.sim.sensors import SensorSuite
    from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

    ctrl = controller
    # Depth every step in the env, so that both sides read the image of the same state (the runner's
    # 20 Hz refresh phase is its own business); every other setting is the checkpoint's.
    sens = dataclasses.replace(ctrl.sensors, depth=dataclasses.replace(ctrl.sensors.depth, rate_hz=100.0))
    sim_cfg = dataclasses.replace(skill_sim_config(1), num_workers=1)
    env = NavigationEnv(
        NavigationConfig(scenario=scenario, num_envs=1, sim=sim_cfg, sensors=sens, history=ctrl.history_len, seed=3)
    )
    try:
        s, jm, world = env.sim, env.sim.jmap, env.sim.env_worlds[0]
        suite = SensorSuite(ctrl.sensors, world)  # what the runner builds for the controller's sensors
        buf = {
            "height_map": np.zeros(ctrl.sensors.height_map.shape, np.float32),
            "depth": np.zeros((ctrl.sensors.depth.height, ctrl.sensors.depth.width), np.float32),
            "rays": np.zeros(ctrl.sensors.rays.num_rays, np.float32),
        }
        seen: list[dict[str, torch.Tensor]] = []
        ctrl.reset(MissionSim(model=None, data=None, robot=ctrl.robot, jmap=jm, world=world, policy_dt_s=env.dt))
        r, rv = jm.root_qpos, jm.root_qvel
        moved, agree = 0.0, 0
        start = s.qpos[0, r : r + 2].copy()
        for k in range(60):
            q, v = s.qpos[0], s.qvel[0]
            pos, quat = q[r : r + 3], q[r + 3 : r + 7]
            # The runner hands the depth camera MuJoCo's xmat of the base (as the env's worker does).
            mat = s._local.datas[0].xmat[jm.root_body]
            suite.height_map(pos, yaw_of_quat(quat), buf["height_map"])
            suite.rays(pos, yaw_of_quat(quat), buf["rays"])
            suite.depth(pos, mat.reshape(3, 3), buf["depth"])
            ob = Observation(
                t=k * env.dt,
                root_pos=pos,
                root_quat=quat,
                lin_vel=v[rv : rv + 3],
                ang_vel=v[rv + 3 : rv + 6],
                joint_pos=q[jm.qpos],
                joint_vel=v[jm.qvel],
                sensors=buf,
            )
            cmd = Command(target_xy=env.target_xy[0].double().numpy(), speed=float(env.v_cmd[0]))
            expected = env.get_observations()
            targets = ctrl.act(ob, cmd)
            mine = {g: torch.from_numpy(v) for g, v in ctrl.last_observation.items()}  # what the ONNX step built
            seen.append(mine)
            for g in ACTOR_GROUPS:
                assert mine[g].shape == expected[g].shape, g
                # equal up to float32 rounding (ONNX Runtime's kernels vs torch's)
                assert torch.allclose(mine[g], expected[g], rtol=1e-6, atol=1e-6), (g, k)
            # The ONNX step picks the torch network's code (same LSTM history) and decodes it into the
            # targets the training wrapper decodes for the same state.
            with torch.inference_mode():
                ref_code = ctrl.model(mine).reshape(-1).long()
            agree += int(ref_code[0]) == ctrl.last_code
            ref = CodebookEnv(env, ctrl.primitive).decode(torch.tensor([ctrl.last_code]))
            assert torch.allclose(torch.from_numpy(targets).float()[None], ref, rtol=0, atol=1e-5)
            _, _, done, _ = env.step_targets(torch.from_numpy(targets).float()[None])
            assert not bool(done[0]), f"episode ended at step {k}"
            moved = float(np.hypot(*(s.qpos[0, r : r + 2] - start)))
        # the state really evolves under the policy's targets (not 60 copies of the spawn state)
        assert len(seen) == 60 and (seen[-1]["proprio"] - seen[0]["proprio"]).abs().max() > 0.05, moved
        assert agree == 60
    finally:
        env.close()


def test_short_mission_on_a_30m_site_runs_with_the_skill_policy(controller) -> None:
    from quadinspect.mission.runner import MissionConfig, run_mission
    from quadinspect.planning.coverage import boustrophedon
    from quadinspect.planning.grid import site_grid
    from quadinspect.terrain.highway import SiteConfig, build_site

    site = build_site(SiteConfig(size_m=30.0))
    grid = site_grid(site.world.bounds)
    wp = grid.waypoints(boustrophedon(grid.blocked, grid.start))
    cfg = MissionConfig(max_waypoints=3, max_sim_time_s=3.0)
    res = run_mission(site.world, wp, controller, cfg, controller_name="go2-skill", progress=False)
    rec = res.record
    assert rec["controller"] == "go2-skill" and rec["robot"] == "go2"
    assert rec["sensors"]["depth"]["rate_hz"] == 20.0
    assert rec["metrics"]["total_time_s"] == pytest.approx(3.0, abs=0.011)
    assert rec["counts"]["controller_error"] == 0 and rec["counts"]["nan_action"] == 0, rec["first_controller_error"]
    assert rec["timing"]["sensors_s"] > 0 and rec["timing"]["controller_s"] > 0
    t = controller.timing()
    assert t["calls"] >= 300 and set(t["per_call_ms"]) == {"inputs", "network", "decode"}
    assert rec["timing"]["controller_parts"] == t  # the controller's own split lands in mission.json
    # ... and so do its weights and the primitive that decoded them
    about = rec["controller_detail"]
    assert about["checkpoint"] == str(controller.checkpoint)
    assert about["primitive_fingerprint"] == controller.primitive.fingerprint()


PRIOR = Path(__file__).resolve().parents[2] / "checkpoints/skill/flat_v4/prior/prior.pt"


@pytest.mark.skipif(not PRIOR.is_file(), reason="committed flat prior missing")
def test_a_dagger_prior_drives_the_controller_with_its_student_weights(tmp_path) -> None:
    """A prior checkpoint (``student_state_dict``, no PPO actor) is a skill network too."""
    from quadinspect.mission.learned import SkillController

    ctrl = SkillController(PRIOR)
    student = torch.load(PRIOR, map_location="cpu", weights_only=False)["student_state_dict"]
    mine = ctrl.model.state_dict()
    assert set(mine) == set(student) and all(torch.equal(mine[k], v) for k, v in student.items())
    d = torch.load(PRIOR, map_location="cpu", weights_only=False)
    del d["student_state_dict"]
    torch.save(d, tmp_path / "no_weights.pt")
    with pytest.raises(QuadinspectError, match="not a skill checkpoint"):
        SkillController(tmp_path / "no_weights.pt")
