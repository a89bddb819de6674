"""The site record and the one reader/writer of its files.

Files (``save_site``/``load_site``): ``site.json`` (metadata, components, obstacles) and
``heightmap.npy`` (float32 [ny, nx], ``heights[i, j]`` at x = xmin + j·res, y = ymin + i·res). Downstream
stages read only these two files: the mission through :func:`load_site`, planning and the report
through :mod:`quadinspect.site_file` (the same fields, no simulator). Sites come from the procedural
highway (:mod:`quadinspect.terrain.highway`) or user height maps
(:mod:`quadinspect.terrain.heightmap_import`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import check_sha256, ensure_dir, file_sha256, save_npy, write_json
from quadinspect.sim.config import SITE_FRICTION
from quadinspect.sim.world import Heightfield, Obstacle, World
from quadinspect.site_file import HEIGHTMAP_FILE, SITE_FILE, heightmap_path, read_site_json, site_json_path

__all__ = ["HEIGHTMAP_FILE", "MAX_VERTICES", "SITE_FILE", "Site", "SiteComponent", "component_counts"]

MAX_VERTICES = 25_000_000
"""Largest height map accepted (vertices): ~100 MB as float32, 500 m × 500 m at 0.1 m."""
_CORE = ("type", "name", "position", "extent")


@dataclass(kw_only=True)
class SiteComponent:
    """One described part of a site (a strip of the cross-section, a step, a guardrail line, a rock …)."""

    type: str
    """Component type: ``carriageway``, ``guardrail``, ``rock``, ``user_terrain`` …"""
    name: str
    """Human-readable name."""
    position: list[float]
    """Representative point [x, y, z] (m, world frame)."""
    extent: list[float]
    """Footprint [xmin, ymin, xmax, ymax] (m)."""
    details: dict[str, Any] = field(default_factory=dict)
    """Type-specific fields, each named with its unit (``height_m``, ``clearance_m``, ``posts`` …)."""

    def to_json(self) -> dict[str, Any]:
        return {"type": self.type, "name": self.name, "position": self.position, "extent": self.extent, **self.details}

    @classmethod
    def from_json(cls, record: dict[str, Any]) -> SiteComponent:
        return cls(
            type=str(record["type"]),
            name=str(record.get("name", "")),
            position=list(record.get("position", [])),
            extent=list(record.get("extent", [])),
            details={k: v for k, v in record.items() if k not in _CORE},
        )


@dataclass(kw_only=True)
class Site:
    """A built or loaded site: the world plus its description."""

    world: World
    components: list[SiteComponent] = field(default_factory=list)
    """The described parts of the site (procedural sites; one ``user_terrain`` for imported ones)."""
    seed: int | None = None
    source: str = "procedural"
    """``procedural`` or the imported height-map file names."""
    config: dict = field(default_factory=dict)

    @property
    def heightfield(self) -> Heightfield:
        assert self.world.heightfield is not None
        return self.world.heightfield

    @property
    def size_xy(self) -> tuple[float, float]:
        b = self.world.bounds
        return (b[2] - b[0], b[3] - b[1])

    def metadata(self) -> dict:
        """The content of site.json."""
        h = self.heightfield.heights
        sx, sy = self.size_xy
        return {
            "size_m": round(sx, 6) if abs(sx - sy) < 1e-9 else [round(sx, 6), round(sy, 6)],
            "area_m2": round(sx * sy, 3),
            "bounds_m": [round(float(v), 6) for v in self.world.bounds],
            "resolution_m": self.heightfield.resolution,
            "elevation_min_m": round(float(h.min()), 4),
            "elevation_max_m": round(float(h.max()), 4),
            "friction": self.world.friction,
            "seed": self.seed,
            "source": self.source,
            "heightmap_file": HEIGHTMAP_FILE,
            "heightmap_shape": list(h.shape),
            "heightmap_layout": "float32 [ny, nx]; heights[i, j] is the ground at x = xmin + j * resolution_m, "
            "y = ymin + i * resolution_m (m)",
            "components": [c.to_json() for c in self.components],
            "component_counts": component_counts(self.components),
            "obstacles": [
                {
                    "kind": o.kind,
                    "pos": [round(float(v), 4) for v in o.pos],
                    "size": [round(float(v), 4) for v in o.size],
                    "quat": [round(float(v), 6) for v in o.quat],
                    "component": o.component,
                    "rgba": [round(float(v), 3) for v in o.rgba],
                }
                for o in self.world.obstacles
            ],
            "config": self.config,
        }


def component_counts(components: list[SiteComponent]) -> dict[str, int]:
    """Number of components of each type."""
    counts: dict[str, int] = {}
    for c in components:
        counts[c.type] = counts.get(c.type, 0) + 1
    return counts


def grid_count(size: float, resolution: float, what: str) -> int:
    """Vertices along a side; the size must be a whole number of cells."""
    if not size > 0:
        raise QuadinspectError(f"{what}: site size must be > 0 m, got {size}")
    if not resolution > 0:
        raise QuadinspectError(f"{what}: resolution must be > 0 m, got {resolution}")
    cells = size / resolution
    if abs(cells - round(cells)) > 1e-6 or round(cells) < 2:
        raise QuadinspectError(f"{what}: size {size} m is not a whole number (≥ 2) of {resolution} m cells")
    n = int(round(cells)) + 1
    if n * n > MAX_VERTICES:
        raise QuadinspectError(
            f"{what}: {n}×{n} height map exceeds {MAX_VERTICES:,} vertices; use a coarser resolution"
        )
    return n


def save_site(site: Site, out: Path) -> dict:
    """Write ``heightmap.npy`` and then ``site.json`` into ``out`` (each atomically); returns the metadata
    written. site.json records the height map's sha256 (``heightmap_sha256``), which :func:`load_site`
    checks: heights that do not belong to the JSON (an interrupted or hand-mixed folder) are refused.
    Use :func:`quadinspect.fileio.staged_dir` around it to replace a whole site folder at once."""
    out = ensure_dir(out)
    hm = save_npy(out / HEIGHTMAP_FILE, site.heightfield.heights.astype(np.float32))
    meta = site.metadata()
    meta["heightmap_sha256"] = file_sha256(hm)
    write_json(out / SITE_FILE, meta)
    return meta


def load_site(directory: Path) -> Site:
    """Rebuild a Site (World with heightfield and obstacles, components) from a site directory."""
    path = site_json_path(directory)
    meta = read_site_json(path)
    try:
        res = float(meta["resolution_m"])
        bounds = tuple(float(v) for v in meta["bounds_m"])
        hm = heightmap_path(path, meta)
        obstacles = [
            Obstacle(
                kind=o["kind"],
                pos=tuple(o["pos"]),
                size=tuple(o["size"]),
                quat=tuple(o.get("quat", (1, 0, 0, 0))),
                component=o.get("component", "obstacle"),
                rgba=tuple(o.get("rgba", (0.6, 0.6, 0.6, 1.0))),
            )
            for o in meta.get("obstacles", [])
        ]
        friction = float(meta.get("friction", SITE_FRICTION))
    except (KeyError, TypeError, ValueError) as e:
        raise QuadinspectError(f"{path}: malformed site file ({e.__class__.__name__}: {e})") from None
    if len(bounds) != 4 or not (np.isfinite(res) and res > 0) or not np.all(np.isfinite(bounds)):
        raise QuadinspectError(f"{path}: bounds_m must be 4 finite numbers and resolution_m a finite number > 0")
    if not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise QuadinspectError(f"{path}: bounds_m must have xmax > xmin and ymax > ymin, got {list(bounds)}")
    cells = ((bounds[2] - bounds[0]) / res + 1) * ((bounds[3] - bounds[1]) / res + 1)
    if cells > 4 * MAX_VERTICES:
        raise QuadinspectError(f"{path}: bounds_m / resolution_m describe {cells:.3g} height-map vertices")
    check_sha256(hm, meta.get("heightmap_sha256"), path)
    try:
        heights = np.load(hm, allow_pickle=False)
    except FileNotFoundError:
        raise QuadinspectError(f"{hm}: height map named by {path} not found") from None
    except (ValueError, OSError, EOFError) as e:
        raise QuadinspectError(f"{hm}: not a readable .npy array ({e})") from None
    ny, nx = heights.shape if heights.ndim == 2 else (0, 0)
    want = (round((bounds[3] - bounds[1]) / res) + 1, round((bounds[2] - bounds[0]) / res) + 1)
    if (ny, nx) != want:
        raise QuadinspectError(f"{hm}: height map shape {heights.shape} does not match bounds/resolution ({want})")
    try:
        hf = Heightfield(heights=heights, resolution=res, origin=(bounds[0], bounds[1]))
    except ValueError as e:
        raise QuadinspectError(f"{hm}: {e}") from None
    world = World(heightfield=hf, obstacles=obstacles, friction=friction, bounds=bounds)  # type: ignore[arg-type]
    return Site(
        world=world,
        components=[SiteComponent.from_json(c) for c in meta.get("components", [])],
        seed=meta.get("seed"),
        source=str(meta.get("source", "")),
        config=dict(meta.get("config", {})),
    )
