"""Coverage geometry against hand-computed areas and cell masks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from quadinspect.errors import QuadinspectError
from quadinspect.planning.coverage import boustrophedon
from quadinspect.planning.geometry import cell_coverage, coverage_fraction
from quadinspect.planning.grid import site_grid

SQUARE = (0.0, 0.0, 10.0, 10.0)


def test_straight_line_across_a_square():
    # A band 2 m wide across a 10 m square; the round caps lie outside the square: 20 / 100.
    assert coverage_fraction([[-1, 5], [11, 5]], 1.0, SQUARE) == pytest.approx(0.2, abs=1e-12)
    # Same with the square given as a polygon.
    assert coverage_fraction([[-1, 5], [11, 5]], 1.0, shapely.box(*SQUARE)) == pytest.approx(0.2, abs=1e-12)


def test_segment_inside_the_square_has_two_half_disc_caps():
    # 6 m × 2 m band plus a full disc of radius 1 (two halves): (12 + π) / 100.
    f = coverage_fraction([[2, 5], [8, 5]], 1.0, SQUARE)
    assert f == pytest.approx((12 + math.pi) / 100, rel=2e-3)  # buffer discs are 64-gons
    assert f < (12 + math.pi) / 100  # a polygon inscribed in the circle is a little smaller


def test_a_point_in_a_corner_sees_a_quarter_disc():
    assert coverage_fraction([[0, 0]], 2.0, SQUARE) == pytest.approx(math.pi * 4 / 4 / 100, rel=2e-3)
    # Standing still (repeated samples) is the same as one point.
    assert coverage_fraction([[0, 0]] * 5, 2.0, SQUARE) == pytest.approx(math.pi / 100, rel=2e-3)


def test_an_l_shaped_walk_overlap_is_not_counted_twice():
    # Along y = 1, turn at (9, 1), up x = 9: band y∈[0,2] (20 m²) + band x∈[8,10] (20 m²) − their
    # overlap [8,10]×[0,2] (4 m²) = 36 m², less the outer corner [9,10]×[0,1] that the round join
    # leaves outside its quarter disc: 1 − π/4 m².
    f = coverage_fraction([[-1, 1], [9, 1], [9, 11]], 1.0, SQUARE)
    assert f == pytest.approx((36 - (1 - math.pi / 4)) / 100, rel=1e-3)


def test_degenerate_cases():
    assert coverage_fraction(np.zeros((0, 2)), 1.0, SQUARE) == 0.0
    assert coverage_fraction([[-1, 5], [11, 5]], 0.0, SQUARE) == 0.0
    assert coverage_fraction([[50, 50], [60, 60]], 1.0, SQUARE) == 0.0  # walked elsewhere
    assert coverage_fraction([[5, 5]], 100.0, SQUARE) == pytest.approx(1.0)
    triangle = shapely.Polygon([(0, 0), (10, 0), (0, 10)])
    assert coverage_fraction([[0, 0], [20, 0]], 1.0, triangle) == pytest.approx((10 - 0.5) / 50, rel=1e-9)
    with pytest.raises(QuadinspectError, match="sensing_radius_m"):
        coverage_fraction([[0, 0]], -1.0, SQUARE)
    with pytest.raises(QuadinspectError, match="trajectory"):
        coverage_fraction([[0, 0], [1, np.nan]], 1.0, SQUARE)
    with pytest.raises(QuadinspectError, match="area"):
        coverage_fraction([[0, 0]], 1.0, (0, 0, 0, 10))


def test_the_planned_route_sweeps_the_site():
    g = site_grid((0, 0, 120, 120))
    wp = g.waypoints(boustrophedon(g.blocked, g.start))
    # At radius cell/2 the columns' bands touch and tile the site; what stays unseen are the corner
    # corner pieces outside the round joins and caps, (1 − π/4)·2.5² ≈ 1.34 m² each: 2 outer corners at
    # each of the 23 turns, plus 2 beside the round cap at the start and 2 at the end: 50 · 1.34 =
    # 67.1 m² of 14 400 m² → 99.53 %.
    f = coverage_fraction(wp, 2.5, g.bounds_m)
    assert f == pytest.approx(1 - 50 * (1 - math.pi / 4) * 2.5**2 / 14400, abs=2e-4)
    assert coverage_fraction(wp, 5.0, g.bounds_m) == pytest.approx(1.0)


def test_cell_coverage_of_a_row():
    g = site_grid((0, 0, 4, 4), cell_m=1.0, margin_m=0.0)  # centres 0.5 … 3.5
    traj = [[0.0, 0.5], [4.0, 0.5]]  # two samples only: the segment between them counts
    expected = np.zeros((4, 4), dtype=bool)
    expected[0, :] = True  # row y = 0
    np.testing.assert_array_equal(cell_coverage(traj, g, 0.1), expected)
    np.testing.assert_array_equal(cell_coverage(traj, g, 0.99), expected)
    expected[1, :] = True  # centres at y = 1.5 are exactly 1 m away: inclusive
    np.testing.assert_array_equal(cell_coverage(traj, g, 1.0), expected)


def test_cell_coverage_of_a_diagonal():
    g = site_grid((0, 0, 4, 4), cell_m=1.0, margin_m=0.0)
    traj = [[0, 0], [4, 4]]
    np.testing.assert_array_equal(cell_coverage(traj, g, 0.5), np.eye(4, dtype=bool))
    # Off-diagonal neighbours are 1/√2 ≈ 0.707 m away.
    band = np.abs(np.subtract.outer(np.arange(4), np.arange(4))) <= 1
    np.testing.assert_array_equal(cell_coverage(traj, g, 0.71), band)
    np.testing.assert_array_equal(cell_coverage(np.zeros((0, 2)), g, 1.0), np.zeros((4, 4), dtype=bool))


def test_cell_coverage_follows_the_route_and_is_indexed_y_x():
    g = site_grid((0, 0, 120, 120))
    cells = boustrophedon(g.blocked, g.start)
    wp = g.waypoints(cells)
    assert cell_coverage(wp, g, 0.5).all()
    half = cell_coverage(wp[:24], g, 0.5)  # the first column, x = 0
    assert half[:, 0].all() and not half[:, 1:].any()
