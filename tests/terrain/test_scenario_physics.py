"""Each scenario compiles into a MuJoCo model and a Go2 dropped at the start pose settles on it."""

import mujoco
import numpy as np
import pytest

from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import joint_map
from quadinspect.terrain.highway import SiteConfig, build_site
from quadinspect.terrain.scenario import make_scenario

scene = pytest.importorskip("quadinspect.sim.scene")


def _settle(world, pos, yaw, seconds=1.0):
    robot = go2_robot()
    model = scene.build_model(world, robot)
    data = mujoco.MjData(model)
    jm = joint_map(model, robot)
    data.qpos[jm.root_qpos : jm.root_qpos + 3] = pos
    data.qpos[jm.root_qpos + 3 : jm.root_qpos + 7] = (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2))
    data.qpos[jm.qpos] = robot.stand_pose
    data.ctrl[jm.actuator] = robot.stand_pose  # the PD holds the stand pose
    heights = []
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        x, y, z = data.qpos[jm.root_qpos : jm.root_qpos + 3]
        heights.append(z - world.ground_height(np.array([x]), np.array([y]))[0])
    return np.array(heights), data.qpos[jm.root_qpos : jm.root_qpos + 3].copy()


@pytest.mark.parametrize("kind", ["holes", "hurdles", "rough", "cubes"])
@pytest.mark.parametrize("seed", [0, 5])
def test_go2_settles_at_the_start_of_each_scenario(kind, seed):
    sc = make_scenario(kind, seed)
    heights, final = _settle(sc.world, sc.start_pos, sc.start_yaw)
    assert np.all(np.isfinite(heights))
    assert heights.min() > 0.2  # never sinks into the terrain
    assert heights[-1] == pytest.approx(0.26, abs=0.03)  # stands at its stand height
    assert np.hypot(final[0] - sc.start_pos[0], final[1] - sc.start_pos[1]) < 0.1


def test_go2_stands_on_the_site_carriageway():
    site = build_site(SiteConfig(size_m=30.0, seed=0))
    x, y = 10.0, 15.0  # westbound carriageway at 30 m
    z = float(site.world.ground_height(np.array([x]), np.array([y]))[0]) + 0.3
    heights, _ = _settle(site.world, (x, y, z), 0.0, seconds=0.5)
    assert heights.min() > 0.2 and heights[-1] == pytest.approx(0.26, abs=0.03)
