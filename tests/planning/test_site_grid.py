"""Site grid: cell counts and centres for several sizes/cells/margins, occupancy, world ↔ cell."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from quadinspect.errors import QuadinspectError
from quadinspect.planning.coverage import boustrophedon, path_length
from quadinspect.planning.grid import block_footprints, site_grid


def test_paper_site_is_24_by_24_from_2_5():
    g = site_grid((0, 0, 120, 120), cell_m=5.0, margin_m=0.25)
    assert g.shape == (24, 24)
    np.testing.assert_allclose(g.x_centres, 2.5 + 5.0 * np.arange(24))
    np.testing.assert_allclose(g.y_centres, 2.5 + 5.0 * np.arange(24))
    assert g.start == (0, 0)
    assert g.cell_bounds == pytest.approx((0, 0, 120, 120))
    wp = g.waypoints(boustrophedon(g.blocked, g.start))
    assert len(wp) == 576
    np.testing.assert_allclose(wp[0], (2.5, 2.5))
    np.testing.assert_allclose(wp[1], (2.5, 7.5))
    np.testing.assert_allclose(wp[24], (7.5, 117.5))
    assert path_length(wp) == pytest.approx(2875.0)


def test_margin_does_not_change_the_paper_grid():
    # 120 − 2·0.25 = 119.5 m → ceil(23.9) = 24 cells; without margin 120 / 5 = 24: same cells.
    with_m = site_grid((0, 0, 120, 120), 5.0, 0.25)
    without = site_grid((0, 0, 120, 120), 5.0, 0.0)
    np.testing.assert_array_equal(with_m.x_centres, without.x_centres)
    np.testing.assert_array_equal(with_m.y_centres, without.y_centres)
    # A margin that crosses a multiple of the cell does change it: 120 − 2·2.5 = 115 → 23 cells.
    assert site_grid((0, 0, 120, 120), 5.0, 2.5).shape == (23, 23)


@pytest.mark.parametrize(
    "bounds, cell, margin, shape, x_first, y_first",
    [
        ((0, 0, 100, 60), 5.0, 0.25, (12, 20), 2.5, 2.5),  # 99.5 → 20, 59.5 → 12
        ((0, 0, 122, 122), 5.0, 0.25, (25, 25), 1.0, 1.0),  # 121.5 → 25, 125 m of cells centred on 61
        ((-60, -60, 60, 60), 5.0, 0.25, (24, 24), -57.5, -57.5),
        ((0, 0, 10, 10), 3.0, 0.0, (4, 4), 0.5, 0.5),  # 10 / 3 → 4 cells spanning 12 m, centred
        ((0, 0, 10, 10), 5.0, 2.5, (1, 1), 5.0, 5.0),  # usable 5 m → one cell in the middle
        ((0, 0, 10, 4), 2.0, 0.5, (2, 5), 1.0, 1.0),  # 9 → 5 (centres 1..9), 3 → 2 (centres 1, 3)
        ((0, 0, 1.1, 1.1), 0.1, 0.0, (11, 11), 0.05, 0.05),  # 1.1/0.1 = 11.000000000000002 in floats
    ],
)
def test_site_grid_counts(bounds, cell, margin, shape, x_first, y_first):
    g = site_grid(bounds, cell_m=cell, margin_m=margin)
    assert g.shape == shape
    assert g.x_centres[0] == pytest.approx(x_first)
    assert g.y_centres[0] == pytest.approx(y_first)
    np.testing.assert_allclose(np.diff(g.x_centres), cell)
    # Centred on the site, so symmetric.
    assert g.x_centres[0] + g.x_centres[-1] == pytest.approx(bounds[0] + bounds[2])
    assert g.y_centres[0] + g.y_centres[-1] == pytest.approx(bounds[1] + bounds[3])


@pytest.mark.parametrize("seed", range(5))
def test_cells_cover_the_usable_area_and_centres_stay_inside_it(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        size = rng.uniform(1, 200, 2)
        cell = rng.uniform(0.3, 12)
        margin = rng.uniform(0, 0.45) * size.min()
        g = site_grid((0, 0, *size), cell, margin)
        for centres, s in ((g.x_centres, size[0]), (g.y_centres, size[1])):
            usable = s - 2 * margin
            n = len(centres)
            assert n * cell >= usable - 1e-9  # covers the usable width …
            assert (n - 1) * cell < usable  # … with the fewest cells
            assert centres.min() > margin and centres.max() < s - margin


def test_bad_arguments():
    for cell in (0.0, -5.0, float("nan"), "5"):
        with pytest.raises(QuadinspectError, match="--cell"):
            site_grid((0, 0, 10, 10), cell_m=cell)
    with pytest.raises(QuadinspectError, match="--margin"):
        site_grid((0, 0, 10, 10), margin_m=-0.1)
    with pytest.raises(QuadinspectError, match="--margin 5 m leaves no room"):
        site_grid((0, 0, 10, 40), margin_m=5.0)
    with pytest.raises(QuadinspectError, match="bounds_m"):
        site_grid((0, 0, 10))
    with pytest.raises(QuadinspectError, match="bounds_m"):
        site_grid((10, 0, 0, 10))


def test_occupancy_map_and_footprints():
    g = site_grid((0, 0, 20, 10), cell_m=5.0, margin_m=0.0)  # H = 2 (y), W = 4 (x)
    assert g.shape == (2, 4)
    assert not g.blocked.any()
    occ = np.zeros((2, 4), dtype=int)
    occ[1, 3] = 1  # the cell (x=3, y=1), centre (17.5, 7.5)
    go = site_grid((0, 0, 20, 10), 5.0, 0.0, occupancy=occ)
    assert go.blocked[1, 3] and go.blocked.sum() == 1
    with pytest.raises(QuadinspectError, match="occupancy"):
        site_grid((0, 0, 20, 10), 5.0, 0.0, occupancy=np.zeros((4, 2)))
    # A footprint over the centre (7.5, 2.5) blocks (x=1, y=0); one between centres blocks nothing.
    gb = block_footprints(g, [shapely.box(6, 1, 9, 4), shapely.box(0, 0, 1, 1)])
    assert gb.blocked[0, 1] and gb.blocked.sum() == 1
    assert not g.blocked.any()  # the original is untouched


def test_world_to_cell_and_back():
    g = site_grid((0, 0, 120, 120))
    cells = [(0, 0), (3, 7), (23, 23)]
    wp = g.waypoints(cells)
    np.testing.assert_allclose(wp, [[2.5, 2.5], [17.5, 37.5], [117.5, 117.5]])
    np.testing.assert_array_equal(g.cell_of(wp), cells)
    np.testing.assert_array_equal(g.cell_of([[0.1, 119.9], [-1, 5], [5, 121]]), [[0, 23], [-1, -1], [-1, -1]])
    assert g.centres().shape == (24, 24, 2)
    np.testing.assert_allclose(g.centres()[7, 3], (17.5, 37.5))  # [y, x]
