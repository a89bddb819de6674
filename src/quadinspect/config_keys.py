"""Config fields renamed to carry their unit (issue 6), and the one mapping that lets old files load.

Files written before the rename (capture reports' ``timing``, ``config.yaml`` and checkpoint configs,
mission records) name these fields without their unit. :func:`upgrade_keys` rewrites a saved record
of a config dataclass to the current field names, recursing into nested config fields, so a reader
takes old and new files alike. Plain data, no imports from the stages.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

from quadinspect.errors import QuadinspectError

RENAMED_FIELDS: dict[str, dict[str, str]] = {
    # motion/controller_config.py
    "GaitTiming": {"period": "period_s", "swing_height": "swing_height_m"},
    "ControllerConfig": {
        "mass": "mass_kg",
        "inertia": "inertia_kg_m2",
        "stand_height": "stand_height_m",
        "foot_radius": "foot_radius_m",
        "raibert_gain": "raibert_gain_s",
        "height_freq": "height_freq_radps",
        "attitude_freq": "attitude_freq_radps",
        "velocity_gain": "velocity_gain_per_s",
        "position_gain": "position_gain_per_s2",
        "max_lead": "max_lead_m",
        "max_yaw_lead": "max_yaw_lead_rad",
        "ik_damping": "ik_damping_m2",
        "hop_land_time": "hop_land_time_s",
        "hop_push_time": "hop_push_time_s",
        "hop_takeoff_speed": "hop_takeoff_speed_mps",
    },
    # motion/capture.py
    "GaitParams": {"speed": "speed_mps", "lateral_speed": "lateral_speed_mps", "yaw_rate": "yaw_rate_radps"},
    # robots/go2.py
    "PDConfig": {
        "kp": "kp_nm_per_rad",
        "kd": "kd_nm_s_per_rad",
        "hip_thigh_torque_limit": "hip_thigh_torque_limit_nm",
        "calf_torque_limit": "calf_torque_limit_nm",
    },
    # sim/config.py, sim/scene.py, sim/sensors.py
    "SimConfig": {"max_joint_vel": "max_joint_vel_radps", "max_root_vel": "max_root_vel_mps"},
    "PhysicsConfig": {"timestep": "timestep_s", "contact_timeconst": "contact_timeconst_s"},
    "HeightMapConfig": {
        "length": "length_m",
        "width": "width_m",
        "resolution": "resolution_m",
        "forward_offset": "forward_offset_m",
    },
    "DepthConfig": {"max_range": "max_range_m", "position": "position_m"},
    "RayRingConfig": {"max_range": "max_range_m", "height_offset": "height_offset_m"},
    "SensorConfig": {"march_step": "march_step_m"},
    # mission/
    "MissionConfig": {"policy_dt": "policy_dt_s"},
    "ExpertConfig": {
        "max_yaw_rate": "max_yaw_rate_radps",
        "yaw_gain": "yaw_gain_per_s",
        "turn_in_place": "turn_in_place_rad",
        "slow_radius": "slow_radius_m",
        "speed_limit": "speed_limit_mps",
    },
    "GoToConfig": {
        "max_speed": "max_speed_mps",
        "max_yaw_rate": "max_yaw_rate_radps",
        "yaw_gain": "yaw_gain_per_s",
        "turn_in_place": "turn_in_place_rad",
        "slow_radius": "slow_radius_m",
        "reached_radius": "reached_radius_m",
    },
    # terrain/base.py
    "RobotEnvelope": {
        "width": "width_m",
        "length": "length_m",
        "stand_top": "stand_top_m",
        "crouch_top": "crouch_top_m",
        "max_jump_height": "max_jump_height_m",
        "max_jump_length": "max_jump_length_m",
        "step_over_height": "step_over_height_m",
    },
}
"""Per config class name: old field name → current field name."""


def _config_class(tp: Any) -> type | None:
    """The dataclass inside ``tp`` (``X``, ``X | None``), or None."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    for arg in typing.get_args(tp):
        found = _config_class(arg)
        if found is not None:
            return found
    return None


def upgrade_keys(record: Mapping[str, Any], cls: type) -> dict[str, Any]:
    """``record`` (a saved ``asdict`` of dataclass ``cls``) with old field names replaced by the current
    ones, in nested config fields too (``SimConfig.physics``, ``ControllerConfig.timings[gait]``).
    Keys that are no field of ``cls`` pass through unchanged; a record naming a field both ways is an
    error."""
    renames = RENAMED_FIELDS.get(cls.__name__, {})
    out: dict[str, Any] = {}
    for key, value in record.items():
        new = renames.get(key, key)
        if new in out:
            raise QuadinspectError(f"{cls.__name__} record names {new!r} twice (old name {key!r} and new)")
        out[new] = value
    hints = typing.get_type_hints(cls) if dataclasses.is_dataclass(cls) else {}
    for f in dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ():
        value = out.get(f.name)
        hint = hints.get(f.name)
        if not isinstance(value, Mapping) or hint is None:
            continue
        if typing.get_origin(hint) is dict:  # dict[str, Config]: a record per key
            item = _config_class(typing.get_args(hint)[-1])
            if item is not None:
                out[f.name] = {k: upgrade_keys(v, item) if isinstance(v, Mapping) else v for k, v in value.items()}
        elif (sub := _config_class(hint)) is not None:
            out[f.name] = upgrade_keys(value, sub)
    return out


def flat_config_from_record(cls: type, record: Mapping[str, Any], *, drop_unknown: bool = False) -> Any:
    """An instance of the flat config dataclass ``cls`` from its saved ``asdict`` record: old field
    names upgraded and JSON/YAML lists back to the tuples the configs hold. Unknown keys are an error
    (a record of another class), unless ``drop_unknown`` (a record from a newer or older version whose
    extra fields do not matter to the reader). Nested config fields are the caller's to rebuild."""
    rec = upgrade_keys(record, cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(rec) - names)
    if unknown and not drop_unknown:
        raise QuadinspectError(f"{cls.__name__} record has fields it does not know: {', '.join(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in rec.items() if k in names})
