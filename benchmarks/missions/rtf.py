"""Real-time factor of the mission runner on a site, per phase (writes JSON next to this file).

    .venv/bin/python benchmarks/missions/rtf.py [--size 120] [--seconds 20] [--model SKILL.pt]

Controllers, each on the same site and route for ``--seconds`` of simulated time:

* ``go2-expert`` — blind, the model-based expert;
* ``sensing-stub`` — stands still and asks for every sensor (height map, depth, rays): the runner's
  cost for a learned controller minus its network;
* ``go2-skill`` — the learned skill policy with every sensor and its network in the loop (ONNX
  Runtime, the default backend), and ``go2-skill-torch``, the same with the network in torch.

Wall clock on a shared machine says more about the neighbours than about the code, so each run also
records the process's CPU time: ``cpu`` holds the RTF per CPU-second (incl. setup, and of the loop
alone: from the first to the last controller call) — what one free core would give — with the
controller's CPU per step measured inside ``act`` and the rest of the loop's CPU split in the
proportions of its wall-clock phases. ``controller_parts`` is the skill controller's own split
(CPU time).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from quadinspect.mission.controllers import make_controller
from quadinspect.mission.runner import MissionConfig, run_mission
from quadinspect.planning.coverage import boustrophedon
from quadinspect.planning.grid import site_grid
from quadinspect.policies.shipped_skills import MISSION_SKILL, shipped_skill_path
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.sensors import SensorConfig
from quadinspect.terrain.highway import SiteConfig, build_site


class SensingStub:
    """Stands still with every sensor on."""

    sensors = SensorConfig.all()

    def __init__(self) -> None:
        self.robot = go2_robot()

    def reset(self, sim) -> None:
        pass

    def act(self, obs, command) -> np.ndarray:
        assert obs.sensors["height_map"].size and obs.sensors["depth"].size and obs.sensors["rays"].size
        return np.asarray(self.robot.stand_pose)


class CpuClock:
    """Wraps a controller: process CPU and wall time from the first ``act`` to the end of the last, and
    the CPU time inside ``act`` (the controller's own share, exactly)."""

    def __init__(self, inner) -> None:
        self.inner, self.robot, self.sensors = inner, inner.robot, inner.sensors
        self.cpu0 = self.wall0 = None
        self.cpu1 = self.wall1 = 0.0
        self.act_cpu = 0.0
        self.calls = 0

    def reset(self, sim) -> None:
        self.inner.reset(sim)

    def act(self, obs, command) -> np.ndarray:
        c = time.process_time()
        if self.cpu0 is None:
            self.cpu0, self.wall0 = c, time.perf_counter()
        a = self.inner.act(obs, command)
        self.cpu1, self.wall1 = time.process_time(), time.perf_counter()
        self.act_cpu += self.cpu1 - c
        self.calls += 1
        return a


def measure(name: str, ctrl, world, wp, cfg: MissionConfig) -> dict:
    clock = CpuClock(ctrl)
    cpu0 = time.process_time()
    r = run_mission(world, wp, clock, cfg, controller_name=name, progress=False).record
    cpu_total = time.process_time() - cpu0
    m, t = r["metrics"], r["timing"]
    sim_t = m["total_time_s"]
    loop_cpu, loop_wall = clock.cpu1 - clock.cpu0, clock.wall1 - clock.wall0
    steps = max(clock.calls, 1)
    # The rest of the loop (physics, sensors, bookkeeping) split in the proportions of its wall times.
    rest = {k: v for k, v in t["per_policy_step_ms"].items() if k != "controller"}
    rest_cpu_ms = 1000.0 * (loop_cpu - clock.act_cpu) / steps
    rest_wall_ms = sum(rest.values()) or 1.0
    split = {"controller": round(1000.0 * clock.act_cpu / steps, 4)}
    split |= {k: round(v / rest_wall_ms * rest_cpu_ms, 4) for k, v in rest.items()}
    out = {
        "metrics": m,
        "timing": t,
        "cpu": {
            "cpu_s": round(cpu_total, 3),
            "real_time_factor": round(sim_t / cpu_total, 3),
            "loop_cpu_s": round(loop_cpu, 3),
            "loop_wall_s": round(loop_wall, 3),
            "loop_real_time_factor": round(sim_t / loop_cpu, 3) if loop_cpu > 0 else None,
            "per_policy_step_ms": split,
            "note": "controller: CPU inside act(), measured; the rest of the loop's CPU split like its wall times",
        },
    }
    if hasattr(ctrl, "timing"):
        out["controller_parts"] = ctrl.timing()
    c = out["cpu"]
    parts = out.get("controller_parts", {}).get("per_call_ms")
    print(
        f"{name}: wall RTF {m['real_time_factor']:.2f} (loop {t['loop_real_time_factor']:.2f}); "
        f"CPU RTF {c['real_time_factor']:.2f} (loop {c['loop_real_time_factor']}); "
        f"per step, CPU ms {c['per_policy_step_ms']}" + (f"; controller parts, CPU ms {parts}" if parts else "")
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=120.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--model", type=Path, default=None, help="go2-skill checkpoint (default: the shipped flat skill)")
    ap.add_argument("--only", nargs="*", default=None, help="controllers to run (default: all)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    site = build_site(SiteConfig(size_m=args.size))
    grid = site_grid(site.world.bounds)
    wp = grid.waypoints(boustrophedon(grid.blocked, grid.start))
    out = {
        "size_m": args.size,
        "obstacles": len(site.world.obstacles),
        "site_build_s": time.perf_counter() - t0,
        "cpus": os.cpu_count(),
        "load_average_at_start": list(os.getloadavg()),
    }
    cfg = MissionConfig(max_sim_time_s=args.seconds)

    def skill(backend: str):
        from quadinspect.mission.learned import SkillController

        t = time.perf_counter()
        model = args.model or shipped_skill_path(MISSION_SKILL)  # the flat v4 prior's weights
        c = SkillController(model, backend=backend, clock=time.process_time)  # parts in CPU time
        out.setdefault("skill_controller_build_s", {})[backend] = round(time.perf_counter() - t, 3)
        return c

    controllers = {
        "go2-expert": lambda: make_controller("go2-expert"),
        "sensing-stub": SensingStub,
        "go2-skill": lambda: skill("onnx"),
        "go2-skill-torch": lambda: skill("torch"),
    }
    for name, make in controllers.items():
        if args.only and name not in args.only:
            continue
        out[name] = measure(name, make(), site.world, wp, cfg)
    out["load_average_at_end"] = list(os.getloadavg())
    path = Path(__file__).with_name(f"rtf_{int(args.size)}m.json")
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
