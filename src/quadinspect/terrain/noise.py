"""Perlin gradient noise and its fractal sum, in numpy, deterministic from a random generator.

Written here rather than taken from a package because terrain needs whole grids at once (one
vectorised evaluation of ~1.4 M points for the 120 m site) and bit-identical results from a seed.
"""

from __future__ import annotations

import numpy as np


def _fade(t: np.ndarray) -> np.ndarray:
    """Perlin's quintic fade 6t^5 - 15t^4 + 10t^3 (C2-continuous, so slopes are continuous)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def perlin2(x: np.ndarray, y: np.ndarray, frequency: float, rng: np.random.Generator) -> np.ndarray:
    """2D Perlin noise at points (x, y) (m) with ``frequency`` lattice cells per metre.

    Random unit gradients sit on an integer lattice in scaled coordinates; values lie in about
    [-0.7, 0.7] with zero mean. The gradient lattice is drawn from ``rng``, so the same generator state
    gives the same field.
    """
    if not frequency > 0:
        raise ValueError(f"noise frequency must be > 0, got {frequency}")
    u = np.asarray(x, dtype=np.float64) * frequency
    v = np.asarray(y, dtype=np.float64) * frequency
    u0 = np.floor(u.min()) if u.size else 0.0
    v0 = np.floor(v.min()) if v.size else 0.0
    u = u - u0
    v = v - v0
    nu = int(np.floor(u.max())) + 2 if u.size else 2
    nv = int(np.floor(v.max())) + 2 if v.size else 2
    angle = rng.uniform(0.0, 2.0 * np.pi, size=(nv, nu))
    gx, gy = np.cos(angle), np.sin(angle)
    i = np.minimum(np.floor(u).astype(np.int64), nu - 2)
    j = np.minimum(np.floor(v).astype(np.int64), nv - 2)
    fu = u - i
    fv = v - j

    def corner(di: int, dj: int) -> np.ndarray:
        return gx[j + dj, i + di] * (fu - di) + gy[j + dj, i + di] * (fv - dj)

    su, sv = _fade(fu), _fade(fv)
    bottom = corner(0, 0) + su * (corner(1, 0) - corner(0, 0))
    top = corner(0, 1) + su * (corner(1, 1) - corner(0, 1))
    return bottom + sv * (top - bottom)


def fractal2(
    x: np.ndarray,
    y: np.ndarray,
    *,
    frequency: float,
    octaves: int,
    persistence: float,
    lacunarity: float = 2.0,
    rng: np.random.Generator,
) -> np.ndarray:
    """Fractal (fBm) sum of Perlin octaves, normalised so the sum of octave weights is 1.

    Octave k has frequency ``frequency * lacunarity**k`` and weight ``persistence**k``: the
    persistence is the *roughness* (higher = more small-scale relief). Values stay in about [-0.7, 0.7].
    """
    if octaves < 1:
        raise ValueError(f"octaves must be >= 1, got {octaves}")
    total = np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)
    weight_sum = 0.0
    for k in range(octaves):
        w = persistence**k
        total += w * perlin2(x, y, frequency * lacunarity**k, rng)
        weight_sum += w
    return total / weight_sum


def fractal_grid(
    nx: int,
    ny: int,
    resolution: float,
    *,
    amplitude: float,
    frequency: float,
    octaves: int,
    persistence: float,
    rng: np.random.Generator,
    origin: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """[ny, nx] fractal noise heights (m) on a grid, scaled so the peak |value| is ``amplitude``.

    Scaling by the realised peak (not a theoretical bound) makes ``amplitude`` mean what it says: the
    highest bump or deepest dip is exactly ``amplitude`` metres from the mean.
    """
    xs = origin[0] + np.arange(nx) * resolution
    ys = origin[1] + np.arange(ny) * resolution
    gx, gy = np.meshgrid(xs, ys)
    n = fractal2(gx, gy, frequency=frequency, octaves=octaves, persistence=persistence, rng=rng)
    peak = float(np.abs(n).max())
    return n * (amplitude / peak) if peak > 0 else n
