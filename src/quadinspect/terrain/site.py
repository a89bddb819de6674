"""The full-scale highway site (paper Sec. III.A, Figs. 5–6) and user height-map import.

The procedural site is a highway cross-section that runs along +y, so features change along x (the
coverage route's rows run along y and advance in x, as in the paper's Fig. 15). West to east, at the
default 120 m (positions scale with ``size_m``):

    0–12 m     rough unpaved ground, falling gently toward the ditch
    12–18 m    drainage ditch (26° banks, the lowest point of the site)
    18–30 m    berm, then the west embankment slope (17°) up to the road
    30 m       abrupt transition: kerb step (0.2 m), gutter channel, guardrail
    30–60.5 m  shoulder, carriageway (3 lanes, 2 % crossfall), median with two guardrails,
               carriageway, shoulder, gutter, guardrail, kerb step
    60.5–70 m  east embankment slope (15°) down to natural ground
    70–78 m    rough unpaved ground
    78–120 m   cut slope in three terraces separated by abrupt steps (0.25 m, 0.3 m), up to a rough
               hilltop — the highest point of the site

Fractal noise roughens every unpaved surface (weighted by surface type, zero on paving); rocks and
vegetation are scattered on unpaved ground and a few fallen rocks lie on the carriageway. Finally the
height map is mapped affinely onto the target elevation range, so the default site spans exactly
−1.93 m … 5.33 m (paper) whatever the seed; flat strips stay flat under an affine map.

Files (``save_site``/``load_site``): ``site.json`` (metadata, components, obstacles) and
``heightmap.npy`` (float32 [ny, nx], ``heights[i, j]`` at x = j·res, y = i·res, lower-left corner at
the origin). Downstream stages read only these two files.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.sim.world import Heightfield, Obstacle, World
from quadinspect.terrain.base import yaw_quat
from quadinspect.terrain.noise import fractal_grid

SITE_FILE = "site.json"
HEIGHTMAP_FILE = "heightmap.npy"
DESIGN_SIZE = 120.0
"""Size (m) at which the cross-section below is laid out; other sizes scale it."""
MAX_VERTICES = 25_000_000
"""Largest height map accepted (vertices): ~100 MB as float32, 500 m × 500 m at 0.1 m."""

# Cross-section profile at 120 m: (x m, z m) control points, linear between them. Two points at the
# same x (a hair apart) make an abrupt step.
_PROFILE = (
    (0.0, -0.3),
    (12.0, -0.8),
    (14.3, -1.93),
    (15.7, -1.93),
    (18.0, -0.8),
    (20.0, -0.8),
    (30.0, 2.2),
    (30.001, 2.4),
    (33.0, 2.4),
    (44.25, 2.625),
    (46.25, 2.625),
    (57.5, 2.4),
    (60.5, 2.4),
    (60.501, 2.2),
    (70.0, -0.3),
    (78.0, 0.0),
    (86.0, 1.5),
    (86.001, 1.75),
    (96.0, 3.0),
    (96.001, 3.3),
    (108.0, 5.0),
    (120.0, 5.1),
)
# Weight of the small-scale roughness by position (x m, weight): 0 on paving and under the guardrails
# (so the creep gap is constant), 0.25 on the median's grass strip.
_ROUGH_WEIGHT = (
    (0.0, 1.0),
    (11.0, 1.0),
    (12.5, 0.3),
    (17.5, 0.3),
    (19.0, 0.6),
    (21.0, 0.4),
    (29.9, 0.4),
    (29.95, 0.0),
    (44.7, 0.0),
    (44.9, 0.25),
    (45.6, 0.25),
    (45.8, 0.0),
    (60.55, 0.0),
    (60.6, 0.4),
    (69.0, 0.4),
    (71.0, 1.0),
    (77.0, 1.0),
    (79.0, 0.5),
    (107.0, 0.5),
    (110.0, 1.0),
    (120.0, 1.0),
)
# Weight of the large-scale undulation: natural ground only.
_UNDULATION_WEIGHT = (
    (0.0, 1.0),
    (10.0, 1.0),
    (12.0, 0.0),
    (70.0, 0.0),
    (72.0, 1.0),
    (78.0, 1.0),
    (80.0, 0.3),
    (106.0, 0.3),
    (110.0, 1.0),
    (120.0, 1.0),
)
# Strips (type, name, x0, x1) at 120 m, for the component list.
_STRIPS = (
    ("rough_ground", "west unpaved ground", 0.0, 12.0),
    ("drainage_ditch", "drainage ditch", 12.0, 18.0),
    ("rough_ground", "berm", 18.0, 20.0),
    ("embankment_slope", "west embankment slope", 20.0, 30.0),
    ("shoulder", "west shoulder", 30.0, 33.0),
    ("carriageway", "westbound carriageway", 33.0, 44.25),
    ("median", "central median", 44.25, 46.25),
    ("carriageway", "eastbound carriageway", 46.25, 57.5),
    ("shoulder", "east shoulder", 57.5, 60.5),
    ("embankment_slope", "east embankment slope", 60.5, 70.0),
    ("rough_ground", "east unpaved ground", 70.0, 78.0),
    ("cut_slope", "cut slope, lower terrace", 78.0, 86.0),
    ("cut_slope", "cut slope, middle terrace", 86.0, 96.0),
    ("cut_slope", "cut slope, upper terrace", 96.0, 108.0),
    ("rough_ground", "hilltop", 108.0, 120.0),
)
# Abrupt transitions (x at 120 m, name).
_STEPS = (
    (30.0, "west kerb step"),
    (60.5, "east kerb step"),
    (86.0, "lower terrace step"),
    (96.0, "upper terrace step"),
)
# Gutter channels (x0, x1 at 120 m) just inside each kerb: narrow gaps across the route's rows.
_GUTTERS = ((30.3, 30.6), (59.9, 60.2))
# Guardrail lines (x at 120 m): shoulder edges and both sides of the median.
_GUARDRAILS = (31.0, 44.5, 46.0, 59.5)
# Unpaved zones for rocks/vegetation (x0, x1 at 120 m) and the carriageway for fallen rocks.
_NATURAL = ((0.5, 11.5), (18.5, 29.5), (61.0, 77.5), (78.5, 119.5))
_CARRIAGEWAY = ((33.5, 44.0), (46.5, 57.0))
_PAVED = (30.0, 60.5)


@dataclass(kw_only=True)
class SiteConfig:
    """Parameters of the procedural highway site; defaults reproduce the paper's site."""

    size_m: float = 120.0
    """Side of the square site (m); the cross-section is laid out at 120 m and scales with this."""
    resolution_m: float = 0.1
    """Height-map resolution (m): 0.1 m halves the trot step rate vs a plane, 0.05 m costs 25 % more."""
    seed: int = 0
    """Seed of the noise, guardrail openings, rocks and vegetation."""
    friction: float = 0.7
    """Sliding friction of the ground and obstacles (paper: 0.7)."""
    elevation_min_m: float = -1.93
    """Lowest terrain height (m) of a 120 m site (paper Fig. 6)."""
    elevation_max_m: float = 5.33
    """Highest terrain height (m) of a 120 m site (paper Fig. 6)."""
    scale_elevation_with_size: bool = True
    """Scale the elevation range by size_m / 120 so slopes keep their angles on smaller sites."""
    rough_amplitude_m: float = 0.18
    """Peak of the small-scale roughness on fully rough ground (m)."""
    rough_frequency_per_m: float = 0.25
    """Base frequency of the roughness (noise cells per metre)."""
    rough_octaves: int = 4
    rough_persistence: float = 0.5
    """Octave weight ratio (the roughness)."""
    undulation_amplitude_m: float = 0.5
    """Peak of the large-scale undulation of natural ground (m)."""
    undulation_frequency_per_m: float = 0.02
    """(1/m): 50 m swells."""
    gutter_depth_m: float = 0.2
    """Depth of the gutter channels beside the kerbs (m); their width is 0.3 m."""
    guardrail_clearance_m: float = 0.29
    """Gap under the guardrail rails (m): the holes scenario's range (creep under, not walk under)."""
    guardrail_rail_height_m: float = 0.31
    """Vertical size of a rail (W-beam, m)."""
    guardrail_post_spacing_m: float = 2.0
    """Post spacing along a guardrail (m)."""
    guardrail_opening_m: float = 4.0
    """Length of the one opening (emergency crossing) in each guardrail line (m)."""
    rocks: int = 40
    """Isolated rocks on unpaved ground at 120 m (scaled by area)."""
    fallen_rocks: int = 4
    """Rocks lying on the carriageway at 120 m (scaled by area)."""
    trees: int = 30
    """Trees (cylinders) at 120 m (scaled by area)."""
    bushes: int = 30
    """Bushes (boxes) at 120 m (scaled by area)."""


