"""Where a reset puts the robot: its last position, or the nearest safe spot when that one is not.

The paper: "next initial position consistent with last position". It is silent on a fall on a slope
or into an obstacle, where a standing respawn would fall again at once, so the rule chosen here is:
a spot is **safe** when, over a disc of ``clearance_m`` around it, (1) nothing rises above the
terrain (the obstacle-top surface raster equals the terrain: no rock, rail or post), (2) the terrain's
best-fit plane is tilted less than ``max_slope_deg`` and (3) no terrain sample is more than
``max_roughness_m`` off that plane (no kerb step or gutter under the feet). The respawn spot is the
safe candidate nearest the last position, searched on rings ``ring_step_m`` apart out to
``search_radius_m``, all inside the site shrunk by ``edge_margin_m``; if none is safe the last
position (clamped inside) is used and the event says so. The robot is placed in its stand pose with
the trunk parallel to that disc's terrain plane, the base at stand height along the plane's normal,
so all four feet touch at once: a level trunk dropped onto a 17° bank landed on its uphill feet and
tipped over while merely standing (5 of 10 respawn spots of a 30 m site's west bank).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadinspect.mission.metrics import surface_at
from quadinspect.sim.world import World


@dataclass(kw_only=True)
class RespawnConfig:
    """How a reset chooses its spot (see the module docstring)."""

    clearance_m: float = 0.5
    """Radius of the disc that must be clear and even (m): about Go2's half length plus a margin."""
    max_slope_deg: float = 20.0
    """Steepest terrain plane a robot is respawned on (deg); the site's banks are 15–26°."""
    max_roughness_m: float = 0.06
    """Largest terrain deviation from the fitted plane inside the disc (m)."""
    obstacle_tolerance_m: float = 0.02
    """Surface above terrain by less than this is not an obstacle (m)."""
    search_radius_m: float = 5.0
    """Farthest a respawn may move from the last position (m)."""
    ring_step_m: float = 0.25
    """Spacing of the search rings and of the candidates along a ring (m)."""
    edge_margin_m: float = 1.0
    """Respawn spots stay this far inside the site bounds (m)."""


class SafeSpotFinder:
    """Finds respawn spots on one world (terrain heights + obstacle-top surface)."""

    def __init__(
        self,
        world: World,
        surface: np.ndarray,
        surface_origin: tuple[float, float],
        surface_res: float,
        config: RespawnConfig | None = None,
    ) -> None:
        self.world, self.cfg = world, config or RespawnConfig()
        self.surface, self.origin, self.res = surface, surface_origin, surface_res
        r = self.cfg.clearance_m
        step = max(min(surface_res, r / 3), 1e-3)
        g = np.arange(-r, r + 1e-9, step)
        gx, gy = np.meshgrid(g, g)
        inside = gx**2 + gy**2 <= r * r
        self._dx, self._dy = gx[inside], gy[inside]
        self._A = np.stack([self._dx, self._dy, np.ones_like(self._dx)], axis=1)

    def clamp(self, xy: np.ndarray) -> np.ndarray:
        """``xy`` moved inside the site bounds shrunk by the edge margin."""
        b, m = self.world.bounds, self.cfg.edge_margin_m
        return np.array([min(max(float(xy[0]), b[0] + m), b[2] - m), min(max(float(xy[1]), b[1] + m), b[3] - m)])

    def plane(self, xy: np.ndarray) -> np.ndarray:
        """Least-squares terrain plane over the disc around ``xy``: (a, b, c) of z = a·dx + b·dy + c."""
        x, y = float(xy[0]) + self._dx, float(xy[1]) + self._dy
        coef, *_ = np.linalg.lstsq(self._A, self.world.ground_height(x, y), rcond=None)
        return coef

    def is_safe(self, xy: np.ndarray) -> bool:
        """The spot rule of the module docstring."""
        c = self.cfg
        x, y = float(xy[0]) + self._dx, float(xy[1]) + self._dy
        terrain = self.world.ground_height(x, y)
        top = surface_at(self.surface, self.origin, self.res, x, y)
        if np.any(top - terrain > c.obstacle_tolerance_m):
            return False
        coef, *_ = np.linalg.lstsq(self._A, terrain, rcond=None)
        if math.degrees(math.atan(math.hypot(coef[0], coef[1]))) > c.max_slope_deg:
            return False
        return bool(np.abs(terrain - self._A @ coef).max() <= c.max_roughness_m)

    def find(self, xy: np.ndarray) -> tuple[np.ndarray, bool]:
        """The nearest safe spot to ``xy`` and whether one was found (else the clamped ``xy``)."""
        c = self.cfg
        start = self.clamp(np.asarray(xy, dtype=np.float64))
        if self.is_safe(start):
            return start, True
        for k in range(1, int(c.search_radius_m / c.ring_step_m) + 1):
            r = k * c.ring_step_m
            n = max(8, int(math.ceil(2 * math.pi * r / c.ring_step_m)))
            for a in np.arange(n) * (2 * math.pi / n):
                p = self.clamp(start + r * np.array([math.cos(a), math.sin(a)]))
                if self.is_safe(p):
                    return p, True
        return start, False
