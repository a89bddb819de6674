"""Holes: guardrails across the course with a gap beneath that the Go2 must creep through.

Each guardrail is a rail box spanning the corridor (plus margin) on posts; the clearance under the rail
is lower than the standing Go2's top (0.366 m) but higher than its crouch top (0.19 m), and the rail's
top is out of jumping reach, so creeping under is the way through (paper Sec. II.C.1 (1)).
Flat ground (plane): no heightfield.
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
    finish,
    integer,
    params_record,
    uniform,
)

RAIL_RGBA = (0.75, 0.75, 0.8, 1.0)
POST_RGBA = (0.45, 0.45, 0.5, 1.0)


@dataclass(kw_only=True)
class HolesParams:
    """Parameter vector c of a holes scenario."""

    course: Course = field(default_factory=Course)
    """Distance, corridor and body friction (:class:`~quadinspect.terrain.base.Course`)."""
    hole_height_m: float = 0.29
    """Clearance under each rail (m): ground to the rail's underside."""
    spacing_m: float = 3.0
    """Distance between consecutive guardrails along the course (m)."""
    count: int = 3
    """Number of guardrails to pass under."""
    rail_height_m: float = 0.3
    """Vertical size of the rail (m); rail top = hole height + this, beyond jumping reach."""
    rail_depth_m: float = 0.12
    """Rail thickness along the course (m): how far the robot travels under it."""
    post_spacing_m: float = 2.0
    """Distance between the rail's posts across the course (m); no post stands on the centreline."""
    post_width_m: float = 0.08
    """Side of the square posts (m)."""


@dataclass(kw_only=True)
class HolesSpace:
    """Sampling space C of the holes parameters: inclusive (low, high) ranges."""

    course: CourseSpace = field(default_factory=CourseSpace)
    """Distance, corridor width and body friction ranges."""
    hole_height_m: tuple[float, float] = (0.25, 0.32)
    """(m): ≥ crouch top 0.19 + 0.06 margin, ≤ stand top 0.366 − 0.046."""
    spacing_m: tuple[float, float] = (2.0, 4.0)
    """(m): at least ~3 robot lengths, room to stand up between rails; shrunk to fit the course."""
    count: tuple[int, int] = (2, 5)
    rail_height_m: tuple[float, float] = (0.25, 0.4)
    """(m): rail top 0.5–0.72 m, twice the Go2's jump height."""
    rail_depth_m: tuple[float, float] = (0.06, 0.3)
    """(m): a W-beam (0.06) up to a deck edge (0.3)."""
    post_spacing_m: tuple[float, float] = (1.5, 2.5)
    """(m): gaps between posts ≥ 1.4 m, four robot widths."""


def sample(rng: np.random.Generator, space: HolesSpace | None = None) -> HolesParams:
    """Draw c from the space; the spacing is capped so all rails fit 2 m clear of start and target."""
    sp = space or HolesSpace()
    distance = uniform(rng, sp.course.distance_m)
    count = integer(rng, sp.count)
    spacing_hi = sp.spacing_m[1] if count == 1 else min(sp.spacing_m[1], (distance - 4.0) / (count - 1))
    width = uniform(rng, sp.course.corridor_width_m)
    # Drawn in this order (the course's body friction last): each seed keeps its scenario.
    rest = dict(
        hole_height_m=uniform(rng, sp.hole_height_m),
        spacing_m=uniform(rng, (sp.spacing_m[0], max(sp.spacing_m[0], spacing_hi))),
        count=count,
        rail_height_m=uniform(rng, sp.rail_height_m),
        rail_depth_m=uniform(rng, sp.rail_depth_m),
        post_spacing_m=uniform(rng, sp.post_spacing_m),
    )
    course = Course(distance_m=distance, corridor_width_m=width, body_friction=uniform(rng, sp.course.body_friction))
    return HolesParams(course=course, **rest)


def rail_positions(p: HolesParams) -> np.ndarray:
    """x (m) of each guardrail: the set is centred between start and target."""
    span = (p.count - 1) * p.spacing_m
    return (p.course.distance_m - span) / 2 + np.arange(p.count) * p.spacing_m


def generate(p: HolesParams, seed: int = 0) -> Scenario:
    """Build the holes scenario (the layout is fully set by ``p``; ``seed`` is recorded)."""
    if p.count < 1 or p.hole_height_m <= 0 or p.spacing_m <= 0 or p.post_spacing_m <= p.post_width_m:
        raise ValueError(f"holes: invalid parameters {p}")
    bounds = p.course.bounds
    half_span = p.course.corridor_width_m / 2 + OBSTACLE_MARGIN
    # Posts at ±post_spacing/2 + k·post_spacing: never on the centreline the course follows.
    n_side = int(np.floor((half_span - p.post_spacing_m / 2) / p.post_spacing_m)) + 1
    post_y = np.concatenate([s * (p.post_spacing_m / 2 + np.arange(n_side) * p.post_spacing_m) for s in (-1.0, 1.0)])
    post_y = post_y[np.abs(post_y) <= half_span]
    top = p.hole_height_m + p.rail_height_m
    obstacles: list[Obstacle] = []
    for x in rail_positions(p):
        obstacles.append(
            Obstacle(
                kind="box",
                pos=(float(x), 0.0, p.hole_height_m + p.rail_height_m / 2),
                size=(p.rail_depth_m / 2, half_span, p.rail_height_m / 2),
                component="guardrail_rail",
                rgba=RAIL_RGBA,
            )
        )
        for y in post_y:
            obstacles.append(
                Obstacle(
                    kind="box",
                    pos=(float(x), float(y), top / 2),
                    size=(p.post_width_m / 2, p.post_width_m / 2, top / 2),
                    component="guardrail_post",
                    rgba=POST_RGBA,
                )
            )
    world = World(heightfield=None, obstacles=obstacles, friction=p.course.body_friction, bounds=bounds)
    return finish(kind="holes", seed=seed, world=world, distance=p.course.distance_m, params=params_record(p))