@dataclass(kw_only=True)
class Site:
    """A built or loaded site: the world plus its description."""

    world: World
    components: list[dict] = field(default_factory=list)
    """One dict per component: type, name, position [x, y, z] (m), extent [xmin, ymin, xmax, ymax] (m)."""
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
            "components": self.components,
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


def component_counts(components: list[dict]) -> dict[str, int]:
    """Number of components of each type."""
    counts: dict[str, int] = {}
    for c in components:
        counts[c["type"]] = counts.get(c["type"], 0) + 1
    return counts


def _grid_count(size: float, resolution: float, what: str) -> int:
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


def _interp(x: np.ndarray, points: tuple[tuple[float, float], ...], scale: float) -> np.ndarray:
    px, pz = np.array(points).T
    return np.interp(x, px * scale, pz)


def _ground_min(world: World, x: float, y: float, r: float) -> float:
    """Lowest ground (m) under a disc of radius r: objects placed on it do not float."""
    u = np.array([-r, 0.0, r])
    gx, gy = np.meshgrid(x + u, y + u)
    return float(world.ground_height(gx, gy).min())


def _tilted_quat(rng: np.random.Generator, max_tilt: float) -> tuple[float, float, float, float]:
    """Random yaw, then a tilt of up to ``max_tilt`` rad about a random horizontal axis (wxyz)."""
    w0, _, _, z0 = yaw_quat(float(rng.uniform(0, 2 * np.pi)))
    tilt, axis = float(rng.uniform(0, max_tilt)), float(rng.uniform(0, 2 * np.pi))
    w1, s1 = np.cos(tilt / 2), np.sin(tilt / 2)
    x1, y1 = s1 * np.cos(axis), s1 * np.sin(axis)
    # q = q_tilt ⊗ q_yaw (tilt applied in the world frame after the yaw)
    return (float(w1 * w0), float(x1 * w0 + y1 * z0), float(y1 * w0 - x1 * z0), float(w1 * z0))


