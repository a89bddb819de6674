"""The `quadinspect` command: `quadinspect GROUP [SUB] [--flags]`. Wiring only.

Each entry maps a command to a typed function in the module that owns the concept; tyro turns the
function's parameters (and their docstrings) into flags. Modules are imported lazily so `--help`
and small commands start fast.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import io
import re
import sys
from collections.abc import Callable

import tyro

from quadinspect.errors import QuadinspectError

# "group sub" -> "module:function". Keep sorted by group.
COMMANDS: dict[str, str] = {
    "bench sim": "quadinspect.sim.bench:bench_sim_command",
    "bench train": "quadinspect.rl.bench:bench_train_command",
    "eval primitive": "quadinspect.rl.commands:eval_primitive_command",
    "eval skill": "quadinspect.rl.commands:eval_skill_command",
    "export primitive": "quadinspect.rl.export:export_primitive_command",
    "inspect": "quadinspect.mission.commands:inspect_command",
    "motions capture": "quadinspect.motion.capture:capture_command",
    "motions import": "quadinspect.motion.commands:import_command",
    "motions list": "quadinspect.motion.commands:list_command",
    "motions retarget": "quadinspect.motion.commands:retarget_command",
    "motions show": "quadinspect.motion.commands:show_command",
    "pipeline": "quadinspect.pipeline:pipeline_command",
    "plan": "quadinspect.planning.commands:plan_command",
    "play primitive": "quadinspect.rl.play:play_primitive_command",
    "report": "quadinspect.report.table:report_command",
    "scenario show": "quadinspect.terrain.commands:scenario_show_command",
    "site build": "quadinspect.terrain.commands:site_build_command",
    "train primitive": "quadinspect.rl.commands:train_primitive_command",
    "train skill": "quadinspect.rl.commands:train_skill_command",
}


def _usage() -> str:
    lines = ["usage: quadinspect COMMAND [--help] [flags]", "", "commands:"]
    lines += [f"  quadinspect {name}" for name in COMMANDS]
    return "\n".join(lines)


def _resolve(argv: list[str]) -> tuple[str, list[str]]:
    """Longest-prefix match of argv against the command table."""
    for n in (2, 1):
        name = " ".join(argv[:n])
        if len(argv) >= n and name in COMMANDS:
            return name, argv[n:]
    group = argv[0]
    subs = [name for name in COMMANDS if name.split()[0] == group]
    if subs:
        given = " ".join(a for a in argv[:2] if not a.startswith("-"))
        raise QuadinspectError(
            f"unknown command {given!r}; '{group}' takes one of: {', '.join(s.split()[1] for s in subs)}"
            " (see 'quadinspect --help')"
        )
    raise QuadinspectError(f"unknown command {group!r}; run 'quadinspect --help' for the list")


def _parse(fn: Callable[..., object], args: list[str], prog: str) -> Callable[[], object] | int:
    """Parse ``args`` for ``fn`` with tyro; return a thunk that runs it, or an exit code.

    Parsing happens apart from running so that tyro's boxed error report can be folded into one
    line (``error: …``) without also capturing what the command itself writes to stderr.
    """

    @functools.wraps(fn)
    def bind(*a, **kw):
        return lambda: fn(*a, **kw)

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return tyro.cli(bind, args=args, prog=prog)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
        if code != 0:
            print(f"error: {_one_line(err.getvalue())} (see '{prog} --help')", file=sys.stderr)
        return code


def _one_line(report: str) -> str:
    """The gist of a tyro error box: its title and the lines before its first rule."""
    title, body = "", []
    for raw in report.splitlines():
        line = raw.strip()
        if line.startswith("╭"):
            title = line.strip("╭╮─ ")
        elif line.startswith("│"):
            text = line.strip("│ ")
            if not text.strip("─"):
                break
            body.append(text)
        elif line and not line.startswith("╰"):
            body.append(line)
    text = " ".join(body) or "invalid arguments"
    return re.sub(r"\s+", " ", f"{title}: {text}" if title else text)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `quadinspect` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    if argv[0] == "--version":
        from quadinspect import __version__

        print(f"quadinspect {__version__}")
        return 0
    try:
        name, rest = _resolve(argv)
        module, func = COMMANDS[name].split(":")
        fn = getattr(importlib.import_module(module), func)
        run = _parse(fn, rest, f"quadinspect {name}")
        if isinstance(run, int):
            return run
        return int(run() or 0)
    except QuadinspectError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        print(f"error: {e.strerror or e}: {e.filename}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` etc.: stop quietly
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
