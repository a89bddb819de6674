"""Skill training: the prior pull is PPO's auxiliary loss, a tiny real run writes resumable checkpoints."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
import torch.nn.functional as F

from quadinspect.errors import QuadinspectError
from quadinspect.rl.primitive import PrimitiveTrainConfig, train_primitive
from quadinspect.rl.skill import (
    PriorPull,
    SkillPPOConfig,
    SkillPriorConfig,
    SkillTrainConfig,
    dagger_beta,
    kl_coef_at,
    train_skill,
)
from quadinspect.sim.config import SimConfig
from quadinspect.tasks.imitation import ImitationConfig
from quadinspect.tasks.navigation import NavigationConfig


def test_prior_pull_is_the_negative_log_likelihood_of_the_teacher_codes():
    logits = torch.log_softmax(torch.randn(3, 5, 256), -1)  # [T, B, codes], already unpadded
    actor = SimpleNamespace(output_distribution_params=(logits,))
    labels = torch.randint(0, 256, (3, 5, 1))
    batch = SimpleNamespace(observations={"teacher_code": labels.float()}, masks=None)
    pull = PriorPull(0.5)
    got = pull.compute_loss(actor, batch, 15)
    assert torch.allclose(got, 0.5 * F.nll_loss(logits.reshape(-1, 256), labels.reshape(-1)))
    assert pull.means()["prior_ce"] == pytest.approx(2 * got.item(), rel=1e-6)
    assert pull.means() == {"prior_ce": 0.0, "prior_kl": 0.0}  # reset by the call
    perfect = torch.full((3, 5, 256), -1e4).scatter(-1, labels, 0.0)
    actor.output_distribution_params = (perfect,)
    assert PriorPull(0.5).compute_loss(actor, batch, 15).item() == pytest.approx(0.0, abs=1e-6)


def test_prior_kl_is_the_policys_divergence_from_the_prior():
    logp = torch.log_softmax(torch.randn(3, 5, 8), -1)
    prior = torch.log_softmax(torch.randn(3, 5, 8), -1)
    actor = SimpleNamespace(output_distribution_params=(logp,))
    batch = SimpleNamespace(observations={"prior_logp": prior}, masks=None)
    want = torch.distributions.kl_divergence(
        torch.distributions.Categorical(logits=logp), torch.distributions.Categorical(logits=prior)
    ).mean()
    assert torch.allclose(PriorPull(0.0, 2.0).compute_loss(actor, batch, 15), 2 * want)
    same = SimpleNamespace(observations={"prior_logp": logp}, masks=None)
    assert PriorPull(0.0, 2.0).compute_loss(actor, same, 15).item() == pytest.approx(0.0, abs=1e-6)
    assert PriorPull(0.0, 0.0).compute_loss(actor, batch, 15).item() == 0.0  # terms at 0 are skipped


def test_kl_weight_decays_linearly_to_its_floor_or_stays_constant():
    cfg = SkillPPOConfig(kl_coef=1.0, kl_decay_iterations=100, kl_coef_min=0.2)
    assert kl_coef_at(0, cfg) == 1.0
    assert kl_coef_at(50, cfg) == pytest.approx(0.6)
    assert kl_coef_at(500, cfg) == pytest.approx(0.2)
    assert kl_coef_at(500, SkillPPOConfig(kl_coef=0.3)) == 0.3


@pytest.fixture(scope="module")
def tiny_primitive(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("prim")
    cfg = PrimitiveTrainConfig(out=str(out), teacher_iterations=1, student_iterations=1, save_every=1)
    cfg.task = ImitationConfig(num_envs=8, clips=("a1_walk",), sim=SimConfig(num_workers=0))
    cfg.ppo.num_steps_per_env = 4
    cfg.dagger.num_steps_per_env = 4
    cfg.dagger.batch_size = 16
    cfg.dagger.updates_per_iteration = 1
    cfg.dagger.buffer_size = 256
    train_primitive(cfg)
    return out / "student" / "student.pt"


def test_dagger_beta_falls_linearly_to_its_floor_and_stays():
    cfg = SkillPriorConfig(beta_iterations=100, beta_min=0.3)
    assert dagger_beta(0, cfg) == 1.0
    assert dagger_beta(50, cfg) == pytest.approx(0.5)
    assert dagger_beta(70, cfg) == pytest.approx(0.3)
    assert dagger_beta(1000, cfg) == pytest.approx(0.3)
    assert dagger_beta(1000, SkillPriorConfig(beta_min=0.0)) == 0.0
    assert dagger_beta(0, SkillPriorConfig(beta_iterations=0, beta_min=0.4)) == 0.4  # the floor at once


def test_tiny_skill_run_writes_prior_and_ppo_checkpoints(tiny_primitive: Path, tmp_path: Path):
    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), save_every=1)
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 2, 4, 1
    cfg.ppo.iterations, cfg.ppo.num_steps_per_env, cfg.ppo.num_mini_batches = 2, 4, 1
    res = train_skill(cfg)
    assert not res["stopped"]
    assert (tmp_path / "prior" / "prior.pt").is_file() and (tmp_path / "ppo" / "skill.pt").is_file()
    prior = torch.load(tmp_path / "prior" / "prior.pt", weights_only=False)["student_state_dict"]
    skill = torch.load(tmp_path / "ppo" / "skill.pt", weights_only=False)["actor_state_dict"]
    assert prior.keys() == skill.keys()  # PPO's actor is the prior's network, fine-tuned
    # The prior's observation normaliser learned from its rollouts (it stayed at identity once).
    assert prior["obs_normalizer._mean"].abs().sum() > 0 and not torch.allclose(
        prior["obs_normalizer._std"], torch.ones_like(prior["obs_normalizer._std"])
    )
    # both PPO iterations fall in the critic warm-up: the actor is the prior, its logits divided by T
    t = cfg.ppo.init_temperature
    assert torch.allclose(prior["head.weight"] / t, skill["head.weight"]) and torch.allclose(
        prior["head.bias"] / t, skill["head.bias"]
    )
    assert torch.equal(prior["fc.0.weight"], skill["fc.0.weight"])
    rows = (tmp_path / "ppo" / "progress.jsonl").read_text().splitlines()
    assert len(rows) == 2 and '"prior_ce"' in rows[0]
    assert train_skill(cfg, resume=True)["skill"] == res["skill"]  # finished runs resume to their result
    cfg.ppo.critic_warmup_iterations, cfg.stage = 0, "ppo"  # without warm-up PPO moves the actor at once
    train_skill(cfg)
    moved = torch.load(tmp_path / "ppo" / "skill.pt", weights_only=False)["actor_state_dict"]
    assert not torch.allclose(prior["head.weight"] / t, moved["head.weight"])


def test_ppo_with_a_kl_term_to_the_frozen_prior(tiny_primitive: Path, tmp_path: Path):
    import json

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    train_skill(cfg)
    cfg.stage, cfg.ppo.prior_coef, cfg.ppo.kl_coef, cfg.ppo.critic_warmup_iterations = "ppo", 0.0, 0.5, 1
    cfg.ppo.iterations, cfg.ppo.num_steps_per_env, cfg.ppo.num_mini_batches = 3, 4, 1
    train_skill(cfg)
    rows = [json.loads(r) for r in (tmp_path / "ppo" / "progress.jsonl").read_text().splitlines()]
    assert [r["kl_coef"] for r in rows] == [0.5, 0.5, 0.5]
    kls = [r["prior_kl"] for r in rows]
    # while the actor is frozen it is the sharpened prior: only the normaliser's drift separates them
    assert -1e-6 <= kls[0] < 0.05 and all(k >= -1e-6 for k in kls)
    assert kls[-1] > 0.0  # PPO moved the actor away from the prior
    cfg.ppo.kl_coef, cfg.ppo.kl_coef_min = 0.0, 0.1
    with pytest.raises(QuadinspectError, match="kl-coef-min needs"):
        train_skill(cfg)
    cfg.ppo.kl_coef, cfg.ppo.kl_coef_min = 0.5, 0.0
    with pytest.raises(QuadinspectError, match="needs the prior"):
        (tmp_path / "prior" / "prior.pt").unlink()
        for f in (tmp_path / "ppo").rglob("*.pt"):
            f.unlink()
        train_skill(cfg)


def test_ppo_can_start_from_another_skill_checkpoint(tiny_primitive: Path, tmp_path: Path):
    """--ppo.init-checkpoint: a PPO checkpoint's actor is taken as it is (no second sharpening), the
    critic warms up first, and the KL reference is that starting policy."""
    import json

    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1)
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    cfg.ppo.iterations, cfg.ppo.num_steps_per_env, cfg.ppo.num_mini_batches = 2, 4, 1
    cfg.ppo.critic_warmup_iterations = 0
    first = Path(train_skill(cfg)["skill"])
    cfg.out, cfg.stage = str(tmp_path / "b"), "ppo"  # no prior in b: only the checkpoint to start from
    cfg.ppo.init_checkpoint, cfg.ppo.critic_warmup_iterations, cfg.ppo.kl_coef = str(first), 2, 0.5
    second = Path(train_skill(cfg)["skill"])
    a = torch.load(first, weights_only=False)["actor_state_dict"]
    b = torch.load(second, weights_only=False)["actor_state_dict"]
    assert torch.equal(a["head.weight"], b["head.weight"]) and torch.equal(a["fc.0.weight"], b["fc.0.weight"])
    rows = [json.loads(r) for r in (tmp_path / "b" / "ppo" / "progress.jsonl").read_text().splitlines()]
    # the reference is the starting policy: only the actor's normaliser has moved (one tiny rollout)
    assert all(r["actor_frozen"] for r in rows) and -1e-6 <= rows[0]["prior_kl"] < 0.05
    cfg.out, cfg.ppo.init_checkpoint = str(tmp_path / "c"), str(tiny_primitive)
    with pytest.raises(QuadinspectError, match="not a skill checkpoint"):
        train_skill(cfg)


def test_prior_can_start_from_a_skill_checkpoint(tiny_primitive: Path, tmp_path: Path):
    """--prior.init-checkpoint: the DAgger student starts from that network's weights (a prior here; a
    PPO checkpoint's actor likewise), not from random ones; other weights (the primitive's VQ-VAE) are
    refused with the file's name."""
    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    first = Path(train_skill(cfg)["prior"])
    cfg.out, cfg.prior.init_checkpoint, cfg.prior.learning_rate = str(tmp_path / "b"), str(first), 0.0
    second = Path(train_skill(cfg)["prior"])
    a = torch.load(first, weights_only=False)["student_state_dict"]
    b = torch.load(second, weights_only=False)["student_state_dict"]
    assert torch.equal(a["head.weight"], b["head.weight"]) and torch.equal(a["fc.0.weight"], b["fc.0.weight"])
    cfg.out, cfg.prior.init_checkpoint = str(tmp_path / "c"), str(tiny_primitive)
    with pytest.raises(QuadinspectError, match="student.pt: its weights do not fit the skill network"):
        train_skill(cfg)


