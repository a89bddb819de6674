"""Coverage path generation: the boustrophedon planner of the paper's Algorithm 1.

Index convention (read this once, it is used everywhere in :mod:`quadinspect.planning`):

* The paper writes the grid map as ``M(x, y)`` with ``H, W = shape(M)``, bounds ``0 <= y < H`` and
  ``0 <= x < W``. So ``H`` counts cells along **y** and ``W`` cells along **x**, and the shape is
  (rows, columns) = (y, x). In numpy that is ``M[y, x]``: ``M.shape == (H, W) == (ny, nx)``, row
  ``y`` = 0 is the lowest y (south edge), column ``x`` = 0 the lowest x (west edge).
* A cell is written ``(x, y)`` — the paper's order — everywhere in this package: the path, the start
  cell, ``route.json``'s ``start_cell`` and ``cells``. Only array indexing swaps it: ``M[y, x]``.
* ``M == 0`` (False) is a free, not yet visited cell; anything else is blocked (or visited, which is
  how Algorithm 1 marks its own trail: ``M(x, y) <- 1``).

The algorithm walks along y (the "column" x) in direction ``d``; when the next cell along y is off the
map or not free it flips ``d`` and steps one cell in +x; when that is impossible too it stops. On an
all-free H × W map started at the lower-left corner it is the H·W-cell snake: x = 0 from y = 0 up to
y = H−1, x = 1 back down, and so on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadinspect.errors import QuadinspectError


def _validated_map(grid: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, int, int]:
    """A private boolean copy of ``grid`` (True = not free) and the start cell, or a clear error."""
    m = np.asarray(grid)
    if m.ndim != 2:
        raise QuadinspectError(f"impossible map: grid must be 2D (H, W), got shape {m.shape}")
    if m.size == 0:
        raise QuadinspectError(f"impossible map: grid is empty (shape {m.shape})")
    if m.dtype.kind not in "biuf":
        raise QuadinspectError(f"impossible map: grid must be numeric or boolean, got dtype {m.dtype}")
    try:
        x0, y0 = (int(v) for v in start)
    except (TypeError, ValueError):
        raise QuadinspectError(f"impossible map: start must be a cell (x, y) of two integers, got {start!r}") from None
    h, w = m.shape
    if not (0 <= x0 < w and 0 <= y0 < h):
        raise QuadinspectError(f"impossible map: start cell (x={x0}, y={y0}) is outside the {w} × {h} (x × y) grid")
    # Copy: Algorithm 1 writes its trail into M, the caller's map must stay as it was.
    visited = m != 0
    if visited[y0, x0]:
        raise QuadinspectError(f"impossible map: start cell (x={x0}, y={y0}) is blocked")
    return visited, x0, y0


def boustrophedon(grid: np.ndarray, start: tuple[int, int], *, skip_blocked: bool = False) -> list[tuple[int, int]]:
    """Coverage path over a grid map, exactly as the paper's Algorithm 1.

    Args:
        grid: map ``M`` of shape (H, W) = (cells along y, cells along x), indexed ``M[y, x]``; 0/False
            is a free cell, nonzero/True is blocked. Not modified.
        start: start cell ``(x0, y0)`` (paper order: x = column, y = row). Must be inside and free.
        skip_blocked: opt-in generalisation, off by default (see below).

    Returns:
        The cells ``(x, y)`` in visiting order. Each cell appears at most once.

    Literal behaviour (default): each iteration appends the current cell, marks it visited, then tries
    ``(x, y + d)``; if that is off the map or not free it sets ``d <- -d`` and tries ``(x + 1, y)``; if
    that is off the map or not free as well, it stops. Consequences on maps with blocked cells, kept on
    purpose because they are what the paper specifies:

    * A blocked cell ahead in the column makes the walk leave the column at once, sideways to
      ``(x + 1, y)``, and the rest of the column beyond the blocked cell is never visited.
    * If the cell to the +x side is blocked too, the walk **ends** there, even though free cells remain.
    * Cells of the start column on the −d side of the start, and all columns x < x0, are never visited.

    The paper assumes no prior knowledge of obstacles, so its maps are all free and none of this
    happens there; a mission runner that must avoid obstacles does so while walking, not here.

    ``skip_blocked=True`` (a generalisation the paper does not describe): within a column the walk
    jumps over blocked cells to the next free cell in direction ``d``; on leaving a column it enters
    the next column that has any free cell, at its free cell furthest in the old direction, then walks
    it in the new direction. From the lower-left start it visits every free cell, column by column in
    alternating directions; consecutive cells are then no longer always adjacent. On an all-free map
    it gives the same path as the literal algorithm.
    """
    visited, x, y = _validated_map(grid, start)
    step = _skip_blocked_step if skip_blocked else _literal_step
    path: list[tuple[int, int]] = []
    state: tuple[int, int, int] | None = (x, y, 1)
    while state is not None:
        x, y, d = state
        path.append((x, y))
        visited[y, x] = True
        state = step(visited, x, y, d)
    return path


def _literal_step(visited: np.ndarray, x: int, y: int, d: int) -> tuple[int, int, int] | None:
    """Algorithm 1's move from ``(x, y)`` walking in ``d``: on along y, else flip ``d`` and step +x,
    else None (stop). Returns the next cell and direction."""
    h, w = visited.shape
    yn = y + d
    if 0 <= yn < h and not visited[yn, x]:
        return x, yn, d
    xn = x + 1
    if 0 <= xn < w and not visited[y, xn]:
        return xn, y, -d
    return None


def _skip_blocked_step(visited: np.ndarray, x: int, y: int, d: int) -> tuple[int, int, int] | None:
    """The ``skip_blocked`` move: the next free cell ahead in the column, else the entry of the next
    column with a free cell walking in ``-d``, else None (stop)."""
    nxt = _next_free_along(visited[:, x], y, d)
    if nxt is not None:
        return x, nxt, d
    entry = _next_column_entry(visited, x + 1, -d)
    if entry is None:
        return None
    return entry[0], entry[1], -d


def _next_free_along(column: np.ndarray, y: int, d: int) -> int | None:
    """Index of the first free cell strictly beyond ``y`` in direction ``d`` in a column, if any."""
    ahead = column[y + 1 :] if d > 0 else column[:y][::-1]
    free = np.flatnonzero(~ahead)
    if free.size == 0:
        return None
    k = int(free[0])
    return y + 1 + k if d > 0 else y - 1 - k


def _next_column_entry(visited: np.ndarray, x_from: int, d: int) -> tuple[int, int] | None:
    """First column ``>= x_from`` with a free cell, entered at the free cell furthest along ``-d``."""
    for x in range(x_from, visited.shape[1]):
        free = np.flatnonzero(~visited[:, x])
        if free.size:
            # Walking in direction d, start at the end the previous column finished on (along -d).
            return x, int(free[0] if d > 0 else free[-1])
    return None


def path_length(waypoints: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Total length (m) of the polyline through ``waypoints`` [N, 2] (0 for fewer than 2 points)."""
    p = np.asarray(waypoints, dtype=np.float64)
    if p.size == 0:
        return 0.0
    if p.ndim != 2 or p.shape[1] < 2:
        raise QuadinspectError(f"waypoints must be an [N, 2] array, got shape {p.shape}")
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1).sum())
