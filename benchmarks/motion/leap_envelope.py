"""Where the expert controller's leap holds: every expert, take-off speeds × hop shapes × seeds.

    .venv/bin/python benchmarks/motion/leap_envelope.py [--robots a1 laikago spirit40]
        [--speeds 0.5 0.7 1.0] [--apex 0.3 0.6] [--crouch 0.75 0.8] [--seeds 0] [--seconds 10]
        [--json benchmarks/motion/results/leap_envelope.json]

Each run is a capture (``quadinspect motions capture --gait leap --params.speed V --params.jump-height A
--params.crouch C``, 1 s unrecorded settling); it reports whether the robot fell (and when),
the leaps, the forward speed in flight against the take-off command (the capture's tolerance: 15 %),
the mean speed and how high the lowest foot got (m, on the expert). The defaults of
the leap's timing (``controller_config``) are the shape every robot held at every seed tried.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
from pathlib import Path

from quadinspect.fileio import write_json
from quadinspect.motion.capture import CaptureConfig, run_capture
from quadinspect.motion.controller_config import controller_config, default_command
from quadinspect.robots.experts import get_robot


def leap_run(robot: str, speed: float, apex: float, crouch: float, seed: int, seconds: float) -> dict:
    """One leap capture with the given take-off speed and hop shape; its summary."""
    spec = get_robot(robot)
    timing = dataclasses.replace(controller_config(spec).timings["leap"], hop_apex=apex, hop_crouch=crouch)
    cmd = dataclasses.replace(default_command("leap"), vx=speed)
    res = run_capture(spec, "leap", CaptureConfig(duration_s=seconds, seed=seed), cmd, timing=timing, progress=False)
    r = res.report
    return {
        "robot": robot, "speed_cmd_mps": speed, "apex": apex, "crouch": crouch, "seed": seed,
        "fell_at_s": r["fall_time_s"], "leaps": r["hops"], "flight_speed_mps": round(r["flight_speed_mps"], 3),
        "mean_speed_mps": round(r["mean_vx_mps"], 3), "within_tolerance": r["within_tolerance"],
        "lowest_foot_max_m": round(float(res.clip.keypoints[:, :4, 2].min(axis=1).max()), 3),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["a1", "laikago", "spirit40"])
    ap.add_argument("--speeds", nargs="+", type=float, default=[0.5, 0.7, 1.0])
    ap.add_argument("--apex", nargs="+", type=float, default=[0.3, 0.6])
    ap.add_argument("--crouch", nargs="+", type=float, default=[0.75, 0.8])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path, default=Path("benchmarks/motion/results/leap_envelope.json"))
    a = ap.parse_args()
    rows = []
    for robot, speed, apex, crouch, seed in itertools.product(a.robots, a.speeds, a.apex, a.crouch, a.seeds):
        row = leap_run(robot, speed, apex, crouch, seed, a.seconds)
        rows.append(row)
        print(json.dumps(row))
    write_json(a.json, {"runs": rows, "args": {k: str(v) for k, v in vars(a).items()}}, indent=1)
    held = [r for r in rows if r["fell_at_s"] is None and r["within_tolerance"]]
    print(f"{len(held)} of {len(rows)} runs upright and within tolerance; wrote {a.json}")


if __name__ == "__main__":
    main()