def test_a_bad_init_checkpoint_is_refused_before_the_run_folder_is_touched(tiny_primitive: Path, tmp_path: Path):
    """--prior.init-checkpoint naming a file with no skill weights is a clear error raised before the new
    stage clears the folder: the earlier run's prior and progress log are still there."""
    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    first = Path(train_skill(cfg)["prior"])
    log = first.parent / "progress.jsonl"
    before = (first.read_bytes(), log.read_text())
    bad = tmp_path / "not_a_skill.pt"
    torch.save({"kind": "something else", "weights": torch.zeros(3)}, bad)
    cfg.prior.init_checkpoint = str(bad)
    with pytest.raises(QuadinspectError, match="not_a_skill.pt: not a skill checkpoint"):
        train_skill(cfg)
    assert (first.read_bytes(), log.read_text()) == before


def test_a_skill_trained_on_one_primitive_is_refused_with_another(tiny_primitive: Path, tmp_path: Path):
    """Skill checkpoints record the primitive's fingerprint: continuing, evaluating or driving a mission
    with another primitive (whose code indices mean other motions) is a clear error naming the file."""
    from quadinspect.policies.primitive import load_primitive
    from quadinspect.rl.codebook_env import PRIMITIVE_KEY, check_primitive

    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    prior = Path(train_skill(cfg)["prior"])
    d = torch.load(prior, weights_only=False)
    tiny = load_primitive(tiny_primitive).fingerprint()
    assert d[PRIMITIVE_KEY] == tiny and tiny != load_primitive().fingerprint()
    check_primitive(d, (tiny,), prior)  # the same primitive passes
    # PPO from that prior on the shipped primitive
    cfg.out, cfg.primitive, cfg.stage = str(tmp_path / "b"), "", "ppo"
    cfg.ppo.init_checkpoint, cfg.ppo.iterations = str(prior), 1
    with pytest.raises(QuadinspectError, match=f"prior.pt: trained on the primitive with fingerprint {tiny}"):
        train_skill(cfg)


