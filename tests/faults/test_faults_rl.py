"""Learning stages (train / eval / export / play primitive, train / eval skill) under missing and
corrupt checkpoints, and a training run killed while it writes a checkpoint."""

from __future__ import annotations

import shutil
import signal
from pathlib import Path

import pytest
import torch
from faults_harness import assert_clean_error, cli, leftovers, run_killed, snapshot

from quadinspect.policies.primitive import shipped_primitive_path
from quadinspect.rl.checkpoint import load_checkpoint, newest_checkpoint, save_checkpoint

TINY_PRIMITIVE = ["--teacher-iterations", "3", "--student-iterations", "1", "--save-every", "1",
                  "--task.num-envs", "8", "--task.clips", "a1_walk", "--task.sim.num-workers", "0",
                  "--ppo.num-steps-per-env", "4"]  # fmt: skip


def _bad_checkpoint(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / f"{kind}.pt"
    if kind == "missing":
        return p
    if kind == "garbage":
        p.write_bytes(b"\x00not a checkpoint at all")
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "truncated":
        data = shipped_primitive_path().read_bytes()
        p.write_bytes(data[: len(data) // 2])
    elif kind == "tensor":
        torch.save(torch.zeros(3), p)
    elif kind == "foreign_dict":
        torch.save({"actor_state_dict": {}}, p)
    elif kind == "directory":
        p.mkdir()
    return p


KINDS = ["missing", "garbage", "empty", "truncated", "tensor", "foreign_dict", "directory"]
COMMANDS = {
    "eval primitive": lambda ck, out: ["eval", "primitive", "--checkpoint", ck, "--out", out],
    "export primitive": lambda ck, out: ["export", "primitive", "--checkpoint", ck, "--out", out],
    "play primitive": lambda ck, out: ["play", "primitive", "--clip", "a1_walk", "--checkpoint", ck, "--out", out],
    "eval skill": lambda ck, out: ["eval", "skill", "flat", "--checkpoint", ck, "--out", out],
    "eval skill --primitive": lambda ck, out: [
        "eval",
        "skill",
        "flat",
        "--policy",
        "teacher",
        "--primitive",
        ck,
        "--out",
        out,
    ],  # fmt: skip
}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("command", list(COMMANDS))
def test_missing_or_corrupt_checkpoints_are_a_clean_error(command, kind, tmp_path, capsys):
    ck = _bad_checkpoint(tmp_path, kind)
    out = tmp_path / "out"
    rc, o, err = cli(COMMANDS[command](ck, out), capsys)
    assert_clean_error(rc, err, ck.name)
    assert not out.exists() or snapshot(out) == {}


def test_export_parity_failure_leaves_the_previous_export(tmp_path, capsys):
    out = tmp_path / "exp"
    out.mkdir()
    (out / "metadata.json").write_text('{"old": true}\n')
    before = snapshot(out)
    rc, o, err = cli(["export", "primitive", "--out", out, "--atol", "-1"], capsys)  # no parity can pass
    assert rc == 2 and "Traceback" not in err
    assert snapshot(out) == before and leftovers(tmp_path) == []


@pytest.mark.parametrize("file", ["teacher/teacher.pt", "teacher/checkpoints/model_2.pt"])
def test_resume_on_a_corrupt_primitive_checkpoint_is_a_clean_error(file, tmp_path, capsys):
    run = tmp_path / "run"
    (run / file).parent.mkdir(parents=True)
    (run / file).write_bytes(b"PK\x03\x04 half a zip")
    rc, o, err = cli(["train", "primitive", "--out", run, "--resume", *TINY_PRIMITIVE], capsys)
    assert_clean_error(rc, err, Path(file).name, "not a readable checkpoint")
    assert (run / file).read_bytes() == b"PK\x03\x04 half a zip"  # left for the user to inspect


@pytest.mark.parametrize("file", ["prior/prior.pt", "prior/checkpoints/model_1.pt"])
def test_resume_on_a_corrupt_skill_checkpoint_is_a_clean_error(file, tmp_path, capsys):
    run = tmp_path / "run"
    (run / file).parent.mkdir(parents=True)
    (run / file).write_bytes(b"garbage")
    rc, o, err = cli(["train", "skill", "flat", "--out", run, "--resume", "--task.num-envs", "2",
                      "--task.sim.num-workers", "0", "--prior.iterations", "2"], capsys)  # fmt: skip
    assert_clean_error(rc, err, Path(file).name)


def test_train_skill_with_a_missing_primitive(tmp_path, capsys):
    rc, o, err = cli(["train", "skill", "flat", "--out", tmp_path / "run", "--primitive", tmp_path / "no.pt"], capsys)
    assert_clean_error(rc, err, "no.pt")


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--teacher-iterations", "0"], "iterations"), (["--save-every", "0"], "--save-every"),
     (["--task.clips", "no_such_clip"], "no_such_clip")],
)  # fmt: skip
def test_train_primitive_refuses_bad_settings_before_work(args, needle, tmp_path, capsys):
    rc, o, err = cli(["train", "primitive", "--out", tmp_path / "run", *TINY_PRIMITIVE, *args], capsys)
    assert_clean_error(rc, err, needle)


def test_a_checkpoint_write_killed_midway_keeps_the_previous_file(tmp_path):
    path = tmp_path / "model.pt"
    save_checkpoint(path, {"iter": 1, "w": torch.ones(1000)})
    before = snapshot(path)
    code = ["-c", "import torch; from quadinspect.rl.checkpoint import save_checkpoint; "
            f"save_checkpoint({str(path)!r}, {{'iter': 2, 'w': torch.zeros(1000)}})"]  # fmt: skip
    import subprocess
    import sys
    import textwrap

    hook = textwrap.dedent(
        """
        import os, signal
        real = os.fsync
        os.fsync = lambda fd: (os.kill(os.getpid(), signal.SIGKILL), real(fd))
        """
    )
    res = subprocess.run([sys.executable, "-c", hook + code[1]], capture_output=True, timeout=120)
    assert res.returncode == -signal.SIGKILL
    assert snapshot(path) == before and load_checkpoint(path)["iter"] == 1


def test_a_training_killed_while_checkpointing_leaves_the_previous_checkpoint(tmp_path, capsys):
    """SIGKILL at the 3rd fsync: config.yaml (1), model_1.pt (2), model_2.pt (3, killed)."""
    run = tmp_path / "run"
    res = run_killed(["train", "primitive", "--out", run, *TINY_PRIMITIVE], at="fsync", nth=3)
    assert res.returncode == -signal.SIGKILL, res.stderr[-2000:]
    ckpts = run / "teacher" / "checkpoints"
    assert newest_checkpoint(ckpts) == ckpts / "model_1.pt"
    assert load_checkpoint(ckpts / "model_1.pt", ("actor_state_dict", "iter"))["iter"] == 1
    # the folder the next command reads: a corrupt newest checkpoint is still a clean error
    shutil.copy(ckpts / "model_1.pt", ckpts / "model_2.pt")
    (ckpts / "model_2.pt").write_bytes((ckpts / "model_2.pt").read_bytes()[:100])
    rc, o, err = cli(["train", "primitive", "--out", run, "--resume", *TINY_PRIMITIVE], capsys)
    assert_clean_error(rc, err, "model_2.pt")


@pytest.mark.parametrize("opset", ["17", "99", "0"])
def test_export_refuses_an_opset_it_cannot_write(opset, tmp_path, capsys):
    """Unsupported opsets used to export silently at the exporter's own opset, with a traceback printed."""
    rc, o, err = cli(["export", "primitive", "--opset", opset, "--out", tmp_path / "x"], capsys)
    assert_clean_error(rc, err, "--opset")
    assert not (tmp_path / "x").exists()


def test_a_progress_row_cut_by_a_kill_is_dropped_by_the_reader_and_repaired_on_resume(tmp_path):
    from quadinspect.report.primitive import read_progress
    from quadinspect.rl.runlog import append_row

    p = tmp_path / "progress.jsonl"
    append_row(p, {"iter": 1, "env_steps": 10})
    with open(p, "ab") as f:
        f.write(b'{"iter": 2, "env_st')  # killed mid-write
    assert [r["iter"] for r in read_progress(p)] == [1]
    append_row(p, {"iter": 2, "env_steps": 20})  # the resumed run
    assert p.read_text().splitlines() == ['{"iter": 1, "env_steps": 10}', '{"iter": 2, "env_steps": 20}']
    p.write_text('{"iter": 1}\nnot json\n{"iter": 3}\n')
    with pytest.raises(Exception, match="line 2 is not a JSON row"):
        read_progress(p)


@pytest.mark.parametrize(
    "flag", ["--task.sim.physics.integrator", "--task.sim.physics.cone", "--ppo.schedule", "--vqvae.activation"]
)
def test_a_choice_outside_its_set_is_refused_at_parse_time(flag, tmp_path, capsys):
    """These were free strings: 'foo' was an AttributeError/KeyError deep inside, or (schedule) silently fixed."""
    rc, o, err = cli(["train", "primitive", "--out", tmp_path / "run", *TINY_PRIMITIVE, flag, "foo"], capsys)
    assert_clean_error(rc, err, flag)


@pytest.mark.parametrize("damage", ["no_vqvae", "vqvae_not_a_dict", "unknown_field"])
def test_a_primitive_whose_network_record_is_damaged_is_a_clean_error(damage, tmp_path):
    from quadinspect.errors import QuadinspectError
    from quadinspect.policies.primitive import load_vqvae

    d = load_checkpoint(shipped_primitive_path())
    if damage == "no_vqvae":
        del d["vqvae"]
    elif damage == "vqvae_not_a_dict":
        d["vqvae"] = [1, 2]
    else:
        d["vqvae"] = dict(d["vqvae"], not_a_field=3)
    p = tmp_path / "damaged.pt"
    torch.save(d, p)
    with pytest.raises(QuadinspectError, match="damaged.pt"):
        load_vqvae(p)
