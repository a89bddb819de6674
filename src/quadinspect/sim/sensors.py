"""Exteroception: a yaw-aligned height map, a front depth map and a ring of horizontal rays.

Terrain and obstacles take two paths, because that is what is cheap (facts.md): MuJoCo rays into a
heightfield cost ~40 µs each, so the **terrain** is ray-marched on the height array, while
**obstacles** (static boxes, capsules, cylinders) are intersected exactly by a compiled kernel
with a bounding-sphere cull (:mod:`quadinspect.sim.raycast`; tested against ``mj_multiRay``).
The height map reads a precomputed raster holding the top surface of terrain and obstacles (what a
downward-looking scanner sees; a bar overhead reads as the bar's top). All outputs are float32 and
written into caller-provided arrays (no per-step allocation of the outputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadinspect.sim import raycast
from quadinspect.sim.world import World


@dataclass(kw_only=True)
class HeightMapConfig:
    """2D grid of surface heights around the robot, aligned with its yaw."""

    length_m: float = 1.6
    """Extent along the robot's heading (m)."""
    width_m: float = 1.0
    """Extent across the heading (m)."""
    resolution_m: float = 0.1
    """Grid spacing (m); 1.6 × 1.0 at 0.1 gives 17 × 11 points."""
    forward_offset_m: float = 0.0
    """Shift of the grid centre ahead of the root (m)."""

    @property
    def shape(self) -> tuple[int, int]:
        return (int(round(self.length_m / self.resolution_m)) + 1, int(round(self.width_m / self.resolution_m)) + 1)


@dataclass(kw_only=True)
class DepthConfig:
    """Forward-looking depth camera (pinhole), fixed to the trunk."""

    width: int = 16
    """Horizontal pixels."""
    height: int = 12
    """Vertical pixels."""
    fov_h_deg: float = 87.0
    """Horizontal field of view (deg), as an Intel RealSense D435."""
    fov_v_deg: float = 58.0
    """Vertical field of view (deg)."""
    max_range_m: float = 3.0
    """Distance reported for no hit (m)."""
    position_m: tuple[float, float, float] = (0.30, 0.0, 0.05)
    """Camera position in the base frame (m), at the Go2's head."""
    pitch_deg: float = 20.0
    """Downward tilt of the optical axis (deg)."""
    rate_hz: float = 20.0
    """Update rate (Hz); between updates the last image is kept. Must divide the policy rate."""


@dataclass(kw_only=True)
class RayRingConfig:
    """Horizontal rays over 360° around the robot (a 2D lidar)."""

    num_rays: int = 72
    """Rays, evenly spaced in yaw starting straight ahead, counter-clockwise."""
    max_range_m: float = 5.0
    """Distance reported for no hit (m)."""
    height_offset_m: float = 0.0
    """Height of the ray plane above the root (m)."""


@dataclass(kw_only=True)
class SensorConfig:
    """Which sensors run; None switches one off."""

    height_map: HeightMapConfig | None = None
    depth: DepthConfig | None = None
    rays: RayRingConfig | None = None
    march_step_m: float = 0.1
    """Ray-march step on the terrain (m); the crossing is refined linearly inside the step."""

    @staticmethod
    def all() -> SensorConfig:
        """Every sensor with its defaults."""
        return SensorConfig(height_map=HeightMapConfig(), depth=DepthConfig(), rays=RayRingConfig())


@dataclass
class SurfaceRaster:
    """Top surface of terrain and obstacles on a regular grid (for the height map)."""

    heights: np.ndarray
    resolution: float
    origin: tuple[float, float]


def surface_raster(world: World, resolution: float = 0.05) -> SurfaceRaster:
    """Rasterise terrain + obstacle tops once per world (rays straight down onto obstacle footprints);
    on the heightfield's own grid, or at ``resolution`` over ``world.bounds`` for a plane."""
    hf = world.heightfield
    if hf is not None:
        res, origin = hf.resolution, hf.origin
        heights = hf.heights.astype(np.float64).copy()
    else:
        xmin, ymin, xmax, ymax = world.bounds
        res, origin = resolution, (xmin, ymin)
        nx = int(math.ceil((xmax - xmin) / res)) + 1
        ny = int(math.ceil((ymax - ymin) / res)) + 1
        heights = np.zeros((ny, nx))
    if world.obstacles:
        raycast.raise_to_primitive_tops(*raycast.primitive_arrays(world.obstacles), heights, origin[0], origin[1], res)
    return SurfaceRaster(heights=heights, resolution=res, origin=origin)