def test_a_finished_prior_continues_when_asked_for_more_iterations(tiny_primitive: Path, tmp_path: Path):
    import json

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    first = Path(train_skill(cfg)["prior"])
    assert train_skill(cfg, resume=True)["prior"] == str(first)  # nothing more to do
    cfg.prior.iterations = 2
    train_skill(cfg, resume=True)
    rows = [json.loads(r) for r in (tmp_path / "prior" / "progress.jsonl").read_text().splitlines()]
    assert [r["iter"] for r in rows] == [1, 2]
    assert torch.load(first, weights_only=False)["iter"] == 2


def test_polyak_update_moves_the_average_toward_the_model_and_copies_buffers():
    from quadinspect.rl.skill_prior import polyak_update

    avg, model = torch.nn.BatchNorm1d(3), torch.nn.BatchNorm1d(3)
    with torch.no_grad():
        avg.weight.fill_(1.0), model.weight.fill_(3.0)
        avg.running_mean.fill_(-1.0), model.running_mean.fill_(5.0)
    polyak_update(avg, model, 0.75)
    assert torch.allclose(avg.weight, torch.full((3,), 1.5))  # 0.75·1 + 0.25·3
    assert torch.equal(avg.running_mean, model.running_mean)  # statistics are copied, not averaged
    assert torch.equal(model.weight, torch.full((3,), 3.0))  # the model is untouched


