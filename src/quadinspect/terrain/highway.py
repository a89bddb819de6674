"""The procedural full-scale highway site (paper Sec. III.A, Figs. 5–6).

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

The result is a :class:`~quadinspect.terrain.site.Site`; its files are written by
:func:`~quadinspect.terrain.site.save_site`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Annotated

import numpy as np
import tyro

from quadinspect.errors import QuadinspectError
from quadinspect.rotations import yaw_quat
from quadinspect.sim.config import SITE_FRICTION
from quadinspect.sim.world import Heightfield, Obstacle, World
from quadinspect.terrain.highway_layout import (
    _CARRIAGEWAY,
    _GUARDRAILS,
    _GUTTERS,
    _NATURAL,
    _PROFILE,
    _ROUGH_WEIGHT,
    _STEPS,
    _STRIPS,
    _UNDULATION_WEIGHT,
    DESIGN_SIZE,
)
from quadinspect.terrain.noise import fractal_grid
from quadinspect.terrain.site import Site, SiteComponent, grid_count

SITE_SIZE_M = 120.0
"""Default side of the highway site (m), the paper's 120 m × 120 m: ``SiteConfig.size_m`` and the
``--size`` defaults of ``quadinspect inspect`` and ``quadinspect pipeline``."""


@dataclass(kw_only=True)
class SiteConfig:
    """Parameters of the procedural highway site; defaults reproduce the paper's site. ``site build``
    takes every field as a flag (``--size`` and ``--resolution`` name the first two)."""

    size_m: Annotated[float, tyro.conf.arg(aliases=("--size",))] = SITE_SIZE_M
    """Side of the square site (m); the cross-section is laid out at 120 m and scales with this."""
    resolution_m: Annotated[float, tyro.conf.arg(aliases=("--resolution",))] = 0.1
    """Height-map resolution (m): 0.1 m halves the trot step rate vs a plane, 0.05 m costs 25 % more."""
    seed: int = 0
    """Seed of the noise, guardrail openings, rocks and vegetation."""
    friction: float = SITE_FRICTION
    """Sliding friction of the ground and obstacles for the robot's body (paper: 0.7); feet use their own."""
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


def min_size(resolution: float) -> float:
    """Smallest site side (m) at ``resolution``: every cross-section strip spans at least one cell."""
    narrowest = min(x1 - x0 for _, _, x0, x1 in _STRIPS)  # at the 120 m design size
    return float(np.ceil(DESIGN_SIZE * resolution / narrowest / resolution) * resolution)


def build_site(cfg: SiteConfig | None = None) -> Site:
    """Build the procedural highway site (deterministic from ``cfg.seed``)."""
    cfg = cfg or SiteConfig()
    n = grid_count(cfg.size_m, cfg.resolution_m, "site build")
    smallest = min_size(cfg.resolution_m)
    if cfg.size_m < smallest:
        raise QuadinspectError(
            f"site build: size {cfg.size_m:g} m is too small for the procedural highway at resolution "
            f"{cfg.resolution_m:g} m: its narrowest strip must span a grid cell, so the size must be ≥ {smallest:g} m"
        )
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
    records = _strip_components(world, s, vscale, cfg)
    records += _add_guardrails(world, s, cfg, rng)
    records += _add_rocks_and_vegetation(world, s, cfg, rng)
    components = [SiteComponent.from_json(r) for r in records]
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


_ROCK_RGBA = (0.5, 0.48, 0.45, 1.0)
_TREE_RGBA = (0.35, 0.25, 0.15, 1.0)
_BUSH_RGBA = (0.2, 0.5, 0.2, 1.0)


def _item_record(kind: str, name: str, x: float, y: float, z: float, r: float, **extra) -> dict:
    """Component record of one scattered item of horizontal radius ``r`` (m) centred at (x, y, z)."""
    return {
        "type": kind,
        "name": name,
        "position": [round(x, 3), round(y, 3), round(z, 3)],
        "extent": [round(x - r, 3), round(y - r, 3), round(x + r, 3), round(y + r, 3)],
        **extra,
    }


def _place_rock(world: World, rng: np.random.Generator, point: tuple[float, float], name: str) -> dict:
    """A tilted box at ``point``, sunk into the ground; appends its geom, returns its record."""
    x, y = point
    half = (float(rng.uniform(0.15, 0.6)), float(rng.uniform(0.15, 0.6)), float(rng.uniform(0.1, 0.4)))
    r = float(np.hypot(half[0], half[1]))
    z = _ground_min(world, x, y, r) + 0.6 * half[2]  # sunk by 40 % of its height: rests, never floats
    quat = _tilted_quat(rng, np.radians(15))
    world.obstacles.append(Obstacle(kind="box", pos=(x, y, z), size=half, quat=quat, component="rock", rgba=_ROCK_RGBA))
    return _item_record("rock", name, x, y, z, r, size_m=[round(2 * v, 3) for v in half])


def _place_tree(world: World, rng: np.random.Generator, point: tuple[float, float], name: str) -> dict:
    """An upright cylinder at ``point`` standing 5 cm deep; appends its geom, returns its record."""
    x, y = point
    radius, half_len = float(rng.uniform(0.08, 0.25)), float(rng.uniform(1.0, 2.5))
    z = _ground_min(world, x, y, radius) + half_len - 0.05
    size = (radius, half_len)
    world.obstacles.append(Obstacle(kind="cylinder", pos=(x, y, z), size=size, component="vegetation", rgba=_TREE_RGBA))
    return _item_record("vegetation", name, x, y, z, radius, form="tree", height_m=round(2 * half_len, 3))


def _place_bush(world: World, rng: np.random.Generator, point: tuple[float, float], name: str) -> dict:
    """A yawed box at ``point`` standing 5 cm deep; appends its geom, returns its record."""
    x, y = point
    half = (float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.2, 0.5)))
    r = float(np.hypot(half[0], half[1]))
    z = _ground_min(world, x, y, r) + half[2] - 0.05
    quat = yaw_quat(float(rng.uniform(0, np.pi)))
    world.obstacles.append(
        Obstacle(kind="box", pos=(x, y, z), size=half, quat=quat, component="vegetation", rgba=_BUSH_RGBA)
    )
    return _item_record("vegetation", name, x, y, z, r, form="bush", height_m=round(2 * half[2], 3))


def _add_rocks_and_vegetation(world: World, s: float, cfg: SiteConfig, rng: np.random.Generator) -> list[dict]:
    """Scatter rocks (tilted boxes, partly sunk), trees (upright cylinders) and bushes (boxes) on unpaved
    ground and a few fallen rocks on the carriageway. Appends geoms; returns one component per item.

    The draws happen in this order (each item's point, then its shape), which fixes every seed's site."""
    size, area = cfg.size_m, s * s
    kinds = (
        (cfg.rocks, _NATURAL, _place_rock, "rock"),
        (cfg.fallen_rocks, _CARRIAGEWAY, _place_rock, "fallen rock"),
        (cfg.trees, _NATURAL, _place_tree, "tree"),
        (cfg.bushes, _NATURAL, _place_bush, "bush"),
    )
    out = []
    for count, zones, place, label in kinds:
        for i in range(_scaled_count(count, area)):
            out.append(place(world, rng, _random_point(rng, zones, s, size), f"{label} {i}"))
    return out