class SensorSuite:
    """Computes the configured sensors of one env in one world; reused every step."""

    def __init__(self, cfg: SensorConfig, world: World, raster: SurfaceRaster | None = None):
        self.cfg = cfg
        self.world = world
        self.raster = raster if raster is not None else surface_raster(world)
        self.has_obstacles = bool(world.obstacles)
        raycast.warmup()
        self._prims = raycast.primitive_arrays(world.obstacles)
        if world.heightfield is not None:
            self._coarse = raycast.coarse_max(world.heightfield.heights)
        hm = cfg.height_map
        if hm is not None:
            nl, nw = hm.shape
            u = np.linspace(-hm.length_m / 2, hm.length_m / 2, nl) + hm.forward_offset_m
            v = np.linspace(hm.width_m / 2, -hm.width_m / 2, nw)  # left to right
            self._hm_u, self._hm_v = (a.ravel().copy() for a in np.meshgrid(u, v, indexing="ij"))
            self._hm_out = np.zeros(self._hm_u.size)
        rr = cfg.rays
        if rr is not None:
            a = np.arange(rr.num_rays) * (2 * math.pi / rr.num_rays)
            self._ring_local = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
            self._ring_dist = np.zeros(rr.num_rays)
            self._ring_dirs = np.zeros((rr.num_rays, 3))
            self._ring_terrain = np.zeros(rr.num_rays)
            self._ring_origin = np.zeros(3)
        dc = cfg.depth
        if dc is not None:
            # Pinhole directions in the camera frame (x forward, y left, z up), row 0 = top of image.
            th = math.tan(math.radians(dc.fov_h_deg) / 2)
            tv = math.tan(math.radians(dc.fov_v_deg) / 2)
            ys = np.linspace(th, -th, dc.width)
            zs = np.linspace(tv, -tv, dc.height)
            zz, yy = np.meshgrid(zs, ys, indexing="ij")
            d = np.stack([np.ones_like(yy), yy, zz], axis=-1).reshape(-1, 3)
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            p = math.radians(dc.pitch_deg)
            rot = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
            self._depth_local = d @ rot.T  # pitched down about the camera y axis
            self._depth_pos = np.asarray(dc.position_m)
            self._depth_dist = np.zeros(len(d))
            self._depth_terrain = np.zeros(len(d))

    # --- terrain ray-march --------------------------------------------------------------------------
    def _march(self, origin: np.ndarray, dirs: np.ndarray, max_range: float, out: np.ndarray) -> np.ndarray:
        """Distance along each unit ray to the terrain (``max_range`` when no hit), into ``out``."""
        hf = self.world.heightfield
        if hf is None:  # plane z = 0: closed form
            vz = dirs[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(vz < -1e-9, -origin[2] / vz, max_range)
            out[:] = np.clip(np.where(t < 0, 0.0, t), 0.0, max_range)
            return out
        raycast.march(
            hf.heights,
            self._coarse,
            hf.origin[0],
            hf.origin[1],
            hf.resolution,
            origin,
            dirs,
            max_range,
            self.cfg.march_step_m,
            out,
        )
        return out

    def _obstacles(self, origin: np.ndarray, dirs: np.ndarray, out: np.ndarray, rng: float) -> np.ndarray:
        """Distance along each ray to the nearest obstacle (``rng`` when none), into ``out``."""
        if not self.has_obstacles:
            out[:] = rng
            return out
        raycast.rays_vs_primitives(*self._prims, origin, dirs, rng, out)
        return out

    # --- sensors ---------------------------------------------------------------------------------------
    def height_map(self, root_pos: np.ndarray, yaw: float, out: np.ndarray) -> None:
        """Surface height minus root height (m) on the yaw-aligned grid, shape ``HeightMapConfig.shape``."""
        r = self.raster
        raycast.yaw_grid_heights(
            r.heights,
            r.origin[0],
            r.origin[1],
            r.resolution,
            root_pos[0],
            root_pos[1],
            root_pos[2],
            yaw,
            self._hm_u,
            self._hm_v,
            self._hm_out,
        )
        out.reshape(-1)[:] = self._hm_out

    def rays(self, root_pos: np.ndarray, yaw: float, out: np.ndarray) -> None:
        """Distance (m) to the nearest terrain or obstacle along each horizontal ray."""
        rr = self.cfg.rays
        dirs, o = self._ring_dirs, self._ring_origin
        raycast.yaw_rotate(self._ring_local, yaw, dirs)
        o[:] = root_pos
        o[2] += rr.height_offset_m
        ob = self._obstacles(o, dirs, self._ring_dist, rr.max_range_m)
        np.minimum(ob, self._march(o, dirs, rr.max_range_m, self._ring_terrain), out=out)

    def depth(self, root_pos: np.ndarray, root_rot: np.ndarray, out: np.ndarray) -> None:
        """Distance (m) along each camera ray, image ``[height, width]``, row 0 at the top."""
        dc = self.cfg.depth
        dirs = self._depth_local @ root_rot.T
        o = root_pos + root_rot @ self._depth_pos
        ob = self._obstacles(o, dirs, self._depth_dist, dc.max_range_m)
        np.minimum(ob, self._march(o, dirs, dc.max_range_m, self._depth_terrain), out=out.reshape(-1))
