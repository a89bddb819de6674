"""``quadinspect site build`` and ``quadinspect scenario show``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tyro

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import ensure_parent, staged_dir, write_json
from quadinspect.sim.world import MAX_FRICTION
from quadinspect.terrain.heightmap_import import site_from_heightmaps
from quadinspect.terrain.highway import SiteConfig, build_site
from quadinspect.terrain.scenario import make_scenario, passability
from quadinspect.terrain.site import Site, component_counts, save_site
from quadinspect.validate import positive
from quadinspect.validate import seed as seed_check

SCENARIO_FILE = "scenario.json"


def min_procedural_size(resolution: float) -> float:
    """Smallest procedural site side (m) at ``resolution`` (:func:`quadinspect.terrain.highway.min_size`)."""
    from quadinspect.terrain.highway import min_size

    return min_size(resolution)


def site_build_command(
    out: Path,
    site: Annotated[SiteConfig, tyro.conf.arg(name="")] = SiteConfig(),  # noqa: B008 - tyro reads the default
    heightmap: list[Path] | None = None,
    elevation_range: tuple[float, float] | None = None,
) -> int:
    """Build the highway inspection site and write site.json, heightmap.npy and site.png into OUT.

    Without --heightmap the site is the procedural highway cross-section (paper Figs. 5-6): carriageway,
    shoulders, median, guardrails, embankment slopes, kerb and terrace steps, gutters, a drainage ditch,
    rough ground, rocks and vegetation, with elevation -1.93 m to 5.33 m at 120 m; every field of its
    config is a flag (--size, --seed, --rough-amplitude-m …) and site.json records them all. With
    --heightmap the terrain comes from the files (only --resolution and --friction apply): .npy holds
    float metres with row 0 at y = 0; a 16-bit greyscale PNG has row 0 at the top (north) edge and needs
    --elevation-range. Several files are tiles placed side by side along +x in the order given and must
    have the same number of rows.

    Args:
        out: output directory (created if missing).
        site: the procedural site's parameters (resolution and friction also apply to --heightmap).
        heightmap: user height map file(s), .npy (metres) or 16-bit .png, instead of the procedural site.
        elevation_range: MIN MAX (m): heights of PNG values 0 and 65535, or the range to rescale a .npy to.
    """
    ensure_parent(out, "--out")
    if Path(out).exists() and not Path(out).is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")
    _check_site_flags(site)
    if heightmap:
        built = site_from_heightmaps(
            list(heightmap), resolution=site.resolution_m, elevation_range=elevation_range, friction=site.friction
        )
    else:
        if elevation_range is not None:
            raise QuadinspectError("--elevation-range applies to --heightmap files only")
        _check_procedural_size(site)
        built = build_site(site)
    _write_site(built, Path(out))
    return 0


def _check_site_flags(site: SiteConfig) -> None:
    positive(site.resolution_m, "--resolution", "m")
    mu = positive(site.friction, "--friction")
    if mu > MAX_FRICTION:
        raise QuadinspectError(f"--friction must be ≤ {MAX_FRICTION:g}, got {site.friction}")


def _check_procedural_size(site: SiteConfig) -> None:
    size, resolution = site.size_m, site.resolution_m
    if not size > 0:
        raise QuadinspectError(f"--size must be > 0 m, got {size}")
    smallest = min_procedural_size(resolution)
    if size < smallest:
        raise QuadinspectError(
            f"--size {size:g} m is too small for the procedural highway at --resolution {resolution:g} m: its "
            f"narrowest strip must span a grid cell, so the size must be ≥ {smallest:g} m (or use a finer "
            "--resolution)"
        )


def _write_site(site: Site, out: Path) -> None:
    heights = site.heightfield.heights
    if not np.all(np.isfinite(heights.astype(np.float32))):
        raise QuadinspectError("site build: heights beyond float32 range (±3.4e38 m) in the height map(s)")
    from quadinspect.report.terrain import site_figure

    # The three files describe one site: built in a fresh folder and swapped in together, so an
    # interrupted or failed build leaves the previous site intact (never new heights beside old JSON).
    with staged_dir(out, "--out") as stage:
        site_figure(site, stage / "site.png")
        meta = save_site(site, stage)
    sx, sy = site.size_xy
    counts = ", ".join(f"{k} {v}" for k, v in component_counts(site.components).items())
    print(
        f"site: {sx:g} m x {sy:g} m ({meta['area_m2']:g} m2) at {site.heightfield.resolution:g} m, source {site.source}"
    )
    print(
        f"elevation {meta['elevation_min_m']:.2f} m to {meta['elevation_max_m']:.2f} m, friction {site.world.friction}"
    )
    print(f"components: {counts}; {len(site.world.obstacles)} obstacle geoms")
    print(f"wrote {Path(out) / 'site.json'}, heightmap.npy, site.png")


def scenario_show_command(
    kind: Annotated[Literal["holes", "hurdles", "rough", "cubes"], tyro.conf.Positional],
    out: Path,
    seed: int = 0,
) -> int:
    """Generate one modular training scenario and write scenario.json and scenario.png into OUT.

    Args:
        kind: holes (creep under rails), hurdles (jump bars, gaps), rough (noise and slopes), cubes (detour).
        out: output directory (created if missing).
        seed: seed of the parameter sample and the geometry.
    """
    seed_check(seed, "--seed")
    if Path(out).exists() and not Path(out).is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")
    sc = make_scenario(kind, seed)
    check = passability(sc)
    hf = sc.world.heightfield
    record = {
        "kind": sc.kind,
        "seed": sc.seed,
        "params": sc.params,
        "start": list(sc.start_pos),
        "start_yaw": sc.start_yaw,
        "target": list(sc.target),
        "distance": round(sc.distance, 4),
        "bounds_m": list(sc.world.bounds),
        "friction": sc.world.friction,
        "terrain": "plane"
        if hf is None
        else {"resolution_m": hf.resolution, "shape": list(hf.heights.shape), "origin": list(hf.origin),
              "min_m": float(hf.heights.min()), "max_m": float(hf.heights.max())},
        "obstacles": sc.obstacles,
        "passability": check.as_dict(),
        "figure": "scenario.png",
    }  # fmt: skip
    out = Path(out)
    from quadinspect.report.terrain import scenario_figure

    with staged_dir(out, "--out") as stage:
        scenario_figure(sc, stage / "scenario.png")
        write_json(stage / SCENARIO_FILE, record)
    n_fail = sum(not c.ok for c in check.checks)
    print(f"{kind} seed {seed}: start {tuple(round(v, 2) for v in sc.start_pos)} -> target {sc.target[0]:.2f}, "
          f"{sc.target[1]:.2f} ({sc.distance:.2f} m), {'plane' if hf is None else f'heightfield {hf.resolution} m'}, "
          f"{len(sc.world.obstacles)} obstacle geoms")  # fmt: skip
    print(f"passability: {'ok' if check.ok else 'FAILED'} ({len(check.checks) - n_fail}/{len(check.checks)} checks)")
    for line in check.failed():
        print(f"  failed {line}")
    print(f"wrote {out / SCENARIO_FILE}, scenario.png")
    return 0
