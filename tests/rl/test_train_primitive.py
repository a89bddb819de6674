"""Primitive training: a tiny real run, exact resume, the frozen API, evaluation schema, bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from quadinspect.cli import main
from quadinspect.errors import QuadinspectError
from quadinspect.policies.primitive import load_primitive, load_vqvae
from quadinspect.rl.evaluate import EvalConfig, evaluate, vqvae_policy
from quadinspect.rl.primitive import PrimitiveTrainConfig, train_primitive, train_teacher
from quadinspect.rl.runlog import StopFlag
from quadinspect.sim.config import SimConfig
from quadinspect.tasks.imitation import ImitationConfig

CLIPS = ("a1_walk", "a1_jump")


def _cfg(out: Path, teacher: int = 4, student: int = 4, save_every: int = 2) -> PrimitiveTrainConfig:
    cfg = PrimitiveTrainConfig(
        out=str(out), teacher_iterations=teacher, student_iterations=student, save_every=save_every
    )
    cfg.task = ImitationConfig(num_envs=16, clips=CLIPS, sim=SimConfig(num_workers=0))
    cfg.ppo.num_steps_per_env = 8
    cfg.dagger.num_steps_per_env = 8
    cfg.dagger.batch_size = 128
    cfg.dagger.updates_per_iteration = 4
    cfg.dagger.buffer_size = 4096
    return cfg


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("prim")
    summary = train_primitive(_cfg(out))
    assert not summary["stopped"]
    return out


def test_tiny_training_writes_a_loadable_primitive_and_logs(tiny_run: Path):
    ckpt = tiny_run / "student" / "student.pt"
    net, meta = load_vqvae(ckpt)
    assert meta["clip_names"] == list(CLIPS)
    assert set(meta["obs_layout"]) == {"proprio", "reference", "privileged"}
    assert (tiny_run / "config.yaml").is_file()
    rows = [json.loads(x) for x in (tiny_run / "teacher" / "progress.jsonl").read_text().splitlines()]
    assert [r["iter"] for r in rows] == [1, 2, 3, 4]
    assert any(p.name.startswith("events") for p in (tiny_run / "teacher" / "tb").iterdir())
    assert sorted(p.name for p in (tiny_run / "teacher" / "checkpoints").iterdir()) == ["model_2.pt", "model_4.pt"]


def test_frozen_primitive_decodes_without_gradient_and_guards_its_codebook(tiny_run: Path):
    prim = load_primitive(tiny_run / "student" / "student.pt")
    proprio = torch.randn(3, prim.proprio_dim)
    idx = torch.tensor([0, 17, 255])
    a = prim.decode(idx, proprio)
    assert a.shape == (3, 12) and not a.requires_grad
    assert torch.allclose(a, prim.decode(prim.codebook[idx], proprio))  # index and vector give the same action
    cb = prim.codebook
    cb += 100.0  # a caller's copy: the primitive's own vocabulary is untouched
    assert torch.allclose(prim.decode(idx, proprio), a)
    assert all(not p.requires_grad for p in prim._net.parameters())
    with pytest.raises(ValueError, match="code indices"):
        prim.decode(torch.tensor([256]), proprio[:1])
    q = torch.zeros(3, 12)
    assert torch.allclose(prim.joint_targets(idx, proprio, q), prim.action_scale * a)


def test_resume_equals_an_uninterrupted_run(tmp_path: Path):
    torch.set_num_threads(1)
    straight = _cfg(tmp_path / "a", teacher=4, save_every=2)
    flag = StopFlag()
    try:
        train_teacher(straight, resume=False, stop=flag)
        interrupted = _cfg(tmp_path / "b", teacher=4, save_every=2)
        flag.requested = 1  # a SIGTERM arrived: the run stops at its next checkpoint (iteration 2)
        train_teacher(interrupted, resume=False, stop=flag)
        assert not (tmp_path / "b" / "teacher" / "teacher.pt").exists()
        flag.requested = 0
        train_teacher(interrupted, resume=True, stop=flag)
        # a finished 2-iteration run continued to 4 with --resume is the same run as well
        short = _cfg(tmp_path / "c", teacher=2, save_every=2)
        train_teacher(short, resume=False, stop=flag)
        train_teacher(_cfg(tmp_path / "c", teacher=4, save_every=2), resume=True, stop=flag)
    finally:
        flag.restore()

    def actor(run: str) -> dict:
        return torch.load(tmp_path / run / "teacher" / "teacher.pt", weights_only=False)["actor_state_dict"]

    a, b, c = actor("a"), actor("b"), actor("c")
    assert a.keys() == b.keys() == c.keys()
    assert all(torch.equal(a[k], b[k]) and torch.equal(a[k], c[k]) for k in a)


def test_eval_json_schema_on_a_tiny_primitive(tiny_run: Path):
    net, meta = load_vqvae(tiny_run / "student" / "student.pt")
    task = ImitationConfig(clips=CLIPS, sim=SimConfig(num_workers=0))
    doc, raw = evaluate(
        vqvae_policy(net), task, EvalConfig(episodes_per_clip=2, tsne=False, max_seconds=2.0), num_codes=256
    )
    assert set(doc) >= {"clips", "codes_in_use", "episodes"}
    assert doc["episodes"] == 4 and set(doc["clips"]) == set(CLIPS)
    keys = {
        "gait",
        "completion",
        "fall_rate",
        "joint_error_rad",
        "root_pos_error_m",
        "root_vel_error_mps",
        "toe_error_m",
    }
    for c in doc["clips"].values():
        assert keys <= set(c)
        assert 0.0 <= c["completion"] <= 1.0 and 0.0 <= c["fall_rate"] <= 1.0
        assert c["joint_error_rad"] >= 0.0
    assert 1 <= doc["codes_in_use"] <= 256
    assert raw["feet"].shape[0] == 4


@pytest.mark.parametrize("content", [b"", b"not a checkpoint at all", None])
def test_bad_checkpoint_is_a_one_line_error_naming_the_file(tmp_path: Path, capsys, content):
    bad = tmp_path / "prim.pt"
    if content is not None:
        bad.write_bytes(content)
    rc = main(["eval", "primitive", "--checkpoint", str(bad), "--out", str(tmp_path / "e")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and str(bad) in err and len(err.splitlines()) == 1


def test_a_foreign_torch_file_is_rejected(tmp_path: Path):
    f = tmp_path / "other.pt"
    torch.save({"actor_state_dict": {}}, f)
    with pytest.raises(QuadinspectError, match="other.pt"):
        load_vqvae(f)


def test_student_can_start_from_an_existing_primitive(tiny_run: Path, tmp_path: Path):
    """--student-init: a fresh DAgger run starts from that primitive's VQ-VAE (with the learning rate at
    0 its decoder is still that one after an iteration); a file that is not a primitive is refused."""
    from quadinspect.rl.student import train_student

    init = tiny_run / "student" / "student.pt"
    teacher = tiny_run / "teacher" / "teacher.pt"
    cfg = _cfg(tmp_path / "warm", student=1)
    cfg.student_init, cfg.dagger.learning_rate = str(init), 0.0
    flag = StopFlag()
    try:
        out = train_student(cfg, teacher, resume=False, stop=flag)
        cold = _cfg(tmp_path / "cold", student=1)
        cold.dagger.learning_rate = 0.0
        fresh = train_student(cold, teacher, resume=False, stop=flag)
        cfg = _cfg(tmp_path / "bad", student=1)
        cfg.student_init = str(teacher)
        with pytest.raises(QuadinspectError, match="teacher.pt"):
            train_student(cfg, teacher, resume=False, stop=flag)
    finally:
        flag.restore()

    def decoder(path) -> dict:
        d = torch.load(path, weights_only=False)["student_state_dict"]
        return {k: v for k, v in d.items() if k.startswith("decoder")}

    a, b, c = decoder(init), decoder(out), decoder(fresh)
    assert a and all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def _anchor_file(init: Path, path: Path, n: int = 512) -> Path:
    """A hand-made anchor for ``init``: random codes at random proprioception, decoded by ``init``."""
    import numpy as np

    from quadinspect.policies.primitive import load_primitive

    prim = load_primitive(init)
    gen = torch.Generator().manual_seed(5)
    codes = torch.randint(prim.num_codes, (n,), generator=gen)
    proprio = torch.randn(n, prim.proprio_dim, generator=gen) * 0.3
    np.savez(
        path,
        codes=codes.numpy(),
        proprio=proprio.numpy(),
        actions=prim.decode(codes, proprio).numpy(),
        fingerprint=np.array(prim.fingerprint()),
    )
    return path


def _anchor_error(checkpoint: Path, anchor: Path) -> float:
    import numpy as np

    from quadinspect.policies.primitive import load_primitive

    prim, z = load_primitive(checkpoint), np.load(anchor)
    pred = prim.decode(torch.as_tensor(z["codes"]), torch.as_tensor(z["proprio"]))
    return float((pred - torch.as_tensor(z["actions"])).square().mean())


def test_a_frozen_codebook_stays_the_init_ones_while_encoder_and_decoder_learn(tiny_run: Path, tmp_path: Path):
    """--dagger.freeze-codebook: a fine-tune from --student-init keeps every code vector bit-identical
    (the skills' vocabulary) while the decoder moves; without it the EMA moves the codebook. With
    --dagger.anchor the decoder stays closer to its init's actions on the anchor states, and only that
    run declares the init's codes its own (the code lineage)."""
    from quadinspect.rl.student import train_student

    init = tiny_run / "student" / "student.pt"
    teacher = tiny_run / "teacher" / "teacher.pt"
    anchor = _anchor_file(init, tmp_path / "anchor.npz")
    flag = StopFlag()
    outs, paths = {}, {}
    try:
        for name, frozen, anchored in (("frozen", True, False), ("free", False, False), ("anchored", True, True)):
            cfg = _cfg(tmp_path / name, student=2)
            cfg.student_init, cfg.dagger.freeze_codebook = str(init), frozen
            cfg.dagger.learning_rate = 3e-3  # a visible move of the decoder in 2 iterations
            if anchored:
                cfg.dagger.anchor, cfg.dagger.anchor_weight = str(anchor), 10.0
            paths[name] = train_student(cfg, teacher, resume=False, stop=flag)
            outs[name] = torch.load(paths[name], weights_only=False)
    finally:
        flag.restore()
    assert _anchor_error(paths["anchored"], anchor) < 0.5 * _anchor_error(paths["frozen"], anchor)
    outs[True], outs[False] = outs["frozen"], outs["free"]
    start = torch.load(init, weights_only=False)["student_state_dict"]
    frozen, free = outs[True]["student_state_dict"], outs[False]["student_state_dict"]
    assert torch.equal(frozen["codebook"], start["codebook"])
    assert not torch.equal(free["codebook"], start["codebook"])
    dec = [k for k in start if k.startswith("decoder") and k.endswith("weight")]
    assert dec and not all(torch.equal(frozen[k], start[k]) for k in dec)
    # the frozen one declares its codes those of its init: skills trained on the init decode through it
    from quadinspect.policies.primitive import CODE_LINEAGE_KEY, code_fingerprints, load_vqvae
    from quadinspect.rl.codebook_env import PRIMITIVE_KEY, check_primitive

    init_fp = code_fingerprints(*load_vqvae(init))
    assert outs["anchored"][CODE_LINEAGE_KEY] == list(init_fp)
    assert outs[True][CODE_LINEAGE_KEY] == [] and outs[False][CODE_LINEAGE_KEY] == []
    tuned = code_fingerprints(*load_vqvae(paths["anchored"]))
    free_fp = code_fingerprints(*load_vqvae(paths["frozen"]))
    assert tuned[0] != init_fp[0] and tuned[1:] == init_fp
    skill = {PRIMITIVE_KEY: init_fp[0]}
    check_primitive(skill, tuned, "skill.pt")  # accepted through the lineage
    with pytest.raises(QuadinspectError, match="fingerprint"):
        check_primitive(skill, free_fp, "skill.pt")  # frozen codebook, decoder not anchored: refused


def _assert_refused_before_start(tiny_run: Path, tmp_path: Path, field: str, cases) -> None:
    """Each (anchor file, frozen codebook, error text) of ``cases`` set as ``cfg.dagger.<field>`` is
    refused with that text before the student's run folder exists."""
    from quadinspect.rl.student import train_student

    init, teacher = tiny_run / "student" / "student.pt", tiny_run / "teacher" / "teacher.pt"
    flag = StopFlag()
    try:
        for anchor, frozen, match in cases:
            cfg = _cfg(tmp_path / "run", student=1)
            cfg.student_init, cfg.dagger.freeze_codebook = str(init), frozen
            setattr(cfg.dagger, field, str(anchor))
            with pytest.raises(QuadinspectError, match=match):
                train_student(cfg, teacher, resume=False, stop=flag)
            assert not (tmp_path / "run" / "student").exists()
    finally:
        flag.restore()


def test_a_bad_anchor_is_refused_before_the_student_run_starts(tiny_run: Path, tmp_path: Path):
    good = _anchor_file(tiny_run / "student" / "student.pt", tmp_path / "anchor.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    cases = (
        (good, False, "freeze-codebook"),
        (tmp_path / "missing.npz", True, "no such file"),
        (tmp_path / "junk.npz", True, "not an anchor file"),
    )
    _assert_refused_before_start(tiny_run, tmp_path, "anchor", cases)


def test_a_frozen_encoder_stays_the_init_one_while_the_decoder_learns(tiny_run: Path, tmp_path: Path):
    """--dagger.freeze-encoder: a fine-tune from --student-init keeps every encoder weight bit-identical
    (the codes the skill teachers pick) while the decoder moves; it is refused without an init."""
    from quadinspect.rl.student import train_student

    init = tiny_run / "student" / "student.pt"
    teacher = tiny_run / "teacher" / "teacher.pt"
    flag = StopFlag()
    try:
        cfg = _cfg(tmp_path / "run", student=2)
        cfg.student_init, cfg.dagger.freeze_codebook, cfg.dagger.freeze_encoder = str(init), True, True
        cfg.dagger.learning_rate = 3e-3
        out = torch.load(train_student(cfg, teacher, resume=False, stop=flag), weights_only=False)
        bare = _cfg(tmp_path / "bare", student=1)
        bare.dagger.freeze_encoder = True
        with pytest.raises(QuadinspectError, match="freeze-encoder"):
            train_student(bare, teacher, resume=False, stop=flag)
    finally:
        flag.restore()
    start, tuned = torch.load(init, weights_only=False)["student_state_dict"], out["student_state_dict"]
    enc = [k for k in start if k.startswith("encoder")]
    dec = [k for k in start if k.startswith("decoder") and k.endswith("weight")]
    assert enc and all(torch.equal(tuned[k], start[k]) for k in enc)
    assert dec and not all(torch.equal(tuned[k], start[k]) for k in dec)


def _encoder_anchor_file(init: Path, path: Path, n: int = 512, fingerprint: str | None = None) -> Path:
    """A hand-made encoder anchor for ``init``: random inputs, the latents ``init``'s encoder gives them."""
    import numpy as np

    net, _ = load_vqvae(init)
    gen = torch.Generator().manual_seed(6)
    proprio = torch.randn(n, net.proprio_dim, generator=gen) * 0.3
    reference = torch.randn(n, net.reference_dim, generator=gen) * 0.3
    with torch.no_grad():
        latents = net.encode(proprio, reference)
    fp = fingerprint or load_primitive(init).fingerprint()
    np.savez(
        path, proprio=proprio.numpy(), reference=reference.numpy(), latents=latents.numpy(), fingerprint=np.array(fp)
    )
    return path


def _encoder_anchor_error(checkpoint: Path, anchor: Path) -> float:
    import numpy as np

    net, _ = load_vqvae(checkpoint)
    z = np.load(anchor)
    with torch.no_grad():
        lat = net.encode(torch.as_tensor(z["proprio"]), torch.as_tensor(z["reference"]))
    return float((lat - torch.as_tensor(z["latents"])).square().mean())


def test_an_encoder_anchor_holds_the_init_latents_where_the_teachers_go(tiny_run: Path, tmp_path: Path):
    """--dagger.encoder-anchor: the fine-tuned encoder stays far nearer its init's latents on the anchor
    inputs than the same fine-tune without it, while it still learns (its weights move)."""
    from quadinspect.rl.student import train_student

    init = tiny_run / "student" / "student.pt"
    teacher = tiny_run / "teacher" / "teacher.pt"
    anchor = _encoder_anchor_file(init, tmp_path / "enc.npz")
    flag, paths = StopFlag(), {}
    try:
        for name, anchored in (("free", False), ("anchored", True)):
            cfg = _cfg(tmp_path / name, student=2)
            cfg.student_init, cfg.dagger.freeze_codebook = str(init), True
            cfg.dagger.learning_rate = 3e-3
            if anchored:
                cfg.dagger.encoder_anchor, cfg.dagger.encoder_anchor_weight = str(anchor), 10.0
            paths[name] = train_student(cfg, teacher, resume=False, stop=flag)
    finally:
        flag.restore()
    assert _encoder_anchor_error(paths["anchored"], anchor) < 0.5 * _encoder_anchor_error(paths["free"], anchor)
    start = torch.load(init, weights_only=False)["student_state_dict"]
    tuned = torch.load(paths["anchored"], weights_only=False)["student_state_dict"]
    assert not all(torch.equal(tuned[k], start[k]) for k in start if k.startswith("encoder"))
    rows = [json.loads(x) for x in (tmp_path / "anchored" / "student" / "progress.jsonl").read_text().splitlines()]
    assert all("loss_encoder_anchor" in r for r in rows)


def test_a_bad_encoder_anchor_is_refused_before_the_student_run_starts(tiny_run: Path, tmp_path: Path):
    init = tiny_run / "student" / "student.pt"
    good = _encoder_anchor_file(init, tmp_path / "enc.npz")
    alien = _encoder_anchor_file(init, tmp_path / "alien.npz", fingerprint="0123456789abcdef")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    cases = (
        (good, False, "freeze-codebook"),
        (tmp_path / "missing.npz", True, "no such file"),
        (tmp_path / "junk.npz", True, "not an encoder-anchor file"),
        (alien, True, "does not keep"),
    )
    _assert_refused_before_start(tiny_run, tmp_path, "encoder_anchor", cases)


class _Constant(torch.nn.Module):
    def __init__(self, value: float):
        super().__init__()
        self.value = value

    def forward(self, obs) -> torch.Tensor:
        return torch.full((obs["proprio"].shape[0], 12), self.value)


def test_a_routed_teacher_labels_each_env_by_the_teacher_of_its_clip():
    from quadinspect.rl.student import ClipRoutedTeacher
    from quadinspect.tasks.imitation import ImitationEnv

    env = ImitationEnv(ImitationConfig(num_envs=4, clips=CLIPS, sim=SimConfig(num_workers=0)))
    try:
        routed = ClipRoutedTeacher(_Constant(0.0), _Constant(1.0), env, ("a1_jump",))
        jump = env.ref.names.index("a1_jump")
        env.clip[:] = torch.tensor([jump, 1 - jump, jump, 1 - jump])
        action = routed(env.get_observations())
        assert action[:, 0].tolist() == [1.0, 0.0, 1.0, 0.0]
        env.clip[:] = 1 - jump  # no env on the second teacher's clips
        assert (routed(env.get_observations()) == 0.0).all()
        for bad in ((), ("a1_moonwalk",)):
            with pytest.raises(QuadinspectError, match="second-teacher-clips"):
                ClipRoutedTeacher(_Constant(0.0), _Constant(1.0), env, bad)
    finally:
        env.close()


def test_second_teacher_clips_without_a_second_teacher_are_refused(tiny_run: Path, tmp_path: Path):
    from quadinspect.rl.student import train_student

    cfg = _cfg(tmp_path / "routed", student=1)
    cfg.dagger.second_teacher_clips = ("a1_jump",)
    flag = StopFlag()
    try:
        with pytest.raises(QuadinspectError, match="needs --dagger.second-teacher"):
            train_student(cfg, tiny_run / "teacher" / "teacher.pt", resume=False, stop=flag)
        cfg.dagger.second_teacher = str(tiny_run / "teacher" / "teacher.pt")
        assert train_student(cfg, tiny_run / "teacher" / "teacher.pt", resume=False, stop=flag) is not None
    finally:
        flag.restore()


def _library_files(*names: str) -> list[str]:
    from quadinspect.motion.library import library_dir

    return [str(library_dir() / f"{n}.npz") for n in names]


def test_a_teacher_is_evaluated_like_a_primitive_without_codes(tiny_run: Path, tmp_path: Path):
    """``eval primitive --teacher``: the PPO teacher on the same episodes, eval.json marked as a
    teacher's, no codes and so no codebook figure."""
    out = tmp_path / "t"
    rc = main(
        ["eval", "primitive", "--teacher", str(tiny_run / "teacher" / "teacher.pt"), "--out", str(out)]
        + ["--clip", *_library_files("a1_walk")]
        + ["--episodes-per-clip", "2", "--max-seconds", "0.5", "--no-tsne"]
    )
    assert rc == 0
    doc = json.loads((out / "eval.json").read_text())
    assert doc["policy"] == "teacher" and doc["codes_in_use"] == 0 and doc["episodes"] == 2
    assert set(doc["clips"]) == {"a1_walk"}
    assert (out / "per_clip.png").is_file() and not (out / "codebook_usage.png").exists()


@pytest.mark.parametrize("which", ["both", "primitive_as_teacher"])
def test_bad_teacher_arguments_are_one_line_errors(tiny_run: Path, tmp_path: Path, capsys, which):
    teacher, student = tiny_run / "teacher" / "teacher.pt", tiny_run / "student" / "student.pt"
    args = ["--teacher", str(teacher), "--checkpoint", str(student)] if which == "both" else ["--teacher", str(student)]
    rc = main(["eval", "primitive", *args, "--out", str(tmp_path / "e"), "--clip", *_library_files("a1_walk")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert ("not both" in err) if which == "both" else (str(student) in err and "actor_state_dict" in err)


def test_the_teacher_acts_on_the_reference_and_the_student_on_the_current_pose():
    """``base_pose``: what a teacher's (reference) and a student's (current) action is a residual on;
    ``targets_to_actions`` inverts it (the DAgger label of a teacher's targets)."""
    from quadinspect.tasks.imitation import ImitationEnv

    env = ImitationEnv(ImitationConfig(num_envs=3, clips=CLIPS, sim=SimConfig(num_workers=0), start_uniform=True))
    try:
        env.step_targets(env.joint_pos.clone())  # off the reset pose: current and reference differ
        ref_next = env.ref.joint_pos[env._row(env.frame + 1)]
        assert torch.equal(env.base_pose("reference"), ref_next)
        assert torch.equal(env.base_pose("current"), env.joint_pos)
        assert not torch.allclose(ref_next, env.joint_pos)
        a = torch.randn(3, 12)
        targets = env.base_pose("reference") + env.cfg.action_scale * a
        assert torch.allclose(env.targets_to_actions(targets, "reference"), a, atol=1e-5)
        current = env.targets_to_actions(targets, "current")
        assert torch.allclose(env.joint_pos + env.cfg.action_scale * current, targets, atol=1e-5)
    finally:
        env.close()


def test_a_third_teacher_takes_its_clips_and_leaves_the_others_routed_as_before():
    from quadinspect.rl.student import ClipRoutedTeacher
    from quadinspect.tasks.imitation import ImitationEnv

    clips = ("a1_walk", "a1_jump", "a1_run")
    env = ImitationEnv(ImitationConfig(num_envs=3, clips=clips, sim=SimConfig(num_workers=0)))
    try:
        pair = ClipRoutedTeacher(_Constant(0.0), _Constant(1.0), env, ("a1_jump",))
        three = ClipRoutedTeacher(pair, _Constant(2.0), env, ("a1_run",), "--dagger.third-teacher-clips")
        env.clip[:] = torch.tensor([env.ref.names.index(n) for n in clips])
        assert three(env.get_observations())[:, 0].tolist() == [0.0, 1.0, 2.0]
        with pytest.raises(QuadinspectError, match="third-teacher-clips"):
            ClipRoutedTeacher(pair, _Constant(2.0), env, ("a1_moonwalk",), "--dagger.third-teacher-clips")
    finally:
        env.close()


def test_third_teacher_clips_are_checked_before_the_run(tiny_run: Path, tmp_path: Path):
    from quadinspect.rl.student import train_student

    teacher = str(tiny_run / "teacher" / "teacher.pt")
    flag = StopFlag()
    try:
        cfg = _cfg(tmp_path / "a", student=1)
        cfg.dagger.third_teacher_clips = ("a1_jump",)
        with pytest.raises(QuadinspectError, match="needs --dagger.third-teacher"):
            train_student(cfg, tiny_run / "teacher" / "teacher.pt", resume=False, stop=flag)
        cfg = _cfg(tmp_path / "b", student=1)
        cfg.dagger.second_teacher, cfg.dagger.second_teacher_clips = teacher, ("a1_jump",)
        cfg.dagger.third_teacher, cfg.dagger.third_teacher_clips = teacher, ("a1_jump",)
        with pytest.raises(QuadinspectError, match="second teacher's already"):
            train_student(cfg, tiny_run / "teacher" / "teacher.pt", resume=False, stop=flag)
    finally:
        flag.restore()
