"""Writing outputs so that no reader ever sees half of one: the package's one atomic-write helper.

Every command writes through these functions (numpy, matplotlib, PIL, torch and ONNX writers are
handed a file object or a temporary path):

* one file: written to a hidden temporary name beside the target (``.<name>.<random>.tmp``), flushed,
  fsynced and renamed over the target (``os.replace`` is atomic within one file system). A killed
  process leaves either the old file or the new one, plus at worst a hidden temporary file; an
  exception removes the temporary file and leaves the old file untouched.
* several files that only make sense together (a site directory, a motion library): :func:`staged_dir`
  builds the new content in a fresh hidden folder beside the target, seeded with a copy of the
  target's current files, and swaps it in at the end (``renameat2(RENAME_EXCHANGE)`` where the kernel
  has it, else two renames). A reader sees the old folder or the new one, never a mix.
* JSON is written with ``allow_nan=False``: a NaN or Infinity in a result raises a QuadinspectError
  naming the file and the field instead of writing non-standard JSON.

Filesystem errors (an ``--out`` that is a file, ``/dev/null``, a read-only or full disk) become a
QuadinspectError naming the path. This module is a leaf: stdlib and numpy only (numpy lazily).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from quadinspect.errors import QuadinspectError

_UMASK = os.umask(0)
os.umask(_UMASK)


def _oserror(path: Path, e: OSError, doing: str) -> QuadinspectError:
    reason = e.strerror or e.__class__.__name__
    return QuadinspectError(f"{path}: cannot {doing} ({reason})")


def ensure_dir(path: str | Path, flag: str | None = None) -> Path:
    """Create directory ``path`` (and parents); a QuadinspectError if it is a file or cannot be made.

    ``flag`` (e.g. ``"--out"``) is put in front of the path in the message.
    """
    path = Path(path)
    label = f"{flag} {path}" if flag else str(path)
    if path.exists() and not path.is_dir():
        raise QuadinspectError(f"{label}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise QuadinspectError(f"{label}: a parent of it exists and is not a directory") from None
    except NotADirectoryError:
        raise QuadinspectError(f"{label}: a parent of it is not a directory") from None
    except OSError as e:
        raise QuadinspectError(f"{label}: cannot create directory ({e.strerror or e})") from None
    return path


def ensure_parent(path: str | Path, flag: str | None = None) -> Path:
    """Create the folder ``path`` goes into; the message names ``path`` (and ``flag``), not the parent."""
    path = Path(path)
    label = f"{flag} {path}" if flag else str(path)
    parent = path.parent
    for p in (parent, *parent.parents):
        if p.exists():
            if not p.is_dir():
                raise QuadinspectError(f"{label}: {p} exists and is not a directory")
            break
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadinspectError(f"{label}: cannot create {parent} ({e.strerror or e})") from None
    return parent


def _write_via_temp(path: Path, prefix: str, suffix: str, fill: Callable[[str], Any]) -> Path:
    """The one temp-file-then-rename mechanism: ``fill(tmp)`` writes a temporary file beside ``path``
    (``prefix``…``suffix``), which gets the usual permissions, is fsynced and renamed onto ``path``; on
    any failure the temporary file is removed."""
    if path.is_dir():
        raise QuadinspectError(f"{path}: is a directory, cannot write a file there")
    ensure_parent(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=path.parent)
        os.close(fd)
    except OSError as e:
        raise _oserror(path.parent, e, "create a file in this directory") from None
    try:
        fill(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise _oserror(path, e, "write") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """Write ``path`` atomically: ``write(f)`` fills a binary temporary file that is then renamed."""
    path = Path(path)

    def fill(tmp: str) -> None:
        with open(tmp, "wb") as f:
            write(f)

    return _write_via_temp(path, f".{path.name}.", ".tmp", fill)


def atomic_path(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Like :func:`atomic_write` for writers that want a file name: ``write(tmp)`` writes ``tmp``
    (a path beside ``path`` with the same suffix), which is then renamed to ``path``."""
    path = Path(path)
    return _write_via_temp(path, f".{path.stem}.", f".tmp{path.suffix}", lambda tmp: write(Path(tmp)))


def write_bytes(path: str | Path, data: bytes) -> Path:
    """``data`` at ``path``, atomically."""
    return atomic_write(path, lambda f: f.write(data))


def write_text(path: str | Path, text: str) -> Path:
    """``text`` (UTF-8) at ``path``, atomically."""
    return atomic_write(path, lambda f: f.write(text.encode()))


