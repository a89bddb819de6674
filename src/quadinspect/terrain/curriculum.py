"""Difficulty levels of the scenario spaces, for a terrain curriculum (as legged_gym's terrain levels).

Level 0 is each family's easy space (:data:`EASY_SPACES`: low hurdles, narrow ditches, gentle bumps, a
few boxes), level 1 the full sampling space C the skills are evaluated on. In between, every numeric
range of the space is interpolated linearly between the two (integer ranges rounded), so a level is a
space like any other and ``sample(rng, space_at(kind, level))`` draws from it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from quadinspect.errors import QuadinspectError
from quadinspect.terrain.cubes import CubesSpace
from quadinspect.terrain.holes import HolesSpace
from quadinspect.terrain.hurdles import HurdlesSpace
from quadinspect.terrain.rough import RoughSpace

EASY_SPACES: dict[str, Any] = {
    # Bars a trot's swing clears (0.06 m) and ditches narrower than a foot placement, one or two of them.
    "hurdles": HurdlesSpace(
        count=(1, 2), height_m=(0.02, 0.05), bar_depth_m=(0.05, 0.1), gap_width_m=(0.05, 0.1), gap_depth_m=(0.1, 0.2)
    ),
    # One rail, the highest opening of the space.
    "holes": HolesSpace(count=(1, 1), hole_height_m=(0.32, 0.32)),
    # Gravel-sized noise on level ground.
    "rough": RoughSpace(amplitude_m=(0.0, 0.02), slope_deg=(0.0, 0.0)),
    # A few boxes beside a nearly straight lane.
    "cubes": CubesSpace(count=(2, 4), lane_amplitude_m=(1.0, 1.0)),
}
"""The easy end (level 0) of each scenario family; its other fields are the full space's."""


def _lerp(easy: Any, full: Any, level: float) -> Any:
    """``easy`` → ``full`` at ``level``: numbers and tuples of numbers interpolated (ints rounded),
    nested dataclasses field by field, anything else taken from ``full``."""
    if dataclasses.is_dataclass(full):
        fields = dataclasses.fields(full)
        return dataclasses.replace(
            full, **{f.name: _lerp(getattr(easy, f.name), getattr(full, f.name), level) for f in fields}
        )
    if isinstance(full, tuple) and isinstance(easy, tuple) and len(full) == len(easy):
        return tuple(_lerp(e, f, level) for e, f in zip(easy, full, strict=True))
    if isinstance(full, bool) or not isinstance(full, int | float):
        return full
    value = easy + level * (full - easy)
    return int(round(value)) if isinstance(full, int) else float(value)


def space_at(kind: str, level: float) -> Any:
    """The sampling space of scenario family ``kind`` at difficulty ``level`` ∈ [0, 1] (1 = the full space)."""
    if kind not in EASY_SPACES:
        raise QuadinspectError(f"no curriculum for scenario kind {kind!r}; choose one of {', '.join(EASY_SPACES)}")
    if not (math.isfinite(level) and 0.0 <= level <= 1.0):
        raise QuadinspectError(f"curriculum level must be in [0, 1], got {level}")
    easy = EASY_SPACES[kind]
    return _lerp(easy, type(easy)(), level)
