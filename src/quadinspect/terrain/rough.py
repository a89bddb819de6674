"""Rough terrain: fractal Perlin noise over a hill of constant incline (paper Sec. II.C.1 (3)).

The paper names frequency, amplitude and roughness; here roughness is the fractal persistence (weight
ratio between successive octaves). The incline is a trapezoid along the course — flat lead-in, climb
at ``slope_deg``, plateau, descent at the same angle, flat run-out — so the robot must climb and
descend "slopes" as well as balance on bumps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadinspect.sim.world import World
from quadinspect.terrain.base import (
    GO2,
    LEAD_IN,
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
from quadinspect.terrain.noise import fractal_grid


@dataclass(kw_only=True)
class RoughParams:
    """Parameter vector c of a rough-terrain scenario."""

    course: Course = field(default_factory=lambda: Course(corridor_width_m=5.0))
    """Distance, corridor and body friction (:class:`~quadinspect.terrain.base.Course`)."""
    amplitude_m: float = 0.08
    """Peak height of the noise above/below its mean (m)."""
    frequency_per_m: float = 0.3
    """Base-octave lattice frequency (cells per metre): 1/frequency is the size of the largest bumps."""
    roughness: float = 0.5
    """Persistence: weight ratio of each octave to the previous one (0–1); higher = rougher."""
    octaves: int = 3
    """Number of noise octaves (each doubles the frequency)."""
    slope_deg: float = 10.0
    """Incline of the hill's climb and descent (degrees)."""
    slope_length_m: float = 3.0
    """Horizontal length of the climb, and of the descent (m)."""
    plateau_m: float = 2.0
    """Length of the flat hilltop (m)."""
    resolution_m: float = 0.1
    """Heightfield resolution (m)."""


@dataclass(kw_only=True)
class RoughSpace:
    """Sampling space C of the rough-terrain parameters: inclusive (low, high) ranges."""

    course: CourseSpace = field(default_factory=lambda: CourseSpace(corridor_width_m=(4.0, 6.0)))
    """Distance, corridor width and body friction ranges."""
    amplitude_m: tuple[float, float] = (0.02, 0.12)
    """(m): a few cm (gravel) to about half the Go2's leg length."""
    frequency_per_m: tuple[float, float] = (0.15, 0.5)
    """(1/m): largest bumps 2–7 m across."""
    roughness: tuple[float, float] = (0.3, 0.55)
    octaves: tuple[int, int] = (2, 4)
    """Finest octave ≤ 4 cells/m, i.e. ≥ 2.5 heightfield cells per noise cell at 0.1 m."""
    slope_deg: tuple[float, float] = (0.0, 15.0)
    """(deg): ≤ 15°, within friction 0.4's angle (21.8°) with margin for the noise on top."""
    slope_length_m: tuple[float, float] = (2.0, 5.0)
    """(m)."""
    plateau_m: tuple[float, float] = (1.0, 3.0)
    """(m); shrunk so the hill ends 1 m before the target."""


def sample(rng: np.random.Generator, space: RoughSpace | None = None) -> RoughParams:
    """Draw c from the space; the plateau is shortened so the whole hill fits before the target."""
    sp = space or RoughSpace()
    distance = uniform(rng, sp.course.distance_m)
    slope_length = uniform(rng, sp.slope_length_m)
    plateau_hi = min(sp.plateau_m[1], distance - LEAD_IN - 1.0 - 2 * slope_length)
    width = uniform(rng, sp.course.corridor_width_m)
    # Drawn in this order (the course's body friction last): each seed keeps its scenario.
    rest = dict(
        amplitude_m=uniform(rng, sp.amplitude_m),
        frequency_per_m=uniform(rng, sp.frequency_per_m),
        roughness=uniform(rng, sp.roughness),
        octaves=integer(rng, sp.octaves),
        slope_deg=uniform(rng, sp.slope_deg),
        slope_length_m=slope_length,
        plateau_m=uniform(rng, (min(sp.plateau_m[0], plateau_hi), plateau_hi)),
    )
    course = Course(distance_m=distance, corridor_width_m=width, body_friction=uniform(rng, sp.course.body_friction))
    return RoughParams(course=course, **rest)


