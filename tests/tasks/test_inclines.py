"""Inclined ground at the primitive level: tilted planes, tilted clips, the imitation task on them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.sim.config import SimConfig
from quadinspect.tasks import quat as Q
from quadinspect.tasks.imitation import ImitationConfig, ImitationEnv
from quadinspect.tasks.inclines import (
    incline_deg,
    incline_reference_table,
    incline_rotations,
    inclined_plane,
    spread_inclined,
)

FOOT_RADIUS_M = 0.022  # Go2's collision spheres (../shared/facts.md)


def test_rotations_tilt_by_the_drawn_angle_about_a_horizontal_axis():
    rot = incline_rotations(64, (5.0, 12.0), torch.Generator().manual_seed(0))
    deg = incline_deg(rot)
    assert ((deg > 5.0 - 1e-3) & (deg < 12.0 + 1e-3)).all() and deg.max() - deg.min() > 3.0
    assert torch.allclose(rot[:, 3], torch.zeros(64)) and torch.allclose(rot.norm(dim=-1), torch.ones(64))
    # downhill azimuths cover the circle: the normals' horizontal parts point every way
    up = torch.tensor([[0.0, 0.0, 1.0]]).expand(64, 3)
    n = Q.quat_rotate(rot, up)
    az = torch.atan2(n[:, 1], n[:, 0])
    assert (az > 1.5).any() and (az < -1.5).any() and (az.abs() < 1.0).any()


@pytest.mark.parametrize("bad", [(-1.0, 5.0), (10.0, 5.0), (0.0, 45.0)])
def test_impossible_incline_ranges_are_refused(bad):
    with pytest.raises(QuadinspectError, match="incline range"):
        incline_rotations(4, bad, torch.Generator())


def test_the_level_floor_turned_by_r_lies_on_the_inclined_plane():
    rot = incline_rotations(3, (8.0, 15.0), torch.Generator().manual_seed(1))
    gen = torch.Generator().manual_seed(2)
    for r in rot:
        world = inclined_plane(r, 20.0)
        p = torch.zeros(50, 3)
        p[:, :2] = (torch.rand(50, 2, generator=gen) - 0.5) * 30.0
        q = Q.quat_rotate(r.expand(50, 4), p).double().numpy()
        ground = world.ground_height(q[:, 0], q[:, 1])
        assert np.allclose(ground, q[:, 2], atol=1e-4)
        assert np.ptp(ground) > 1.0  # really inclined, not a plane at z = 0


def _level_table():
    env = ImitationEnv(ImitationConfig(num_envs=2, clips=("a1_walk",), sim=SimConfig(num_workers=0)))
    try:
        return env.ref, env.sim.jmap
    finally:
        env.close()


def test_a_tilted_clip_keeps_its_gait_and_its_feet_heights_above_the_tilted_plane():
    level, jmap = _level_table()
    rot = incline_rotations(2, (12.0, 12.0), torch.Generator().manual_seed(3))
    table = incline_reference_table(level, rot, jmap.root_qpos, jmap.root_qvel)
    rows = len(level.root_pos)
    assert len(table.root_pos) == 3 * rows and torch.equal(table.start, level.start)
    assert torch.equal(table.root_pos[:rows], level.root_pos)  # copy 0 is the level clip set
    up = torch.tensor([0.0, 0.0, 1.0])
    for k, r in enumerate(rot, start=1):
        sl = slice(k * rows, (k + 1) * rows)
        n = Q.quat_rotate(r[None], up[None])[0]
        # distance of each foot from the plane n·p = 0 equals its height above the level floor
        assert torch.allclose(table.foot_pos[sl] @ n, level.foot_pos[..., 2], atol=1e-5)
        assert torch.equal(table.joint_pos[sl], level.joint_pos)
        assert torch.allclose(table.root_lin_vel[sl].norm(dim=-1), level.root_lin_vel.norm(dim=-1), atol=1e-5)
        # the reset state is the tilted reference
        assert np.allclose(table.qpos0[sl, :3], table.root_pos[sl].numpy(), atol=1e-5)
        assert np.allclose(table.qvel0[sl, :3], table.root_lin_vel[sl].numpy(), atol=1e-5)
        # the trunk is tilted by the incline (the walk's own pitch is a degree or two)
        tilt = torch.rad2deg(Q.tilt_angle(table.root_quat[sl]))
        assert (tilt - 12.0).abs().median() < 2.5


def test_inclined_envs_are_spread_over_the_workers_and_the_planes():
    c = spread_inclined(16, 0.5, 3)
    assert int((c > 0).sum()) == 8 and (c[:8] > 0).sum() == 4  # each half of the envs gets its share
    assert sorted(set(c.tolist())) == [0, 1, 2, 3]
    assert torch.equal(spread_inclined(8, 0.0, 4), torch.zeros(8, dtype=torch.long))
    assert (spread_inclined(8, 1.0, 4) > 0).all()
    with pytest.raises(QuadinspectError, match="share"):
        spread_inclined(8, 1.5, 4)


def test_episodes_on_inclined_planes_start_standing_on_their_plane():
    """Every env starts on the clip tilted onto its own plane: its feet rest on that plane (not above or
    inside it), and s^p's root height is taken above the ground under it, not above z = 0."""
    cfg = ImitationConfig(
        num_envs=8,
        clips=("a1_walk", "a1_run"),
        incline_share=0.75,
        incline_planes=3,
        incline_deg_range=(12.0, 15.0),
        sim=SimConfig(num_workers=0),
    )
    env = ImitationEnv(cfg)
    try:
        assert (env.copy_of_env > 0).sum() == 6
        feet = env.foot_pos.numpy()
        clearance = np.stack([env.sim.env_worlds[i].ground_height(feet[i, :, 0], feet[i, :, 1]) for i in range(8)])
        clearance = feet[..., 2] - clearance
        assert clearance.min() > FOOT_RADIUS_M - 0.01 and np.median(clearance.min(1)) < FOOT_RADIUS_M + 0.02
        inclined = env.copy_of_env > 0
        assert (env.root_pos[inclined, 2] - env.ground_z[inclined]).abs().max() < 0.5
        assert (env.ground_z[inclined].abs() > 0.01).any()  # the roots are not all above z = 0
        assert torch.allclose(env.hist[:, 0, 0], env.root_pos[:, 2] - env.ground_z)
        # the reference the env is scored against is its own copy's
        row = env._row(env.frame)
        assert torch.allclose(env.root_pos, env.ref.root_pos[row], atol=1e-5)
        tilt = torch.rad2deg(Q.tilt_angle(env.root_quat))
        assert (tilt[inclined] > 8.0).all() and (tilt[~inclined] < 6.0).all()
        # PD on the next reference pose keeps it close to its tilted reference
        env.cfg.action_base = "reference"
        for _ in range(20):
            _, _, done, ex = env.step(torch.zeros(8, 12))
        assert not done.any() and ex["root_err"].max() < 0.3
    finally:
        env.close()


def test_level_only_imitation_builds_one_plane_world():
    env = ImitationEnv(ImitationConfig(num_envs=2, clips=("a1_walk",), sim=SimConfig(num_workers=0)))
    try:
        assert env.incline_rotations.shape == (0, 4) and all(w.heightfield is None for w in env.sim.env_worlds)
        assert math.isclose(float(env.ground_z.abs().max()), 0.0)
    finally:
        env.close()