def _scaled_count(n: int, area_scale: float) -> int:
    return max(1, int(round(n * area_scale))) if n > 0 else 0


def build_site(cfg: SiteConfig | None = None) -> Site:
    """Build the procedural highway site (deterministic from ``cfg.seed``)."""
    cfg = cfg or SiteConfig()
    n = _grid_count(cfg.size_m, cfg.resolution_m, "site build")
    if not cfg.elevation_max_m > cfg.elevation_min_m:
        raise QuadinspectError(
            f"site build: elevation range must have max > min, got {cfg.elevation_min_m}…{cfg.elevation_max_m}"
        )
    s = cfg.size_m / DESIGN_SIZE
    res = cfg.resolution_m
    xs = np.arange(n) * res
    rng = np.random.default_rng([cfg.seed, 0x5173])
    raw = np.broadcast_to(_interp(xs, _PROFILE, s), (n, n)).copy()
    # Built at the 120 m design's heights; the affine map below scales them (by ~s with the default
    # scale_elevation_with_size), while frequencies scale with 1/s, so the whole design shrinks evenly.
    rough = fractal_grid(
        n,
        n,
        res,
        amplitude=cfg.rough_amplitude_m,
        frequency=cfg.rough_frequency_per_m / s,
        octaves=cfg.rough_octaves,
        persistence=cfg.rough_persistence,
        rng=rng,
    )
    swell = fractal_grid(
        n,
        n,
        res,
        amplitude=cfg.undulation_amplitude_m,
        frequency=cfg.undulation_frequency_per_m / s,
        octaves=2,
        persistence=0.5,
        rng=rng,
    )
    raw += _interp(xs, _ROUGH_WEIGHT, s)[None, :] * rough + _interp(xs, _UNDULATION_WEIGHT, s)[None, :] * swell
    for x0, x1 in _GUTTERS:
        inside = (xs > x0 * s) & (xs < x1 * s)
        raw[:, inside] -= cfg.gutter_depth_m
    # Affine map onto the target range: exact min/max, flat strips stay flat.
    k = s if cfg.scale_elevation_with_size else 1.0
    lo, hi = cfg.elevation_min_m * k, cfg.elevation_max_m * k
    rmin, rmax = float(raw.min()), float(raw.max())
    heights = lo + (raw - rmin) * ((hi - lo) / (rmax - rmin))
    heights = heights.astype(np.float32).astype(np.float64)  # what is saved is what is simulated
    hf = Heightfield(heights=heights, resolution=res, origin=(0.0, 0.0))
    world = World(heightfield=hf, friction=cfg.friction, bounds=(0.0, 0.0, cfg.size_m, cfg.size_m))
    vscale = (hi - lo) / (rmax - rmin)
    components = _strip_components(world, s, vscale, cfg)
    components += _add_guardrails(world, s, cfg, rng)
    components += _add_rocks_and_vegetation(world, s, cfg, rng)
    return Site(world=world, components=components, seed=cfg.seed, source="procedural", config=asdict(cfg))


