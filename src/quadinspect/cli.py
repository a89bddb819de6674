"""The `quadinspect` command: `quadinspect GROUP [SUB] [--flags]`. Wiring only.

Each entry maps a command to a typed function in the module that owns the concept; tyro turns the
function's parameters (and their docstrings) into flags. Modules are imported lazily so `--help`
and small commands start fast.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import functools
import importlib
import inspect
import io
import os
import re
import signal
import sys
import threading
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import tyro

from quadinspect.errors import QuadinspectError

# "group sub" -> "module:function". Keep sorted by group.
COMMANDS: dict[str, str] = {
    "bench sim": "quadinspect.sim.bench:bench_sim_command",
    "bench train": "quadinspect.rl.bench:bench_train_command",
    "eval primitive": "quadinspect.rl.commands:eval_primitive_command",
    "eval skill": "quadinspect.rl.commands:eval_skill_command",
    "export primitive": "quadinspect.rl.export:export_primitive_command",
    "export skill": "quadinspect.rl.export_skill:export_skill_command",
    "inspect": "quadinspect.mission.commands:inspect_command",
    "motions capture": "quadinspect.motion.capture:capture_command",
    "motions import": "quadinspect.motion.commands:import_command",
    "motions list": "quadinspect.motion.commands:list_command",
    "motions repack": "quadinspect.motion.commands:repack_command",
    "motions retarget": "quadinspect.motion.commands:retarget_command",
    "motions show": "quadinspect.motion.commands:show_command",
    "pipeline": "quadinspect.pipeline:pipeline_command",
    "plan": "quadinspect.plan_command:plan_command",
    "play primitive": "quadinspect.rl.play:play_primitive_command",
    "play skill": "quadinspect.rl.play_skill:play_skill_command",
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
    line (``error: …``) without also capturing what the command itself writes to stderr. The parsed
    values then pass the checks every command shares (:func:`quadinspect.validate.check_arguments`)
    and a sequence flag given without values is refused (tyro would take it as an empty list).
    """
    bound: dict[str, Any] = {}

    @functools.wraps(fn)
    def bind(*a, **kw):
        bound.update(inspect.signature(fn).bind(*a, **kw).arguments)
        return lambda: fn(*a, **kw)

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            run = tyro.cli(bind, args=args, prog=prog)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
        if code != 0:
            print(f"error: {_one_line(err.getvalue())} (see '{prog} --help')", file=sys.stderr)
        return code
    _check_parsed(fn, bound, args)
    return run


def _flag_prefixes(fn: Callable[..., object]) -> dict[str, str]:
    """Parameter name → the flag prefix tyro gives it ('' for ``tyro.conf.arg(name="")`` configs)."""
    try:
        hints = typing.get_type_hints(fn, include_extras=True)
    except Exception:  # an unresolvable annotation: fall back to the parameter names
        hints = {}
    out = {}
    for name in inspect.signature(fn).parameters:
        meta = getattr(hints.get(name), "__metadata__", ())
        out[name] = "" if any(getattr(m, "name", None) == "" for m in meta) else name
    return out


def _flag_values(prefix: str, value: Any, into: dict[str, Any]) -> None:
    if prefix:
        into["--" + prefix.replace("_", "-")] = value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _flag_values(f"{prefix}.{f.name}" if prefix else f.name, getattr(value, f.name), into)


def _check_parsed(fn: Callable[..., object], bound: dict[str, Any], args: list[str]) -> None:
    from quadinspect.validate import check_arguments

    prefixes = _flag_prefixes(fn)
    flags: dict[str, Any] = {}
    for name, value in bound.items():
        _flag_values(prefixes.get(name, name), value, flags)
    for i, tok in enumerate(args):
        if not tok.startswith("--") or "=" in tok:
            continue
        nxt = args[i + 1] if i + 1 < len(args) else None
        value = flags.get(tok)
        if (nxt is None or nxt.startswith("--")) and isinstance(value, list | tuple) and not value:
            raise QuadinspectError(f"{tok} needs at least one value (leave the flag out for the default)")
    params = inspect.signature(fn).parameters
    defaults = {n: (None if p.default is inspect.Parameter.empty else p.default) for n, p in params.items()}
    check_arguments([(prefixes.get(name, name), name, value, defaults.get(name)) for name, value in bound.items()])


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
    if title and text.lower().startswith(title.lower()):
        title = ""  # tyro repeats the title as the first body line for some errors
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
    previous = _catch_sigterm()
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the atomic writers clean up their temporary files."""


def _on_sigterm(signum, frame) -> None:
    raise _Terminated


def _catch_sigterm():
    """Install the SIGTERM handler when nobody else has one (main thread only); returns the old one."""
    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return None
    return signal.signal(signal.SIGTERM, _on_sigterm)


def _run(argv: list[str]) -> int:
    rest: list[str] = []
    try:
        name, rest = _resolve(argv)
        module, func = COMMANDS[name].split(":")
        fn = getattr(importlib.import_module(module), func)
        run = _parse(fn, rest, f"quadinspect {name}")
        if isinstance(run, int):
            return run
        return int(run() or 0)
    except QuadinspectError as e:
        print(f"error: {_single(str(e))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` etc.: stop quietly
        with contextlib.suppress(OSError):
            sys.stderr.close()
        return 0
    except OSError as e:  # a path the user named: missing, a directory, not writable, disk full …
        print(f"error: {_os_error(e, rest)}", file=sys.stderr)
        return 2
    except MemoryError:
        print("error: out of memory (the arguments ask for more than this machine holds; use smaller sizes)",
              file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt as e:
        what = "terminated" if isinstance(e, _Terminated) else "interrupted"
        print(f"{what} (outputs left as they were before the command)", file=sys.stderr)
        return 143 if isinstance(e, _Terminated) else 130
    except Exception as e:  # a bug, not the user's input: still one line, the traceback on request
        if os.environ.get("QUADINSPECT_TRACEBACK"):
            raise
        print(
            f"error: internal error {type(e).__name__}: {_single(str(e))} "
            "(a bug in quadinspect; set QUADINSPECT_TRACEBACK=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


def _single(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


def _os_error(e: OSError, args: list[str]) -> str:
    """One line for an OSError, naming the flag whose value is (or contains) the failing path."""
    reason = e.strerror or (errno.errorcode.get(e.errno or 0) if e.errno else None) or type(e).__name__
    path = e.filename
    if path is None:
        return f"{reason}: {_single(str(e))}"
    path = str(path)
    label = path
    for i, tok in enumerate(args):
        if i == 0 or not args[i - 1].startswith("--"):
            continue
        try:
            if tok == path or Path(tok) in Path(path).parents or Path(path) in Path(tok).parents:
                label = f"{args[i - 1]} {tok}" if tok == path else f"{args[i - 1]} {tok} ({path})"
                break
        except (TypeError, ValueError):
            continue
    return f"{label}: {reason}"


if __name__ == "__main__":
    sys.exit(main())
