"""The inspection mission: a controller walks the planned route on a site under the paper's rules.

* :mod:`~quadinspect.mission.controllers` — the controller protocol and the registry by name.
* :mod:`~quadinspect.mission.runner` — :func:`run_mission`, the reset/skip rules, :class:`MissionConfig`.
* :mod:`~quadinspect.mission.metrics` — Table IV metrics, area coverage, hazard line of sight.
* :mod:`~quadinspect.mission.respawn` — where a reset puts the robot.
* :mod:`~quadinspect.mission.commands` — ``quadinspect inspect``.
"""
