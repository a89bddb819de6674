"""Motion-matching teacher: rule-based clip choice, phase matching, references in the primitive's layout."""

from __future__ import annotations

import pytest
import torch

from quadinspect.rl.clip_bank import build_clip_bank
from quadinspect.rl.motion_matching import MotionMatchingConfig, MotionMatchingTeacher
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.config import SimConfig
from quadinspect.tasks.imitation import ImitationConfig, ImitationEnv, load_clips


def _teacher(n: int = 5, exclude: frozenset[str] = frozenset(), **kw) -> MotionMatchingTeacher:
    bank = build_clip_bank(load_clips(ImitationConfig()), go2_robot(), 0.01, exclude=exclude)
    return MotionMatchingTeacher(None, bank, n, [1, 3], 0.01, MotionMatchingConfig(**kw))


def _env_on_clip(clip: str) -> ImitationEnv:
    """One imitation env standing in the first frame of ``clip``."""
    env = ImitationEnv(ImitationConfig(num_envs=1, clips=(clip,), start_uniform=False, sim=SimConfig(num_workers=0)))
    env.forced_clip = torch.zeros(1, dtype=torch.long)
    env._reset_envs(torch.arange(1))
    return env


def test_rules_pick_spins_turns_and_the_nearest_speed():
    t = _teacher(use_turn_clips=True)
    b = t.bank
    cmd = torch.tensor(
        [
            [0.0, 5.0, 1.0],  # target 90° left: spin counter-clockwise
            [0.0, -5.0, 1.0],  # 90° right: clockwise (the library's clockwise spin)
            [5.0, 2.0, 1.0],  # atan2(2, 5) = 0.38 rad, inside the turn band: walk turning left
            [10.0, 0.0, 3.0],  # straight ahead at 3 m/s: the fastest forward clip
            [10.0, 0.0, 0.5],  # straight ahead at 0.5 m/s: a walk
        ]
    )
    want = t.desired_clip(cmd)
    cats = [b.category[i] for i in want.tolist()]
    assert cats == ["spin_ccw", "spin_cw", "turn_left", "forward", "forward"]
    speeds = b.speed[want[3:]]
    fwd = torch.tensor([s for s, c in zip(b.speed.tolist(), b.category, strict=True) if c == "forward"])
    assert speeds[0] == fwd[(fwd - 3.0).abs().argmin()] and abs(speeds[1] - 0.5) < 0.1
    # without clockwise spins in the bank (a primitive that does not track them) the spins are mirrored,
    # but a mirrored spin is used only when asked: else a target on the right is turned to the long way
    # round, counter-clockwise
    no_cw = frozenset(f"{r}_spin_cw" for r in ("a1", "laikago", "spirit40"))
    ccw = _teacher(exclude=no_cw)
    assert [ccw.bank.category[i] for i in ccw.desired_clip(cmd[:2]).tolist()] == ["spin_ccw", "spin_ccw"]
    mirrored = _teacher(exclude=no_cw, mirror_spin=True)
    got = mirrored.desired_clip(cmd[:2]).tolist()
    assert mirrored.bank.names[got[1]].endswith("_spin_mirrored") and mirrored.bank.category[got[1]] == "spin_cw"


def test_phase_match_finds_the_frame_of_the_current_pose():
    t = _teacher(1)
    b = t.bank
    c = b.names.index("a1_walk")
    frame = 437
    q = b.joint_pos[b.start[c] + frame][None]
    qd = b.joint_vel[b.start[c] + frame][None]
    t._match(torch.tensor([0]), torch.tensor([c]), q, qd)
    # a periodic gait repeats its poses: any frame with the same pose and velocity is a correct match
    assert t.clip[0] == c
    assert torch.allclose(b.joint_pos[b.start[c] + t.phase[0]], q[0], atol=2e-2)
    t._match(torch.tensor([0]), torch.tensor([c]), q + 0.3, qd)  # a pose the clip never takes still gets a frame
    assert 0 <= int(t.phase[0]) < int(b.length[c])


