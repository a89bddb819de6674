"""The inspection mission: a controller walks the planned route on a site under the paper's rules.

* :mod:`~quadinspect.mission.controllers` — the controller protocol and the registry by name.
* :mod:`~quadinspect.mission.runner` — :func:`run_mission`: the stepping loop and the reset/skip rules.
* :mod:`~quadinspect.mission.rules` — :class:`MissionConfig`, the failure kinds, the critical-point draw.
* :mod:`~quadinspect.mission.rig` — the simulated robot: spawn, sensors, step, fall/site/divergence checks.
* :mod:`~quadinspect.mission.log` — events, trajectory samples, per-waypoint tally, phase timer.
* :mod:`~quadinspect.mission.summary` — mission.json's content from what was recorded.
* :mod:`~quadinspect.mission.metrics` — Table IV metrics, area coverage, hazard line of sight.
* :mod:`~quadinspect.mission.respawn` — where a reset puts the robot.
* :mod:`~quadinspect.mission.commands` — ``quadinspect inspect``.
"""
