"""Fault-injection harness: drive the real CLI with bad inputs and interruptions.

* :func:`cli` runs ``quadinspect ARGV`` in-process (fast) and returns ``(rc, stdout, stderr)``.
* :func:`assert_clean_error` checks the contract every bad input must meet: exit code 2, one line on
  stderr starting ``error:`` that names the problem, no traceback.
* :func:`snapshot` hashes every file under a folder (hidden leftovers included), so a test can assert
  that a failed or interrupted command changed nothing.
* :func:`run_killed` runs the CLI in a subprocess that signals itself (SIGKILL or SIGINT) at the
  N-th call of a filesystem primitive of the atomic-write path (``fsync``: data written, not yet
  renamed; ``replace``: a file about to be renamed into place; ``rename``: a folder about to be
  swapped in), i.e. at the moment it writes.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from quadinspect.cli import main


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_clean_error(rc: int, err: str, *needles: str, code: int = 2) -> str:
    """The one-line error contract; ``needles`` must all appear (case-insensitive) in the message."""
    line = err.strip()
    assert rc == code, f"exit code {rc}, expected {code}; stderr: {err!r}"
    assert "Traceback" not in err, err
    assert line.startswith("error: "), err
    assert "\n" not in line, f"more than one line: {err!r}"
    for n in needles:
        assert n.lower() in line.lower(), f"{n!r} not in {line!r}"
    return line


def snapshot(root: Path) -> dict[str, str]:
    """Relative path → sha256 of every file under ``root`` (empty dict if it does not exist)."""
    root = Path(root)
    if not root.exists():
        return {}
    if root.is_file():
        return {root.name: hashlib.sha256(root.read_bytes()).hexdigest()}
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def leftovers(parent: Path) -> list[str]:
    """Hidden temporary files or staging folders of the atomic writers under ``parent``."""
    return sorted(
        str(p.relative_to(parent))
        for p in Path(parent).rglob(".*")
        if p.name.endswith((".tmp", ".staging", ".old")) or ".tmp" in p.name
    )


_KILLER = textwrap.dedent(
    """
    import os, signal, sys
    target, nth, sig, argv = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
    # a test run started in the background (`cmd &` in a script) inherits SIGINT ignored: the CLI
    # must see a Ctrl-C as a terminal would deliver it
    signal.signal(signal.SIGINT, signal.default_int_handler)
    real = getattr(os, target)
    calls = [0]
    def hooked(*a, **kw):
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), getattr(signal, sig))
            if sig == "SIGKILL":
                signal.pause()
        return real(*a, **kw)
    setattr(os, target, hooked)
    from quadinspect.cli import main
    sys.exit(main(argv))
    """
)


def run_killed(argv: list[str], *, at: str = "fsync", nth: int = 1, sig: str = "SIGKILL", cwd: Path | None = None):
    """Run the CLI in a subprocess that sends itself ``sig`` at the ``nth`` call of ``os.<at>``."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run(
        [sys.executable, "-c", _KILLER, at, str(nth), sig, *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=cwd,
        env=env,
    )


def run_cli(argv: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    """The CLI in a fresh process (for cases that must not share the test process)."""
    return subprocess.run(
        [sys.executable, "-c", "import sys; from quadinspect.cli import main; sys.exit(main(sys.argv[1:]))", *argv],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=cwd,
    )