def test_synthetic_reference_equals_the_imitation_reference_on_the_clip_itself():
    """A robot standing exactly in a clip's frame gets the same reference from the teacher as the
    imitation task gives while tracking that clip: the teacher speaks the primitive's language."""
    env = _env_on_clip("a1_walk")
    try:
        expected = env._reference_obs()[0]
        t = _teacher(1)
        t.clip[0] = t.bank.names.index("a1_walk")
        t.phase[0] = 0
        got = t.reference(env.root_pos[:, 2])[0]
        assert torch.allclose(got, expected, atol=2e-4), (got - expected).abs().max()
    finally:
        env.close()


def test_by_default_moderate_bearings_steer_the_forward_gait_and_speed_steps_up():
    t = _teacher(2)
    cmd = torch.tensor([[5.0, 2.0, 3.0], [5.0, 2.0, 3.0]])
    want = t.desired_clip(cmd, speed_level=torch.tensor([0.5, 3.0]))
    assert [t.bank.category[i] for i in want.tolist()] == ["forward", "forward"]
    slow, fast = t.bank.speed[want]
    assert slow < 1.0 < 2.5 < fast  # from a standstill a walk first, at speed the fastest run


def test_steering_bends_the_reference_toward_the_turn():
    t = _teacher(1)
    t.clip[0] = t.bank.names.index("a1_run")
    t.phase[0] = 100
    h = torch.tensor([0.3])
    straight = t.reference(h)
    left = t.reference(h, torch.tensor([0.6]))
    # the look-ahead position (frame +3 starts at 27) moves left and the velocity turns left
    assert left[0, 28] > straight[0, 28] and left[0, 27 + 22] > straight[0, 27 + 22]


def test_anchored_reference_equals_the_imitation_reference_and_runs_ahead_of_a_lagging_robot():
    """Anchored at a robot standing in the clip's first frame, the teacher shows what the imitation task
    shows; when the robot then stays put, the reference moves on in the world (the position error the
    primitive learned to close) until it leads by more than ``max_lead_m`` and is re-anchored."""
    env = _env_on_clip("a1_run")
    try:
        expected = env._reference_obs()[0]
        t = _teacher(1, max_lead_m=0.3)
        t.clip[0] = t.bank.names.index("a1_run")
        t.phase[0] = 0
        t._anchor(torch.tensor([0]), env.root_pos, env.root_quat)
        zero = torch.zeros(1)
        got = t.anchored_reference(env.root_pos, env.root_quat, env.root_pos[:, 2], zero)[0]
        assert torch.allclose(got, expected, atol=2e-4), (got - expected).abs().max()
        t.fresh[:] = False
        cmd = torch.tensor([[10.0, 0.0, 1.6]])
        q, qd = env.joint_pos, env.joint_vel
        leads = []
        for _ in range(40):  # the robot does not move; the clip runs at ≈ 1.6 m/s
            t.advance(cmd, env.root_pos[:, 2], q, qd, env.root_pos, env.root_quat)
            leads.append(float((t.anchor_xy - env.root_pos[:, :2]).norm()))
        assert max(leads) > 0.2  # it ran ahead…
        assert max(leads) <= 0.3 + 0.05  # …but never much beyond the re-anchoring distance
        assert min(leads[5:]) < 0.1  # and was re-anchored at least once
    finally:
        env.close()


def test_clips_the_primitive_does_not_track_are_left_out(tmp_path):
    import json

    from quadinspect.rl.clip_bank import untracked_clips

    f = tmp_path / "eval.json"
    f.write_text(json.dumps({"clips": {"a1_run": {"success_rate": 0.5}, "a1_walk": {"success_rate": 1.0}}}))
    skip = untracked_clips(f, 0.9)
    assert skip == {"a1_run"}
    assert untracked_clips(tmp_path / "missing.json", 0.9) == set()
    # a library clip the primitive was never evaluated on (added after it was trained) is left out too
    assert untracked_clips(f, 0.9, ["a1_walk", "a1_run", "a1_crawl"]) == {"a1_run", "a1_crawl"}
    bank = build_clip_bank(load_clips(ImitationConfig()), go2_robot(), 0.01, exclude=skip)
    assert "a1_run" not in bank.names and "a1_walk" in bank.names


