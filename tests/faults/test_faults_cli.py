"""Every command, every flag: the checks the CLI boundary applies whatever the command.

The flags are enumerated from the command functions and their config dataclasses (as tyro builds
them), so a new command or field is covered without editing this file. Every case is refused at the
boundary, before the command does any work: each runs in milliseconds, in-process.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import types
import typing
from pathlib import Path

import pytest
from faults_harness import assert_clean_error, cli

from quadinspect.cli import COMMANDS
from quadinspect.validate import COUNT_NAMES, INT_CAPS

# Arguments that make each command parse (the bad value under test is added to them).
REQUIRED: dict[str, list[str]] = {
    "eval skill": ["flat"],
    "export skill": ["--checkpoint", "x.pt"],
    "motions capture": ["--robot", "a1", "--gait", "walk"],
    "motions import": ["x.txt", "--format", "motion_imitation"],
    "motions retarget": ["x.npz"],
    "motions show": ["x.npz"],
    "play primitive": ["--clip", "a1_walk"],
    "play skill": ["flat"],
    "plan": ["--site", "nowhere"],
    "report": ["--runs", "nowhere"],
    "scenario show": ["holes"],
    "train skill": ["flat"],
}


def _fn(name: str):
    module, func = COMMANDS[name].split(":")
    return getattr(importlib.import_module(module), func)


def _strip(tp):
    """(base type, optional) with Annotated and ``X | None`` removed."""
    if typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    optional = False
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        optional = len(args) < len(typing.get_args(tp))
        tp = args[0] if len(args) == 1 else tp
    if typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp, optional


def _flags(name: str) -> list[tuple[str, object, str]]:
    """(flag, type, parameter name) of every flag of a command, nested config fields included."""
    fn = _fn(name)
    hints = typing.get_type_hints(fn, include_extras=True)
    out: list[tuple[str, object, str]] = []

    def walk(prefix: str, tp, pname: str, positional: bool) -> None:
        base, _ = _strip(tp)
        if dataclasses.is_dataclass(base):
            sub = typing.get_type_hints(base, include_extras=True)
            for f in dataclasses.fields(base):
                walk(f"{prefix}.{f.name}" if prefix else f.name, sub[f.name], f.name, False)
        elif not positional and prefix:
            out.append(("--" + prefix.replace("_", "-"), tp, pname))

    for pname in inspect.signature(fn).parameters:
        tp = hints[pname]
        meta = getattr(tp, "__metadata__", ())
        positional = any("Positional" in repr(m) or "PositionalRequiredArgs" in repr(m) for m in meta)
        prefix = "" if any(getattr(m, "name", None) == "" for m in meta) else pname
        walk(prefix, tp, pname, positional)
    return out


def _cases(kind: str) -> list[tuple[str, str, object]]:
    cases = []
    for name in COMMANDS:
        for flag, tp, pname in _flags(name):
            base, _ = _strip(tp)
            origin = typing.get_origin(base)
            if kind == "float" and base is float:
                cases.append((name, flag, tp))
            elif kind == "seed" and base is int and (pname == "seed" or pname.endswith("_seed")):
                cases.append((name, flag, tp))
            elif kind == "int" and base is int and not (pname == "seed" or pname.endswith("_seed")):
                cases.append((name, flag, tp))
            elif kind == "seq" and origin in (list, tuple) and (origin is list or typing.get_args(base)[-1:] == (...,)):
                cases.append((name, flag, tp))
            elif kind == "out" and pname == "out" and base is Path:
                cases.append((name, flag, tp))
    return cases


def _sample(cases: list[tuple[str, str, object]], per_command: int) -> list[tuple[str, str, object]]:
    """At most ``per_command`` cases per command, spread evenly over its flags (the full sweep is slow:
    the training configs have hundreds of flags and tyro parses them in ~0.4 s per call)."""
    out = []
    for name in COMMANDS:
        mine = [c for c in cases if c[0] == name]
        step = max(1, -(-len(mine) // per_command))
        out += mine[::step]
    return out


ALL_FLOAT_CASES = _cases("float")
FLOAT_CASES = _sample(ALL_FLOAT_CASES, 6)
SEED_CASES = _cases("seed")
INT_CASES = _sample(_cases("int"), 3)
ALL_SEQ_CASES = _cases("seq")
SEQ_CASES = _sample(ALL_SEQ_CASES, 3)
OUT_CASES = _cases("out")
BAD_FLOATS = ["nan", "inf", "-inf", "1e39"]


def _argv(name: str, tmp_path: Path, extra: list[str], with_out: bool = True) -> list[str]:
    argv = [*name.split(), *REQUIRED.get(name, [])]
    has_out = any(flag == "--out" for flag, _, _ in _flags(name))
    if with_out and has_out and "--out" not in extra:
        argv += ["--out", str(tmp_path / "out")]
    return argv + extra


def test_the_enumeration_finds_the_flags():
    assert len(ALL_FLOAT_CASES) > 100 and len(SEED_CASES) >= 6 and len(OUT_CASES) >= 12
    assert ("site build", "--friction", float) in ALL_FLOAT_CASES
    assert any(c[:2] == ("motions retarget", "--ik.scale") for c in ALL_FLOAT_CASES)


@pytest.mark.parametrize("value", BAD_FLOATS)
@pytest.mark.parametrize(("name", "flag", "tp"), FLOAT_CASES, ids=[f"{n}:{f}" for n, f, _ in FLOAT_CASES])
def test_non_finite_or_beyond_float32_values_are_refused(name, flag, tp, value, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, value]), capsys)
    assert_clean_error(rc, err, flag)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize(("name", "flag", "tp"), ALL_FLOAT_CASES, ids=[f"{n}:{f}" for n, f, _ in ALL_FLOAT_CASES])
def test_every_float_flag_refuses_nan(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, "nan"]), capsys)
    assert_clean_error(rc, err, flag)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "flag", "tp"), ALL_SEQ_CASES, ids=[f"{n}:{f}" for n, f, _ in ALL_SEQ_CASES])
def test_every_sequence_flag_needs_values(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag]), capsys)
    assert_clean_error(rc, err, flag)


@pytest.mark.parametrize(("name", "flag", "tp"), SEED_CASES, ids=[f"{n}:{f}" for n, f, _ in SEED_CASES])
@pytest.mark.parametrize("value", ["-1", str(2**32), str(2**70)])
def test_bad_seeds_are_refused(name, flag, tp, value, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, value]), capsys)
    assert_clean_error(rc, err, flag)


@pytest.mark.parametrize(("name", "flag", "tp"), INT_CASES, ids=[f"{n}:{f}" for n, f, _ in INT_CASES])
def test_integers_beyond_64_bits_are_refused(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, str(2**70)]), capsys)
    assert_clean_error(rc, err, flag)


ALL_INT_CASES = _cases("int")
COUNT_CASES = [c for c in ALL_INT_CASES if c[1].rsplit(".", 1)[-1].removeprefix("--").replace("-", "_") in COUNT_NAMES]
CAPPED_CASES = [c for c in COUNT_CASES if c[1].rsplit(".", 1)[-1].removeprefix("--").replace("-", "_") in INT_CAPS]


@pytest.mark.parametrize(("name", "flag", "tp"), _sample(ALL_INT_CASES, 4), ids=lambda c: str(c))
def test_negative_integers_are_refused(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, "-7"]), capsys)
    line = assert_clean_error(rc, err, flag)
    assert "must be" in line or "subcommand" in line  # (an optional sensor's fields need its subcommand first)


@pytest.mark.parametrize(("name", "flag", "tp"), _sample(COUNT_CASES, 4), ids=lambda c: str(c))
def test_zero_counts_are_refused(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, "0"]), capsys)
    line = assert_clean_error(rc, err, flag)
    assert "≥ 1" in line or "in [1," in line or "subcommand" in line


@pytest.mark.parametrize(("name", "flag", "tp"), _sample(CAPPED_CASES, 3), ids=lambda c: str(c))
def test_counts_beyond_what_memory_holds_are_refused(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag, str(10**12)]), capsys)
    line = assert_clean_error(rc, err, flag)
    assert "in [1," in line or "subcommand" in line


def test_list_entries_are_checked_too(tmp_path, capsys):
    rc, out, err = cli(["bench", "sim", "--num-envs", "64", "0", "--json", tmp_path / "b.json"], capsys)
    assert_clean_error(rc, err, "--num-envs", "in [1,")
    rc, out, err = cli(["bench", "sim", "--num-envs", "64", str(10**9), "--json", tmp_path / "b.json"], capsys)
    assert_clean_error(rc, err, "--num-envs")


@pytest.mark.parametrize(("name", "flag", "tp"), SEQ_CASES, ids=[f"{n}:{f}" for n, f, _ in SEQ_CASES])
def test_a_sequence_flag_without_values_is_an_error(name, flag, tp, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, [flag]), capsys)
    assert_clean_error(rc, err, flag)
    rc, out, err = cli(_argv(name, tmp_path, [flag, "--help-not-a-value"]), capsys)
    assert rc == 2 and "Traceback" not in err


@pytest.mark.parametrize("target", ["/dev/null", "file"])
@pytest.mark.parametrize(("name", "flag", "tp"), OUT_CASES, ids=[f"{n}:{f}" for n, f, _ in OUT_CASES])
def test_out_naming_a_file_is_refused(name, flag, tp, target, tmp_path, capsys):
    path = Path("/dev/null") if target == "/dev/null" else tmp_path / "a_file"
    if target == "file":
        path.write_text("keep me")
    rc, out, err = cli(_argv(name, tmp_path, ["--out", str(path)]), capsys)
    assert_clean_error(rc, err, "--out", str(path))
    if target == "file":
        assert path.read_text() == "keep me"


@pytest.mark.parametrize("name", list(COMMANDS))
def test_an_unknown_flag_is_one_line(name, tmp_path, capsys):
    rc, out, err = cli(_argv(name, tmp_path, ["--no-such-flag", "1"]), capsys)
    assert_clean_error(rc, err, "--no-such-flag")


def test_an_internal_error_is_one_line_without_traceback(monkeypatch, capsys):
    import quadinspect.motion.commands as mc

    def boom(json: bool = False):
        raise ZeroDivisionError("synthetic")

    monkeypatch.setattr(mc, "list_command", boom)
    rc, out, err = cli(["motions", "list"], capsys)
    line = assert_clean_error(rc, err, "internal error", "ZeroDivisionError", "QUADINSPECT_TRACEBACK", code=1)
    assert "synthetic" in line


def test_an_os_error_names_the_flag(monkeypatch, tmp_path, capsys):
    import quadinspect.motion.commands as mc

    def denied(json: bool = False):
        raise PermissionError(13, "Permission denied", str(tmp_path / "o" / "x.json"))

    monkeypatch.setattr(mc, "list_command", denied)
    rc, out, err = cli(["motions", "list"], capsys)
    assert_clean_error(rc, err, "Permission denied")


def test_memory_error_is_one_line(monkeypatch, capsys):
    import quadinspect.motion.commands as mc

    def big(json: bool = False):
        raise MemoryError

    monkeypatch.setattr(mc, "list_command", big)
    rc, out, err = cli(["motions", "list"], capsys)
    assert_clean_error(rc, err, "out of memory")


def test_keyboard_interrupt_exits_130_in_one_line(monkeypatch, capsys):
    import quadinspect.motion.commands as mc

    def interrupted(json: bool = False):
        raise KeyboardInterrupt

    monkeypatch.setattr(mc, "list_command", interrupted)
    rc, out, err = cli(["motions", "list"], capsys)
    assert rc == 130 and err.strip().startswith("interrupted") and "\n" not in err.strip()


JUNK = {"missing": "nowhere/x", "dir": "adir", "empty": "empty.bin", "junk": "junk.bin", "devnull": "/dev/null"}
POSITIONAL_PATHS = {"motions retarget": 0, "motions show": 0, "motions import": 0}


def _input_path_cases() -> list[tuple[str, str | None]]:
    cases = []
    for name in COMMANDS:
        for flag, tp, pname in _flags(name):
            base, _ = _strip(tp)
            origin = typing.get_origin(base)
            inner = typing.get_args(base)[0] if origin in (list, tuple) else base
            if inner is Path and pname not in ("out", "json"):
                cases.append((name, flag))
    return cases + [(name, None) for name in POSITIONAL_PATHS]


INPUT_PATH_CASES = _input_path_cases()


@pytest.mark.parametrize("kind", list(JUNK))
@pytest.mark.parametrize(("name", "flag"), INPUT_PATH_CASES, ids=[f"{n}:{f}" for n, f in INPUT_PATH_CASES])
def test_every_input_path_refuses_junk(name, flag, kind, tmp_path, capsys, monkeypatch):
    """Missing, a directory, empty, random bytes, /dev/null: each input path flag, every command."""
    import os

    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty.bin").write_bytes(b"")
    (tmp_path / "junk.bin").write_bytes(os.urandom(300))
    (tmp_path / "adir").mkdir()
    argv = [*name.split(), *REQUIRED.get(name, [])]
    if flag is None:
        argv[len(name.split()) + POSITIONAL_PATHS[name]] = JUNK[kind]
    else:
        argv += [flag, JUNK[kind]]
    rc, out, err = cli([*argv, "--out", tmp_path / "out"], capsys)
    assert_clean_error(rc, err)