def test_the_averaged_student_is_checkpointed_beside_it_and_resumes(tiny_primitive: Path, tmp_path: Path):
    """--prior.ema-decay: checkpoints keep the Polyak average beside the student; a resume continues both
    (the average from the average, the student from the student); eval's --policy average reads it."""
    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    start = Path(train_skill(cfg)["prior"])
    assert "average_state_dict" not in torch.load(start, weights_only=False)  # none kept by default
    w0 = torch.load(start, weights_only=False)["student_state_dict"]["head.weight"]
    cfg.out, cfg.prior.init_checkpoint, cfg.prior.ema_decay = str(tmp_path / "b"), str(start), 0.5
    final = Path(train_skill(cfg)["prior"])
    one = torch.load(final.parent / "checkpoints" / "model_1.pt", weights_only=False)
    online1, avg1 = one["student_state_dict"]["head.weight"], one["average_state_dict"]["head.weight"]
    assert not torch.allclose(online1, w0)  # the student learned
    assert torch.allclose(avg1, 0.5 * w0 + 0.5 * online1)
    assert torch.equal(torch.load(final, weights_only=False)["average_state_dict"]["head.weight"], avg1)
    cfg.prior.iterations = 2
    train_skill(cfg, resume=True)
    two = torch.load(final.parent / "checkpoints" / "model_2.pt", weights_only=False)
    online2 = two["student_state_dict"]["head.weight"]
    assert not torch.allclose(online2, online1)
    assert torch.allclose(two["average_state_dict"]["head.weight"], 0.5 * avg1 + 0.5 * online2)
    from quadinspect.policies.primitive import load_primitive
    from quadinspect.rl.codebook_env import CodebookEnv
    from quadinspect.rl.eval_skill import load_skill_policy
    from quadinspect.tasks.navigation import NavigationEnv

    env = CodebookEnv(NavigationEnv(cfg.task), load_primitive(str(tiny_primitive)))
    try:
        obs, ckpt = env.get_observations(), final.parent / "checkpoints" / "model_2.pt"
        for policy, key in (("prior", "student_state_dict"), ("average", "average_state_dict")):
            got = load_skill_policy(obs, ckpt, policy, env.primitive, "flat").state_dict()["head.weight"]
            assert torch.equal(got, two[key]["head.weight"]), policy
        with pytest.warns(UserWarning, match=r"model_2.pt: a flat skill run on holes"):
            load_skill_policy(obs, ckpt, "prior", env.primitive, "holes")
        with pytest.raises(
            QuadinspectError, match=r"model_1.pt: not a skill checkpoint \(none of \['average_state_dict'\]\)"
        ):
            load_skill_policy(
                obs,
                start.parent.parent.parent / "a" / "prior" / "checkpoints" / "model_1.pt",
                "average",
                env.primitive,
                "flat",
            )
    finally:
        env.close()


