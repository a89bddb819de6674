import json

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.terrain.highway import SiteConfig, build_site
from quadinspect.terrain.site import component_counts, load_site, save_site

PAPER_MIN, PAPER_MAX = -1.93, 5.33
REQUIRED = {
    "carriageway",
    "shoulder",
    "embankment_slope",
    "step",
    "drainage_ditch",
    "guardrail",
    "rough_ground",
    "rock",
    "vegetation",
}


@pytest.fixture(scope="module")
def small_site():
    return build_site(SiteConfig(size_m=30.0, seed=3))


def test_small_site_spans_the_scaled_paper_range_and_has_every_component(small_site):
    h = small_site.heightfield.heights
    assert h.shape == (301, 301)
    s = 30.0 / 120.0
    assert h.min() == pytest.approx(PAPER_MIN * s, abs=1e-4)
    assert h.max() == pytest.approx(PAPER_MAX * s, abs=1e-4)
    counts = component_counts(small_site.components)
    assert REQUIRED <= set(counts)
    assert counts["guardrail"] == 4 and counts["carriageway"] == 2
    assert small_site.world.friction == 0.7
    assert small_site.world.bounds == (0.0, 0.0, 30.0, 30.0)


def test_site_is_deterministic_per_seed():
    a = build_site(SiteConfig(size_m=20.0, seed=1))
    b = build_site(SiteConfig(size_m=20.0, seed=1))
    c = build_site(SiteConfig(size_m=20.0, seed=2))
    np.testing.assert_array_equal(a.heightfield.heights, b.heightfield.heights)
    assert [o.pos for o in a.world.obstacles] == [o.pos for o in b.world.obstacles]
    assert not np.array_equal(a.heightfield.heights, c.heightfield.heights)


def test_paved_strips_are_flat_along_the_road_and_rough_ground_is_not(small_site):
    hf = small_site.heightfield
    xs = np.arange(hf.heights.shape[1]) * hf.resolution
    for c in small_site.components:
        x0, _, x1, _ = c.extent
        cols = (xs > x0 + 0.2) & (xs < x1 - 0.2)
        if not cols.any():
            continue
        along_y = hf.heights[:, cols].std(axis=0).max()
        if c.type == "carriageway":
            assert along_y < 1e-4  # constant along the road (crossfall only across it)
        if c.type == "rough_ground":
            assert along_y > 0.005


def test_guardrails_leave_a_creep_gap_above_the_paving(small_site):
    w = small_site.world
    rails = [o for o in w.obstacles if o.component == "guardrail_rail"]
    posts = [o for o in w.obstacles if o.component == "guardrail_post"]
    assert len(rails) >= 4 and len(posts) > 20
    for r in rails:
        ground = w.ground_height(np.array([r.pos[0]]), np.array([r.pos[1]]))[0]
        assert r.pos[2] - r.size[2] - ground == pytest.approx(0.29, abs=1e-3)
    for p in posts:  # posts reach the ground (no floating, bottom within 1 mm of it)
        ground = w.ground_height(np.array([p.pos[0]]), np.array([p.pos[1]]))[0]
        assert p.pos[2] - p.size[2] == pytest.approx(ground, abs=1e-3)


def test_rocks_and_vegetation_rest_on_the_ground(small_site):
    w = small_site.world
    for o in w.obstacles:
        if o.component not in ("rock", "vegetation"):
            continue
        ground = w.ground_height(np.array([o.pos[0]]), np.array([o.pos[1]]))[0]
        half = o.size[2] if o.kind == "box" else o.size[1]
        assert o.pos[2] - half <= ground + 1e-6  # bottom at or below the ground under the centre
        assert o.pos[2] + half > ground + 0.05  # and it sticks out
        assert 0 <= o.pos[0] <= 30 and 0 <= o.pos[1] <= 30


def test_save_and_load_round_trip(tmp_path, small_site):
    meta = save_site(small_site, tmp_path)
    on_disk = json.loads((tmp_path / "site.json").read_text())
    assert on_disk == json.loads(json.dumps(meta))
    for key in (
        "size_m",
        "area_m2",
        "elevation_min_m",
        "elevation_max_m",
        "friction",
        "components",
        "bounds_m",
        "resolution_m",
        "heightmap_file",
        "obstacles",
        "seed",
    ):
        assert key in on_disk
    assert on_disk["bounds_m"] == [0.0, 0.0, 30.0, 30.0] and on_disk["area_m2"] == 900.0
    assert np.load(tmp_path / "heightmap.npy").dtype == np.float32
    site = load_site(tmp_path)
    np.testing.assert_array_equal(site.heightfield.heights, small_site.heightfield.heights)
    assert len(site.world.obstacles) == len(small_site.world.obstacles)
    for a, b in zip(site.world.obstacles, small_site.world.obstacles, strict=True):
        assert a.kind == b.kind and a.component == b.component
        np.testing.assert_allclose(a.pos, b.pos, atol=1e-4)
        np.testing.assert_allclose(a.quat, b.quat, atol=1e-6)
    assert site.world.friction == 0.7 and site.world.bounds == small_site.world.bounds


def test_load_site_rejects_missing_or_mismatched_files(tmp_path, small_site):
    with pytest.raises(QuadinspectError, match="site file not found"):
        load_site(tmp_path)
    save_site(small_site, tmp_path)
    np.save(tmp_path / "heightmap.npy", np.zeros((10, 10), np.float32))
    with pytest.raises(QuadinspectError, match="does not match"):
        load_site(tmp_path)
    (tmp_path / "site.json").write_text("{not json")
    with pytest.raises(QuadinspectError, match="not valid JSON"):
        load_site(tmp_path)


@pytest.mark.parametrize(
    ("size", "res", "match"), [(0.0, 0.1, "size must be > 0"), (30.0, -0.1, "resolution"), (30.05, 0.1, "whole number")]
)
def test_bad_site_config_is_rejected(size, res, match):
    with pytest.raises(QuadinspectError, match=match):
        build_site(SiteConfig(size_m=size, resolution_m=res))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_full_site_spans_the_paper_elevation_range(seed):
    site = build_site(SiteConfig(seed=seed))
    h = site.heightfield.heights
    assert h.shape == (1201, 1201)
    assert h.min() == pytest.approx(PAPER_MIN, abs=1e-4) and h.max() == pytest.approx(PAPER_MAX, abs=1e-4)
    assert REQUIRED <= set(component_counts(site.components))
    meta = site.metadata()
    assert meta["size_m"] == 120.0 and meta["area_m2"] == 14400.0 and meta["friction"] == 0.7
    # Walkable design: apart from the deliberate steps and gutters, unpaved slopes stay under 30°.
    gy, gx = np.gradient(h, 0.1)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    xs = np.arange(1201) * 0.1
    abrupt = np.zeros(1201, bool)
    for c in site.components:
        if c.type in ("step", "gutter"):
            abrupt |= (xs >= c.extent[0] - 0.2) & (xs <= c.extent[2] + 0.2)
    assert np.percentile(slope[:, ~abrupt], 99.9) < 30.0
