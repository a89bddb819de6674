"""Cubes: scattered boxes (fallen rocks, trees) the Go2 must detour around (paper Sec. II.C.1 (4)).

Sampling first lays out a free lane — a sine-shaped centre line from start to target, ``y(x) =
A sin(π k x / d)``, 1 m wide — then scatters boxes anywhere they do not intrude on it; one box sits
on the straight start–target line where the lane swings away, so the straight line is always blocked
and the robot has to detour. Box count, sizes, yaws and 2D positions are all in the parameter vector.
Flat ground (plane).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from quadinspect.rotations import yaw_quat
from quadinspect.sim.world import Obstacle, World
from quadinspect.terrain.base import (
    GO2,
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

CUBE_RGBA = (0.55, 0.45, 0.35, 1.0)
GRID = 0.05
"""Occupancy-grid resolution (m) of the passability check."""


@dataclass(kw_only=True)
class CubesParams:
    """Parameter vector c of a cubes scenario."""

    course: Course = field(default_factory=lambda: Course(corridor_width_m=6.0))
    """Distance, corridor and body friction (:class:`~quadinspect.terrain.base.Course`)."""
    positions: tuple[tuple[float, float], ...] = ((8.75, 0.0),)
    """Box centres (x, y) (m), one per box."""
    sizes: tuple[tuple[float, float, float], ...] = ((0.4, 0.4, 0.3),)
    """Box half-extents (x, y, z) (m) in the box frame, one per box."""
    yaws: tuple[float, ...] = (0.0,)
    """Box headings about +z (rad), one per box."""
    lane_amplitude_m: float = 1.5
    """Lateral swing A of the free lane's centre line (m) (metadata; the lane shaped the positions)."""
    lane_waves: int = 1
    """Half-waves k of the free lane between start and target."""
    lane_half_width_m: float = 0.5
    """Half width of the free lane kept clear of boxes (m): robot half width 0.165 + 0.335 margin."""

    @property
    def count(self) -> int:
        """Number of boxes."""
        return len(self.positions)


@dataclass(kw_only=True)
class CubesSpace:
    """Sampling space C of the cubes parameters: inclusive (low, high) ranges."""

    course: CourseSpace = field(default_factory=lambda: CourseSpace(corridor_width_m=(5.0, 8.0)))
    """Distance, corridor width and body friction ranges."""
    count: tuple[int, int] = (8, 24)
    """Boxes to place (fewer if the corridor fills up)."""
    half_size_m: tuple[float, float] = (0.15, 0.5)
    """Half side (m) in x and y: 0.3–1 m boxes, about the Go2's width to 1.5× its length."""
    half_height_m: tuple[float, float] = (0.2, 0.5)
    """Half height (m): 0.4–1 m tall, beyond stepping or jumping onto."""
    lane_waves: tuple[int, int] = (1, 3)
    lane_amplitude_m: tuple[float, float] = (1.0, 2.5)
    """(m); capped at corridor half width − lane half width − 0.2."""
    on_line_fraction: float = 0.5
    """Share of boxes aimed near the straight start–target line (the rest fall anywhere)."""
    start_target_clearance_m: float = 1.0
    """No box closer than this (m) to the start or target."""


def lane_y(x: np.ndarray, amplitude: float, waves: int, distance: float) -> np.ndarray:
    """Centre line y (m) of the free lane at x (m); zero at start and target."""
    return amplitude * np.sin(np.pi * waves * np.clip(np.asarray(x) / distance, 0.0, 1.0))


def _lane_distance(x: float, y: float, amplitude: float, waves: int, distance: float) -> float:
    """Distance (m) from a point to the lane's centre line (dense polyline)."""
    xs = np.linspace(0.0, distance, 2001)
    return float(np.min(np.hypot(xs - x, lane_y(xs, amplitude, waves, distance) - y)))


