"""``quadinspect plan``: the pure route (:mod:`quadinspect.planning.route`) written with its figure
(:mod:`quadinspect.report.route`). Planning stays a numpy/shapely leaf; this command joins the two."""

from __future__ import annotations

from pathlib import Path

from quadinspect.fileio import staged_dir, write_text
from quadinspect.planning.route import FIGURE_FILE, ROUTE_FILE, plan_route, route_json_text, route_summary


def plan_command(site: Path, out: Path, cell: float = 5.0, margin: float = 0.25, speed: float = 2.0) -> int:
    """Plan the coverage inspection route of a site (paper Algorithm 1, Sec. IV.C, Fig. 13).

    Reads SITE/site.json, grids the site into square cells inside a safety margin, runs the
    boustrophedon planner from the lower-left cell and writes OUT/route.json and OUT/route.png.

    Args:
        site: site directory holding site.json (from 'quadinspect site build'), or the site.json file.
        out: output directory for route.json and route.png (created if missing).
        cell: grid cell edge, i.e. spacing of the inspection points (m). Paper: 5.
        margin: safety boundary kept clear along the site edge (m). Paper: 0.25.
        speed: commanded walking speed written with the route (m/s).
    """
    route = plan_route(site, cell=cell, margin=margin, speed=speed)
    out = Path(out)
    text = route_json_text(route.record, out / ROUTE_FILE)
    # Lazy: the figure pulls in matplotlib.
    from quadinspect.report.route import plot_route

    # route.json and route.png change together: a fresh folder swapped in (the old route stays on failure).
    with staged_dir(out, "--out") as stage:
        write_text(stage / ROUTE_FILE, text)
        plot_route(stage / ROUTE_FILE, stage / FIGURE_FILE)
    print(route_summary(route, out))
    return 0