def test_an_envs_driver_is_drawn_per_episode_not_per_rollout(tiny_primitive: Path, tmp_path: Path):
    """driver_switch="episode": an env keeps its driver (teacher or student) across rollouts until its
    episode ends, so student-driven episodes are the student's alone."""
    from quadinspect.rl.skill_prior import _rollout, _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.task = NavigationConfig(num_envs=16, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.num_steps_per_env, cfg.prior.driver_switch = 3, "episode"
    p, *_ = _start(cfg, tmp_path / "prior", resume=False)
    try:
        obs = p.env.get_observations()
        obs, _ = _rollout(p, obs, 0.5)
        first = p.driven.clone()
        assert 0 < int(first.sum()) < 16  # both drivers present
        for _ in range(3):
            obs, _ = _rollout(p, obs, 0.5)
        running = p.env.env.episode_length_buf >= 4 * cfg.prior.num_steps_per_env  # never reset so far
        assert int(running.sum()) > 8
        assert torch.equal(p.driven[running], first[running])
    finally:
        p.env.close()


def test_a_stalled_student_driven_env_is_handed_to_the_teacher(tiny_primitive: Path, tmp_path: Path):
    """stall_handover_s: a student-driven env that stops getting nearer its target is driven by the
    teacher (its label is what the env receives) for stall_recover_s, then the student drives again."""
    from quadinspect.rl.skill_prior import _rollout, _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.task = NavigationConfig(num_envs=8, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.num_steps_per_env, cfg.prior.driver_switch = 6, "episode"
    p, *_ = _start(cfg, tmp_path / "prior", resume=False)
    dt = p.env.env.dt
    cfg.prior.stall_handover_s, cfg.prior.stall_progress_m, cfg.prior.stall_recover_s = 3 * dt, 100.0, 4 * dt
    from quadinspect.rl.skill_prior import _watch_stalls

    _watch_stalls(p)  # every env "stalls" (100 m of progress asked for) once its episode is 4 steps old
    real_act, real_step, seen = p.teacher.act_soft, p.env.step, []

    def act_soft(obs, env, temperature, scale="mean"):
        _, soft = real_act(obs, env, temperature, scale)
        return torch.full((env.num_envs,), 7, dtype=torch.long), soft  # the teacher's code: always 7

    def step(actions):
        seen.append((actions.reshape(-1).clone(), p.handover.clone()))
        return real_step(actions)

    p.teacher.act_soft, p.env.step = act_soft, step
    try:
        obs = p.env.get_observations()
        _, st = _rollout(p, obs, 0.0)  # β = 0: the student drives every env
        _, st2 = _rollout(p, obs, 0.0)
        assert st["handovers"] > 0
        for actions, handover in seen:
            assert torch.all(actions[handover > 0] == 7)  # handed over: the teacher's code
        handed = torch.stack([h for _, h in seen])  # [steps, envs]
        assert int(handed.max()) == 4  # stall_recover_s in steps
        student_codes = torch.stack([a for a, _ in seen])[handed == 0]
        assert bool((student_codes != 7).any())  # elsewhere the student's own codes
    finally:
        p.env.close()


def test_the_prior_labels_with_the_configured_label_scale(tiny_primitive: Path, tmp_path: Path):
    """prior.label_scale reaches the teacher's soft labels: the rollout's labels are those of
    soft_labels at that scale (median and mean differ on the same latents)."""
    from quadinspect.rl.motion_matching import soft_labels
    from quadinspect.rl.skill_prior import _rollout, _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.task = NavigationConfig(num_envs=8, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.num_steps_per_env, cfg.prior.label_scale = 2, "median"
    p, *_ = _start(cfg, tmp_path / "prior", resume=False)
    real_act, seen = p.teacher.act_soft, []

    def act_soft(obs, env, temperature, scale="mean"):
        idx, soft = real_act(obs, env, temperature, scale)
        z = p.teacher.last_latent
        seen.append((soft, soft_labels(z, p.teacher.net.codebook, temperature, "median"), scale))
        return idx, soft

    p.teacher.act_soft = act_soft
    try:
        _rollout(p, p.env.get_observations(), 0.5)
        assert seen and all(scale == "median" for *_, scale in seen)
        assert all(torch.allclose(soft, want) for soft, want, _ in seen)
    finally:
        p.env.close()


def test_drivers_take_turns_of_stint_s_staggered_across_envs(tiny_primitive: Path, tmp_path: Path):
    """driver_switch="stint": an env keeps its driver for stint_s (or until its episode ends), then a new
    one is drawn; the turns of different envs end at different steps."""
    from quadinspect.rl.skill_prior import _rollout, _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.task = NavigationConfig(num_envs=16, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.num_steps_per_env, cfg.prior.driver_switch = 4, "stint"
    p, *_ = _start(cfg, tmp_path / "prior", resume=False)
    cfg.prior.stint_s = 5 * p.env.env.dt
    real_step, seen = p.env.step, []

    def step(actions):
        seen.append((p.driven.clone(), p.stint_left.clone(), p.env.env.episode_length_buf.clone()))
        return real_step(actions)

    p.env.step = step
    try:
        obs = p.env.get_observations()
        for _ in range(5):
            obs, _ = _rollout(p, obs, 0.5)
        driven = torch.stack([d for d, _, _ in seen])  # [20 steps, 16 envs]
        left = torch.stack([s for _, s, _ in seen])
        age = torch.stack([a for _, _, a in seen])
        assert int(left.max()) <= 5 and int(left.min()) >= 1
        assert len(set(left[0].tolist())) > 1  # staggered: the first turns end at different steps
        for t in range(1, len(seen)):
            same_turn = (left[t] == left[t - 1] - 1) & (age[t] == age[t - 1] + 1)
            assert torch.equal(driven[t][same_turn], driven[t - 1][same_turn])  # a turn keeps its driver
            new_turn = left[t - 1] == 1
            assert torch.all(left[t][new_turn] == 5)  # after the last step of a turn, a full one starts
        switched = (driven[1:] != driven[:-1]).any(0)
        assert int(switched.sum()) > 2  # drivers are redrawn within episodes, unlike "episode"
        assert 0 < int(driven.float().mean(1).mul(16).min()) and int(driven.float().mean(1).mul(16).max()) < 16
    finally:
        p.env.close()


def test_stagger_desynchronises_episodes_without_updating_the_student(tiny_primitive: Path, tmp_path: Path):
    """stagger_s: the first episodes end at random ages up to stagger_s, the replay fills meanwhile, and
    the student's weights are not touched before the first iteration."""
    from quadinspect.rl.skill_prior import _stagger, _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.task = NavigationConfig(num_envs=16, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.num_steps_per_env = 4
    p, *_ = _start(cfg, tmp_path / "prior", resume=False)
    e = p.env.env
    cfg.prior.stagger_s = 10 * e.dt
    before = {k: v.clone() for k, v in p.student.state_dict().items() if "normalizer" not in k}
    try:
        assert int(e.episode_length_buf.max()) == 0  # a fresh batch: every episode at age 0
        _stagger(p, p.env.get_observations(), 0.5)
        age = e.episode_length_buf
        assert int(age.max()) < 12  # 12 steps rolled out: every first episode was cut by age 10
        assert len(set(age.tolist())) > 3  # and at different ages, so the new ones are out of step
        assert p.replay.filled == 3  # ceil(10 / 4) rollouts kept for the first update
        after = p.student.state_dict()
        assert all(torch.equal(v, after[k]) for k, v in before.items())
    finally:
        p.env.close()


def test_spin_weighted_labels_scale_each_steps_cross_entropy_by_its_weight():
    from quadinspect.rl.skill_prior import spin_weighted

    g = torch.Generator().manual_seed(0)
    logits = torch.randn(4, 8, generator=g)
    q = torch.softmax(torch.randn(4, 8, generator=g), -1)
    spinning = torch.tensor([True, False, False, False])
    wq = spin_weighted(q, spinning, 5.0)
    w = torch.tensor([5.0, 1.0, 1.0, 1.0]) / 2.0  # mean weight 2
    ce = -(q * torch.log_softmax(logits, -1)).sum(-1)
    assert torch.allclose(wq.sum(-1), w)
    assert torch.allclose(-(wq * torch.log_softmax(logits, -1)).sum(-1), w * ce)
    # the batch loss is the weighted mean: the spinning step counts five times as much as any other
    assert torch.allclose(F.cross_entropy(logits, wq), (w * ce).mean())
    assert torch.equal(spin_weighted(q, torch.zeros(4, dtype=torch.bool), 5.0), q)


def test_spin_weight_needs_soft_labels(tiny_primitive: Path, tmp_path: Path):
    from quadinspect.rl.skill_prior import _start

    cfg = SkillTrainConfig(out=str(tmp_path), primitive=str(tiny_primitive), stage="prior")
    cfg.prior.spin_label_weight, cfg.prior.label_temperature = 3.0, 0.0
    with pytest.raises(QuadinspectError, match="spin_label_weight"):
        _start(cfg, tmp_path / "prior", resume=False)


def test_target_features_warm_start_learns_the_new_columns_and_resumes(tiny_primitive: Path, tmp_path: Path):
    """--prior.target-features from a checkpoint without them: the columns start at zero, DAgger moves
    them (they are in the optimiser), the checkpoint keeps them, and a resume without the flag goes on
    with them (they come with the weights)."""
    from quadinspect.policies.skill import TARGET_FEATURE_KEY

    cfg = SkillTrainConfig(out=str(tmp_path / "a"), primitive=str(tiny_primitive), save_every=1, stage="prior")
    cfg.task = NavigationConfig(num_envs=4, sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg.prior.iterations, cfg.prior.num_steps_per_env, cfg.prior.epochs = 1, 4, 1
    first = Path(train_skill(cfg)["prior"])
    assert TARGET_FEATURE_KEY not in torch.load(first, weights_only=False)["student_state_dict"]
    cfg.out, cfg.prior.init_checkpoint, cfg.prior.target_features = str(tmp_path / "b"), str(first), True
    second = Path(train_skill(cfg)["prior"])
    d = torch.load(second.parent / "checkpoints" / "model_1.pt", weights_only=False)
    w = d["student_state_dict"][TARGET_FEATURE_KEY]
    assert w.shape == (256, 3) and w.abs().sum() > 0
    # the new columns learn in their own group, at their own rate
    assert [g["lr"] for g in d["optimizer_state_dict"]["param_groups"]] == [cfg.prior.learning_rate, 1e-3]
    cfg.prior.target_features, cfg.prior.iterations = False, 2
    with pytest.warns(UserWarning, match=r"prior\.target_features: True → False"):  # the resume says so
        train_skill(cfg, resume=True)
    d = torch.load(second, weights_only=False)
    assert d["iter"] == 2 and not torch.equal(d["student_state_dict"][TARGET_FEATURE_KEY], w)


def test_any_primitive_decodes_a_skill_through_a_primitive_it_was_not_trained_on(tiny_primitive: Path):
    """``eval skill --any-primitive``: the measurement of a skill through another vocabulary runs where
    the plain evaluation refuses it."""
    from quadinspect.rl.eval_skill import SkillEvalConfig, evaluate_skill

    task = NavigationConfig(scenario="flat", sim=SimConfig(num_workers=0, foot_friction_range=(0.2, 0.7)))
    cfg = SkillEvalConfig(trials=1, parallel=1, seed=3)
    with pytest.raises(QuadinspectError, match="trained on the primitive with fingerprint"):
        evaluate_skill(task, cfg, None, str(tiny_primitive), "skill")
    cfg.any_primitive = True
    doc, _ = evaluate_skill(task, cfg, None, str(tiny_primitive), "skill")
    assert doc["trials"] == 1 and len(doc["per_trial"]) == 1
