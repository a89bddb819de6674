"""The `quadinspect` entry point: help lists every command, unknown commands fail cleanly."""

from __future__ import annotations

import subprocess
import sys

import pytest

from quadinspect.cli import COMMANDS, main


@pytest.mark.parametrize("argv", [["--help"], ["-h"], []])
def test_help_lists_every_command(argv, capsys):
    assert main(argv) == 0
    out = capsys.readouterr().out
    listed = [line.strip().removeprefix("quadinspect ") for line in out.splitlines() if line.startswith("  ")]
    assert listed == list(COMMANDS)


def test_console_script_help_runs_in_a_fresh_process():
    res = subprocess.run(
        [sys.executable, "-c", "import sys; from quadinspect.cli import main; sys.exit(main(['--help']))"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0
    assert all(f"quadinspect {name}" in res.stdout for name in COMMANDS)


@pytest.mark.parametrize("argv", [["frobnicate"], ["motions", "frobnicate"], ["plan-all", "--site", "x"]])
def test_unknown_command_is_a_one_line_error(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("error: unknown command") and "\n" not in err
    assert "quadinspect --help" in err
    assert captured.out == ""


def test_command_table_entries_are_module_function_pairs():
    for name, target in COMMANDS.items():
        module, _, func = target.partition(":")
        assert module.startswith("quadinspect.") and func.isidentifier(), name
        assert name == name.strip() and 1 <= len(name.split()) <= 2, name
    assert list(COMMANDS) == sorted(COMMANDS)  # "Keep sorted by group"


@pytest.mark.parametrize(
    "argv",
    [["bench", "sim", "--num-envs", "abc"], ["scenario", "show", "bogus", "--out", "x"], ["site", "build"]],
)
def test_bad_flags_are_a_one_line_error(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "--help" in err
    assert "╭" not in err  # tyro's box folded into one line


def test_progress_files_of_one_folder_keep_a_curve_each(tmp_path):
    """``eval primitive --progress A B``: two files side by side (a shipped folder's
    progress_teacher.jsonl and progress_student.jsonl) are two curves, not one overwriting the other;
    a run's …/teacher/progress.jsonl is named by its stage folder."""
    from pathlib import Path

    from quadinspect.rl.commands import _progress_files

    given = (tmp_path / "progress_teacher.jsonl", tmp_path / "progress_student.jsonl")
    assert _progress_files(Path("x.pt"), given) == {"progress_teacher": given[0], "progress_student": given[1]}
    run = (tmp_path / "teacher" / "progress.jsonl", tmp_path / "student" / "progress.jsonl")
    assert _progress_files(Path("x.pt"), run) == {"teacher": run[0], "student": run[1]}
    same = (tmp_path / "a" / "teacher" / "progress.jsonl", tmp_path / "b" / "teacher" / "progress.jsonl")
    assert len(_progress_files(Path("x.pt"), same)) == 2
