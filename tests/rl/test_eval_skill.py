"""`eval skill`'s trial loop: trials are counted per ended episode, held codes change every k steps."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.rl.eval_skill import SkillEvalConfig, _run_trials, evaluate_skill
from quadinspect.tasks.navigation import NavigationConfig


class _CountingModel:
    """A 'policy' whose code is the number of times it was called (so every call is a new code)."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, obs, stochastic_output: bool = False) -> torch.Tensor:
        self.calls += 1
        return torch.full((2, 1), float(self.calls % 256))

    def reset(self, done) -> None:
        pass


class _FakeEnv:
    """Two envs; env 0's episodes last 7 steps and succeed, env 1's last 11 and fall."""

    def __init__(self) -> None:
        self.num_envs = 2
        self.applied: list[torch.Tensor] = []
        self.t = torch.zeros(2, dtype=torch.long)
        self.env = SimpleNamespace(
            scenario_params=[{"seed": 0}, {"seed": 1}],
            episode_length_buf=self.t,
            dt=0.01,
            v_cmd=torch.ones(2),
            sim=SimpleNamespace(foot_friction=np.array([0.3, 0.6])),
        )
        self.resets = 0

    def step(self, act: torch.Tensor):
        self.applied.append(act.reshape(-1).clone())
        self.t += 1
        done = torch.tensor([self.t[0] == 7, self.t[1] == 11])
        ex = {"v_along": torch.ones(2), "time_outs": torch.zeros(2, dtype=torch.bool)}
        ids = done.nonzero().flatten()
        if len(ids):
            ex |= {
                "done_ids": ids,
                "done_success": ids == 0,
                "done_fell": ids == 1,
                "done_v_bar": torch.ones(len(ids)),
                "done_v_cmd": torch.ones(len(ids)),
                "done_distance_m": torch.where(ids == 0, 0.2, 3.0),
                "done_duration_s": self.t[ids].float() * 0.01,
                "done_closest_m": torch.where(ids == 0, 0.2, 1.5),
                "done_off_course": ids == 1,
            }
            self.t[ids] = 0
            for i in ids.tolist():  # a reset draws the next trial's friction: 0.3, 0.6, then 0.01·(reset number)
                self.resets += 1
                self.env.sim.foot_friction[i] = 0.01 * self.resets
        return None, None, done, ex


def test_codes_are_held_for_k_steps_from_each_trial_start():
    env = _FakeEnv()
    trials, hist, _, _ = _run_trials(
        env, None, SkillEvalConfig(trials=5, parallel=2, hold_steps=3), _CountingModel(), None
    )
    assert len(trials) == 5 and [t["trial"] for t in trials] == list(range(5))
    assert {t["success"] for t in trials if t["params"]["seed"] == 0} == {True}
    # each record carries its own env's end state: env 0 arrives (0.2 m left) after 7 steps, env 1 falls after 11
    by_env = {
        s: {
            (round(t["distance_left_m"], 6), round(t["duration_s"], 6), round(t["closest_m"], 6))
            for t in trials
            if t["params"]["seed"] == s
        }
        for s in (0, 1)
    }
    assert by_env == {0: {(0.2, 0.07, 0.2)}, 1: {(3.0, 0.11, 1.5)}}
    # each trial keeps the friction its env drew at the trial's start, not the next trial's
    # (trials 2, 3, 4 start at the resets of steps 7 (env 0), 11 (env 1), 14 (env 0): resets 1, 2, 3)
    assert [round(t["foot_friction"], 6) for t in trials] == [0.3, 0.6, 0.01, 0.02, 0.03]
    codes = torch.stack(env.applied)  # [steps, 2]
    for e, length in ((0, 7), (1, 11)):
        age = 0
        for k in range(1, len(codes)):
            age = 0 if (k % length == 0) else age + 1  # env e's trial restarts every `length` steps
            changed = bool(codes[k, e] != codes[k - 1, e])
            assert changed == (age % 3 == 0), (e, k)
    assert int(hist.sum()) > 0


def test_without_hold_every_step_takes_a_new_code():
    env = _FakeEnv()
    _run_trials(env, None, SkillEvalConfig(trials=2, parallel=2), _CountingModel(), None)
    codes = torch.stack(env.applied)
    assert bool((codes[1:] != codes[:-1]).all())


class _LogitModel:
    """Logits that put (nearly) all mass on code 5 and a little on code 9, whose vector is far away."""

    def logits(self, obs) -> torch.Tensor:
        lg = torch.full((2, 256), -30.0)
        lg[:, 5], lg[:, 9] = 0.0, -1.0
        return lg

    def reset(self, done) -> None:
        pass


def test_latent_mean_decision_applies_the_code_nearest_the_expected_code_vector():
    env = _FakeEnv()
    book = torch.zeros(256, 2)
    book[:, 0] = torch.arange(256).float()  # code k sits at (k, 0)
    env.primitive = SimpleNamespace(codebook=book)
    _run_trials(env, None, SkillEvalConfig(trials=2, parallel=2, decision="latent_mean"), _LogitModel(), None)
    # the mean of codes 5 and 9 weighted 1 : e^-1 lies at 6.08: code 6, neither the argmax nor code 9
    assert set(torch.stack(env.applied).flatten().tolist()) == {6.0}


