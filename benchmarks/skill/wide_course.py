"""How many trials do the course's side edges cost? ``quadinspect`` with the lateral edges moved out.

    .venv/bin/python benchmarks/skill/wide_course.py W eval skill cubes --trials 200 --seed 2 --out DIR

Runs the ``quadinspect`` command line (the arguments after ``W``) with a navigation episode ending
off the course only when the root is more than ``W`` metres beyond a side edge of the walkable
corridor (the ends stay where they are). On a plane (cubes) the ground goes on past the edges and no
sensor shows them, so a detour round a box near the edge that leaves the corridor is not a fall of
the gait; this measures how many of a skill's failures are such exits (a diagnostic, not an
evaluation: ``eval skill`` keeps the course as defined).
"""

from __future__ import annotations

import sys

import torch

from quadinspect.cli import main
from quadinspect.tasks.navigation import NavigationEnv, outside


def widened(margin_m: float):
    """``NavigationEnv._off_course`` with the side edges ``margin_m`` further out."""
    grow = torch.tensor([0.0, -margin_m, 0.0, margin_m])

    def off_course(self: NavigationEnv) -> torch.Tensor:
        return outside(self.root_pos[:, :2], self.bounds + grow)

    return off_course


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    NavigationEnv._off_course = widened(float(sys.argv[1]))
    sys.exit(main(sys.argv[2:]))
