"""Hurdles: raised bars and ditches across the course that the Go2 must jump (paper Sec. II.C.1 (2)).

A bar is a low box lying across the corridor, taller than a normal trot's swing clearance and lower
than the Go2's jump height; a gap is a ditch carved into a 0.05 m heightfield, wider than a step and
narrower than a leap. With no gap in the set the ground stays a plane (about twice as fast to simulate).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadinspect.sim.world import Obstacle, World
from quadinspect.terrain.base import (
    GO2,
    OBSTACLE_MARGIN,
    Check,
    Course,
    CourseSpace,
    Passability,
    Scenario,
    check_layout,
    course_grid,
    finish,
    integer,
    make_heightfield,
    params_record,
    uniform,
)

BAR_RGBA = (0.85, 0.55, 0.2, 1.0)
GAP_PROBE_DEPTH = 0.05
"""A heightfield vertex this far (m) below the surrounding ground counts as part of a gap."""


@dataclass(kw_only=True)
class HurdlesParams:
    """Parameter vector c of a hurdles scenario."""

    course: Course = field(default_factory=Course)
    """Distance, corridor and body friction (:class:`~quadinspect.terrain.base.Course`)."""
    count: int = 4
    """Number of hurdles."""
    spacing_m: float = 3.0
    """Distance between consecutive hurdle centres along the course (m)."""
    height_m: float = 0.15
    """Height of the raised bars (m)."""
    bar_depth_m: float = 0.2
    """Bar thickness along the course (m)."""
    gap_width_m: float = 0.3
    """Width of the ditches along the course (m), at ground level."""
    gap_depth_m: float = 0.3
    """Depth of the ditches (m)."""
    kinds: tuple[str, ...] = ("bar", "gap", "bar", "gap")
    """Kind of each hurdle in course order, ``"bar"`` or ``"gap"``; length = ``count``."""
    resolution_m: float = 0.05
    """Heightfield resolution (m) when there are gaps: fine enough for sharp ditch edges."""


@dataclass(kw_only=True)
class HurdlesSpace:
    """Sampling space C of the hurdles parameters: inclusive (low, high) ranges."""

    course: CourseSpace = field(default_factory=CourseSpace)
    """Distance, corridor width and body friction ranges."""
    count: tuple[int, int] = (2, 6)
    spacing_m: tuple[float, float] = (1.8, 4.0)
    """(m): landing room ≥ 1.3 m (~2 robot lengths); shrunk to fit the course."""
    height_m: tuple[float, float] = (0.08, 0.2)
    """(m): above trot swing clearance 0.06, below jump height 0.25."""
    bar_depth_m: tuple[float, float] = (0.08, 0.25)
    """(m)."""
    gap_width_m: tuple[float, float] = (0.15, 0.4)
    """(m): wider than a foot placement, at most 0.45 with the heightfield's edge cells (leap 0.5)."""
    gap_depth_m: tuple[float, float] = (0.2, 0.5)
    """(m): a foot that drops in is caught."""
    gap_probability: float = 0.5
    """Chance that each hurdle is a gap rather than a bar."""


def sample(rng: np.random.Generator, space: HurdlesSpace | None = None) -> HurdlesParams:
    """Draw c from the space; the spacing is capped so all hurdles fit 2 m clear of start and target."""
    sp = space or HurdlesSpace()
    distance = uniform(rng, sp.course.distance_m)
    count = integer(rng, sp.count)
    spacing_hi = sp.spacing_m[1] if count == 1 else min(sp.spacing_m[1], (distance - 4.0) / (count - 1))
    width = uniform(rng, sp.course.corridor_width_m)
    # Drawn in this order (the course's body friction last): each seed keeps its scenario.
    rest = dict(
        count=count,
        spacing_m=uniform(rng, (sp.spacing_m[0], max(sp.spacing_m[0], spacing_hi))),
        height_m=uniform(rng, sp.height_m),
        bar_depth_m=uniform(rng, sp.bar_depth_m),
        gap_width_m=uniform(rng, sp.gap_width_m),
        gap_depth_m=uniform(rng, sp.gap_depth_m),
        kinds=tuple("gap" if rng.random() < sp.gap_probability else "bar" for _ in range(count)),
    )
    course = Course(distance_m=distance, corridor_width_m=width, body_friction=uniform(rng, sp.course.body_friction))
    return HurdlesParams(course=course, **rest)