def test_the_teacher_slows_to_a_walk_before_crawling_under_a_rail():
    """Overhead rail at x = 2 (underside 0.30 m): far away the speed level is kept, in the slow zone
    (``crawl_slow_m`` before the crawl zone) it drops to a walk, nearer the teacher crawls."""
    from types import SimpleNamespace

    from quadinspect.rl.motion_matching import WALK_LEVEL_MPS
    from quadinspect.sim.world import Obstacle, World

    rail = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.35), size=(0.05, 3.0, 0.05))])
    t = _teacher(3, crawl_lookahead_m=0.5, crawl_slow_m=0.5)
    x = torch.tensor([-1.0, 0.8, 1.5])  # crawl zone from 2 − 0.5 − 0.45 (margin) = 1.05, slow from 0.55
    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[rail] * 3),
        root_pos=torch.stack([x, torch.zeros(3), torch.full((3,), 0.3)], dim=-1),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(3, 1),
    )
    t.level[:] = 2.0
    crawl = t.bank.category.index("crawl")
    slow_v = torch.full((3,), float(t.bank.speed[crawl]))  # commanded at the first crawl's own pace
    override = t.obstacle_cues(env, slow_v)
    assert override.tolist() == [-1, -1, crawl]
    assert t.level.tolist() == [2.0, WALK_LEVEL_MPS, WALK_LEVEL_MPS]
    want = t.desired_clip(torch.tensor([[10.0, 0.0, 2.5]]).repeat(3, 1), t.level, override)
    speeds = t.bank.speed[want]
    assert speeds[0] > 1.2 and speeds[1] < 0.7 and int(want[2]) == crawl
    assert _teacher(3, crawl_lookahead_m=0.5, crawl_slow_m=0.0).obstacle_cues(env, slow_v).tolist() == [-1, -1, crawl]


def test_the_teacher_crawls_with_the_crawl_nearest_the_commanded_speed():
    """Of the library's crawls (0.34–0.85 m/s on Go2) the teacher takes the one nearest v*: a fast command
    crawls under the rail with the fastest, a slow one with the slowest."""
    from types import SimpleNamespace

    from quadinspect.sim.world import Obstacle, World

    rail = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.35), size=(0.05, 3.0, 0.05))])
    t = _teacher(2, crawl_lookahead_m=0.5, crawl_slow_m=0.0)
    crawls = [i for i, k in enumerate(t.bank.category) if k == "crawl"]
    speeds = t.bank.speed[crawls]
    assert len(crawls) >= 2 and float(speeds.max() - speeds.min()) > 0.3
    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[rail] * 2),
        root_pos=torch.tensor([[1.5, 0.0, 0.3], [1.5, 0.0, 0.3]]),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(2, 1),
    )
    got = t.obstacle_cues(env, torch.tensor([3.0, 0.3])).tolist()
    assert got == [crawls[int(speeds.argmax())], crawls[int(speeds.argmin())]]


def test_the_teacher_steps_high_over_a_bar_and_spins_clockwise_with_the_librarys_clip():
    from types import SimpleNamespace

    from quadinspect.sim.world import Obstacle, World

    bar = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.075), size=(0.05, 3.0, 0.075))])  # 0.15 m
    t = _teacher(2, step_lookahead_m=0.6)
    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[bar] * 2),
        root_pos=torch.tensor([[0.0, 0.0, 0.3], [1.5, 0.0, 0.3]]),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(2, 1),
    )
    high = t.bank.category.index("high_step")
    assert t.obstacle_cues(env, torch.ones(2)).tolist() == [-1, high]
    # the library holds clockwise spins, so no spin is mirrored and a target on the right turns clockwise
    assert not any(n.endswith("_mirrored") for n in t.bank.names)
    right = t.desired_clip(torch.tensor([[0.0, -5.0, 1.0]]))
    assert t.bank.category[int(right[0])] == "spin_cw" and t.bank.names[int(right[0])].endswith("spin_cw")


