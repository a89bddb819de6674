"""`quadinspect plan` end to end through `quadinspect.cli.main`, and its bad-input errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadinspect.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _site(tmp_path: Path, meta: dict | str, heightmap: np.ndarray | None = None) -> Path:
    site = tmp_path / "site"
    site.mkdir()
    (site / "site.json").write_text(meta if isinstance(meta, str) else json.dumps(meta))
    if heightmap is not None:
        np.save(site / "heightmap.npy", heightmap)
    return site


def _full_site_meta(size: float = 120.0) -> dict:
    """site.json as `quadinspect site build` writes it (fields agreed with the terrain engineer)."""
    return {
        "size_m": size,
        "area_m2": size * size,
        "elevation_min_m": -0.5,
        "elevation_max_m": 1.2,
        "friction": 0.8,
        "components": [{"component": "slope", "x_m": 5.0}],
        "bounds_m": [0.0, 0.0, size, size],
        "resolution_m": 0.5,
        "heightmap_file": "heightmap.npy",
    }


def _plan(site: Path, out: Path, *extra: str) -> int:
    return main(["plan", "--site", str(site), "--out", str(out), *extra])


def test_plan_paper_site_end_to_end(tmp_path, capsys):
    x = np.linspace(0, 120, 241)
    hm = 0.3 * np.sin(x[None, :] / 9) + 0.2 * np.cos(x[:, None] / 13)
    site = _site(tmp_path, _full_site_meta(), hm)
    out = tmp_path / "plan"
    assert _plan(site, out) == 0
    route = json.loads((out / "route.json").read_text())
    assert route["num_waypoints"] == 576 == len(route["waypoints"]) == len(route["cells"])
    assert route["waypoints"][0] == [2.5, 2.5]
    assert route["waypoints"][1] == [2.5, 7.5]
    assert route["waypoints"][23] == [2.5, 117.5]
    assert route["waypoints"][24] == [7.5, 117.5]
    assert route["waypoints"][-1] == [117.5, 2.5]
    assert route["planned_length_m"] == pytest.approx(2875.0)
    assert route["grid_shape"] == [24, 24]
    assert route["start_cell"] == [0, 0]
    assert (route["cell_m"], route["margin_m"], route["speed_mps"]) == (5.0, 0.25, 2.0)
    assert route["site"] == str(site)
    assert route["free_cells"] == 576 and route["visited_free_fraction"] == 1.0
    wp = np.asarray(route["waypoints"])
    assert len({tuple(p) for p in route["waypoints"]}) == 576
    np.testing.assert_allclose(np.abs(np.diff(wp, axis=0)).sum(axis=1), 5.0)  # neighbours, 5 m apart
    png = (out / "route.png").read_bytes()
    assert png.startswith(PNG_MAGIC) and len(png) > 10_000
    printed = capsys.readouterr().out
    assert "576 waypoints" in printed and "2875.0 m" in printed and "24 × 24 cells" in printed


def test_plan_without_heightmap_and_other_options(tmp_path):
    site = _site(tmp_path, {"size_m": [100, 50]})  # no bounds_m: lower-left corner at (0, 0)
    out = tmp_path / "plan"
    assert _plan(site, out, "--cell", "10", "--margin", "1", "--speed", "1.5") == 0
    route = json.loads((out / "route.json").read_text())
    assert route["grid_shape"] == [5, 10]  # 48 m → 5 cells along y, 98 m → 10 along x
    assert route["waypoints"][0] == [5.0, 5.0]
    assert route["planned_length_m"] == pytest.approx((50 - 1) * 10.0)
    assert route["speed_mps"] == 1.5
    assert (out / "route.png").read_bytes().startswith(PNG_MAGIC)


def test_plan_accepts_site_json_path_and_offset_bounds(tmp_path):
    site = _site(tmp_path, {"bounds_m": [-60, -30, 60, 30]})
    out = tmp_path / "plan"
    assert _plan(site / "site.json", out) == 0
    route = json.loads((out / "route.json").read_text())
    assert route["grid_shape"] == [12, 24]
    assert route["waypoints"][0] == [-57.5, -27.5]


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "meta, needle",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2, 3]", "JSON object"),
        ({"area_m2": 100}, "bounds_m"),
        ({"bounds_m": [0, 0, 10]}, "bounds_m"),
        ({"bounds_m": [0, 0, "ten", 10]}, "bounds_m"),
        ({"bounds_m": [10, 0, 0, 10]}, "no extent"),
        ({"size_m": "big"}, "size_m"),
        ({"size_m": -5}, "no extent"),
    ],
)
def test_malformed_site_json(tmp_path, capsys, meta, needle):
    site = _site(tmp_path, meta)
    assert _plan(site, tmp_path / "plan") == 2
    err = _error(capsys)
    assert needle in err and "site.json" in err
    assert not (tmp_path / "plan" / "route.json").exists()


def test_missing_site(tmp_path, capsys):
    assert _plan(tmp_path / "nowhere", tmp_path / "plan") == 2
    err = _error(capsys)
    assert "nowhere/site.json" in err and "not found" in err


def test_unreadable_heightmap_names_the_file(tmp_path, capsys):
    site = _site(tmp_path, _full_site_meta(), np.zeros(7))  # 1D: not a height map
    assert _plan(site, tmp_path / "plan") == 2
    assert "heightmap.npy" in _error(capsys)


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--cell", "0"], "--cell"),
        (["--cell=-5"], "--cell"),
        (["--margin=-0.1"], "--margin"),
        (["--margin", "60"], "--margin"),
        (["--speed", "0"], "--speed"),
    ],
)
def test_bad_arguments(tmp_path, capsys, flags, needle):
    site = _site(tmp_path, {"size_m": 120})
    assert _plan(site, tmp_path / "plan", *flags) == 2
    assert needle in _error(capsys)


def test_route_figure_from_files(tmp_path):
    from quadinspect.errors import QuadinspectError
    from quadinspect.report.route import _heightmap_extent, plot_route

    # 241 vertices at 0.5 m span 120 m: pixels centred on vertices, half a pixel past the bounds.
    meta = {"bounds_m": [0, 0, 120, 120], "resolution_m": 0.5}
    assert _heightmap_extent((241, 241), meta, [0, 0, 120, 120]) == (-0.25, 120.25, -0.25, 120.25)
    assert _heightmap_extent((100, 100), meta, [0, 0, 120, 120]) == (0, 120, 0, 120)  # not vertices

    site = _site(tmp_path, _full_site_meta(), np.zeros((241, 241)))
    out = tmp_path / "plan"
    assert _plan(site, out) == 0
    # Redraw from the files alone, pointing at the site explicitly.
    png = plot_route(out / "route.json", tmp_path / "again.png", site_json=site / "site.json")
    assert png.read_bytes().startswith(PNG_MAGIC)
    (tmp_path / "bad.json").write_text(json.dumps({"waypoints": [[0, 0]]}))
    with pytest.raises(QuadinspectError, match="bad.json: malformed route file"):
        plot_route(tmp_path / "bad.json", tmp_path / "bad.png")
