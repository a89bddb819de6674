"""The imitation task: Table I reward terms, observation layout, reference initialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.sim.config import SimConfig
from quadinspect.tasks import quat as Q
from quadinspect.tasks.imitation import (
    REFERENCE_FRAME_DIM,
    ClipSampler,
    ImitationConfig,
    ImitationEnv,
    observation_layout,
    reward_end_effector,
    reward_joint_pos,
    reward_joint_vel,
    reward_root_pose,
    reward_root_vel,
)
from quadinspect.tasks.proprio import PROPRIO_FRAME_DIM


def _cfg(**kw) -> ImitationConfig:
    return ImitationConfig(num_envs=4, clips=("a1_walk", "a1_spin"), sim=SimConfig(num_workers=0), **kw)


def test_root_pose_reward_matches_hand_computation():
    p_ref = torch.tensor([[1.0, 0.0, 0.3]])
    p = torch.tensor([[0.9, 0.1, 0.3]])  # ‖Δp‖² = 0.02
    q_ref = Q.yaw_quat(torch.tensor([0.2]))
    q = Q.yaw_quat(torch.tensor([0.0]))  # θ = 0.2 rad
    expected = math.exp(-20 * 0.02 - 10 * 0.04)
    assert reward_root_pose(p_ref, p, q_ref, q).item() == pytest.approx(expected, rel=1e-5)


def test_root_velocity_reward_matches_hand_computation():
    v_ref, v = torch.tensor([[1.0, 0.0, 0.0]]), torch.tensor([[0.5, 0.0, 0.0]])
    w_ref, w = torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[0.0, 0.0, 0.0]])
    assert reward_root_vel(v_ref, v, w_ref, w).item() == pytest.approx(math.exp(-2 * 0.25 - 0.2 * 1.0), rel=1e-5)


def test_end_effector_and_joint_rewards_match_hand_computation():
    x_ref = torch.zeros(1, 4, 3)
    x = torch.zeros(1, 4, 3)
    x[0, :, 2] = 0.05  # four toes 5 cm off: Σ‖Δ‖² = 4 · 0.0025
    assert reward_end_effector(x_ref, x).item() == pytest.approx(math.exp(-40 * 0.01), rel=1e-5)
    q_ref, q = torch.zeros(1, 12), torch.full((1, 12), 0.1)
    assert reward_joint_pos(q_ref, q).item() == pytest.approx(math.exp(-5 * 12 * 0.01), rel=1e-5)
    assert reward_joint_vel(q_ref, q * 10).item() == pytest.approx(math.exp(-0.1 * 12 * 1.0), rel=1e-5)


def test_perfect_tracking_earns_the_full_weight_sum():
    one = torch.ones(1)
    assert reward_root_pose(
        torch.zeros(1, 3), torch.zeros(1, 3), Q.yaw_quat(one), Q.yaw_quat(one)
    ).item() == pytest.approx(1.0)
    w = ImitationConfig().rewards
    assert w.root_pose + w.root_vel + w.end_effector + w.joint_pos + w.joint_vel == pytest.approx(1.0)


def test_observation_layout_covers_every_value_and_matches_the_state():
    cfg = _cfg()
    env = ImitationEnv(cfg)
    try:
        obs = env.get_observations()
        layout = observation_layout(cfg)
        for group, rows in layout.items():
            assert rows[0][1] == 0 and rows[-1][2] == obs[group].shape[1]
            assert all(a[2] == b[1] for a, b in zip(rows[:-1], rows[1:], strict=True))  # contiguous, no gaps
        assert obs["proprio"].shape[1] == cfg.history * PROPRIO_FRAME_DIM
        assert obs["reference"].shape[1] == len(cfg.ref_offsets_s) * REFERENCE_FRAME_DIM
        sl = {name: (a, b) for name, a, b in layout["proprio"]}
        a, b = sl["root_height[t-0]"]
        assert torch.allclose(obs["proprio"][:, a:b].flatten(), torch.from_numpy(env.sim.qpos[:, 2]).float())
        a, b = sl["joint_pos[t-0]"]
        assert torch.allclose(obs["proprio"][:, a:b], torch.from_numpy(env.sim.joint_pos).float())
    finally:
        env.close()


def test_reference_observation_is_expressed_in_the_robot_heading_frame():
    """Rotating the robot and its reference about world z leaves the reference observation unchanged."""
    cfg = _cfg()
    env = ImitationEnv(cfg)
    try:
        ref_obs = env._reference_obs().clone()
        yaw = torch.full((4,), 0.7)
        rq = Q.yaw_quat(yaw)
        r = env.ref
        r.root_pos = Q.quat_rotate(rq[:1].expand(len(r.root_pos), -1), r.root_pos)
        r.root_quat = Q.quat_mul(rq[:1].expand(len(r.root_quat), -1), r.root_quat)
        r.root_lin_vel = Q.quat_rotate(rq[:1].expand(len(r.root_pos), -1), r.root_lin_vel)
        env.root_pos = Q.quat_rotate(rq, env.root_pos)
        env.root_quat = Q.quat_mul(rq, env.root_quat)
        assert torch.allclose(env._reference_obs(), ref_obs, atol=1e-4)
    finally:
        env.close()


def test_episodes_start_on_the_reference_and_score_near_one():
    env = ImitationEnv(_cfg(action_base="reference"))
    try:
        row = env._row(env.frame)
        assert torch.allclose(env.root_pos, env.ref.root_pos[row], atol=1e-5)
        assert torch.allclose(env.joint_pos, env.ref.joint_pos[row], atol=1e-5)
        _, reward, _, ex = env.step(torch.zeros(4, 12))  # PD on the next reference pose
        assert (ex["terms"]["root_pose"] > 0.9).all() and (ex["terms"]["joint_pos"] > 0.8).all()
    finally:
        env.close()


def test_falling_over_terminates_the_episode():
    env = ImitationEnv(_cfg(action_base="stand"))
    try:
        q = env.sim.qpos.copy()
        q[:, 3:7] = [math.cos(0.6), math.sin(0.6), 0.0, 0.0]  # rolled 69°
        env.sim.reset(None, qpos=q)
        _, reward, done, ex = env.step(torch.zeros(4, 12))
        assert done.all() and ex["terminated"].all() and ex["fell"].all() and (reward == 0).all()
        assert not ex["time_outs"].any()
    finally:
        env.close()


def test_the_end_of_the_clip_is_a_time_out_not_a_failure():
    env = ImitationEnv(_cfg(action_base="reference"))
    try:
        env.frame[:] = env.ref.length[env.clip] - 2
        rows = (env.ref.start[env.clip] + env.frame).numpy()
        env.sim.reset(None, qpos=env.ref.qpos0[rows], qvel=env.ref.qvel0[rows])
        env._read_state()
        _, _, done, ex = env.step(torch.zeros(4, 12))
        assert done.all() and ex["time_outs"].all() and not ex["terminated"].any()
    finally:
        env.close()


def test_a_nan_action_ends_the_episode_as_a_divergence():
    env = ImitationEnv(_cfg())
    try:
        a = torch.zeros(4, 12)
        a[1, 3] = float("nan")
        _, _, done, ex = env.step(a)
        assert ex["diverged"][1] and done[1] and not ex["diverged"][0]
        assert torch.isfinite(env.get_observations()["proprio"]).all()
    finally:
        env.close()


def test_sampler_prefers_badly_tracked_clips():
    s = ClipSampler(3, floor=0.1, ema=1.0, generator=torch.Generator().manual_seed(0))
    s.update(torch.tensor([0, 1, 2]), torch.tensor([1.0, 0.5, 0.0]))
    w = s.weights
    assert w[0] < w[1] < w[2]
    assert w.sum().item() == pytest.approx(1.0)
    counts = torch.bincount(s.sample(3000), minlength=3)
    assert counts[2] > counts[1] > counts[0] > 0


def test_unknown_clip_names_are_a_clear_error():
    with pytest.raises(QuadinspectError, match="not in the library"):
        ImitationEnv(ImitationConfig(num_envs=1, clips=("a1_moonwalk",), sim=SimConfig(num_workers=0)))


def test_env_state_round_trip_reproduces_the_next_step():
    env = ImitationEnv(_cfg())
    try:
        for _ in range(5):
            env.step(torch.randn(4, 12, generator=torch.Generator().manual_seed(1)) * 0.3)
        snap = env.state_dict()
        env.load_state_dict(snap)
        a = torch.full((4, 12), 0.1)
        o1, r1, _, _ = env.step(a)
        env.load_state_dict(snap)
        o2, r2, _, _ = env.step(a)
        assert torch.equal(r1, r2) and torch.equal(o1["proprio"], o2["proprio"])
        assert np.isfinite(env.sim.qpos).all()
    finally:
        env.close()
