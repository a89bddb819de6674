"""Mission metric definitions on hand-made trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadinspect.mission.metrics import (
    area_coverage,
    coverage_rate,
    hazards_detected,
    line_of_sight,
    path_length,
    split_segments,
)
from quadinspect.mission.runner import critical_points


def test_path_length_sums_segments_and_skips_reset_jumps() -> None:
    square = np.array([[0, 0], [3, 0], [3, 4], [0, 4]], dtype=float)
    assert path_length(square) == pytest.approx(10.0)
    # Same walk, then a reset teleports 100 m away and walks 2 m more: the jump is not walked.
    xy = np.concatenate([square, [[100, 0], [102, 0]]])
    seg = np.array([0, 0, 0, 0, 1, 1])
    assert path_length(xy, seg) == pytest.approx(12.0)
    assert [len(p) for p in split_segments(xy, seg)] == [4, 2]


def test_area_coverage_of_a_point_and_a_line_on_a_known_footprint() -> None:
    bounds = (0.0, 0.0, 100.0, 100.0)
    one = area_coverage(np.array([[50.0, 50.0]]), np.array([0]), 2.0, bounds)
    assert one == pytest.approx(math.pi * 4 / 1e4, rel=5e-3)
    line = np.array([[20.0, 50.0], [30.0, 50.0], [40.0, 50.0]])
    got = area_coverage(line, np.zeros(3, int), 2.0, bounds)
    assert got == pytest.approx((20 * 4 + math.pi * 4) / 1e4, rel=5e-3)
    # A footprint hanging over the site edge counts only inside it (a half disc at the edge).
    edge = area_coverage(np.array([[0.0, 50.0]]), np.array([0]), 2.0, bounds)
    assert edge == pytest.approx(one / 2, rel=5e-3)
    # Two segments far apart: the disc union, not the jump's corridor.
    two = area_coverage(np.array([[10.0, 10.0], [90.0, 90.0]]), np.array([0, 1]), 2.0, bounds)
    assert two == pytest.approx(2 * one, rel=5e-3)


def test_coverage_rate_counts_skipped_points_as_not_covered() -> None:
    assert coverage_rate(["reached", "skipped", "reached", "reached"]) == pytest.approx(0.75)
    assert coverage_rate(["reached", "not_attempted"]) == pytest.approx(0.5)


def _wall_surface() -> tuple[np.ndarray, tuple[float, float], float]:
    """20 m × 20 m flat at 0 with a 1 m high wall along x = 10 m for y in 5…15 m."""
    res = 0.1
    s = np.zeros((201, 201))
    s[50:151, 99:102] = 1.0
    return s, (0.0, 0.0), res


def test_line_of_sight_is_blocked_behind_a_wall_and_clear_beside_it() -> None:
    s, o, res = _wall_surface()
    target = np.array([12.0, 10.0, 0.05])
    eyes = np.array(
        [
            [8.0, 10.0, 0.4],  # straight through the wall: blocked
            [12.0, 8.0, 0.4],  # same side as the target: clear
            [9.5, 19.0, 0.4],  # past the wall's end (crosses x = 10 at y ≈ 17): clear
            [8.0, 10.0, 3.0],  # high above the wall, looking down over it: clear
        ]
    )
    assert line_of_sight(s, o, res, eyes, target).tolist() == [False, True, True, True]


def test_hazard_detection_needs_range_and_line_of_sight() -> None:
    s, o, res = _wall_surface()
    hazards = np.array([[12.0, 10.0, 0.05], [2.0, 2.0, 0.05]])
    eyes = np.array([[8.0, 10.0, 0.4], [9.0, 10.0, 0.4], [12.0, 9.0, 0.4], [30.0, 30.0, 0.4]])
    seen, first = hazards_detected(eyes, hazards, 2.5, s, o, res)
    assert seen.tolist() == [True, False]
    assert first.tolist() == [2, -1]  # the first two samples are in range but behind the wall
    seen, _ = hazards_detected(eyes[:2], hazards[:1], 2.5, s, o, res)
    assert not seen.any()


def test_critical_points_are_ten_percent_seeded() -> None:
    a = critical_points(576, 0.1, seed=0)
    assert len(a) == 58 and len(set(a.tolist())) == 58 and a.max() < 576
    assert np.array_equal(a, critical_points(576, 0.1, seed=0))
    assert not np.array_equal(a, critical_points(576, 0.1, seed=1))
    assert len(critical_points(3, 0.1, seed=0)) == 1  # at least one hazard on a short route
    assert len(critical_points(10, 0.0, seed=0)) == 0
