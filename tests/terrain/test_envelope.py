"""The robot envelope the scenarios are sized by, re-measured on the Go2 collision geometry."""

import mujoco
import numpy as np
import pytest

from quadinspect.robots.go2 import go2_robot
from quadinspect.robots.spec import joint_map
from quadinspect.terrain.base import GO2


def _extent(pose):
    robot = go2_robot()
    m = robot.compile()
    d = mujoco.MjData(m)
    jm = joint_map(m, robot)
    d.qpos[jm.root_qpos : jm.root_qpos + 7] = (0, 0, 1.0, 1, 0, 0, 0)
    d.qpos[jm.qpos] = pose
    mujoco.mj_kinematics(m, d)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in range(m.ngeom):
        R = d.geom_xmat[g].reshape(3, 3)
        size = m.geom_size[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            ext = np.abs(R) @ size
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
            ext = np.full(3, size[0])
        else:  # capsule / cylinder along local z
            ext = np.abs(R[:, 2]) * size[1] + size[0]
        lo = np.minimum(lo, d.geom_xpos[g] - ext)
        hi = np.maximum(hi, d.geom_xpos[g] + ext)
    return lo, hi


def test_envelope_matches_the_go2_model():
    lo, hi = _extent(np.array(go2_robot().stand_pose))
    assert hi[2] - lo[2] == pytest.approx(GO2.stand_top_m, abs=0.01)
    assert hi[1] - lo[1] == pytest.approx(GO2.width_m, abs=0.01)
    assert hi[0] - lo[0] == pytest.approx(GO2.length_m, abs=0.02)
    lo, hi = _extent(np.array((0.0, 1.4, -2.72) * 4))
    assert hi[2] - lo[2] == pytest.approx(GO2.crouch_top_m, abs=0.01)
    assert GO2.crouch_top_m < GO2.stand_top_m