def test_the_ray_detour_caps_the_speed_level_only_while_the_way_is_blocked():
    """``gap_max_speed_mps``: an obstacle in the rays' corridor caps the gait's speed level; open ground
    leaves it; 0 never caps."""
    from types import SimpleNamespace

    from quadinspect.sim.sensors import RayRingConfig

    env = SimpleNamespace(cfg=SimpleNamespace(sensors=SimpleNamespace(rays=RayRingConfig())), sim=None)
    cmd = torch.tensor([[8.0, 0.0, 3.0], [8.0, 0.0, 3.0]])
    rays = torch.full((2, 72), 5.0)
    rays[1, :3] = rays[1, -2:] = 1.2  # env 1: something 1.2 m ahead
    t = _teacher(n=2, detour_from="rays", gap_max_speed_mps=1.2)
    t.level[:] = 2.5
    t.steer_command(cmd, env, rays)
    assert t.level.tolist() == pytest.approx([2.5, 1.2])
    free = _teacher(n=2, detour_from="rays", gap_max_speed_mps=0.0)
    free.level[:] = 2.5
    free.steer_command(cmd, env, rays)
    assert free.level.tolist() == pytest.approx([2.5, 2.5])


def test_the_ray_detour_replaces_the_world_detour_and_needs_the_rays():
    """``detour_from="rays"`` steers by the observation's ray ring (never the world's obstacles)."""
    from types import SimpleNamespace

    from quadinspect.sim.sensors import RayRingConfig

    with pytest.raises(ValueError, match="detour_from"):
        _teacher(detour_from="map")
    t = _teacher(n=1, detour_from="rays")
    env = SimpleNamespace(cfg=SimpleNamespace(sensors=SimpleNamespace(rays=RayRingConfig())), sim=None)
    cmd = torch.tensor([[8.0, 0.0, 1.5]])
    with pytest.raises(ValueError, match="ray sensor"):
        t.steer_command(cmd, env, None)
    rays = torch.full((1, 72), 5.0)
    assert torch.equal(t.steer_command(cmd, env, rays), cmd)  # nothing seen: straight at the target
    rays[0, :3] = rays[0, -2:] = 1.2  # something 1.2 m ahead, ±10°
    out = t.steer_command(cmd, env, rays)
    assert float(out[0, :2].norm()) == pytest.approx(1.0, abs=1e-5) and abs(float(out[0, 1])) > 0.2


def test_the_tilted_reference_rises_with_the_slope():
    import math

    env = _env_on_clip("a1_walk")
    try:
        t = _teacher(1, follow_slope=True)
        t.clip[:] = t.bank.names.index("a1_walk")
        t.phase[:] = 0
        t._anchor(torch.arange(1), env.root_pos, env.root_quat)
        zero = torch.zeros(1)
        level = t.anchored_reference(env.root_pos, env.root_quat, env.root_pos[:, 2], zero)[0]
        t.slope[:] = 0.2
        tilted = t.anchored_reference(env.root_pos, env.root_quat, env.root_pos[:, 2], zero)[0]
    finally:
        env.close()
    per = level.numel() // len(t.offsets)  # [rel 3, rot6d 6, joints 12, vel 3, ang 3] per future frame
    for k in range(len(t.offsets)):
        a, b = level[k * per : (k + 1) * per], tilted[k * per : (k + 1) * per]
        assert float(b[2] - a[2]) == pytest.approx(0.2 * float(a[0]), abs=1e-5)  # the ground ahead is higher
        assert torch.equal(a[9:21], b[9:21])  # joint targets untouched
        theta = math.atan(0.2)
        vx, vz = float(a[21]), float(a[23])
        assert float(b[23]) == pytest.approx(vx * math.sin(theta) + vz * math.cos(theta), abs=1e-5)