def _strip_components(world: World, s: float, vscale: float, cfg: SiteConfig) -> list[dict]:
    """Component records of the cross-section strips, steps and gutters (measured on the final map)."""
    size = cfg.size_m
    hf = world.heightfield
    assert hf is not None
    xs = np.arange(hf.heights.shape[1]) * hf.resolution
    mean_profile = hf.heights.mean(axis=0)
    out = []
    for kind, name, x0, x1 in _STRIPS:
        a, b = x0 * s, min(x1 * s, size)
        m = (xs >= a) & (xs <= b)
        z = mean_profile[m]
        slope = float(np.degrees(np.arctan(np.abs(np.gradient(z, hf.resolution)).mean()))) if m.sum() > 2 else 0.0
        out.append(
            {
                "type": kind,
                "name": name,
                "position": [round((a + b) / 2, 3), round(size / 2, 3), round(float(z.mean()), 3)],
                "extent": [round(a, 3), 0.0, round(b, 3), size],
                "elevation_range_m": [round(float(hf.heights[:, m].min()), 3), round(float(hf.heights[:, m].max()), 3)],
                "mean_slope_deg": round(slope, 2),
            }
        )
    for x, name in _STEPS:
        xa, xb = x * s - 0.3, x * s + 0.3
        za, zb = float(np.interp(xa, xs, mean_profile)), float(np.interp(xb, xs, mean_profile))
        rise = float(np.diff(_interp(np.array([x - 0.002, x + 0.002]), _PROFILE, 1.0))[0])
        out.append(
            {
                "type": "step",
                "name": name,
                "position": [round(x * s, 3), round(size / 2, 3), round((za + zb) / 2, 3)],
                "extent": [round(xa, 3), 0.0, round(xb, 3), size],
                "height_m": round(abs(rise) * vscale, 3),
            }
        )
    for x0, x1 in _GUTTERS:
        a, b = x0 * s, x1 * s
        out.append(
            {
                "type": "gutter",
                "name": f"gutter at x={a:.1f} m",
                "position": [
                    round((a + b) / 2, 3),
                    round(size / 2, 3),
                    round(float(np.interp((a + b) / 2, xs, mean_profile)), 3),
                ],
                "extent": [round(a, 3), 0.0, round(b, 3), size],
                "depth_m": round(cfg.gutter_depth_m * vscale, 3),
            }
        )
    return out


