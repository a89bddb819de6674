import dataclasses

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.terrain import cubes, holes, hurdles, rough
from quadinspect.terrain.base import GO2, START_CLEARANCE, footprint_ground
from quadinspect.terrain.scenario import SCENARIOS, make_scenario, passability

KINDS = ["holes", "hurdles", "rough", "cubes"]
SEEDS = range(50)


def _arrays(sc):
    hf = sc.world.heightfield
    obs = np.array([[*o.pos, *o.size, *o.quat] for o in sc.world.obstacles if o.kind == "box"]).reshape(-1, 10)
    return (None if hf is None else hf.heights), obs


def test_registry_has_the_four_paper_scenarios():
    assert list(SCENARIOS) == KINDS
    with pytest.raises(QuadinspectError, match="unknown scenario kind 'stairs'"):
        make_scenario("stairs", 0)


@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_scenario_different_seed_differs(kind):
    a, b, c = make_scenario(kind, 7), make_scenario(kind, 7), make_scenario(kind, 8)
    ha, oa = _arrays(a)
    hb, ob = _arrays(b)
    hc, oc = _arrays(c)
    assert a.params == b.params and a.start_pos == b.start_pos and a.target == b.target
    np.testing.assert_array_equal(oa, ob)
    if ha is not None:
        np.testing.assert_array_equal(ha, hb)
    assert a.params != c.params
    differs = oa.shape != oc.shape or not np.array_equal(oa, oc)
    if ha is not None and hc is not None:
        differs |= ha.shape != hc.shape or not np.array_equal(ha, hc)
    assert differs


def sc_flat_keys(params) -> list[str]:
    """Scenario.params is flat: the course's distance and width first, its body friction last."""
    inner = [f.name for f in dataclasses.fields(params) if f.name != "course"]
    return ["distance_m", "corridor_width_m", *inner, "body_friction"]


@pytest.mark.parametrize("kind", KINDS)
def test_sampled_parameters_lie_in_their_space(kind):
    st = SCENARIOS[kind]
    space = st.space()
    for seed in SEEDS:
        params = st.sample(np.random.default_rng(seed))
        # The shared course record (distance, corridor width, body friction) is checked like the rest.
        for sp, p in ((space, params), (space.course, params.course)):
            for f in dataclasses.fields(sp):
                rng_ = getattr(sp, f.name)
                if not (isinstance(rng_, tuple) and hasattr(p, f.name)):
                    continue
                value = getattr(p, f.name)
                if kind == "cubes" and f.name == "lane_amplitude_m":
                    value = abs(value)
                assert rng_[0] - 1e-9 <= value <= rng_[1] + 1e-9, (kind, seed, f.name, value, rng_)
        assert sc_flat_keys(params) == list(st.generate(params, seed).params)
    if kind == "cubes":
        p = st.sample(np.random.default_rng(0))
        assert space.count[0] <= p.count <= space.count[1]
        assert all(space.half_size_m[0] * 0.25 - 1e-9 <= s[0] <= space.half_size_m[1] for s in p.sizes)
        assert all(space.half_height_m[0] <= s[2] <= space.half_height_m[1] for s in p.sizes)


@pytest.mark.parametrize("kind", KINDS)
def test_passable_over_many_seeds_and_target_15_to_20_m(kind):
    for seed in SEEDS:
        sc = make_scenario(kind, seed)
        assert 15.0 <= sc.distance <= 20.0
        check = passability(sc)
        assert check.ok, (kind, seed, check.failed())
        # Start pose: 0.30 m above the highest ground under the footprint, facing the target.
        assert sc.start_pos[2] == pytest.approx(footprint_ground(sc.world, 0.0, 0.0) + START_CLEARANCE)
        assert sc.start_yaw == 0.0 and sc.target[1] == 0.0
        assert 0.2 <= sc.world.friction <= 0.7


@pytest.mark.parametrize("kind", KINDS)
def test_obstacle_metadata_matches_geoms(kind):
    sc = make_scenario(kind, 4)
    geoms = [r for r in sc.obstacles if r["kind"] in ("box", "capsule", "cylinder")]
    assert len(geoms) == len(sc.world.obstacles)
    for rec, o in zip(geoms, sc.world.obstacles, strict=True):
        assert rec["component"] == o.component and rec["kind"] == o.kind
        np.testing.assert_allclose(rec["position"], o.pos, atol=1e-4)
        np.testing.assert_allclose(rec["size"], o.size, atol=1e-4)
    for o in sc.world.obstacles:  # everything stands on the (flat) ground or floats deliberately (rails)
        bottom = o.pos[2] - o.size[2]
        assert bottom >= -1e-9
        if o.component != "guardrail_rail":
            assert bottom == pytest.approx(0.0, abs=1e-9)


def test_holes_geometry_demands_creeping():
    sc = make_scenario("holes", 3)
    rails = [o for o in sc.world.obstacles if o.component == "guardrail_rail"]
    assert len(rails) == sc.params["count"]
    for r in rails:
        under = r.pos[2] - r.size[2]
        assert GO2.crouch_top_m < under < GO2.stand_top_m
    assert sc.world.heightfield is None


def test_holes_passability_rejects_impassable_or_trivial_rails():
    base = holes.sample(np.random.default_rng(0))
    too_low = holes.generate(dataclasses.replace(base, hole_height_m=0.15))
    too_high = holes.generate(dataclasses.replace(base, hole_height_m=0.45))
    posts_close = holes.generate(dataclasses.replace(base, post_spacing_m=0.3))
    assert "clearance_over_crouch_m" in " ".join(holes.passability(too_low).failed())
    assert "clearance_under_stand_m" in " ".join(holes.passability(too_high).failed())
    assert "centre_opening_m" in " ".join(holes.passability(posts_close).failed())


