"""Where to walk to get around the obstacles ahead: the skill teacher's detour cue.

Privileged, like :mod:`quadinspect.rl.overhead` (the teacher reads the world's obstacles; the student
it trains sees only its sensors). Per world and target, once: the footprints of the obstacles that
block a walking robot (standing on the ground, taller than a step) are rasterised over the walkable
area, every cell closer than ``clearance_m`` to one (or to the area's edge) is closed, and Dijkstra
over the open cells (8-connected) gives each cell its path length to the target and the neighbour to
step to. Per step: from the robot's cell (or the nearest open one) the chain of those neighbours is
followed for ``lookahead_m``; where it ends is the sub-goal the teacher steers toward instead of the
target. Without blocking obstacles, or when the target cannot be reached, the sub-goal is the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from quadinspect.rl.overhead import heights_above_ground
from quadinspect.rl.world_cache import WorldCache
from quadinspect.sim.world import World
from quadinspect.terrain.cubes import occupancy

_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))
"""Half of the 8-neighbourhood (row, col); the graph is undirected."""


@dataclass
class _Plan:
    """A world's path field toward one target."""

    x0: float
    y0: float
    res: float
    shape: tuple[int, int]
    nearest_open: np.ndarray | None
    """[2, ny, nx] (row, col) of each cell's nearest open cell; None when there is nothing to plan."""
    next_cell: np.ndarray
    """[ny·nx] flat index of the neighbour one step nearer the target (the cell itself at the target and
    wherever the target cannot be reached from)."""


def _blocking(world: World, min_height_m: float, max_gap_m: float) -> World:
    """The world with only the obstacles a walking robot must go around: their underside within
    ``max_gap_m`` of the ground (not an overhead rail) and their top more than ``min_height_m`` above it."""
    keep = []
    for ob in world.obstacles:
        bottom, top = heights_above_ground(world, ob)
        if bottom < max_gap_m and top > min_height_m:
            keep.append(ob)
    return World(heightfield=None, obstacles=keep, friction=world.friction, bounds=world.bounds)


def plan(
    world: World,
    target: np.ndarray,
    clearance_m: float = 0.3,
    resolution_m: float = 0.1,
    min_height_m: float = 0.15,
    max_gap_m: float = 0.1,
) -> _Plan:
    """The path field of ``world`` toward ``target`` (x, y) (see the module docstring)."""
    walls = _blocking(world, min_height_m, max_gap_m)
    b = world.bounds
    occ, xs, ys = occupancy(walls, resolution_m)
    ny, nx = occ.shape
    x0, y0 = float(xs[0]), float(ys[0])
    n = ny * nx
    ident = np.arange(n)
    if not walls.obstacles:
        return _Plan(x0, y0, resolution_m, (ny, nx), None, ident)
    # metres from each cell to the nearest obstacle cell or the walkable area's edge
    dist = ndimage.distance_transform_edt(np.pad(~occ, 1, constant_values=False))[1:-1, 1:-1] * resolution_m
    free = dist > clearance_m
    ti = int(np.clip(round((target[1] - y0) / resolution_m), 0, ny - 1))
    tj = int(np.clip(round((target[0] - x0) / resolution_m), 0, nx - 1))
    if not free[ti, tj] or not (b[0] <= target[0] <= b[2] and b[1] <= target[1] <= b[3]):
        return _Plan(x0, y0, resolution_m, (ny, nx), None, ident)
    rows, cols, w = [], [], []
    flat = ident.reshape(ny, nx)
    for di, dj in _STEPS:  # di >= 0: each undirected edge once
        r1, c0, c1 = ny - di, max(0, -dj), nx - max(0, dj)
        m = free[:r1, c0:c1] & free[di : r1 + di, c0 + dj : c1 + dj]
        rows.append(flat[:r1, c0:c1][m])
        cols.append(flat[di : r1 + di, c0 + dj : c1 + dj][m])
        w.append(np.full(int(m.sum()), resolution_m * float(np.hypot(di, dj))))
    r, c, wt = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix((wt, (r, c)), shape=(n, n)).tocsr()
    cost = dijkstra(graph, directed=False, indices=ti * nx + tj)
    # each cell's cheapest neighbour (or itself): one step down the cost field
    padded = np.pad(cost.reshape(ny, nx), 1, constant_values=np.inf)
    best = cost.reshape(ny, nx).copy()
    nxt = flat.copy()
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == dj == 0:
                continue
            nb = padded[1 + di : 1 + di + ny, 1 + dj : 1 + dj + nx]
            better = nb < best
            best = np.where(better, nb, best)
            nxt = np.where(better, flat + di * nx + dj, nxt)
    nxt = np.where(np.isfinite(cost.reshape(ny, nx)), nxt, flat)  # unreachable cells stay put
    _, idx = ndimage.distance_transform_edt(~free, return_indices=True)
    return _Plan(x0, y0, resolution_m, (ny, nx), idx, nxt.reshape(-1))


class DetourCue:
    """Per env: the point ``lookahead_m`` along the shortest obstacle-free path to the target (see the
    module docstring); plans are cached per (world, target)."""

    def __init__(self, lookahead_m: float = 1.0, clearance_m: float = 0.3, resolution_m: float = 0.1):
        self.lookahead_m, self.clearance_m, self.resolution_m = lookahead_m, clearance_m, resolution_m
        self._cache: WorldCache[_Plan] = WorldCache()

    def _plan(self, world: World, target: np.ndarray) -> _Plan:
        key = (round(float(target[0]), 3), round(float(target[1]), 3))
        return self._cache.get(world, lambda w: plan(w, target, self.clearance_m, self.resolution_m), *key)

    def __call__(self, worlds: list[World], xy: np.ndarray, target: np.ndarray) -> np.ndarray:
        """[N, 2] sub-goals (world x, y) for robots at ``xy`` [N, 2] heading for ``target`` [N, 2]."""
        out = np.array(target, dtype=np.float64, copy=True)
        if self.lookahead_m <= 0:
            return out
        for i, world in enumerate(worlds):
            if not world.obstacles:
                continue
            p = self._plan(world, target[i])
            if p.nearest_open is None:
                continue
            ny, nx = p.shape
            r = int(np.clip(round((xy[i, 1] - p.y0) / p.res), 0, ny - 1))
            c = int(np.clip(round((xy[i, 0] - p.x0) / p.res), 0, nx - 1))
            cell = int(p.nearest_open[0, r, c]) * nx + int(p.nearest_open[1, r, c])
            if int(p.next_cell[cell]) == cell:
                continue  # at the target already, or the target cannot be reached from here
            walked = 0.0
            while walked < self.lookahead_m:
                step = int(p.next_cell[cell])
                if step == cell:
                    break
                dr, dc = divmod(step, nx)
                cr, cc = divmod(cell, nx)
                walked += p.res * float(np.hypot(dr - cr, dc - cc))
                cell = step
            if int(p.next_cell[cell]) == cell and walked < self.lookahead_m:
                continue  # the path ends within the look-ahead: head for the target itself
            cr, cc = divmod(cell, nx)
            out[i] = (p.x0 + cc * p.res, p.y0 + cr * p.res)
        return out