def hurdle_positions(p: HurdlesParams) -> np.ndarray:
    """x (m) of each hurdle centre: the set is centred between start and target."""
    span = (p.count - 1) * p.spacing_m
    return (p.course.distance_m - span) / 2 + np.arange(p.count) * p.spacing_m


def generate(p: HurdlesParams, seed: int = 0) -> Scenario:
    """Build the hurdles scenario (the layout is fully set by ``p``; ``seed`` is recorded)."""
    if len(p.kinds) != p.count or any(k not in ("bar", "gap") for k in p.kinds):
        raise ValueError(f"hurdles: kinds must be {p.count} of 'bar'/'gap', got {p.kinds}")
    bounds = p.course.bounds
    half_span = p.course.corridor_width_m / 2 + OBSTACLE_MARGIN
    obstacles: list[Obstacle] = []
    records: list[dict] = []
    heights = None
    if "gap" in p.kinds:
        cover = HurdlesSpace().course.corridor_width_m[1]
        xs, ys, origin = course_grid(p.course.distance_m, p.course.corridor_width_m, p.resolution_m, cover_width=cover)
        heights = np.zeros((len(ys), len(xs)))
    for x, kind in zip(hurdle_positions(p), p.kinds, strict=True):
        if kind == "bar":
            obstacles.append(
                Obstacle(
                    kind="box",
                    pos=(float(x), 0.0, p.height_m / 2),
                    size=(p.bar_depth_m / 2, half_span, p.height_m / 2),
                    component="hurdle_bar",
                    rgba=BAR_RGBA,
                )
            )
        else:
            # Vertices strictly inside the ditch drop; with the neighbouring vertex ramps MuJoCo's
            # triangles give a top opening of about gap_width + one cell.
            inside = np.abs(xs - x) < (p.gap_width_m - p.resolution_m) / 2 + 1e-9
            heights[:, inside] = -p.gap_depth_m
            records.append(
                {
                    "component": "hurdle_gap",
                    "kind": "ditch",
                    "position": [round(float(x), 4), 0.0, -p.gap_depth_m / 2],
                    "size": [p.gap_width_m / 2, float(ys[-1] - ys[0]) / 2, p.gap_depth_m / 2],
                }
            )
    hf = make_heightfield(heights, p.resolution_m, origin) if heights is not None else None
    world = World(heightfield=hf, obstacles=obstacles, friction=p.course.body_friction, bounds=bounds)
    distance, params = p.course.distance_m, params_record(p)
    return finish(kind="hurdles", seed=seed, world=world, distance=distance, params=params, extra_records=records)


def centreline_gaps(world: World, x0: float, x1: float, step: float = 0.01) -> list[tuple[float, float]]:
    """(x_start, x_end) of each stretch of the centreline y = 0 whose ground lies ≥ 5 cm below 0."""
    xs = np.arange(x0, x1, step)
    low = world.ground_height(xs, np.zeros_like(xs)) < -GAP_PROBE_DEPTH
    edges = np.flatnonzero(np.diff(low.astype(np.int8)))
    runs, start = [], None
    for e in edges:
        if low[e + 1]:
            start = xs[e + 1]
        elif start is not None:
            runs.append((float(start), float(xs[e])))
            start = None
    return runs


@dataclass(frozen=True)
class _HurdleLayout:
    """What the passability check measures on the built hurdles (m)."""

    bars: list[Obstacle]
    gaps: list[tuple[float, float]]
    """(x_start, x_end) of each ditch on the centreline."""
    spans: list[tuple[float, float]]
    """(x_start, x_end) of every hurdle, bars and gaps, in course order."""
    heights: list[float]
    """Bar heights."""
    widths: list[float]
    """Gap widths on the centreline."""
    room: float
    """Shortest free stretch between consecutive hurdles (inf with one)."""