def sample(rng: np.random.Generator, space: CubesSpace | None = None) -> CubesParams:
    """Draw the lane, then place boxes by rejection so none intrudes on the lane or the start/target."""
    sp = space or CubesSpace()
    distance = uniform(rng, sp.course.distance_m)
    width = uniform(rng, sp.course.corridor_width_m)
    half_lane = 0.5
    amp = uniform(rng, (sp.lane_amplitude_m[0], min(sp.lane_amplitude_m[1], width / 2 - half_lane - 0.2)))
    amp *= 1.0 if rng.random() < 0.5 else -1.0
    waves = integer(rng, sp.lane_waves)
    target_count = integer(rng, sp.count)
    positions: list[tuple[float, float]] = []
    sizes: list[tuple[float, float, float]] = []
    yaws: list[float] = []

    def fits(x: float, y: float, radius: float) -> bool:
        clear = min(np.hypot(x, y), np.hypot(x - distance, y)) - radius >= sp.start_target_clearance_m
        inside = abs(y) + radius <= width / 2 + 0.3  # boxes may poke slightly past the corridor edge
        return clear and inside and _lane_distance(x, y, amp, waves, distance) - radius >= half_lane

    # The blocker: on the straight line where the lane swings furthest from it.
    peak_x = distance * (np.floor(waves / 2) + 0.5) / waves if waves % 2 else distance * 0.5 / waves
    max_half = min(sp.half_size_m[1], (abs(amp) - half_lane - 0.02) / np.sqrt(2))
    hx = uniform(rng, (min(sp.half_size_m[0], max_half), max_half))
    for shrink in (1.0, 0.8, 0.6, 0.4, 0.25):  # where the lane bends back near the peak, go smaller
        if fits(peak_x, 0.0, hx * shrink * np.sqrt(2)):
            positions.append((float(peak_x), 0.0))
            sizes.append((hx * shrink, hx * shrink, uniform(rng, sp.half_height_m)))
            yaws.append(uniform(rng, (0.0, np.pi / 2)))
            break
    for _ in range(target_count * 60):
        if len(positions) >= target_count:
            break
        x = uniform(rng, (1.0, distance - 1.0))
        on_line = rng.random() < sp.on_line_fraction
        y = float(rng.normal(0.0, 0.4)) if on_line else uniform(rng, (-width / 2, width / 2))
        hx, hy = uniform(rng, sp.half_size_m), uniform(rng, sp.half_size_m)
        if fits(x, y, float(np.hypot(hx, hy))):
            positions.append((x, y))
            sizes.append((hx, hy, uniform(rng, sp.half_height_m)))
            yaws.append(uniform(rng, (0.0, np.pi)))
    # Drawn in this order (the course's body friction last): each seed keeps its scenario.
    rest = dict(
        positions=tuple(positions),
        sizes=tuple(sizes),
        yaws=tuple(yaws),
        lane_amplitude_m=amp,
        lane_waves=waves,
        lane_half_width_m=half_lane,
    )
    course = Course(distance_m=distance, corridor_width_m=width, body_friction=uniform(rng, sp.course.body_friction))
    return CubesParams(course=course, **rest)


def generate(p: CubesParams, seed: int = 0) -> Scenario:
    """Build the boxes on a plane (the layout is fully set by ``p``; ``seed`` is recorded)."""
    if not len(p.positions) == len(p.sizes) == len(p.yaws):
        raise ValueError("cubes: positions, sizes and yaws must have one entry per box")
    obstacles = [
        Obstacle(
            kind="box",
            pos=(float(x), float(y), float(s[2])),
            size=tuple(float(v) for v in s),
            quat=yaw_quat(yaw),
            component="cube",
            rgba=CUBE_RGBA,
        )
        for (x, y), s, yaw in zip(p.positions, p.sizes, p.yaws, strict=True)
    ]
    bounds = p.course.bounds
    world = World(heightfield=None, obstacles=obstacles, friction=p.course.body_friction, bounds=bounds)
    return finish(kind="cubes", seed=seed, world=world, distance=p.course.distance_m, params=params_record(p))


def occupancy(world: World, resolution: float = GRID) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boolean grid [ny, nx] of cells inside any obstacle's footprint over ``world.bounds``, with the
    cell-centre coordinates xs [nx], ys [ny]."""
    b = world.bounds
    xs = np.arange(b[0] + resolution / 2, b[2], resolution)
    ys = np.arange(b[1] + resolution / 2, b[3], resolution)
    gx, gy = np.meshgrid(xs, ys)
    occ = np.zeros(gx.shape, dtype=bool)
    for o in world.obstacles:
        w, _, _, z = o.quat
        yaw = 2.0 * np.arctan2(z, w)
        dx, dy = gx - o.pos[0], gy - o.pos[1]
        u = np.cos(yaw) * dx + np.sin(yaw) * dy
        v = -np.sin(yaw) * dx + np.cos(yaw) * dy
        if o.kind == "box":
            occ |= (np.abs(u) <= o.size[0]) & (np.abs(v) <= o.size[1])
        else:  # upright cylinder/capsule: a disc
            occ |= np.hypot(dx, dy) <= o.size[0]
    return occ, xs, ys


def passability(sc: Scenario) -> Passability:
    """Flood-fill the obstacle-free cells wider than the robot: start and target must connect, and the
    straight line between them must be blocked (so a detour is needed)."""
    occ, xs, ys = occupancy(sc.world)
    # Distance (m) from each free cell to the nearest obstacle or corridor edge (padding = edge).
    padded = np.pad(~occ, 1, constant_values=False)
    dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * GRID
    robot_free = dist > GO2.width_m / 2 + 0.05
    labels, _ = ndimage.label(robot_free)

    def cell(x: float, y: float) -> tuple[int, int]:
        return int(np.argmin(np.abs(ys - y))), int(np.argmin(np.abs(xs - x)))

    ls, lt = labels[cell(*sc.start_pos[:2])], labels[cell(*sc.target)]
    connected = float(ls != 0 and ls == lt)
    row = cell(0.0, sc.start_pos[1])[0]
    on_line = (xs >= sc.start_pos[0]) & (xs <= sc.target[0])
    line_clearance = float(np.min(dist[row, on_line]))
    checks = check_layout(sc) + [
        Check(
            name="path_exists",
            value=connected,
            limit=1.0,
            op=">=",
            why="a lane wider than the robot (+10 cm) joins start and target",
        ),
        Check(
            name="straight_line_clearance_m",
            value=line_clearance,
            limit=GO2.width_m / 2,
            op="<=",
            why="the straight line is blocked: the robot must detour",
        ),
        Check(name="cube_count", value=len(sc.world.obstacles), limit=1, op=">=", why="there are obstacles"),
    ]
    return Passability(checks=checks)