def test_scaled_bearing_multiplies_the_bearing_and_keeps_distance_and_speed():
    from quadinspect.rl.eval_skill import scaled_bearing

    cmd = torch.tensor([[3.0, 4.0, 1.5], [0.0, -2.0, 0.7], [-5.0, 0.1, 2.0]])
    out = scaled_bearing(cmd, 1.5)
    assert torch.allclose(out[:, :2].norm(dim=-1), cmd[:, :2].norm(dim=-1))
    assert torch.equal(out[:, 2], cmd[:, 2])
    b_in, b_out = torch.atan2(cmd[:, 1], cmd[:, 0]), torch.atan2(out[:, 1], out[:, 0])
    assert torch.allclose(b_out[:2], 1.5 * b_in[:2], atol=1e-5)
    assert abs(abs(float(b_out[2])) - math.pi) < 1e-5  # beyond ±π it is clamped: still straight behind
    assert torch.allclose(scaled_bearing(cmd, 1.0), cmd, atol=1e-6)


def test_a_bad_bearing_gain_is_refused():
    with pytest.raises(QuadinspectError, match="bearing-gain"):
        evaluate_skill(NavigationConfig(), SkillEvalConfig(bearing_gain=0.0), None, None, "teacher")


def test_a_bad_transition_weight_is_refused():
    with pytest.raises(QuadinspectError, match="transition-weight"):
        evaluate_skill(NavigationConfig(), SkillEvalConfig(transition_weight=float("nan")), None, None, "teacher")


def test_code_transitions_count_consecutive_pairs_within_each_trial_only():
    env = _FakeEnv()
    _, hist, _, trans = _run_trials(env, None, SkillEvalConfig(trials=2, parallel=2), _CountingModel(), None)
    codes = torch.stack(env.applied).long()  # [steps, 2]; env 0's trials restart every 7 steps, env 1's every 11
    expect = torch.zeros(256, 256, dtype=torch.long)
    for e, length in ((0, 7), (1, 11)):
        for k in range(1, min(len(codes), length)):  # only the first trial of each env is counted (trials=2)
            expect[codes[k - 1, e], codes[k, e]] += 1
    assert torch.equal(trans, expect)
    # a trial's first code has no predecessor: one pair fewer than codes per trial
    assert int(trans.sum()) == int(hist.sum()) - 2


def test_transition_decision_follows_the_prior_only_where_it_outweighs_the_policy(tmp_path):
    from quadinspect.policies.skill import transition_code, transition_log_prior

    counts = torch.zeros(256, 256, dtype=torch.long)
    counts[5, 9] = counts[9, 9] = 10_000  # after code 5 or 9 the teacher nearly always emits 9
    lp = transition_log_prior(counts)
    assert torch.allclose(lp.exp().sum(-1), torch.ones(256))
    logits = torch.full((3, 256), -30.0)
    logits[:, 5], logits[:, 9] = 0.0, -1.0  # the policy prefers 5 by 1 nat
    prev = torch.tensor([-1, 5, 5])
    assert transition_code(logits[:1], prev[:1], lp, 1.0).tolist() == [5]  # a trial's first step: the argmax
    assert transition_code(logits[1:2], prev[1:2], lp, 0.0).tolist() == [5]  # weight 0: the argmax
    assert transition_code(logits[2:], prev[2:], lp, 1.0).tolist() == [9]  # the prior's 4+ nats win
    # in the trial loop: the first step of each trial takes the argmax 5, every later one the successor 9
    np.savez(tmp_path / "raw.npz", code_transitions=counts.numpy())
    env = _FakeEnv()
    cfg = SkillEvalConfig(trials=2, parallel=2, decision="transition", transitions=str(tmp_path / "raw.npz"))
    cfg.transition_weight = 1.0
    _run_trials(env, None, cfg, _LogitModel(), None)
    codes = torch.stack(env.applied)
    assert codes[0].tolist() == [5.0, 5.0] and codes[7, 0] == 5.0 and codes[1:7].eq(9.0).all()
    with pytest.raises(QuadinspectError, match="needs --transitions"):
        _run_trials(_FakeEnv(), None, SkillEvalConfig(trials=2, parallel=2, decision="transition"), _LogitModel(), None)


def test_evaluation_samples_the_full_space_whatever_curriculum_the_training_task_had():
    from quadinspect.rl.eval_skill import EVAL_SEED_OFFSET, eval_task
    from quadinspect.tasks.navigation import CurriculumConfig

    trained = NavigationConfig(
        scenario="hurdles", curriculum=CurriculumConfig(enabled=True, init_max_level=0.2), focus_speed_fraction=0.3
    )
    task = eval_task(trained, SkillEvalConfig(trials=10, parallel=4, seed=3, speed_range=(1.0, 2.0)))
    assert not task.curriculum.enabled and task.focus_speed_fraction == 0.0
    assert task.num_envs == 4 and task.seed == 3 and task.speed_range == (1.0, 2.0)
    assert task.world_refresh_prob == 1.0 and task.scenario_seed_offset == EVAL_SEED_OFFSET


def test_a_level_below_one_fixes_every_trial_at_that_curriculum_level_and_bad_levels_are_refused():
    from quadinspect.rl.eval_skill import eval_task

    task = eval_task(NavigationConfig(scenario="hurdles"), SkillEvalConfig(trials=4, level=0.25))
    cur = task.curriculum
    assert cur.enabled and cur.init_min_level == cur.init_max_level == 0.25 and cur.step == 0.0
    for bad in (-0.5, 1.5, float("nan")):
        with pytest.raises(QuadinspectError, match="--level"):
            eval_task(NavigationConfig(scenario="hurdles"), SkillEvalConfig(level=bad))


def test_the_speed_trace_holds_one_trial_only():
    env = _FakeEnv()
    cfg = SkillEvalConfig(trials=4, parallel=2, trace_trial=0)
    _, _, trace, _ = _run_trials(env, None, cfg, _CountingModel(), None)
    t = np.array(trace)[:, 0]
    # trial 0 is env 0's first episode (7 steps): its time rises 0.01 … 0.06, never back to the reset's 0
    np.testing.assert_allclose(t, np.arange(1, 7) * 0.01)