def _add_guardrails(world: World, s: float, cfg: SiteConfig, rng: np.random.Generator) -> list[dict]:
    """Guardrail lines along y on the paving: posts + rail boxes with the creep gap beneath, each line
    broken by one opening. Appends the geoms to ``world.obstacles``; returns one component per line."""
    size = cfg.size_m
    post_w, rail_d = 0.08, 0.06
    out = []
    for x_design in _GUARDRAILS:
        x = x_design * s
        opening = min(cfg.guardrail_opening_m, size / 4)
        y_open = float(rng.uniform(size * 0.15, size * 0.85 - opening))
        segments = [(0.0, y_open), (y_open + opening, size)]
        z0 = float(world.ground_height(np.array([x - rail_d, x + rail_d]), np.array([size / 2] * 2)).max())
        under = z0 + cfg.guardrail_clearance_m
        top = under + cfg.guardrail_rail_height_m
        n_posts = 0
        for a, b in segments:
            if b - a < cfg.guardrail_post_spacing_m:
                continue
            world.obstacles.append(
                Obstacle(
                    kind="box",
                    pos=(x, (a + b) / 2, under + cfg.guardrail_rail_height_m / 2),
                    size=(rail_d / 2, (b - a) / 2, cfg.guardrail_rail_height_m / 2),
                    component="guardrail_rail",
                    rgba=(0.75, 0.75, 0.8, 1.0),
                )
            )
            count = int(np.floor((b - a) / cfg.guardrail_post_spacing_m)) + 1
            for y in np.linspace(a + post_w, b - post_w, count):
                g = float(world.ground_height(np.array([x]), np.array([y]))[0])
                world.obstacles.append(
                    Obstacle(
                        kind="box",
                        pos=(x, float(y), (g + top) / 2),
                        size=(post_w / 2, post_w / 2, (top - g) / 2),
                        component="guardrail_post",
                        rgba=(0.45, 0.45, 0.5, 1.0),
                    )
                )
            n_posts += count
        out.append(
            {
                "type": "guardrail",
                "name": f"guardrail at x={x:.1f} m",
                "position": [round(x, 3), round(size / 2, 3), round(under + cfg.guardrail_rail_height_m / 2, 3)],
                "extent": [round(x - rail_d / 2, 3), 0.0, round(x + rail_d / 2, 3), size],
                "clearance_m": cfg.guardrail_clearance_m,
                "rail_top_m": round(top - z0, 3),
                "posts": n_posts,
                "opening_m": [round(y_open, 3), round(y_open + opening, 3)],
            }
        )
    return out


def _random_point(
    rng: np.random.Generator, zones: tuple[tuple[float, float], ...], s: float, size: float
) -> tuple[float, float]:
    """A point uniform over the union of x-strips ``zones`` (120 m design units), inside the site."""
    widths = np.array([b - a for a, b in zones])
    a, b = zones[int(rng.choice(len(zones), p=widths / widths.sum()))]
    return float(rng.uniform(a * s, b * s)), float(rng.uniform(0.5, size - 0.5))


def _add_rocks_and_vegetation(world: World, s: float, cfg: SiteConfig, rng: np.random.Generator) -> list[dict]:
    """Scatter rocks (tilted boxes, partly sunk), trees (upright cylinders) and bushes (boxes) on unpaved
    ground and a few fallen rocks on the carriageway. Appends geoms; returns one component per item."""
    size = cfg.size_m
    area = s * s
    out = []

    def record(kind: str, name: str, x: float, y: float, z: float, r: float, **extra) -> None:
        out.append(
            {
                "type": kind,
                "name": name,
                "position": [round(x, 3), round(y, 3), round(z, 3)],
                "extent": [round(x - r, 3), round(y - r, 3), round(x + r, 3), round(y + r, 3)],
                **extra,
            }
        )

    def place_rock(i: int, zones: tuple[tuple[float, float], ...], label: str) -> None:
        x, y = _random_point(rng, zones, s, size)
        half = (float(rng.uniform(0.15, 0.6)), float(rng.uniform(0.15, 0.6)), float(rng.uniform(0.1, 0.4)))
        r = float(np.hypot(half[0], half[1]))
        z = _ground_min(world, x, y, r) + 0.6 * half[2]  # sunk by 40 % of its height: rests, never floats
        world.obstacles.append(
            Obstacle(
                kind="box",
                pos=(x, y, z),
                size=half,
                quat=_tilted_quat(rng, np.radians(15)),
                component="rock",
                rgba=(0.5, 0.48, 0.45, 1.0),
            )
        )
        record("rock", f"{label} {i}", x, y, z, r, size_m=[round(2 * v, 3) for v in half])

    for i in range(_scaled_count(cfg.rocks, area)):
        place_rock(i, _NATURAL, "rock")
    for i in range(_scaled_count(cfg.fallen_rocks, area)):
        place_rock(i, _CARRIAGEWAY, "fallen rock")
    for i in range(_scaled_count(cfg.trees, area)):
        x, y = _random_point(rng, _NATURAL, s, size)
        radius, half_len = float(rng.uniform(0.08, 0.25)), float(rng.uniform(1.0, 2.5))
        z = _ground_min(world, x, y, radius) + half_len - 0.05
        world.obstacles.append(
            Obstacle(
                kind="cylinder",
                pos=(x, y, z),
                size=(radius, half_len),
                component="vegetation",
                rgba=(0.35, 0.25, 0.15, 1.0),
            )
        )
        record("vegetation", f"tree {i}", x, y, z, radius, form="tree", height_m=round(2 * half_len, 3))
    for i in range(_scaled_count(cfg.bushes, area)):
        x, y = _random_point(rng, _NATURAL, s, size)
        half = (float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.2, 0.5)))
        r = float(np.hypot(half[0], half[1]))
        z = _ground_min(world, x, y, r) + half[2] - 0.05
        world.obstacles.append(
            Obstacle(
                kind="box",
                pos=(x, y, z),
                size=half,
                quat=yaw_quat(float(rng.uniform(0, np.pi))),
                component="vegetation",
                rgba=(0.2, 0.5, 0.2, 1.0),
            )
        )
        record("vegetation", f"bush {i}", x, y, z, r, form="bush", height_m=round(2 * half[2], 3))
    return out


