"""Worker processes never outlive the simulator's process, closed or not."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np

from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig
from quadinspect.sim.sensors import SensorConfig
from quadinspect.sim.world import Heightfield, World

# Builds a simulator with two forked workers, prints their pids, then fails without closing it.
_CHILD = """
import sys
from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig
from quadinspect.sim.world import World
sim = BatchedSim(World(), SimConfig(num_envs=3, num_workers=3))
sim.reset()
print(" ".join(str(p.pid) for p in sim._pool.processes), flush=True)
if sys.argv[1] == "raise":
    {}["missing"]  # a KeyError before close()
import time
time.sleep(60)
"""


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] == "Z"  # a zombie has exited
    except FileNotFoundError:
        return True


def _wait_gone(pids: list[int], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if all(_gone(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


def _kill(proc: subprocess.Popen, pids: list[int]) -> None:
    """Clean up after a failed check: the test's own child and its workers, by pid."""
    for pid in [proc.pid, *pids]:
        if not _gone(pid):
            os.kill(pid, signal.SIGKILL)
    proc.communicate()


def _start(mode: str) -> tuple[subprocess.Popen, list[int]]:
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, mode], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    line = proc.stdout.readline().decode()
    pids = [int(p) for p in line.split()]
    assert len(pids) == 2, (line, proc.stderr.read().decode() if proc.poll() is not None else "")
    return proc, pids


def test_an_exception_before_close_neither_hangs_the_exit_nor_leaves_workers():
    proc, pids = _start("raise")
    try:
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=20)  # returns once nobody holds the stdout pipe open
        assert time.monotonic() - t0 < 5.0
        assert proc.returncode == 1 and b"KeyError" in err
        assert _wait_gone(pids, 5.0)
    finally:
        _kill(proc, pids)


def test_workers_exit_when_their_parent_is_killed():
    proc, pids = _start("sleep")
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=20)  # the workers must not keep the parent's stdout open either
        assert _wait_gone(pids, 5.0)
    finally:
        _kill(proc, pids)


def test_sensor_read_outs_are_empty_when_off_and_ground_height_is_always_there():
    h = np.tile(np.linspace(0.0, 0.5, 21), (21, 1))  # a ramp along x: 0.25 m per metre
    world = World(heightfield=Heightfield(heights=h, resolution=0.1, origin=(-1.0, -1.0)), bounds=(-1, -1, 1, 1))
    for sensors in (None, SensorConfig(height_map=None, depth=None, rays=None)):
        with BatchedSim([World(), world], SimConfig(num_envs=2, num_workers=0), sensors=sensors) as sim:
            sim.reset()
            assert sim.height_map.shape == (2, 0, 0) and sim.depth.shape == (2, 0, 0) and sim.rays.shape == (2, 0)
            assert sim.ground_z.shape == (2,)
            assert sim.ground_z[0] == 0.0 and abs(sim.ground_z[1] - 0.25) < 1e-9  # root at x = 0
            sim.step(np.tile(sim.robot.stand_pose, (2, 1)))
            x = sim.root_pos[1, 0]
            assert abs(sim.ground_z[1] - world.ground_height(x, sim.root_pos[1, 1])) < 1e-12


# Moves the worker's envs into worlds whose pickled payload is far larger than a socket buffer.
_BIG_WORLDS = """
import numpy as np
from quadinspect.sim.batch import BatchedSim
from quadinspect.sim.config import SimConfig
from quadinspect.sim.world import Heightfield, World
h = np.random.default_rng(0).uniform(0.0, 0.02, (400, 400))  # 1.3 MB of float64 per world
world = World(heightfield=Heightfield(heights=h, resolution=0.05, origin=(-10.0, -10.0)), bounds=(-9, -9, 9, 9))
with BatchedSim(World(), SimConfig(num_envs=4, num_workers=2)) as sim:
    sim.reset()
    ids = np.arange(2, 4)  # the worker's half
    assert all(i >= sim._local.span.stop for i in ids)
    sim.set_worlds(ids, [world, world])
    sim.step(np.tile(sim.robot.stand_pose, (4, 1)))
    print("ok", sim.env_worlds[3] is world, flush=True)
"""


def test_new_worlds_larger_than_a_pipe_buffer_reach_the_worker():
    """The payload used to be sent before the worker was woken to read it: any world set above the
    socket buffer (≈ 200 kB) blocked the parent's send forever (a hurdles evaluation hung)."""
    proc = subprocess.Popen([sys.executable, "-c", _BIG_WORLDS], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError("set_worlds with a large payload hung") from None
    assert proc.returncode == 0, err.decode()[-2000:]
    assert out.decode().split() == ["ok", "True"]
