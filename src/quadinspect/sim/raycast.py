"""Compiled kernels for the terrain half of the sensors: bilinear height look-ups and ray-marching.

Numba because the work is a loop with an early exit per ray — a numpy formulation evaluates every
sample of every ray and measured 5–10× slower per env here. ``cache=True`` stores the machine code
next to this file, so only the very first run pays the ~2 s compile.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True, inline="always")
def _bilinear(h: np.ndarray, x0: float, y0: float, inv_res: float, x: float, y: float) -> float:
    ny, nx = h.shape
    fx = min(max((x - x0) * inv_res, 0.0), nx - 1.000001)
    fy = min(max((y - y0) * inv_res, 0.0), ny - 1.000001)
    j = int(fx)
    i = int(fy)
    tx = fx - j
    ty = fy - i
    return (h[i, j] * (1 - tx) + h[i, j + 1] * tx) * (1 - ty) + (h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx) * ty


@numba.njit(cache=True, fastmath=True)
def heights_at(
    h: np.ndarray, x0: float, y0: float, res: float, xs: np.ndarray, ys: np.ndarray, out: np.ndarray, offset: float
) -> None:
    """``out[k] = bilinear(h, xs[k], ys[k]) - offset`` (grid vertex [0, 0] at (x0, y0), clamped at edges)."""
    inv = 1.0 / res
    for k in range(xs.shape[0]):
        out[k] = _bilinear(h, x0, y0, inv, xs[k], ys[k]) - offset


@numba.njit(cache=True, fastmath=True)
def yaw_grid_heights(
    h: np.ndarray,
    x0: float,
    y0: float,
    res: float,
    px: float,
    py: float,
    pz: float,
    yaw: float,
    u: np.ndarray,
    v: np.ndarray,
    out: np.ndarray,
) -> None:
    """Height map: surface height minus ``pz`` at points ``(u, v)`` of the frame at (px, py) rotated by yaw."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    inv = 1.0 / res
    for k in range(u.shape[0]):
        out[k] = _bilinear(h, x0, y0, inv, px + c * u[k] - s * v[k], py + s * u[k] + c * v[k]) - pz


@numba.njit(cache=True, fastmath=True)
def march(
    h: np.ndarray,
    x0: float,
    y0: float,
    res: float,
    origin: np.ndarray,
    dirs: np.ndarray,
    max_range: float,
    step: float,
    out: np.ndarray,
) -> None:
    """Distance along each unit ray ``dirs[r]`` from ``origin`` to the heightfield surface.

    Steps of ``step`` metres until the ray is at or below the surface, then interpolates the crossing
    linearly between the last two samples; ``max_range`` when nothing is hit, 0 when the origin is
    already below the surface.
    """
    inv = 1.0 / res
    ox, oy, oz = origin[0], origin[1], origin[2]
    for r in range(dirs.shape[0]):
        dx, dy, dz = dirs[r, 0], dirs[r, 1], dirs[r, 2]
        s_prev = oz - _bilinear(h, x0, y0, inv, ox, oy)
        if s_prev <= 0.0:
            out[r] = 0.0
            continue
        result = max_range
        t_prev = 0.0
        t = step
        while t_prev < max_range:
            tt = min(t, max_range)
            s = oz + dz * tt - _bilinear(h, x0, y0, inv, ox + dx * tt, oy + dy * tt)
            if s <= 0.0:
                result = t_prev + (tt - t_prev) * s_prev / (s_prev - s)
                break
            s_prev = s
            t_prev = tt
            t += step
        out[r] = result


def warmup() -> None:
    """Compile (or load from cache) every kernel; call before forking workers so they inherit it."""
    h = np.zeros((2, 2))
    out = np.zeros(1)
    one = np.zeros(1)
    heights_at(h, 0.0, 0.0, 1.0, one, one, out, 0.0)
    yaw_grid_heights(h, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, one, one, out)
    march(h, 0.0, 0.0, 1.0, np.ones(3), np.array([[1.0, 0.0, -1.0]]), 1.0, 0.5, out)