def test_resync_rematches_only_the_envs_another_driver_moved():
    """After resync(mask) the masked envs re-enter their clip at the frame of the robot's pose now; the
    others' clip clocks run on by one frame."""
    t = _teacher(2)
    b = t.bank
    c = b.names.index("a1_walk")
    cmd = torch.tensor([[10.0, 0.0, 0.5], [10.0, 0.0, 0.5]])
    q0 = b.joint_pos[b.start[c]][None].repeat(2, 1)
    qd0 = b.joint_vel[b.start[c]][None].repeat(2, 1)
    t.advance(cmd, torch.full((2,), 0.3), q0, qd0, override=torch.tensor([c, c]))  # both enter a1_walk
    before = t.phase.clone()
    frame = 437
    q = b.joint_pos[b.start[c] + frame][None].repeat(2, 1)  # both robots are now elsewhere in the gait
    qd = b.joint_vel[b.start[c] + frame][None].repeat(2, 1)
    t.resync(torch.tensor([True, False]))
    t.advance(cmd, torch.full((2,), 0.3), q, qd, override=torch.tensor([c, c]))
    assert torch.allclose(b.joint_pos[b.start[c] + t.phase[0] - 1], q[0], atol=2e-2)  # matched, then advanced
    assert int(t.phase[1]) == int(before[1]) + 1  # not resynced: one frame on


def test_anchor_lead_enters_the_clip_ahead_of_the_robot_in_phase_and_place():
    """With ``anchor_lead_s`` the clip is entered that much past the frame matching the robot's pose, and
    its root is put where the clip carries it from the robot's place in that time."""
    env = _env_on_clip("a1_run")
    try:
        lead_s = 0.1
        t = _teacher(1, anchor_lead_s=lead_s)
        b = t.bank
        c = b.names.index("a1_run")
        t._match(torch.arange(1), torch.tensor([c]), env.joint_pos, env.joint_vel)
        matched = _teacher(1)
        matched._match(torch.arange(1), torch.tensor([c]), env.joint_pos, env.joint_vel)
        assert int(t.phase[0]) == int(matched.phase[0]) + 10  # 0.1 s at 100 Hz
        t._anchor(torch.arange(1), env.root_pos, env.root_quat)
        lead = float((t.anchor_xy - env.root_pos[:, :2]).norm())
        now, behind = b.start[c] + t.phase[0], b.start[c] + matched.phase[0]
        assert lead == pytest.approx(float((b.pos[now, :2] - b.pos[behind, :2]).norm()), abs=1e-5)
        assert lead > 0.1  # the run covers ≈ 0.16 m in 0.1 s
    finally:
        env.close()


def test_resync_every_step_rematches_every_env_at_every_step():
    t = _teacher(1, resync_every_step=True)
    b = t.bank
    c = b.names.index("a1_walk")
    cmd = torch.tensor([[10.0, 0.0, 0.5]])
    for frame in (100, 437, 250):  # the robot jumps around the gait: the phase follows it each step
        q = b.joint_pos[b.start[c] + frame][None]
        qd = b.joint_vel[b.start[c] + frame][None]
        t.advance(cmd, torch.full((1,), 0.3), q, qd, override=torch.tensor([c]))
        assert torch.allclose(b.joint_pos[b.start[c] + t.phase[0] - 1], q[0], atol=2e-2)


@pytest.mark.parametrize("gait", ["crawl", "walk"])
def test_the_slope_gait_applies_only_on_steep_ground(gait):
    t = _teacher(2, slope_gait=gait, slope_gait_deg=5.0)
    t.slope[:] = torch.tensor([0.05, 0.12])  # 2.9° and 6.8°
    t.level[:] = 2.0
    out = t.slope_cue(torch.tensor([2.0, 2.0]), None)
    assert float(t.level[0]) == 2.0 and float(t.level[1]) == pytest.approx(0.5)  # a walk on the steep one
    if gait == "crawl":
        assert int(out[0]) == -1 and t.bank.category[int(out[1])] == "crawl"
    else:
        assert out is None
    keep = torch.tensor([3, -1])  # an obstacle cue's clip stays
    got = t.slope_cue(torch.tensor([2.0, 2.0]), keep)
    assert int(got[0]) == 3 and (int(got[1]) == -1 if gait == "walk" else t.bank.category[int(got[1])] == "crawl")


def test_the_slope_cap_holds_the_speed_level_on_steep_ground_only():
    t = _teacher(3, slope_gait="cap", slope_gait_deg=5.0, slope_cap_mps=1.2)
    t.slope[:] = torch.tensor([0.05, 0.12, -0.2])  # 2.9°, 6.8° up, 11.3° down
    t.level[:] = torch.tensor([2.0, 2.0, 0.8])
    assert t.slope_cue(torch.tensor([2.0, 2.0, 2.0]), None) is None  # no clip of its own
    assert t.level.tolist() == pytest.approx([2.0, 1.2, 0.8])  # a slower level is kept


