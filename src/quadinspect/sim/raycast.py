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
def yaw_rotate(local: np.ndarray, yaw: float, out: np.ndarray) -> None:
    """``out = Rz(yaw) @ local`` row by row ([n, 3] directions)."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    for r in range(local.shape[0]):
        out[r, 0] = c * local[r, 0] - s * local[r, 1]
        out[r, 1] = s * local[r, 0] + c * local[r, 1]
        out[r, 2] = local[r, 2]


BLOCK = 8
"""Cells per side of the coarse max-height tiles used to skip empty space while marching."""


def coarse_max(h: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """Max height per ``block``×``block`` tile, dilated by one tile: every point within one tile width
    (``block`` cells) of a tile is at most that tile's value — the bound :func:`march` skips with."""
    ny, nx = h.shape
    ty, tx = -(-ny // block), -(-nx // block)
    padded = np.full((ty * block, tx * block), -np.inf)
    padded[:ny, :nx] = h
    tiles = padded.reshape(ty, block, tx, block).max(axis=(1, 3))
    p = np.pad(tiles, 1, mode="edge")
    return np.max([p[1 + di : 1 + di + ty, 1 + dj : 1 + dj + tx] for di in (-1, 0, 1) for dj in (-1, 0, 1)], axis=0)


@numba.njit(cache=True, fastmath=True)
def march(
    h: np.ndarray,
    coarse: np.ndarray,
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
    already below the surface. Where the ray stays above the tile bound ``coarse`` (see
    :func:`coarse_max`) for a whole tile width, it jumps that far at once.
    """
    inv = 1.0 / res
    ny, nx = h.shape
    cy, cx = coarse.shape
    jump = BLOCK * res
    ox, oy, oz = origin[0], origin[1], origin[2]
    for r in range(dirs.shape[0]):
        dx, dy, dz = dirs[r, 0], dirs[r, 1], dirs[r, 2]
        drop = max(-dz, 0.0) * jump  # how far the ray can descend over one jump
        s_prev = oz - _bilinear(h, x0, y0, inv, ox, oy)
        if s_prev <= 0.0:
            out[r] = 0.0
            continue
        result = max_range
        t_prev = 0.0
        while t_prev < max_range:
            px = ox + dx * t_prev
            py = oy + dy * t_prev
            ti = min(max(int((py - y0) * inv) // BLOCK, 0), cy - 1)
            tj = min(max(int((px - x0) * inv) // BLOCK, 0), cx - 1)
            if oz + dz * t_prev - drop > coarse[ti, tj] and t_prev + jump < max_range:
                t_prev += jump  # the whole jump stays above every surface it passes over
                s_prev = oz + dz * t_prev - _bilinear(h, x0, y0, inv, ox + dx * t_prev, oy + dy * t_prev)
                continue
            tt = min(t_prev + step, max_range)
            s = oz + dz * tt - _bilinear(h, x0, y0, inv, ox + dx * tt, oy + dy * tt)
            if s <= 0.0:
                # a ray already at or below the surface at t_prev (a jump that landed there, or a
                # grazing ray in float rounding) ends where it is: never a division by zero
                denom = s_prev - s
                result = t_prev + (tt - t_prev) * s_prev / denom if s_prev > 0.0 and denom > 0.0 else t_prev
                break
            s_prev = s
            t_prev = tt
        out[r] = result


def warmup() -> None:
    """Compile (or load from cache) every kernel; call before forking workers so they inherit it."""
    h = np.zeros((2, 2))
    out = np.zeros(1)
    one = np.zeros(1)
    yaw_grid_heights(h, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, one, one, out)
    march(h, coarse_max(h), 0.0, 0.0, 1.0, np.ones(3), np.array([[1.0, 0.0, -1.0]]), 1.0, 0.5, out)
    yaw_rotate(np.zeros((1, 3)), 0.0, np.zeros((1, 3)))
    prims = primitive_arrays([])
    rays_vs_primitives(*prims, np.zeros(3), np.array([[1.0, 0.0, 0.0]]), 1.0, out)


def primitive_arrays(obstacles: list) -> tuple[np.ndarray, ...]:
    """Pack ``sim.world.Obstacle``s into the arrays :func:`rays_vs_primitives` takes."""
    kinds = {"box": KIND_BOX, "capsule": KIND_CAPSULE, "cylinder": KIND_CYLINDER}
    n = len(obstacles)
    kind = np.zeros(n, np.int64)
    pos = np.zeros((n, 3))
    rot = np.zeros((n, 3, 3))
    size = np.zeros((n, 3))
    rbound = np.zeros(n)
    for i, ob in enumerate(obstacles):
        kind[i] = kinds[ob.kind]
        pos[i] = ob.pos
        w, x, y, z = np.asarray(ob.quat, dtype=np.float64) / np.linalg.norm(ob.quat)
        rot[i] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
        size[i, : len(ob.size)] = ob.size
        if ob.kind == "box":
            rbound[i] = float(np.linalg.norm(size[i]))
        elif ob.kind == "capsule":
            rbound[i] = size[i, 0] + size[i, 1]
        else:
            rbound[i] = float(np.hypot(size[i, 0], size[i, 1]))
    return kind, pos, rot, size, rbound


# --- rays against static primitives ------------------------------------------------------------------
# One mj_multiRay call measured ~1 µs per ray here, because it visits every geom of the model for every
# ray; obstacles are static boxes/capsules/cylinders, so a compiled loop with a bounding-sphere cull
# does the same exact intersection for a fraction of that.

KIND_BOX, KIND_CAPSULE, KIND_CYLINDER = 0, 1, 2


@numba.njit(cache=True, fastmath=True, inline="always")
def _ray_box(ox, oy, oz, dx, dy, dz, sx, sy, sz) -> float:
    tmin = -1e30
    tmax = 1e30
    for o, d, s in ((ox, dx, sx), (oy, dy, sy), (oz, dz, sz)):
        if abs(d) < 1e-12:
            if o < -s or o > s:
                return -1.0
        else:
            t1 = (-s - o) / d
            t2 = (s - o) / d
            if t1 > t2:
                t1, t2 = t2, t1
            tmin = max(tmin, t1)
            tmax = min(tmax, t2)
            if tmin > tmax:
                return -1.0
    if tmax < 0.0:
        return -1.0
    return max(tmin, 0.0)


@numba.njit(cache=True, fastmath=True, inline="always")
def _ray_side(ox, oy, oz, dx, dy, dz, r, hl) -> float:
    """Nearest t >= 0 on the lateral surface x² + y² = r², |z| <= hl (-1 if none)."""
    a = dx * dx + dy * dy
    if a < 1e-12:
        return -1.0
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - r * r
    disc = b * b - a * c
    if disc < 0.0:
        return -1.0
    sq = math.sqrt(disc)
    for t in ((-b - sq) / a, (-b + sq) / a):
        if t >= 0.0 and abs(oz + t * dz) <= hl:
            return t
    return -1.0


@numba.njit(cache=True, fastmath=True, inline="always")
def _ray_sphere(ox, oy, oz, dx, dy, dz, r) -> float:
    b = ox * dx + oy * dy + oz * dz
    c = ox * ox + oy * oy + oz * oz - r * r
    disc = b * b - c
    if disc < 0.0:
        return -1.0
    sq = math.sqrt(disc)
    if -b - sq >= 0.0:
        return -b - sq
    if -b + sq >= 0.0:
        return 0.0 if c <= 0.0 else -b + sq
    return -1.0


@numba.njit(cache=True, fastmath=True, inline="always")
def _nearest(a: float, b: float) -> float:
    if a < 0.0:
        return b
    if b < 0.0:
        return a
    return min(a, b)


@numba.njit(cache=True, fastmath=True, inline="always")
def _hit(k: int, R: np.ndarray, size: np.ndarray, px, py, pz, wx, wy, wz) -> float:
    """Ray (origin at ``-(px, py, pz)`` from the geom centre, unit direction w, world axes) vs one geom."""
    # Ray origin and direction in the geom frame: R^T (origin - pos), R^T w.
    ox = -(R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz)
    oy = -(R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz)
    oz = -(R[0, 2] * px + R[1, 2] * py + R[2, 2] * pz)
    dx = R[0, 0] * wx + R[1, 0] * wy + R[2, 0] * wz
    dy = R[0, 1] * wx + R[1, 1] * wy + R[2, 1] * wz
    dz = R[0, 2] * wx + R[1, 2] * wy + R[2, 2] * wz
    if k == KIND_BOX:
        return _ray_box(ox, oy, oz, dx, dy, dz, size[0], size[1], size[2])
    rad, hl = size[0], size[1]
    t = _ray_side(ox, oy, oz, dx, dy, dz, rad, hl)
    if k == KIND_CAPSULE:
        t = _nearest(t, _ray_sphere(ox, oy, oz - hl, dx, dy, dz, rad))
        return _nearest(t, _ray_sphere(ox, oy, oz + hl, dx, dy, dz, rad))
    for cap in (-hl, hl):
        if abs(dz) > 1e-12:
            tc = (cap - oz) / dz
            if tc >= 0.0:
                qx = ox + tc * dx
                qy = oy + tc * dy
                if qx * qx + qy * qy <= rad * rad:
                    t = _nearest(t, tc)
    if ox * ox + oy * oy <= rad * rad and abs(oz) <= hl:
        t = 0.0
    return t


@numba.njit(cache=True, fastmath=True)
def rays_vs_primitives(
    kind: np.ndarray,
    pos: np.ndarray,
    rot: np.ndarray,
    size: np.ndarray,
    rbound: np.ndarray,
    origin: np.ndarray,
    dirs: np.ndarray,
    max_range: float,
    out: np.ndarray,
) -> None:
    """Distance along each unit ray to the nearest primitive (``max_range`` if none within range).

    Primitives: ``kind`` (box/capsule/cylinder), centre ``pos``, world-from-local rotation ``rot``
    [n, 3, 3], MuJoCo ``size`` (box half-extents; capsule/cylinder radius, half-length along local z)
    and bounding radius ``rbound``. Geoms whose bounding sphere lies beyond ``max_range`` are skipped.
    """
    for r in range(dirs.shape[0]):
        out[r] = max_range
    for g in range(kind.shape[0]):
        px = pos[g, 0] - origin[0]
        py = pos[g, 1] - origin[1]
        pz = pos[g, 2] - origin[2]
        rb = rbound[g]
        if math.sqrt(px * px + py * py + pz * pz) - rb > max_range:
            continue
        for r in range(dirs.shape[0]):
            wx, wy, wz = dirs[r, 0], dirs[r, 1], dirs[r, 2]
            # Cull: the ray passes farther from the centre than the bounding radius.
            along = px * wx + py * wy + pz * wz
            if along < -rb:
                continue
            cx = px - along * wx
            cy = py - along * wy
            cz = pz - along * wz
            if cx * cx + cy * cy + cz * cz > rb * rb:
                continue
            t = _hit(kind[g], rot[g], size[g], px, py, pz, wx, wy, wz)
            if t >= 0.0 and t < out[r]:
                out[r] = t


@numba.njit(cache=True, fastmath=True)
def raise_to_primitive_tops(
    kind: np.ndarray,
    pos: np.ndarray,
    rot: np.ndarray,
    size: np.ndarray,
    rbound: np.ndarray,
    heights: np.ndarray,
    x0: float,
    y0: float,
    res: float,
) -> None:
    """Raise each grid vertex of ``heights`` to the top surface of any primitive above it (a vertical
    ray from above per vertex inside each primitive's bounding circle)."""
    ny, nx = heights.shape
    for g in range(kind.shape[0]):
        rb = rbound[g]
        top = pos[g, 2] + rb + 1.0
        j0 = max(int(math.floor((pos[g, 0] - rb - x0) / res)), 0)
        j1 = min(int(math.ceil((pos[g, 0] + rb - x0) / res)), nx - 1)
        i0 = max(int(math.floor((pos[g, 1] - rb - y0) / res)), 0)
        i1 = min(int(math.ceil((pos[g, 1] + rb - y0) / res)), ny - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                px = pos[g, 0] - (x0 + j * res)
                py = pos[g, 1] - (y0 + i * res)
                t = _hit(kind[g], rot[g], size[g], px, py, pos[g, 2] - top, 0.0, 0.0, -1.0)
                if t >= 0.0 and top - t > heights[i, j]:
                    heights[i, j] = top - t