def hill_profile(x: np.ndarray, p: RoughParams) -> np.ndarray:
    """Height (m) of the trapezoid hill along the course at positions x (m)."""
    rise = p.slope_length_m * np.tan(np.radians(p.slope_deg))
    x1 = LEAD_IN
    x2 = x1 + p.slope_length_m
    x3 = x2 + p.plateau_m
    x4 = x3 + p.slope_length_m
    return np.interp(x, [x1, x2, x3, x4], [0.0, rise, rise, 0.0])


def friction_margin(foot_friction: np.ndarray | float, slope_deg: np.ndarray | float) -> np.ndarray:
    """μ / tan θ: the foot friction over the hill slope's tangent (inf on level ground).

    Below 1 the ground cannot hold even a robot standing still on the slope; a walking gait, whose feet
    also push along the ground, needs a margin above it. The skill level draws μ from U(0.2, 0.7) and
    the hill from U(0°, 15°) independently, so some courses leave little: the shipped rough skill
    arrives in 177 of 184 held-out trials at a margin ≥ 3 and in 8 of 81 below 2
    (``benchmarks/skill/rough_friction.py``).
    """
    t = np.tan(np.radians(np.asarray(slope_deg, dtype=float)))
    mu = np.asarray(foot_friction, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(t > 0, mu / np.where(t > 0, t, 1.0), np.inf)


def generate(p: RoughParams, seed: int = 0) -> Scenario:
    """Build the rough-terrain heightfield; the noise lattice is drawn from ``seed``."""
    if not (p.amplitude_m >= 0 and p.frequency_per_m > 0 and 0 < p.roughness <= 1 and p.octaves >= 1):
        raise ValueError(f"rough: invalid noise parameters {p}")
    if LEAD_IN + 2 * p.slope_length_m + p.plateau_m > p.course.distance_m:
        raise ValueError(f"rough: the hill ({2 * p.slope_length_m + p.plateau_m:.1f} m) does not fit the course")
    bounds = p.course.bounds
    cover = RoughSpace().course.corridor_width_m[1]
    xs, ys, origin = course_grid(p.course.distance_m, p.course.corridor_width_m, p.resolution_m, cover_width=cover)
    rng = np.random.default_rng([seed, 0x2000])
    noise = fractal_grid(
        len(xs),
        len(ys),
        p.resolution_m,
        amplitude=p.amplitude_m,
        frequency=p.frequency_per_m,
        octaves=p.octaves,
        persistence=p.roughness,
        rng=rng,
        origin=origin,
    )
    heights = noise - noise.mean() + hill_profile(xs, p)[None, :]
    hf = make_heightfield(heights, p.resolution_m, origin)
    world = World(heightfield=hf, friction=p.course.body_friction, bounds=bounds)
    return finish(kind="rough", seed=seed, world=world, distance=p.course.distance_m, params=params_record(p))


def max_slope_deg(world: World, bounds: tuple[float, float, float, float]) -> float:
    """Steepest slope (degrees) of the heightfield over the vertices inside ``bounds``."""
    hf = world.heightfield
    if hf is None:
        return 0.0
    gy, gx = np.gradient(hf.heights, hf.resolution)
    ny, nx = hf.heights.shape
    xs = hf.origin[0] + np.arange(nx) * hf.resolution
    ys = hf.origin[1] + np.arange(ny) * hf.resolution
    mx = (xs >= bounds[0]) & (xs <= bounds[2])
    my = (ys >= bounds[1]) & (ys <= bounds[3])
    g = np.hypot(gx, gy)[np.ix_(my, mx)]
    return float(np.degrees(np.arctan(g.max())))


def passability(sc: Scenario) -> Passability:
    """Check the steepest local slope against the climbable angle, the incline against the friction
    angle, and that there is relief to balance on."""
    p = sc.params
    mu = GO2.min_contact_friction  # feet carry contact priority: their friction governs, not the ground's
    hf = sc.world.heightfield
    relief = float(hf.heights.max() - hf.heights.min()) if hf is not None else 0.0
    checks = check_layout(sc) + [
        Check(
            name="max_local_slope_deg",
            value=max_slope_deg(sc.world, sc.world.bounds),
            limit=GO2.max_climb_deg,
            op="<=",
            why="every patch of ground is climbable",
        ),
        Check(
            name="incline_vs_friction_deg",
            value=p["slope_deg"],
            limit=float(np.degrees(np.arctan(mu))),
            op="<=",
            why="feet do not slide on the incline (foot friction ≥ 0.4)",
        ),
        Check(name="relief_m", value=relief, limit=0.02, op=">=", why="the ground is not flat"),
    ]
    return Passability(checks=checks)