def test_the_stall_cue_walks_only_an_env_that_stopped_getting_nearer():
    t = _teacher(2, stall_walk_s=0.05, stall_walk_progress_m=0.3)  # a 5-step window at 10 ms
    t.level[:] = 2.0
    for k in range(8):  # env 0 stands 10 m off; env 1 closes in at 0.2 m per step
        cmd = torch.tensor([[10.0, 0.0, 2.0], [10.0 - 0.2 * k, 0.0, 2.0]])
        t.stall_cue(cmd)
        if k < 5:  # younger than the window: no stall yet
            assert t.level.tolist() == pytest.approx([2.0, 2.0])
    assert t.level.tolist() == pytest.approx([0.5, 2.0])
    t.reset(torch.tensor([0]))  # a new episode must fill its window again
    t.level[:] = 2.0
    t.stall_cue(torch.tensor([[10.0, 0.0, 2.0], [8.0, 0.0, 2.0]]))
    assert float(t.level[0]) == pytest.approx(2.0)
    off = _teacher(1)
    off.level[:] = 2.0
    for _ in range(300):
        off.stall_cue(torch.tensor([[10.0, 0.0, 2.0]]))
    assert float(off.level[0]) == pytest.approx(2.0)


def test_the_approach_cue_walks_the_last_metres_to_the_target():
    t = _teacher(2, approach_walk_m=1.5, accel_mps2=2.0)
    b = t.bank
    t.level[:] = 2.5
    cmd = torch.tensor([[1.0, 0.2, 2.5], [5.0, 0.0, 2.5]])  # env 0 is 1.02 m from its target
    t.approach_cue(cmd)
    assert t.level.tolist() == pytest.approx([0.5, 2.5])
    clips = t.desired_clip(cmd, t.level)
    speeds = b.speed[clips]
    walk = b.speed[t._forward].min()
    assert float(speeds[0]) < 0.6 and float(speeds[0]) >= float(walk) - 1e-6 and float(speeds[1]) > 1.2
    off = _teacher(1, accel_mps2=2.0)
    off.level[:] = 2.5
    off.approach_cue(cmd[:1])
    assert float(off.level[0]) == pytest.approx(2.5)
    with pytest.raises(ValueError, match="approach_walk_m"):
        _teacher(1, approach_walk_m=1.0, accel_mps2=0.0)


def test_the_teacher_leaps_where_the_leap_cue_fires_and_only_with_a_leap_clip():
    from types import SimpleNamespace

    from quadinspect.sim.world import Obstacle, World

    bar = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.075), size=(0.05, 3.0, 0.075))])  # 0.15 m
    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[bar] * 2),
        root_pos=torch.tensor([[0.0, 0.0, 0.3], [1.5, 0.0, 0.3]]),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(2, 1),
    )
    t = _teacher(2, step_lookahead_m=0.6, leap_lookahead_m=0.6)
    got = t.obstacle_cues(env, torch.ones(2))
    assert got[0] == -1 and t.bank.category[int(got[1])] == "leap"  # the leap takes the bar from the high step
    assert t.level[1] <= 0.5  # at a walk
    leapless = _teacher(2, exclude=frozenset(n for n in t.bank.names if "leap" in n), leap_lookahead_m=0.6)
    high = leapless.bank.category.index("high_step")  # without a leap the bar is stepped over, as before
    assert leapless.leap.lookahead_m == 0 and leapless.obstacle_cues(env, torch.ones(2)).tolist() == [-1, high]


