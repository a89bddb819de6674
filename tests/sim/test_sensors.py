"""Sensors against known geometry: a step, a wall, a bar overhead, a ditch."""

import math

import mujoco
import numpy as np
import pytest

from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig
from quadinspect.sim.scene import build_model
from quadinspect.sim.sensors import DepthConfig, HeightMapConfig, RayRingConfig, SensorConfig, SensorSuite
from quadinspect.sim.world import Heightfield, Obstacle, World

CFG = SensorConfig(
    height_map=HeightMapConfig(length_m=1.6, width_m=1.0, resolution_m=0.1),
    depth=DepthConfig(width=17, height=13, pitch_deg=0.0, max_range_m=3.0),  # odd: a centre pixel looks straight ahead
    rays=RayRingConfig(num_rays=8, max_range_m=5.0),
)


def _suite(world: World, root=(0.0, 0.0, 0.3), yaw=0.0):
    m = build_model(world)
    d = mujoco.MjData(m)
    d.qpos[:3] = root
    d.qpos[3:7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    mujoco.mj_forward(m, d)
    s = SensorSuite(CFG, world)
    pos = d.qpos[:3].copy()
    rot = d.xmat[1].reshape(3, 3).copy()
    hm = np.zeros(CFG.height_map.shape, np.float32)
    rays = np.zeros(CFG.rays.num_rays, np.float32)
    depth = np.zeros((CFG.depth.height, CFG.depth.width), np.float32)
    s.height_map(pos, yaw, hm)
    s.rays(pos, yaw, rays)
    s.depth(pos, rot, depth)
    return hm, rays, depth, s


def _grid_u():
    hm = CFG.height_map
    return np.linspace(-hm.length_m / 2, hm.length_m / 2, hm.shape[0])


def _step(height: float, x0: float = 0.5) -> World:
    h = np.zeros((61, 101))
    xs = -5.0 + 0.1 * np.arange(101)
    h[:, xs >= x0 - 1e-9] = height
    return World(heightfield=Heightfield(heights=h, resolution=0.1, origin=(-5.0, -3.0)), bounds=(-5, -3, 5, 3))


def test_height_map_on_a_step_and_yaw_alignment():
    hm, rays, _, _ = _suite(_step(0.3), root=(0.0, 0.0, 0.4))
    u = _grid_u()
    assert np.allclose(hm[u < 0.39], -0.4, atol=1e-5)  # flat ground, 0.4 m below the root
    assert np.allclose(hm[u > 0.51], -0.1, atol=1e-5)  # on the step
    assert hm.shape == (17, 11)
    # Yawed by 90°: the robot looks along +y, along which the ground is flat everywhere.
    hm90, *_ = _suite(_step(0.3), root=(0.0, 0.0, 0.4), yaw=math.pi / 2)
    assert np.allclose(hm90[:, :5], -0.4, atol=1e-5)  # left columns (v >= 0.1) lie at x = -v < 0: ground
    assert np.allclose(hm90[:, -1], -0.1, atol=1e-5)  # the rightmost column (v = -0.5) lies on the step


def test_rays_hit_the_step_face_within_one_cell():
    _, rays, _, _ = _suite(_step(0.5), root=(0.0, 0.0, 0.3))
    assert abs(rays[0] - 0.5) < 0.1  # ray 0 straight ahead; the step face at x = 0.5 (one 0.1 m cell ramp)
    assert rays[4] == pytest.approx(5.0)  # behind: nothing within range


def test_wall_distances_exact():
    wall = Obstacle(kind="box", pos=(2.0, 0.0, 1.0), size=(0.05, 2.0, 1.0))
    _, rays, depth, _ = _suite(World(obstacles=[wall], bounds=(-5, -5, 5, 5)))
    assert rays[0] == pytest.approx(1.95, abs=1e-6)
    assert rays[2] == pytest.approx(5.0)  # left: nothing
    assert depth[6, 8] == pytest.approx(1.95 - 0.30, abs=1e-6)  # camera 0.30 m ahead of the root


def test_bar_overhead():
    bar = Obstacle(
        kind="capsule",
        pos=(1.0, 0.0, 0.55),
        size=(0.05, 1.5),
        quat=(math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0),
    )
    hm, rays, depth, _ = _suite(World(obstacles=[bar], bounds=(-5, -5, 5, 5)), root=(0.0, 0.0, 0.3))
    u = _grid_u()
    at_bar = np.isclose(u, 1.0)
    assert np.allclose(hm[at_bar], 0.60 - 0.3, atol=0.01)  # top of the bar as seen from above
    assert np.allclose(hm[np.abs(u - 1.0) > 0.2], -0.3, atol=1e-6)
    assert rays[0] == pytest.approx(5.0)  # the ray plane at 0.3 m passes under the bar (bottom 0.5 m)
    assert depth[6, 8] == pytest.approx(3.0)  # the camera axis (z 0.35) passes under it too
    assert depth[3, 8] < 0.8  # a row looking up 14.5° meets the bar 0.7 m ahead


def test_ditch_and_plane_depth():
    h = np.zeros((61, 101))
    xs = -5.0 + 0.1 * np.arange(101)
    h[:, (xs >= 0.8) & (xs <= 1.6)] = -0.5
    ditch = World(heightfield=Heightfield(heights=h, resolution=0.1, origin=(-5.0, -3.0)), bounds=(-5, -3, 5, 3))
    hm, _, depth_ditch, s = _suite(ditch, root=(0.0, 0.0, 0.3))
    u = _grid_u()
    assert np.allclose(hm[(u > 0.85) & (u < 1.55)], -0.8, atol=1e-5)
    cfg = DepthConfig(width=17, height=13, pitch_deg=30.0)
    flat = World(bounds=(-5, -5, 5, 5))
    m = build_model(flat)
    d = mujoco.MjData(m)
    d.qpos[:3] = (0.0, 0.0, 0.3)
    d.qpos[3] = 1
    mujoco.mj_forward(m, d)
    suite = SensorSuite(SensorConfig(depth=cfg), flat)
    img = np.zeros((13, 17), np.float32)
    suite.depth(d.qpos[:3].copy(), np.eye(3), img)
    dirs = suite._depth_local.reshape(13, 17, 3)
    expected = np.where(dirs[..., 2] < 0, 0.35 / -np.minimum(dirs[..., 2], -1e-9), cfg.max_range_m)
    assert np.allclose(img, np.minimum(expected, cfg.max_range_m), atol=1e-5)
    # Marching the heightfield (flat parts at 0) matches the closed-form plane where rays stay short of the ditch.
    hit_x = 0.3 + img * dirs[..., 0]
    near = (img < cfg.max_range_m) & (hit_x < 0.65)  # the ditch edge ramps down over 0.7–0.8 m
    suite_hf = SensorSuite(SensorConfig(depth=cfg), ditch)
    img_hf = np.zeros((13, 17), np.float32)
    suite_hf.depth(d.qpos[:3].copy(), np.eye(3), img_hf)
    assert near.sum() > 20
    assert np.allclose(img_hf[near], img[near], atol=1e-2)  # bracket may reach the ramp: < 1 cm
    far = (img < cfg.max_range_m) & (hit_x > 0.9) & (hit_x < 1.5) & (np.abs(dirs[..., 1]) < 0.2)
    assert far.any() and np.all(img_hf[far] > img[far] + 0.05)  # rays going into the ditch travel further


def test_batched_sensors_refresh_and_depth_rate():
    world = World(obstacles=[Obstacle(kind="box", pos=(1.5, 0.0, 0.5), size=(0.05, 2.0, 0.5))], bounds=(-5, -5, 5, 5))
    sens = SensorConfig(height_map=HeightMapConfig(), depth=DepthConfig(rate_hz=20.0), rays=RayRingConfig())
    with BatchedSim(world, SimConfig(num_envs=2, num_workers=0), sensors=sens) as sim:
        sim.reset()
        assert sim.rays[:, 0] == pytest.approx(1.45, abs=0.02)
        assert sim._depth_period == 5  # 100 Hz policy / 20 Hz depth
        assert sim.height_map.shape == (2, 17, 11) and sim.depth.shape == (2, 12, 16) and sim.rays.shape == (2, 72)
        assert np.all(sim.depth > 0) and np.all(sim.depth <= 3.0)
    with pytest.raises(ValueError):
        BatchedSim(world, SimConfig(num_envs=1, num_workers=0), sensors=SensorConfig(depth=DepthConfig(rate_hz=30.0)))


def test_primitive_kernel_matches_mj_multiray():
    rng = np.random.default_rng(3)
    obstacles = []
    for k in range(30):
        kind = ("box", "capsule", "cylinder")[k % 3]
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        size = tuple(rng.uniform(0.05, 0.6, size=3 if kind == "box" else 2))
        obstacles.append(Obstacle(kind=kind, pos=tuple(rng.uniform(-4, 4, 3)), size=size, quat=tuple(q)))
    world = World(obstacles=obstacles, bounds=(-5, -5, 5, 5))
    m = build_model(world)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    from quadinspect.sim import raycast
    from quadinspect.sim.scene import OBSTACLE_GEOM_GROUP

    prims = raycast.primitive_arrays(obstacles)
    group = np.zeros(6, np.uint8)
    group[OBSTACLE_GEOM_GROUP] = 1
    hits = 0
    for _ in range(20):
        origin = rng.uniform(-5, 5, 3)
        dirs = rng.normal(size=(200, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        ours = np.zeros(200)
        raycast.rays_vs_primitives(*prims, origin, dirs, 8.0, ours)
        geom = np.zeros(200, np.int32)
        ref = np.zeros(200)
        mujoco.mj_multiRay(m, d, origin, dirs.ravel(), group, 1, -1, geom, ref, None, 200, 8.0)
        ref = np.where((ref < 0) | (ref > 8.0), 8.0, ref)
        inside = ours == 0.0  # origin inside a solid: ours reports 0, MuJoCo the exit point
        assert np.allclose(ours[~inside], ref[~inside], atol=1e-6)
        hits += int((ref < 8.0).sum())
    assert hits > 200  # the comparison exercised real hits


def test_heightfield_height_of_one_point_equals_the_array_path() -> None:
    """The scalar fast path of ``height_at`` gives the array path's value bit for bit, inside the grid,
    on its edges and clamped outside it (and the bilinear value at a cell's centre is its corners' mean)."""
    rng = np.random.default_rng(4)
    hf = Heightfield(heights=rng.normal(0.0, 0.5, (23, 31)), resolution=0.1, origin=(-1.2, 0.7))
    xs = rng.uniform(-2.0, 3.0, 400)
    ys = rng.uniform(-0.5, 4.0, 400)
    xs[:3], ys[:3] = (-1.2, 1.8, -5.0), (0.7, 2.9, 9.0)  # origin corner, far corner, far outside
    ref = hf.height_at(xs, ys)
    one = np.array([hf.height_at(float(x), float(y)) for x, y in zip(xs, ys, strict=True)])
    np.testing.assert_array_equal(one, ref)
    assert hf.height_at(np.float64(-1.15), np.float64(0.75)) == pytest.approx(hf.heights[:2, :2].mean(), abs=1e-12)


def test_a_ray_that_lands_inside_the_terrain_ends_there_without_dividing_by_zero() -> None:
    """A horizontal ray whose coarse skip lands it inside a flat-topped wall has the same clearance at
    both samples of the crossing (the interpolation's divisor is 0): it ends where it stands. Before
    the guard this raised ZeroDivisionError from the rays of a rough-scenario evaluation."""
    from quadinspect.sim import raycast

    h = np.zeros((40, 40))
    h[:, 10:] = 1.0  # a 1 m wall from x = 1 m on (0.1 m cells)
    lying = np.full_like(raycast.coarse_max(h), -10.0)  # a bound that lets the ray jump into the wall
    out = np.zeros(1)
    origin = np.array([0.05, 2.0, 0.5])
    raycast.march(h, lying, 0.0, 0.0, 0.1, origin, np.array([[1.0, 0.0, 0.0]]), 3.0, 0.1, out)
    assert np.isfinite(out[0]) and 0.0 < out[0] < 3.0
    # with the true bound the same ray stops at the wall's face, 0.85–0.95 m ahead
    raycast.march(h, raycast.coarse_max(h), 0.0, 0.0, 0.1, origin, np.array([[1.0, 0.0, 0.0]]), 3.0, 0.1, out)
    assert 0.85 <= out[0] <= 0.95