@dataclass(frozen=True)
class _RailLayout:
    """What the passability check measures on the built guardrails (m)."""

    clearance: float
    """Lowest gap under a rail."""
    rail_top: float
    """Lowest rail top."""
    xs: np.ndarray
    """Rail positions along the course, sorted."""
    free_between: float
    """Shortest free stretch between consecutive rails (inf with one rail)."""
    opening: float
    """Free width between the posts either side of the centreline, at the first rail."""
    centre_clear: float
    """Distance from the centreline to the nearest post's side."""
    span: float
    """How far the rails stop short of the corridor edges (negative: they reach past them)."""


def _rail_layout(sc: Scenario) -> _RailLayout:
    rails = [o for o in sc.world.obstacles if o.component == "guardrail_rail"]
    posts = [o for o in sc.world.obstacles if o.component == "guardrail_post"]
    clearance = min(o.pos[2] - o.size[2] for o in rails)
    rail_top = min(o.pos[2] + o.size[2] for o in rails)
    xs = np.sort([o.pos[0] for o in rails])
    depth = max(2 * o.size[0] for o in rails)
    free_between = float(np.min(np.diff(xs)) - depth) if len(xs) > 1 else np.inf
    post_y = np.sort([o.pos[1] for o in posts if abs(o.pos[0] - xs[0]) < 1e-9])
    post_w = max(2 * o.size[0] for o in posts)
    right, left = post_y[post_y < 0], post_y[post_y > 0]
    opening = (left.min() if len(left) else np.inf) - (right.max() if len(right) else -np.inf) - post_w
    centre_clear = float(np.min(np.abs(post_y))) - post_w / 2 if len(post_y) else np.inf
    b = sc.world.bounds
    span = min(min(o.pos[1] - o.size[1] for o in rails) - b[1], b[3] - max(o.pos[1] + o.size[1] for o in rails))
    return _RailLayout(
        clearance=clearance,
        rail_top=rail_top,
        xs=xs,
        free_between=free_between,
        opening=opening,
        centre_clear=centre_clear,
        span=span,
    )


def passability(sc: Scenario) -> Passability:
    """Check from the built geometry that every rail can be crept under but not walked or jumped over,
    that posts leave room between them and that the robot can stand up between rails."""
    r = _rail_layout(sc)
    return Passability(checks=check_layout(sc) + _rail_checks(r) + _course_checks(r, sc))


def _rail_checks(r: _RailLayout) -> list[Check]:
    """Creep under, not over: clearance between crouch and stand height, top out of jumping reach."""
    return [
        Check(
            name="clearance_over_crouch_m",
            value=r.clearance,
            limit=GO2.crouch_top_m + 0.05,
            op=">=",
            why="the crouching robot fits under the rail",
        ),
        Check(
            name="clearance_under_stand_m",
            value=r.clearance,
            limit=GO2.stand_top_m - 0.03,
            op="<=",
            why="the standing robot does not: it must creep",
        ),
        Check(
            name="rail_top_over_jump_m",
            value=r.rail_top,
            limit=GO2.max_jump_height_m + 0.2,
            op=">=",
            why="the rail cannot be jumped or climbed over",
        ),
        Check(
            name="room_between_rails_m",
            value=r.free_between,
            limit=GO2.length_m + 0.5,
            op=">=",
            why="room to stand up between rails",
        ),
    ]


def _course_checks(r: _RailLayout, sc: Scenario) -> list[Check]:
    """The way through: an opening on the course between posts, rails across the corridor, clear
    of the start and the target."""
    return [
        Check(
            name="centre_opening_m",
            value=float(r.opening),
            limit=GO2.width_m + 0.2,
            op=">=",
            why="the opening between the posts on the course is wider than the robot",
        ),
        Check(
            name="centreline_post_clearance_m",
            value=r.centre_clear,
            limit=GO2.width_m / 2 + 0.1,
            op=">=",
            why="no post on the straight course",
        ),
        Check(
            name="rails_span_corridor_m", value=-r.span, limit=0.0, op=">=", why="rails reach past both corridor edges"
        ),
        Check(
            name="first_rail_from_start_m",
            value=float(r.xs[0]) - sc.start_pos[0],
            limit=1.5,
            op=">=",
            why="robot starts clear of the first rail",
        ),
        Check(
            name="last_rail_to_target_m",
            value=sc.target[0] - float(r.xs[-1]),
            limit=1.5,
            op=">=",
            why="target lies clear of the last rail",
        ),
    ]
