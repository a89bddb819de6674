"""The ground's slope along the robot's heading, for the skill teacher's tilted reference.

Privileged: read from the world's terrain (:meth:`~quadinspect.sim.world.World.ground_height`, without
obstacles), so that rails and boxes, which the height map also sees, do not tilt it. The student sees
the same slope in its height map.
"""

from __future__ import annotations

import numpy as np


def ground_gradient(
    worlds: list, xy: np.ndarray, yaw: np.ndarray, half_length_m: float = 0.8, points: int = 9
) -> np.ndarray:
    """[N] least-squares rise per metre of the terrain along each robot's heading, over ``points``
    samples from ``half_length_m`` behind the robot to as far ahead (the height map's extent)."""
    u = np.linspace(-half_length_m, half_length_m, points)
    du = u - u.mean()
    out = np.zeros(len(worlds))
    groups: dict[int, list[int]] = {}
    for i, w in enumerate(worlds):
        if w.heightfield is not None:  # a plane has no slope
            groups.setdefault(id(w), []).append(i)
    for ids in groups.values():
        px = xy[ids, 0, None] + np.cos(yaw[ids])[:, None] * u
        py = xy[ids, 1, None] + np.sin(yaw[ids])[:, None] * u
        h = worlds[ids[0]].ground_height(px, py)
        out[ids] = ((h - h.mean(-1, keepdims=True)) * du).sum(-1) / np.square(du).sum()
    return out