def test_hurdles_gaps_are_carved_into_a_heightfield_bars_are_boxes():
    p = hurdles.HurdlesParams(kinds=("bar", "gap", "gap", "bar"), gap_width_m=0.3, gap_depth_m=0.3, height_m=0.15)
    sc = hurdles.generate(p, 0)
    hf = sc.world.heightfield
    assert hf is not None and hf.resolution == 0.05
    assert hf.heights.min() == pytest.approx(-0.3)
    gaps = hurdles.centreline_gaps(sc.world, -2, 20)
    assert len(gaps) == 2
    for g0, g1 in gaps:
        assert 0.25 <= g1 - g0 <= 0.35
    bars = [o for o in sc.world.obstacles if o.component == "hurdle_bar"]
    assert len(bars) == 2 and all(2 * b.size[2] == pytest.approx(0.15) for b in bars)
    only_bars = hurdles.generate(dataclasses.replace(p, kinds=("bar",) * 4))
    assert only_bars.world.heightfield is None  # flat ground stays a plane


def test_hurdles_passability_rejects_unjumpable_hurdles():
    p = hurdles.HurdlesParams(kinds=("bar", "gap", "gap", "bar"))
    assert hurdles.passability(hurdles.generate(p)).ok
    failed = hurdles.passability(hurdles.generate(dataclasses.replace(p, height_m=0.4))).failed()
    assert any("bar_height_max_m" in f for f in failed)
    failed = hurdles.passability(hurdles.generate(dataclasses.replace(p, gap_width_m=0.9))).failed()
    assert any("gap_width_max_m" in f for f in failed)
    failed = hurdles.passability(hurdles.generate(dataclasses.replace(p, spacing_m=0.6))).failed()
    assert any("landing_room_m" in f for f in failed)
    with pytest.raises(ValueError, match="kinds"):
        hurdles.generate(dataclasses.replace(p, kinds=("bar",)))


def test_rough_terrain_has_the_hill_and_rejects_steep_slopes():
    p = rough.RoughParams(amplitude_m=0.0001, slope_deg=12.0, slope_length_m=3.0, plateau_m=2.0)
    sc = rough.generate(p, 0)
    hf = sc.world.heightfield
    top = sc.world.ground_height(np.array([2.0 + 3.0 + 1.0]), np.array([0.0]))[0]
    assert top == pytest.approx(3.0 * np.tan(np.radians(12.0)), abs=0.01)
    assert hf.resolution == 0.1
    assert rough.max_slope_deg(sc.world, sc.world.bounds) == pytest.approx(12.0, abs=0.3)
    steep = rough.generate(rough.RoughParams(amplitude_m=0.3, frequency_per_m=1.5, octaves=4, roughness=0.6), 0)
    assert any("max_local_slope_deg" in f for f in rough.passability(steep).failed())
    slippery = rough.generate(dataclasses.replace(p, slope_deg=25.0, slope_length_m=2.0), 0)
    assert any("incline_vs_friction_deg" in f for f in rough.passability(slippery).failed())
    with pytest.raises(ValueError, match="does not fit"):
        rough.generate(rough.RoughParams(slope_length_m=9.0, plateau_m=3.0), 0)


def test_rough_noise_depends_on_seed_but_not_the_hill():
    p = rough.sample(np.random.default_rng(1))
    a, b = rough.generate(p, 1).world.heightfield.heights, rough.generate(p, 2).world.heightfield.heights
    assert a.shape == b.shape and not np.array_equal(a, b)
    assert np.abs(a - b).max() <= 2 * p.amplitude_m + 1e-6


def test_rough_friction_margin_is_mu_over_the_slope_tangent():
    m = rough.friction_margin([0.2, 0.4, 0.7], [15.0, 45.0, 0.0])
    np.testing.assert_allclose(m[:2], [0.2 / np.tan(np.radians(15.0)), 0.4], rtol=1e-9)
    assert m[2] == np.inf  # level ground: no slope to hold against
    assert m[0] < 1.0  # a 15° hill at μ 0.2 cannot hold a robot standing still


def test_cubes_keep_a_lane_and_block_the_straight_line():
    for seed in range(10):
        sc = make_scenario("cubes", seed)
        p = sc.params
        xs = np.linspace(0, p["distance_m"], 400)
        lane = cubes.lane_y(xs, p["lane_amplitude_m"], p["lane_waves"], p["distance_m"])
        occ, gx, gy = cubes.occupancy(sc.world)
        ix = np.searchsorted(gx, xs).clip(0, len(gx) - 1)
        iy = np.searchsorted(gy, lane).clip(0, len(gy) - 1)
        assert not occ[iy, ix].any()  # the lane's centre line is free everywhere
        row = np.argmin(np.abs(gy))
        assert occ[row].any()  # and the straight line is not


def test_cubes_passability_detects_a_wall():
    p = cubes.sample(np.random.default_rng(2))
    wall = dataclasses.replace(
        p, positions=p.positions + ((9.0, 0.0),), sizes=p.sizes + ((0.2, 5.0, 0.5),), yaws=p.yaws + (0.0,)
    )
    assert passability(make_scenario("cubes", 2)).ok
    assert any("path_exists" in f for f in cubes.passability(cubes.generate(wall)).failed())


@pytest.mark.parametrize("kind", ["hurdles", "rough"])
def test_heightfield_shape_is_the_same_for_every_sample(kind):
    shapes = set()
    for seed in range(20):
        hf = make_scenario(kind, seed).world.heightfield
        if hf is not None:
            shapes.add((hf.heights.shape, hf.origin))
            assert hf.origin[0] <= -2.0 and hf.origin[0] + hf.size[0] >= make_scenario(kind, seed).target[0] + 2.0
    assert len(shapes) == 1