# ---------------------------------------------------------------------------------------------- import


def load_heightmap(path: Path, resolution: float, elevation_range: tuple[float, float] | None = None) -> np.ndarray:
    """Read a user height map as float64 metres, [ny, nx] with row i at y = i · resolution.

    ``.npy``: a 2D float array of heights in metres, row 0 at the site's lower (south, y = 0) edge; if
    ``elevation_range`` is given the map is rescaled so its min/max land on it.
    ``.png``: 16-bit greyscale (Pillow mode I;16); 0…65535 maps linearly onto ``elevation_range``
    (required). Image row 0 is the *top* (north) edge, as an image is viewed, so rows are flipped.
    8-bit images are refused: 256 levels cannot carry a terrain's elevation.
    """
    path = Path(path)
    if not resolution > 0:
        raise QuadinspectError(f"{path}: resolution must be > 0 m/pixel, got {resolution}")
    if elevation_range is not None and not elevation_range[1] > elevation_range[0]:
        raise QuadinspectError(f"{path}: elevation range must be (min, max) with max > min, got {elevation_range}")
    if not path.is_file():
        raise QuadinspectError(f"{path}: height map file not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            h = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as e:
            raise QuadinspectError(f"{path}: not a readable .npy array ({e})") from None
        if not np.issubdtype(h.dtype, np.floating):
            raise QuadinspectError(f"{path}: height map must hold float metres, got dtype {h.dtype}")
        h = np.asarray(h, dtype=np.float64)
    elif suffix == ".png":
        h = _load_png16(path, elevation_range)
    else:
        raise QuadinspectError(f"{path}: unsupported height map format {suffix!r}; use .npy (metres) or 16-bit .png")
    if h.ndim != 2:
        raise QuadinspectError(f"{path}: height map must be 2D [rows, cols], got shape {h.shape}")
    if min(h.shape) < 2:
        raise QuadinspectError(f"{path}: height map must be at least 2×2, got shape {h.shape}")
    if h.size > MAX_VERTICES:
        raise QuadinspectError(f"{path}: {h.shape[0]}×{h.shape[1]} height map exceeds {MAX_VERTICES:,} vertices")
    if not np.all(np.isfinite(h)):
        raise QuadinspectError(f"{path}: height map contains {int(np.sum(~np.isfinite(h)))} NaN/Inf values")
    if suffix == ".npy" and elevation_range is not None:
        span = float(h.max() - h.min())
        lo, hi = elevation_range
        h = np.full_like(h, lo) if span == 0 else lo + (h - h.min()) * ((hi - lo) / span)
    return h


def _load_png16(path: Path, elevation_range: tuple[float, float] | None) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            mode = im.mode
            arr = np.array(im)
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise QuadinspectError(f"{path}: not a readable PNG ({e})") from None
    if mode in ("L", "P", "1", "LA", "RGB", "RGBA", "PA"):
        raise QuadinspectError(
            f"{path}: PNG mode {mode} is {'8-bit' if mode != '1' else '1-bit'} ({arr.dtype}); elevation needs a "
            "16-bit greyscale PNG (mode I;16)"
        )
    if mode not in ("I;16", "I;16B", "I;16L", "I"):
        raise QuadinspectError(f"{path}: unsupported PNG mode {mode}; use 16-bit greyscale (I;16)")
    if mode == "I" and (arr.min() < 0 or arr.max() > 65535):
        raise QuadinspectError(f"{path}: PNG values outside 0…65535; use 16-bit greyscale (I;16)")
    if elevation_range is None:
        raise QuadinspectError(f"{path}: a PNG height map needs --elevation-range MIN MAX (metres for 0 and 65535)")
    lo, hi = elevation_range
    return lo + arr[::-1].astype(np.float64) * ((hi - lo) / 65535.0)


def save_png16(path: Path, heights: np.ndarray, elevation_range: tuple[float, float]) -> None:
    """Write heights (m, row 0 at y = 0) as a 16-bit PNG that :func:`load_heightmap` reads back."""
    from PIL import Image

    lo, hi = elevation_range
    q = np.round((np.clip(heights, lo, hi) - lo) / (hi - lo) * 65535.0).astype(np.uint16)
    Image.fromarray(q[::-1].copy()).save(path)


def site_from_heightmaps(
    paths: list[Path],
    *,
    resolution: float,
    elevation_range: tuple[float, float] | None = None,
    friction: float = 0.7,
) -> Site:
    """A site from user height maps. Several files are tiles laid side by side along +x in the order
    given (each tile's first column one ``resolution`` east of the previous tile's last); all tiles must
    have the same number of rows. No components or obstacles are added: the terrain is used as given."""
    if not paths:
        raise QuadinspectError("site build: --heightmap needs at least one file")
    tiles = [load_heightmap(p, resolution, elevation_range) for p in paths]
    rows = {t.shape[0] for t in tiles}
    if len(rows) > 1:
        shapes = ", ".join(f"{p}: {t.shape}" for p, t in zip(paths, tiles, strict=True))
        raise QuadinspectError(
            f"height map tiles must have the same number of rows to sit side by side along x ({shapes})"
        )
    h = np.concatenate(tiles, axis=1).astype(np.float32).astype(np.float64)
    if h.size > MAX_VERTICES:
        raise QuadinspectError(f"site build: tiles together make {h.shape} vertices, over {MAX_VERTICES:,}")
    hf = Heightfield(heights=h, resolution=resolution, origin=(0.0, 0.0))
    sx, sy = hf.size
    world = World(heightfield=hf, friction=friction, bounds=(0.0, 0.0, sx, sy))
    names = [Path(p).name for p in paths]
    comp = {
        "type": "user_terrain",
        "name": " + ".join(names),
        "position": [sx / 2, sy / 2, float(h.mean())],
        "extent": [0.0, 0.0, sx, sy],
    }
    config = {
        "heightmaps": [str(p) for p in paths],
        "resolution_m": resolution,
        "elevation_range_m": list(elevation_range) if elevation_range else None,
        "friction": friction,
        "tiles": "concatenated along +x in the order given",
    }
    return Site(world=world, components=[comp], seed=None, source=", ".join(names), config=config)


# ------------------------------------------------------------------------------------------ save / load


def save_site(site: Site, out: Path) -> dict:
    """Write ``site.json`` and ``heightmap.npy`` into ``out``; returns the metadata written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    np.save(out / HEIGHTMAP_FILE, site.heightfield.heights.astype(np.float32))
    meta = site.metadata()
    (out / SITE_FILE).write_text(json.dumps(meta, indent=1, allow_nan=False))
    return meta


def load_site(directory: Path) -> Site:
    """Rebuild a Site (World with heightfield and obstacles, components) from a site directory."""
    directory = Path(directory)
    path = directory / SITE_FILE if directory.is_dir() else directory
    directory = path.parent
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: site file not found (run 'quadinspect site build' first)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise QuadinspectError(f"{path}: cannot read site file ({e})") from None
    except json.JSONDecodeError as e:
        raise QuadinspectError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    try:
        res = float(meta["resolution_m"])
        bounds = tuple(float(v) for v in meta["bounds_m"])
        hm = directory / meta.get("heightmap_file", HEIGHTMAP_FILE)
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
        friction = float(meta.get("friction", 0.7))
    except (KeyError, TypeError, ValueError) as e:
        raise QuadinspectError(f"{path}: malformed site file ({e.__class__.__name__}: {e})") from None
    if len(bounds) != 4 or not res > 0:
        raise QuadinspectError(f"{path}: bounds_m must have 4 values and resolution_m be > 0")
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
        components=list(meta.get("components", [])),
        seed=meta.get("seed"),
        source=str(meta.get("source", "")),
        config=dict(meta.get("config", {})),
    )