def nonfinite_field(data: Any, where: str = "") -> str | None:
    """The key path (``a.b[3]``) of the first NaN/Infinity float in ``data``, or None."""
    if isinstance(data, float):
        return None if math.isfinite(data) else (where or "<value>")
    if isinstance(data, dict):
        for k, v in data.items():
            found = nonfinite_field(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    elif isinstance(data, list | tuple):
        for i, v in enumerate(data):
            found = nonfinite_field(v, f"{where}[{i}]")
            if found:
                return found
    return None


def dumps_json(data: Any, path: str | Path = "<json>", *, indent: int | None = 1) -> str:
    """``json.dumps`` with ``allow_nan=False``; a NaN/Infinity raises a QuadinspectError naming the field."""
    try:
        return json.dumps(data, indent=indent, allow_nan=False)
    except ValueError:
        field = nonfinite_field(data) or "a value"
        raise QuadinspectError(f"{path}: refusing to write a NaN or infinite number (field {field})") from None


def write_json(path: str | Path, data: Any, *, indent: int | None = 1) -> Path:
    """``data`` as JSON (no NaN/Infinity) at ``path``, atomically, with a trailing newline."""
    text = dumps_json(data, path, indent=indent)
    return write_text(path, text + "\n")


def save_npy(path: str | Path, array: Any) -> Path:
    """One array as ``.npy`` at ``path``, atomically."""
    import numpy as np

    return atomic_write(path, lambda f: np.save(f, array, allow_pickle=False))


def save_npz(path: str | Path, *, compressed: bool = False, **arrays: Any) -> Path:
    """Arrays as an ``.npz`` at ``path``, atomically (``compressed``: zlib-compressed)."""
    import numpy as np

    save = np.savez_compressed if compressed else np.savez
    return atomic_write(path, lambda f: save(f, **arrays))


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """A matplotlib figure at ``path`` (format from the suffix), atomically."""
    path = Path(path)
    fmt = kwargs.pop("format", None) or (path.suffix.lstrip(".") or "png")
    return atomic_write(path, lambda f: fig.savefig(f, format=fmt, **kwargs))


def save_image(image: Any, path: str | Path, **kwargs: Any) -> Path:
    """A PIL image at ``path`` (format from the suffix), atomically."""
    path = Path(path)
    fmt = kwargs.pop("format", None) or (path.suffix.lstrip(".").upper() or "PNG")
    return atomic_write(path, lambda f: image.save(f, format=fmt, **kwargs))


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_sha256(path: str | Path, expected: str | None, index: str | Path) -> None:
    """QuadinspectError if ``path``'s bytes do not hash to ``expected`` (recorded in ``index``)."""
    if not expected:
        return
    try:
        actual = file_sha256(path)
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: not found (named by {index})") from None
    except OSError as e:
        raise _oserror(Path(path), e, "read") from None
    if actual != expected:
        raise QuadinspectError(
            f"{path}: content does not match the sha256 recorded in {index} (changed or half-written since; rebuild it)"
        )


def _no_constant(name: str) -> float:
    raise ValueError(f"non-standard JSON number {name}")


def loads_json(text: str) -> Any:
    """``json.loads`` that refuses ``NaN``/``Infinity`` (Python's json reads them; no standard tool writes them)."""
    return json.loads(text, parse_constant=_no_constant)


def read_json(path: str | Path, what: str) -> dict:
    """A JSON object from ``path``, or a QuadinspectError naming the file."""
    path = Path(path)
    try:
        data = loads_json(path.read_text())
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise QuadinspectError(f"{path}: {what} expected, found a directory") from None
    except (OSError, UnicodeDecodeError, ValueError) as e:  # JSONDecodeError is a ValueError
        raise QuadinspectError(f"{path}: cannot read {what} ({e.__class__.__name__}: {e})") from None
    if not isinstance(data, dict):
        raise QuadinspectError(f"{path}: {what} must be a JSON object")
    return data


# ------------------------------------------------------------------------------ directory swap

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2); False where the kernel or libc lacks it."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _swap_in(stage: Path, out: Path) -> None:
    """Put the finished ``stage`` folder at ``out``; the old ``out`` (if any) is deleted afterwards."""
    try:
        os.rename(stage, out)  # out missing, or an empty directory: one atomic rename
        return
    except OSError as e:
        if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
    if _exchange(stage, out):  # stage now holds the old content
        shutil.rmtree(stage, ignore_errors=True)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
    os.rmdir(old)
    os.rename(out, old)  # a reader in this window finds no folder: an error, never a mix
    os.rename(stage, out)
    shutil.rmtree(old, ignore_errors=True)


def _copy_contents(src: Path, dst: Path) -> None:
    for entry in src.iterdir():
        if entry.name.startswith(".") and entry.name.endswith((".tmp", ".staging", ".old")):
            continue  # leftovers of a killed writer
        target = dst / entry.name
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, target, symlinks=True)
        else:
            shutil.copy2(entry, target, follow_symlinks=False)


@contextlib.contextmanager
def staged_dir(out: str | Path, flag: str | None = "--out", *, keep_existing: bool = True) -> Iterator[Path]:
    """Build a multi-file output in a fresh folder and swap it in as ``out`` when the block succeeds.

    The block gets the staging folder (a copy of ``out``'s current files when ``keep_existing``) and
    writes its files there; an exception or a kill leaves ``out`` exactly as it was. When ``out`` is
    the working directory or one of its parents, it cannot be swapped: the files are then written
    in place, one atomic file at a time (the block should write its index file last).
    """
    out = Path(out)
    if out.is_symlink():
        out = out.resolve()
    ensure_parent(out, flag)
    label = f"{flag} {out}" if flag else str(out)
    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"{label}: exists and is not a directory")
    absolute = out.absolute()
    cwd = Path.cwd()
    if absolute == cwd or absolute in cwd.parents or out.name in ("", ".", ".."):
        yield ensure_dir(out, flag)
        return
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".staging", dir=out.parent))
        os.chmod(stage, 0o777 & ~_UMASK)
    except OSError as e:
        raise _oserror(out.parent, e, "create a folder in this directory") from None
    try:
        if keep_existing and out.is_dir():
            _copy_contents(out, stage)
        yield stage
        _swap_in(stage, out)
    except OSError as e:
        shutil.rmtree(stage, ignore_errors=True)
        raise _oserror(out, e, "write the folder") from None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
