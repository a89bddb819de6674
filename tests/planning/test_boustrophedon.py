"""Algorithm 1 (boustrophedon coverage): exact paths, literal behaviour on blocked maps, validation."""

from __future__ import annotations

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.planning.coverage import boustrophedon, path_length


def _snake(h: int, w: int) -> list[tuple[int, int]]:
    """The expected all-free path, built by hand: even columns go up in y, odd columns come down."""
    path = []
    for x in range(w):
        ys = range(h) if x % 2 == 0 else range(h - 1, -1, -1)
        path += [(x, y) for y in ys]
    return path


def test_all_free_24x24_is_the_576_point_snake():
    path = boustrophedon(np.zeros((24, 24), dtype=int), (0, 0))
    assert len(path) == 576
    assert path == _snake(24, 24)
    # Spelled out at the turns: first column bottom to top, then x = 1 top to bottom.
    assert path[:2] == [(0, 0), (0, 1)]
    assert path[23:26] == [(0, 23), (1, 23), (1, 22)]
    assert path[47:49] == [(1, 0), (2, 0)]
    assert path[-1] == (23, 0)


@pytest.mark.parametrize("h, w", [(1, 1), (1, 5), (5, 1), (3, 4), (4, 3), (7, 2)])
def test_all_free_rectangles_follow_the_snake(h, w):
    # M has shape (H, W) = (cells along y, cells along x): rows are y.
    path = boustrophedon(np.zeros((h, w), dtype=bool), (0, 0))
    assert path == _snake(h, w)


def test_literal_blocked_cell_makes_the_walk_leave_the_column():
    # 3 × 3, (x=0, y=2) blocked, indexed M[y, x]. Hand-worked:
    # (0,0) → (0,1); (0,2) blocked → d=-1, step to (1,1); down to (1,0); off the map → d=+1, (2,0);
    # up to (2,2); off the map → d=-1, x=3 off the map → stop. (1,2) is never visited.
    m = np.zeros((3, 3), dtype=int)
    m[2, 0] = 1
    assert boustrophedon(m, (0, 0)) == [(0, 0), (0, 1), (1, 1), (1, 0), (2, 0), (2, 1), (2, 2)]


def test_literal_stops_early_when_both_moves_are_blocked():
    # (0,2) ahead and (1,1) to the side both blocked at (0,1): the literal algorithm ends there.
    m = np.zeros((3, 3), dtype=int)
    m[2, 0] = 1
    m[1, 1] = 1
    assert boustrophedon(m, (0, 0)) == [(0, 0), (0, 1)]


def test_literal_single_column_with_a_gap_stops_at_the_gap():
    m = np.zeros((4, 1), dtype=bool)
    m[1, 0] = True
    assert boustrophedon(m, (0, 0)) == [(0, 0)]


def test_literal_start_mid_column_never_goes_back_below_it():
    # H = 3, W = 2, start (0, 1): up to (0,2), across, all the way down column 1; (0,0) is skipped.
    assert boustrophedon(np.zeros((3, 2)), (0, 1)) == [(0, 1), (0, 2), (1, 2), (1, 1), (1, 0)]


def test_skip_blocked_visits_every_free_cell():
    m = np.zeros((3, 3), dtype=int)
    m[2, 0] = 1
    # Column 0 ends at (0,1); column 1 is entered at its top free cell and walked down.
    assert boustrophedon(m, (0, 0), skip_blocked=True) == [
        (0, 0), (0, 1), (1, 2), (1, 1), (1, 0), (2, 0), (2, 1), (2, 2),
    ]  # fmt: skip
    gap = np.zeros((4, 1), dtype=bool)
    gap[1, 0] = True
    assert boustrophedon(gap, (0, 0), skip_blocked=True) == [(0, 0), (0, 2), (0, 3)]


def test_skip_blocked_jumps_a_fully_blocked_column():
    m = np.zeros((3, 3), dtype=bool)
    m[:, 1] = True
    assert boustrophedon(m, (0, 0), skip_blocked=True) == [(0, 0), (0, 1), (0, 2), (2, 2), (2, 1), (2, 0)]


def test_skip_blocked_equals_literal_on_free_maps_and_covers_random_maps():
    assert boustrophedon(np.zeros((6, 5)), (0, 0), skip_blocked=True) == _snake(6, 5)
    rng = np.random.default_rng(0)
    for _ in range(20):
        m = rng.random((9, 7)) < 0.3
        m[0, 0] = False
        path = boustrophedon(m, (0, 0), skip_blocked=True)
        assert sorted(path) == sorted((int(x), int(y)) for y, x in zip(*np.nonzero(~m), strict=True))


@pytest.mark.parametrize("seed", range(10))
def test_literal_paths_are_unique_adjacent_and_free(seed):
    rng = np.random.default_rng(seed)
    m = rng.random((8, 6)) < 0.15
    m[0, 0] = False
    path = boustrophedon(m, (0, 0))
    assert len(set(path)) == len(path)
    steps = np.abs(np.diff(np.asarray(path), axis=0)).sum(axis=1)
    assert np.all(steps == 1)  # 4-neighbours only
    assert not any(m[y, x] for x, y in path)


def test_input_grid_is_not_modified():
    m = np.zeros((5, 4), dtype=np.int8)
    m[3, 2] = 1
    before = m.copy()
    boustrophedon(m, (0, 0))
    boustrophedon(m, (0, 0), skip_blocked=True)
    np.testing.assert_array_equal(m, before)


def test_start_validation():
    m = np.zeros((3, 4))
    m[1, 2] = 1
    with pytest.raises(QuadinspectError, match="blocked"):
        boustrophedon(m, (2, 1))  # (x=2, y=1) is M[1, 2]
    assert boustrophedon(m, (1, 2))[0] == (1, 2)  # (x=1, y=2) is free
    with pytest.raises(QuadinspectError, match="outside"):
        boustrophedon(m, (4, 0))  # W = 4: x = 4 is off the map
    with pytest.raises(QuadinspectError, match="outside"):
        boustrophedon(m, (0, 3))  # H = 3: y = 3 is off the map
    with pytest.raises(QuadinspectError, match="outside"):
        boustrophedon(m, (-1, 0))
    with pytest.raises(QuadinspectError, match="empty"):
        boustrophedon(np.zeros((0, 5)), (0, 0))
    with pytest.raises(QuadinspectError, match="2D"):
        boustrophedon(np.zeros(5), (0, 0))
    with pytest.raises(QuadinspectError, match="start"):
        boustrophedon(m, (0,))


def test_path_length():
    snake = np.asarray(_snake(24, 24), dtype=float) * 5.0 + 2.5
    assert path_length(snake) == pytest.approx(575 * 5.0)  # 2875 m
    assert path_length([[0, 0], [3, 4], [3, 0]]) == pytest.approx(9.0)
    assert path_length([[1, 1]]) == 0.0
    assert path_length(np.zeros((0, 2))) == 0.0
    with pytest.raises(QuadinspectError):
        path_length([1.0, 2.0, 3.0])