def test_a_timed_leap_waits_for_a_clear_take_off_commits_near_the_hurdle_and_keeps_a_leap_going():
    from types import SimpleNamespace

    from quadinspect.sim.world import Obstacle, World

    bar = World(obstacles=[Obstacle(kind="box", pos=(2.0, 0.0, 0.075), size=(0.05, 3.0, 0.075))])  # 1.95–2.05 m
    stand = torch.tensor(go2_robot().stand_pose, dtype=torch.float32)
    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[bar] * 4),
        root_pos=torch.tensor([[0.0, 0.0, 0.3], [1.0, 0.0, 0.3], [1.7, 0.0, 0.3], [1.2, 0.0, 0.3]]),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(4, 1),
        joint_pos=stand.repeat(4, 1),
        joint_vel=torch.zeros(4, 12),
    )
    # a 1 m margin makes every take-off look blocked: only the commit distance lets the robot leap
    t = _teacher(4, leap_lookahead_m=1.2, leap_timing=True, leap_timing_margin_m=1.0, leap_commit_m=0.3)
    leap = t.bank.category.index("leap")
    t.clip[3], t.fresh[:] = leap, False  # env 3 is already leaping
    got = t.obstacle_cues(env, torch.ones(4))
    assert got[0] == -1  # the bar is 1.95 m ahead: beyond the cue
    assert got[1] == -1  # 0.95 m ahead, blocked: walks on, slowed to a walk
    assert t.bank.category[int(got[2])] == "leap" and bool(t.fresh[2])  # 0.25 m ahead: takes off now
    assert got[3] == leap and not bool(t.fresh[3])  # keeps its leap
    assert (t.level[1:] <= 0.5).all()
    # with a plain margin the take-off is judged by the clip's feet: a decision either way, never an error
    free = _teacher(4, leap_lookahead_m=1.2, leap_timing=True)
    assert free.timing is not None and free.obstacle_cues(env, torch.ones(4)).shape == (4,)


def test_a_leap_past_its_hurdle_lands_before_the_walk_takes_over():
    from types import SimpleNamespace

    from quadinspect.sim.world import World

    env = SimpleNamespace(
        sim=SimpleNamespace(env_worlds=[World()] * 2),
        root_pos=torch.tensor([[0.0, 0.0, 0.3], [0.0, 0.0, 0.3]]),
        root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(2, 1),
        joint_pos=torch.tensor(go2_robot().stand_pose, dtype=torch.float32).repeat(2, 1),
        joint_vel=torch.zeros(2, 12),
    )
    t = _teacher(2, leap_lookahead_m=1.2, leap_timing=True)
    leap = t.bank.category.index("leap")
    b = t.bank
    feet_z = b.feet[b.start[leap] : b.start[leap] + b.length[leap], :, 2]
    down = (feet_z < b.foot_radius + 0.01).all(-1)
    t.clip[:], t.fresh[:] = leap, False
    t.phase[0] = int(down.nonzero()[0])  # env 0 stands in its leap, env 1 is in the air
    t.phase[1] = int((~down).nonzero()[0])
    got = t.obstacle_cues(env, torch.ones(2))  # no hurdle anywhere
    assert got.tolist() == [-1, leap]


def test_median_label_scale_keeps_the_labels_of_the_other_envs_when_one_latent_is_far_from_every_code():
    from quadinspect.errors import QuadinspectError
    from quadinspect.rl.motion_matching import soft_labels

    g = torch.Generator().manual_seed(0)
    codebook = torch.randn(16, 4, generator=g)
    z = codebook[:6] + 0.1 * torch.randn(6, 4, generator=g)  # six envs near their codes
    far = torch.cat([z, 100.0 * torch.ones(1, 4)])  # and one stranded far from every code
    for scale in ("mean", "median"):
        alone, with_far = soft_labels(z, codebook, 0.1, scale), soft_labels(far, codebook, 0.1, scale)[:6]
        top_alone, top_far = alone.max(-1).values, with_far.max(-1).values
        if scale == "median":  # the six labels barely move (the median shifts by one rank)
            assert torch.allclose(top_far, top_alone, atol=0.15)
        else:  # the mean grows ~10^3-fold and flattens them towards uniform (1/16)
            assert (top_far < 0.1).all() and (top_alone > 0.3).all()
    with pytest.raises(QuadinspectError, match="label scale"):
        soft_labels(z, codebook, 0.1, "max")


def test_the_crawl_margin_reaches_the_teachers_crawl_cues():
    t = _teacher(crawl_margin_m=0.3, crawl_slow_m=0.5)
    assert t.overhead.margin_m == 0.3 and t.overhead_slow.margin_m == 0.3
