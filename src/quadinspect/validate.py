"""Validation at the boundary: small checks that raise a QuadinspectError naming the field.

Used by the CLI (every parsed argument goes through :func:`check_arguments`) and by the modules that
read user files or take physical inputs (friction, clip frames, states). Each check returns the value
(converted) so it can be used inline: ``mu = positive(mu, "--friction")``. Leaf module: stdlib and numpy.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from quadinspect.errors import QuadinspectError

FLOAT32_MAX = 3.4028234663852886e38
"""Largest finite float32: the simulator and the saved arrays are float32, so a larger number is Inf."""
SEED_MAX = 2**32 - 1
"""Largest seed every RNG in the stack accepts (numpy, torch, MuJoCo, Python's random)."""
INT_MAX = 2**63 - 1


def finite(value: Any, name: str, unit: str = "") -> float:
    """``value`` as a float; QuadinspectError unless it is a finite number representable in float32."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise QuadinspectError(f"{name} must be a number{_unit(unit)}, got {value!r}") from None
    if not math.isfinite(x):
        raise QuadinspectError(f"{name} must be a finite number{_unit(unit)}, got {value!r}")
    if abs(x) > FLOAT32_MAX:
        raise QuadinspectError(f"{name} = {value!r} is beyond float32 range (±{FLOAT32_MAX:.3g})")
    return x


def positive(value: Any, name: str, unit: str = "") -> float:
    """A finite number > 0."""
    x = finite(value, name, unit)
    if not x > 0:
        raise QuadinspectError(f"{name} must be > 0{_unit(unit)}, got {value!r}")
    return x


def non_negative(value: Any, name: str, unit: str = "") -> float:
    """A finite number ≥ 0."""
    x = finite(value, name, unit)
    if x < 0:
        raise QuadinspectError(f"{name} must be ≥ 0{_unit(unit)}, got {value!r}")
    return x


def in_range(value: Any, name: str, lo: float, hi: float, unit: str = "") -> float:
    """A finite number in [lo, hi]."""
    x = finite(value, name, unit)
    if not lo <= x <= hi:
        raise QuadinspectError(f"{name} must be in [{lo:g}, {hi:g}]{_unit(unit)}, got {value!r}")
    return x


def count(value: Any, name: str, lo: int = 1, hi: int = INT_MAX) -> int:
    """An int in [lo, hi] (a count of envs, iterations, frames …)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise QuadinspectError(f"{name} must be a whole number, got {value!r}")
    if not lo <= value <= hi:
        bound = f"≥ {lo}" if hi == INT_MAX else f"in [{lo}, {hi}]"
        raise QuadinspectError(f"{name} must be {bound}, got {value}")
    return value


def seed(value: Any, name: str = "--seed") -> int:
    """A seed in [0, 2**32 - 1]."""
    return count(value, name, 0, SEED_MAX)


def finite_array(arr: Any, name: str, where: str = "") -> Any:
    """``arr`` as a float64 array; QuadinspectError naming ``name`` (and ``where``) if any entry is NaN/Inf."""
    import numpy as np

    a = np.asarray(arr, dtype=np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        prefix = f"{where}: " if where else ""
        raise QuadinspectError(f"{prefix}{name} holds {int(bad.sum())} NaN/Inf value(s) (first at index {first})")
    return a


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


# ------------------------------------------------------------------------- CLI arguments


def _flag(path: str) -> str:
    return "--" + path.replace("_", "-")


COUNT_NAMES = frozenset(
    {"steps", "repeats", "iterations", "episodes_per_clip", "trials", "parallel", "opset", "max_waypoints",
     "max_iterations", "fps", "width", "height", "teacher_iterations", "student_iterations", "save_every",
     "num_envs", "substeps", "ls_iterations", "num_steps_per_env", "num_learning_epochs", "num_mini_batches",
     "buffer_size", "batch_size", "updates_per_iteration", "code_dim", "num_codes", "epochs", "num_rays",
     "hold_steps"}
)  # fmt: skip
"""Integer settings that count something and must be ≥ 1 wherever they appear (a flag or a config field)."""
INT_CAPS: dict[str, int] = {
    "num_envs": 65_536,
    "width": 8192,
    "height": 8192,
    "fps": 1000,
    "num_codes": 65_536,
    "code_dim": 4096,
    "batch_size": 10_000_000,
    "buffer_size": 100_000_000,
    "substeps": 1000,
}
"""Upper bounds of the counts whose size is memory (or time per step): beyond them a run would exhaust
this machine's memory instead of failing with a message."""


def check_arguments(values: list[tuple[str, str, Any, Any]]) -> None:
    """Checks every parsed command-line value must pass, whatever the command.

    ``values`` holds ``(flag path, parameter name, value, default)`` per parameter (flag path '' for a
    config whose fields are top-level flags); nested dataclasses are walked as tyro builds them.
    Floats must be finite and within float32 range; integers within int64, a count (:data:`COUNT_NAMES`)
    ≥ 1 and within :data:`INT_CAPS`, any other integer ≥ 0 unless its default is negative (then ≥ the
    default: ``-1`` meaning "auto"); anything named ``seed`` a valid seed; a path named ``out`` not an
    existing file. The flag in the message is the one the user typed (``--ik.scale``, ``--seed``).
    """
    for path, name, value, default in values:
        _check_value(path, name, value, default)


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    return None


def _check_int(flag: str, name: str, value: int, default: Any) -> None:
    if name == "seed" or name.endswith("_seed"):
        seed(value, flag)
        return
    if abs(value) > INT_MAX:
        raise QuadinspectError(f"{flag} = {value} is too large (beyond 64-bit integers)")
    if name in COUNT_NAMES:
        count(value, flag, 1, INT_CAPS.get(name, INT_MAX))
        return
    lowest = min(0, default) if isinstance(default, int) and not isinstance(default, bool) else 0
    if value < lowest:
        raise QuadinspectError(f"{flag} must be ≥ {lowest}, got {value}")


def _check_value(path: str, name: str, value: Any, default: Any = None) -> None:
    flag = _flag(path)
    if isinstance(value, bool) or value is None:
        return
    if isinstance(value, float):
        finite(value, flag)
    elif isinstance(value, int):
        _check_int(flag, name, value, default)
    elif isinstance(value, Path):
        if name in ("out", "out_dir") and value.exists() and not value.is_dir():
            raise QuadinspectError(f"{flag} {value}: exists and is not a directory")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            if isinstance(v, list | tuple):
                _check_value(f"{path}[{i}]", name, v)
            elif isinstance(v, float):
                finite(v, flag)
            elif isinstance(v, int) and not isinstance(v, bool):
                _check_int(flag, name, v, None)
            else:
                _check_value(path, name, v)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _check_value(f"{path}.{f.name}" if path else f.name, f.name, getattr(value, f.name), _field_default(f))
