"""The navigation task: Table II terms (and the progress reading), episodes, codes through the primitive."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import FrozenPrimitive
from quadinspect.policies.vqvae import VQVAEConfig, VQVAEPolicy
from quadinspect.rl.skill import CodebookEnv
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.config import SimConfig
from quadinspect.tasks.navigation import (
    NavigationConfig,
    NavigationEnv,
    reward_direction,
    reward_distance_paper,
    reward_distance_progress,
    reward_speed,
)


def _primitive() -> FrozenPrimitive:
    torch.manual_seed(0)
    net = VQVAEPolicy(VQVAEConfig(), 138, 54)
    net.eval()
    robot = go2_robot()
    meta = {
        "task": {"action_scale": 0.25},
        "joint_names": list(robot.joint_names),
        "stand_pose": list(robot.stand_pose),
        "obs_layout": {},
    }
    return FrozenPrimitive(net, meta)


def _env(scenario: str = "flat", n: int = 4, **kw) -> NavigationEnv:
    cfg = NavigationConfig(
        scenario=scenario, num_envs=n, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)), **kw
    )
    return NavigationEnv(cfg)


def test_direction_reward_matches_hand_computation():
    yaw, target = torch.tensor([0.0, 0.0]), torch.tensor([0.0, math.pi / 2])
    r = reward_direction(yaw, target)
    assert r[0].item() == pytest.approx(1.0)
    assert r[1].item() == pytest.approx(math.exp(-5.0))  # 90° off: (1 − cos)² = 1


def test_paper_distance_term_is_nearly_one_for_any_per_step_motion():
    """The reason the progress reading exists: as written, standing still earns the same as walking."""
    d0 = torch.tensor([17.0, 17.0])
    walking = reward_distance_paper(torch.tensor([16.99]), torch.tensor([17.0]), d0[:1])
    standing = reward_distance_paper(torch.tensor([17.0]), torch.tensor([17.0]), d0[:1])
    assert standing.item() == pytest.approx(1.0) and walking.item() > 0.9999


def test_progress_term_pays_for_moving_at_the_commanded_pace():
    v = torch.tensor([1.0, 1.0, 1.0])
    progress = torch.tensor([0.2, 0.0, 0.1])  # over a 0.2 s window: on pace, standing, half pace
    r = reward_distance_progress(progress, v, 0.2)
    assert r[0].item() == pytest.approx(1.0)
    assert r[1].item() == pytest.approx(math.exp(-10.0))
    assert r[2].item() == pytest.approx(math.exp(-10.0 * 0.25))


def test_speed_term_matches_hand_computation():
    assert reward_speed(torch.tensor([1.5]), torch.tensor([2.0])).item() == pytest.approx(math.exp(-4 * 0.25))


def test_observations_have_the_documented_groups_and_the_command_points_at_the_target():
    env = _env()
    try:
        obs = env.get_observations()
        assert obs["proprio"].shape == (4, 138) and obs["command"].shape == (4, 3)
        assert obs["height_map"].shape == (4, 17 * 11) and obs["depth"].shape == (4, 12 * 16)
        assert obs["rays"].shape == (4, 72)
        cmd = obs["command"]
        d = (env.target_xy - env.root_pos[:, :2]).norm(dim=-1)
        assert torch.allclose(cmd[:, :2].norm(dim=-1), d, atol=1e-4)
        assert ((cmd[:, 2] >= 0.5) & (cmd[:, 2] <= 3.0)).all()
        assert ((d > 14.5) & (d < 20.5)).all()
        # root height in s^p is measured above the ground: ≈ stand height on the plane
        assert ((obs["proprio"][:, 0] > 0.25) & (obs["proprio"][:, 0] < 0.32)).all()
    finally:
        env.close()


def test_codes_are_decoded_by_the_frozen_primitive_without_gradient():
    env = CodebookEnv(_env(n=2), _primitive())
    try:
        prim = env.primitive
        proprio, q = env.env.history.flat().clone(), env.env.joint_pos.clone()
        codes = torch.tensor([[3.0], [200.0]], requires_grad=True)
        expected = prim.joint_targets(codes.detach().flatten().long(), proprio, q)
        _, _, _, ex = env.step(codes)
        assert torch.allclose(env.env.targets, expected)
        assert not env.env.targets.requires_grad and ex["codes"].tolist() == [3, 200]
    finally:
        env.close()


def test_a_primitive_with_another_proprioception_size_is_refused():
    env = _env(n=1, history=2)
    try:
        with pytest.raises(QuadinspectError, match="proprioceptive values"):
            CodebookEnv(env, _primitive())
    finally:
        env.close()


def test_reaching_the_target_ends_the_episode_as_a_success_with_the_arrival_term():
    env = _env(n=2)
    try:
        env.target_xy[:] = env.root_pos[:, :2] + torch.tensor([0.1, 0.0])  # within ε = 0.5 m
        _, reward, done, ex = env.step_targets(env.joint_pos.clone())
        assert done.all() and ex["success"].all() and not ex["time_outs"].any()
        assert (reward > 0).all()
    finally:
        env.close()


def test_a_focus_share_draws_that_share_of_commands_from_its_range_and_none_keeps_the_uniform_stream():
    env = _env(n=2)
    try:
        torch.manual_seed(0)
        gen_state = env.gen.get_state()
        uniform = env._draw_speed(4000)
        env.gen.set_state(gen_state)
        expected = 0.5 + 2.5 * torch.rand(4000, generator=env.gen)
        assert torch.equal(uniform, expected)  # no focus: Sec. III.A's draw, the random stream unchanged
        env.cfg = dataclasses.replace(env.cfg, focus_speed_fraction=0.4, focus_speed_range=(0.6, 0.8))
        v = env._draw_speed(4000)
        in_focus = ((v >= 0.6) & (v <= 0.8)).float().mean().item()
        # 40% from the focus range plus the uniform draws that land in it (0.2 / 2.5 of the other 60%).
        assert abs(in_focus - (0.4 + 0.6 * 0.2 / 2.5)) < 0.03
        assert v.min() >= 0.5 and v.max() <= 3.0
    finally:
        env.close()


def test_bad_focus_speed_settings_are_refused():
    with pytest.raises(QuadinspectError, match="focus_speed"):
        _env(n=1, focus_speed_fraction=1.5)
    with pytest.raises(QuadinspectError, match="focus_speed"):
        _env(n=1, focus_speed_fraction=0.2, focus_speed_range=(1.0, 0.5))


def test_time_limit_is_a_truncation():
    env = _env(n=2)
    try:
        env.time_limit[:] = 1
        _, _, done, ex = env.step_targets(env.joint_pos.clone())
        assert done.all() and ex["time_outs"].all() and not ex["success"].any()
    finally:
        env.close()


def test_a_time_out_reports_the_nearest_the_robot_came_to_the_target():
    env = _env(n=2)
    try:
        env.closest[:] = torch.tensor([0.7, 50.0])  # env 0 passed the target at 0.7 m earlier on
        env.time_limit[:] = 1
        d = (env.target_xy - env.root_pos[:, :2]).norm(dim=-1)
        _, _, done, ex = env.step_targets(env.joint_pos.clone())
        assert done.all() and ex["time_outs"].all()
        assert ex["done_closest_m"][0] == pytest.approx(0.7)
        assert ex["done_closest_m"][1] == pytest.approx(float(ex["done_distance_m"][1]), abs=1e-6)
        assert float(ex["done_closest_m"][1]) < 50.0 and float(ex["done_distance_m"][1]) > 10.0
        new_d = (env.target_xy - env.root_pos[:, :2]).norm(dim=-1)  # the next episode starts afresh
        assert torch.allclose(env.closest, new_d) and not torch.allclose(new_d, d)
    finally:
        env.close()


def test_walking_out_of_the_course_ends_the_episode_as_a_fall_marked_off_course():
    env = _env(n=2)
    try:
        _, _, done, _ = env.step_targets(env.joint_pos.clone())
        assert not done.any()
        env.bounds[0, 2] = float(env.root_pos[0, 0]) - 0.1  # env 0's far end now lies behind it
        _, _, done, ex = env.step_targets(env.joint_pos.clone())
        assert done.tolist() == [True, False]
        assert ex["done_fell"].tolist() == [True] and ex["done_off_course"].tolist() == [True]
    finally:
        env.close()


def test_scenario_worlds_are_used_and_unknown_ones_refused():
    env = _env("hurdles", n=2)
    try:
        assert all(len(w.obstacles) > 0 for w in env.sim.env_worlds)
        d = (env.target_xy - env.root_pos[:, :2]).norm(dim=-1)
        assert ((d > 14.0) & (d < 21.0)).all()
    finally:
        env.close()
    with pytest.raises(QuadinspectError, match="unknown scenario"):
        _env("lava")


def test_teacher_soft_labels_peak_on_its_code_and_sharpen_with_lower_temperature():
    from quadinspect.rl.codebook_env import teacher_for

    env = CodebookEnv(_env(n=3), _primitive())  # the teacher encodes with the shipped primitive
    try:
        teacher = teacher_for(env.env, None)
        obs = env.get_observations()
        idx, soft = teacher.act_soft(obs, env.env, 0.1)
        z = teacher.last_latent
        assert z is not None and z.shape == (3, teacher.net.codebook.shape[1])
        d = torch.cdist(z, teacher.net.codebook).square()
        assert torch.equal(idx, d.argmin(-1)) and torch.equal(soft.argmax(-1), idx)
        assert torch.allclose(soft.sum(-1), torch.ones(3))
        tau = 0.1 * d.min(-1).values.mean()
        assert torch.allclose(soft, torch.softmax(-d / tau, -1), atol=1e-6)
        sharp = torch.softmax(-d / (0.01 * d.min(-1).values.mean()), -1)
        own = torch.arange(3), idx
        assert (sharp[own] >= soft[own]).all() and sharp[own].sum() > soft[own].sum()
    finally:
        env.close()


def test_a_teacher_through_a_primitive_without_its_evaluation_warns(tmp_path):
    """teacher_for: the clip set comes from the eval.json beside the primitive; a file without one
    warns (the teacher then also drives clips the primitive may not track), one with it does not."""
    import shutil
    import warnings

    from quadinspect.policies.primitive import shipped_primitive_path
    from quadinspect.rl.codebook_env import teacher_for

    bare = tmp_path / "bare" / "primitive.pt"
    bare.parent.mkdir()
    shutil.copy(shipped_primitive_path(), bare)
    env = CodebookEnv(_env(n=2), _primitive())
    try:
        with pytest.warns(UserWarning, match="eval.json not found"):
            everything = teacher_for(env.env, str(bare))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            shipped = teacher_for(env.env, None)
        assert len(everything.bank.names) > len(shipped.bank.names)
    finally:
        env.close()


def test_the_teacher_leaves_the_fast_runs_out_unless_asked_and_then_only_the_tracked_ones():
    """The shipped primitive tracks Spirit40's and Laikago's fast runs 6 of 6 and A1's 3 of 6 (its
    eval.json); the teacher drives none of them by default (they cost every scenario's teacher 10–26
    points), and with ``fast_runs`` only those the primitive tracks."""
    import json

    from quadinspect.policies.primitive import shipped_primitive_path
    from quadinspect.rl.codebook_env import teacher_for
    from quadinspect.rl.motion_matching import MotionMatchingConfig

    rates = {
        n: c["success_rate"]
        for n, c in json.loads((shipped_primitive_path().parent / "eval.json").read_text())["clips"].items()
    }
    tracked = {n for n in ("a1_fast_run", "spirit40_fast_run", "laikago_fast_run") if rates[n] >= 0.9}
    assert tracked == {"spirit40_fast_run", "laikago_fast_run"}
    env = CodebookEnv(_env(n=2), _primitive())
    try:
        default = set(teacher_for(env.env, None).bank.names)
        with_runs = set(teacher_for(env.env, None, MotionMatchingConfig(fast_runs=True)).bank.names)
    finally:
        env.close()
    assert not {n for n in default if "fast_run" in n}
    assert with_runs - default == tracked
    assert "a1_walk" in default and "spirit40_run" in default


def test_curriculum_levels_rise_on_arrival_fall_on_a_short_failure_and_pick_the_next_world():
    from quadinspect.tasks.navigation import CurriculumConfig

    env = _env("hurdles", n=3, curriculum=CurriculumConfig(enabled=True, init_max_level=0.0, step=0.25))
    try:
        assert (env.levels == 0.0).all()
        assert all(p["height_m"] <= 0.05 for p in env.scenario_params)  # level 0: the easy space
        env.levels[:] = 0.5
        # env 0 arrives, env 1 times out where it started, env 2 goes on
        env.target_xy[0] = env.root_pos[0, :2] + torch.tensor([0.1, 0.0])
        env.time_limit[1] = 1
        _, _, done, ex = env.step_targets(env.joint_pos.clone())
        assert done.tolist() == [True, True, False]
        assert env.levels.tolist() == [0.75, 0.25, 0.5]
        assert ex["curriculum_level"] == pytest.approx(0.5)
        seeds = [p["seed"] for p in env.scenario_params]
        assert seeds[0] != seeds[1] and max(seeds[:2]) > seeds[2]  # both ending envs got new instances
        assert env.scenario_params[1]["height_m"] <= 0.05 + 0.25 * (0.2 - 0.05) + 1e-9
    finally:
        env.close()


def test_a_curriculum_on_flat_ground_is_refused():
    from quadinspect.tasks.navigation import CurriculumConfig

    with pytest.raises(QuadinspectError, match="curriculum"):
        _env("flat", curriculum=CurriculumConfig(enabled=True))


def test_curriculum_levels_survive_a_checkpoint_and_a_change_of_env_count():
    from quadinspect.tasks.navigation import CurriculumConfig

    cur = CurriculumConfig(enabled=True, init_max_level=0.0)
    env = _env("hurdles", n=2, curriculum=cur)
    try:
        env.levels[:] = [0.3, 0.9]
        state = env.curriculum_state()
    finally:
        env.close()
    same, more = _env("hurdles", n=2, curriculum=cur), _env("hurdles", n=3, curriculum=cur)
    try:
        same.restore_curriculum(state)
        more.restore_curriculum(state)
        assert same.levels.tolist() == pytest.approx([0.3, 0.9])
        assert set(np.round(more.levels, 6)) <= {0.3, 0.9}  # drawn from the saved levels
    finally:
        same.close()
        more.close()
    plain = _env("hurdles", n=2)
    try:
        assert plain.curriculum_state() == {}
        plain.restore_curriculum(state)  # no curriculum: the levels stay at the full space
        assert (plain.levels == 1.0).all()
    finally:
        plain.close()


def test_a_curriculum_with_step_zero_keeps_its_envs_at_a_fixed_level():
    from quadinspect.tasks.navigation import CurriculumConfig

    cur = CurriculumConfig(enabled=True, init_min_level=0.4, init_max_level=0.4, step=0.0)
    env = _env("hurdles", n=2, curriculum=cur)
    try:
        env.target_xy[0] = env.root_pos[0, :2] + torch.tensor([0.1, 0.0])  # an arrival
        env.time_limit[1] = 1  # a failure at the start
        _, _, done, _ = env.step_targets(env.joint_pos.clone())
        assert done.all() and env.levels.tolist() == pytest.approx([0.4, 0.4])
    finally:
        env.close()
    with pytest.raises(QuadinspectError, match="init_min_level"):
        _env("hurdles", curriculum=CurriculumConfig(enabled=True, init_min_level=0.6, init_max_level=0.2))
