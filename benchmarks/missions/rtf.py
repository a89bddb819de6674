"""Real-time factor of the mission runner on a site, per phase (writes JSON next to this file).

    .venv/bin/python benchmarks/missions/rtf.py [--size 120] [--seconds 20]

Two controllers: ``go2-expert`` (blind, the model-based expert) and a stand-still stub that asks for
every sensor (height map, depth, rays) — the runner's cost for a learned controller minus its network.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from quadinspect.mission.controllers import make_controller
from quadinspect.mission.runner import MissionConfig, run_mission
from quadinspect.planning.coverage import boustrophedon
from quadinspect.planning.grid import site_grid
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.sensors import SensorConfig
from quadinspect.terrain.site import SiteConfig, build_site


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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=120.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    site = build_site(SiteConfig(size_m=args.size))
    grid = site_grid(site.world.bounds)
    wp = grid.waypoints(boustrophedon(grid.blocked, grid.start))
    out = {"size_m": args.size, "obstacles": len(site.world.obstacles), "site_build_s": time.perf_counter() - t0}
    cfg = MissionConfig(max_sim_time_s=args.seconds)
    for name, ctrl in (("go2-expert", make_controller("go2-expert")), ("sensing-stub", SensingStub())):
        r = run_mission(site.world, wp, ctrl, cfg, controller_name=name, progress=False).record
        out[name] = {"metrics": r["metrics"], "timing": r["timing"]}
        t = r["timing"]
        print(
            f"{name}: RTF {r['metrics']['real_time_factor']:.2f} (loop {t['loop_real_time_factor']:.2f}), "
            f"per policy step (ms) {t['per_policy_step_ms']}"
        )
    path = Path(__file__).with_name(f"rtf_{int(args.size)}m.json")
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
