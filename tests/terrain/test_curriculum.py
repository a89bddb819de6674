"""Curriculum levels of the scenario spaces: level 0 is the easy space, 1 the full one, linear between."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.terrain import hurdles
from quadinspect.terrain.curriculum import EASY_SPACES, space_at
from quadinspect.terrain.scenario import SCENARIOS, make_scenario


@pytest.mark.parametrize("kind", sorted(EASY_SPACES))
def test_level_one_is_the_full_space_and_level_zero_the_easy_one(kind: str) -> None:
    assert space_at(kind, 1.0) == SCENARIOS[kind].space()
    assert space_at(kind, 0.0) == EASY_SPACES[kind]
    assert EASY_SPACES[kind] != SCENARIOS[kind].space()  # the easy end differs somewhere


def test_a_middle_level_interpolates_every_range_and_rounds_integers() -> None:
    mid, easy, full = space_at("hurdles", 0.5), EASY_SPACES["hurdles"], hurdles.HurdlesSpace()
    assert mid.height_m == pytest.approx(tuple((e + f) / 2 for e, f in zip(easy.height_m, full.height_m, strict=True)))
    assert mid.gap_width_m == pytest.approx(
        tuple((e + f) / 2 for e, f in zip(easy.gap_width_m, full.gap_width_m, strict=True))
    )
    assert mid.count == (2, 4) and all(isinstance(c, int) for c in mid.count)  # (1, 2) → (2, 6)
    assert mid.course == full.course and mid.gap_probability == full.gap_probability


def test_hurdles_sampled_at_a_low_level_are_lower_and_narrower_than_at_the_top() -> None:
    def sizes(level: float) -> tuple[float, float]:
        ps = [hurdles.sample(np.random.default_rng(s), space_at("hurdles", level)) for s in range(40)]
        return max(p.height_m for p in ps), max(p.gap_width_m for p in ps)

    (h0, w0), (h1, w1) = sizes(0.0), sizes(1.0)
    assert h0 <= 0.05 and w0 <= 0.1
    assert h1 > 0.15 and w1 > 0.3


def test_make_scenario_uses_the_given_space_and_the_full_one_by_default() -> None:
    easy = make_scenario("hurdles", 7, space_at("hurdles", 0.0))
    full = make_scenario("hurdles", 7)
    assert easy.params["height_m"] <= 0.05 and easy.params["count"] <= 2
    assert full.params == make_scenario("hurdles", 7, space_at("hurdles", 1.0)).params


def test_levels_outside_zero_one_and_unknown_kinds_are_refused() -> None:
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(QuadinspectError, match="level"):
            space_at("hurdles", bad)
    with pytest.raises(QuadinspectError, match="no curriculum"):
        space_at("flat", 0.5)


def test_the_easy_spaces_keep_every_field_of_their_family() -> None:
    for kind, easy in EASY_SPACES.items():
        assert type(easy) is SCENARIOS[kind].space
        assert {f.name for f in dataclasses.fields(easy)} == {f.name for f in dataclasses.fields(SCENARIOS[kind].space)}