def _hurdle_layout(sc: Scenario) -> _HurdleLayout:
    bars = [o for o in sc.world.obstacles if o.component == "hurdle_bar"]
    b = sc.world.bounds
    gaps = centreline_gaps(sc.world, b[0], b[2])
    spans = [(o.pos[0] - o.size[0], o.pos[0] + o.size[0]) for o in bars] + gaps
    spans.sort()
    heights = [2 * o.size[2] for o in bars]
    widths = [g1 - g0 for g0, g1 in gaps]
    room = min((spans[i + 1][0] - spans[i][1] for i in range(len(spans) - 1)), default=np.inf)
    return _HurdleLayout(bars=bars, gaps=gaps, spans=spans, heights=heights, widths=widths, room=room)


def passability(sc: Scenario) -> Passability:
    """Check from the built geometry: every bar is jumpable but not steppable, every gap leapable but
    wider than a step, each hurdle leaves landing room before the next, and they span the corridor."""
    h = _hurdle_layout(sc)
    checks = check_layout(sc) + _size_checks(h, len(sc.params["kinds"])) + _spacing_checks(h, sc)
    return Passability(checks=checks + _corridor_checks(h, sc))


def _size_checks(h: _HurdleLayout, n_expected: int) -> list[Check]:
    """Every hurdle present; bars between a trot's step-over and the jump height, gaps between a
    foot placement and the leap length."""
    return [
        Check(
            name="hurdles_found",
            value=len(h.spans),
            limit=n_expected,
            op=">=",
            why="every hurdle is present in the geometry",
        ),
        Check(
            name="bar_height_max_m",
            value=max(h.heights, default=0.0),
            limit=GO2.max_jump_height_m,
            op="<=",
            why="bars are jumpable",
        ),
        Check(
            name="bar_height_min_m",
            value=min(h.heights, default=np.inf),
            limit=GO2.step_over_height_m,
            op=">=",
            why="bars are not stepped over in a trot",
        ),
        Check(
            name="gap_width_max_m",
            value=max(h.widths, default=0.0),
            limit=GO2.max_jump_length_m,
            op="<=",
            why="gaps are leapable",
        ),
        Check(
            name="gap_width_min_m",
            value=min(h.widths, default=np.inf),
            limit=0.1,
            op=">=",
            why="gaps are wider than a foot placement",
        ),
    ]


def _spacing_checks(h: _HurdleLayout, sc: Scenario) -> list[Check]:
    """Landing room between hurdles and clear of the start and the target."""
    spans = h.spans
    return [
        Check(
            name="landing_room_m",
            value=h.room,
            limit=GO2.length_m + 0.5,
            op=">=",
            why="room to land and recover between hurdles",
        ),
        Check(
            name="first_hurdle_from_start_m",
            value=spans[0][0] - sc.start_pos[0] if spans else np.inf,
            limit=1.5,
            op=">=",
            why="robot starts clear of the first hurdle",
        ),
        Check(
            name="last_hurdle_to_target_m",
            value=sc.target[0] - spans[-1][1] if spans else np.inf,
            limit=1.5,
            op=">=",
            why="target lies clear of the last hurdle",
        ),
    ]


def _corridor_checks(h: _HurdleLayout, sc: Scenario) -> list[Check]:
    """Bars and ditches reach across the whole corridor (checked only for the kinds present)."""
    b = sc.world.bounds
    checks = []
    if h.bars:
        bars = h.bars
        span = min(min(o.pos[1] - o.size[1] for o in bars) - b[1], b[3] - max(o.pos[1] + o.size[1] for o in bars))
        checks.append(
            Check(
                name="bars_span_corridor_m", value=-span, limit=0.0, op=">=", why="bars reach past both corridor edges"
            )
        )
    if h.gaps:
        ys = np.array([b[1], b[3]])
        gx = np.array([(g0 + g1) / 2 for g0, g1 in h.gaps])
        depth_edges = sc.world.ground_height(np.repeat(gx, 2), np.tile(ys, len(gx)))
        checks.append(
            Check(
                name="gaps_span_corridor_m",
                value=-float(np.max(depth_edges)),
                limit=0.1,
                op=">=",
                why="ditches reach both corridor edges",
            )
        )
    return checks
