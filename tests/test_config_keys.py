"""Config fields renamed to carry their unit: the old names of saved files map to the new ones."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

import quadinspect
from quadinspect.config_keys import RENAMED_FIELDS, upgrade_keys
from quadinspect.errors import QuadinspectError
from quadinspect.mission.controllers import ExpertConfig
from quadinspect.mission.goto import GoToConfig
from quadinspect.mission.runner import MissionConfig
from quadinspect.motion.capture import GaitParams
from quadinspect.motion.controller_config import ControllerConfig, GaitTiming, controller_config
from quadinspect.robots.experts import get_robot
from quadinspect.robots.go2 import PDConfig
from quadinspect.sim.config import SimConfig, primitive_sim_config
from quadinspect.sim.scene import PhysicsConfig
from quadinspect.sim.sensors import DepthConfig, HeightMapConfig, RayRingConfig, SensorConfig
from quadinspect.terrain.base import RobotEnvelope

CLASSES = {
    c.__name__: c
    for c in (
        GaitTiming,
        ControllerConfig,
        GaitParams,
        PDConfig,
        SimConfig,
        PhysicsConfig,
        HeightMapConfig,
        DepthConfig,
        RayRingConfig,
        SensorConfig,
        MissionConfig,
        ExpertConfig,
        GoToConfig,
        RobotEnvelope,
    )
}
PRETRAINED_CONFIG = Path(quadinspect.__file__).parent / "pretrained" / "primitive" / "config.yaml"
REPO = Path(__file__).resolve().parents[1]
COMMITTED = [  # every committed run config and checkpoint, all written before the PD gains carried units
    PRETRAINED_CONFIG,
    PRETRAINED_CONFIG.with_name("primitive.pt"),
    *sorted((REPO / "checkpoints").rglob("config.yaml")),
    *sorted((REPO / "checkpoints").rglob("*.pt")),
]


def _old_names(record: dict, cls: type) -> dict:
    """``record`` written with the field names from before the rename (as an old file has them)."""
    back = {new: old for old, new in RENAMED_FIELDS.get(cls.__name__, {}).items()}
    return {back.get(k, k): v for k, v in record.items()}


def test_every_rename_names_a_current_field_and_a_retired_one():
    assert set(RENAMED_FIELDS) == set(CLASSES)
    for name, renames in RENAMED_FIELDS.items():
        fields = {f.name for f in dataclasses.fields(CLASSES[name])}
        assert set(renames.values()) <= fields, name
        assert not set(renames) & fields, name


def test_old_capture_report_timing_loads():
    timing = controller_config(get_robot("a1")).timings["walk"]
    # a report of that time: the old unit-less names, and no hop shape (added with the leap)
    old = {k: v for k, v in _old_names(dataclasses.asdict(timing), GaitTiming).items() if not k.startswith("hop_")}
    assert set(old) == {"period", "duty", "swing_height"}
    assert GaitTiming(**upgrade_keys(old, GaitTiming)) == timing  # a trot's hop shape is the default


def test_nested_timings_of_a_controller_config_are_upgraded():
    cfg = controller_config(get_robot("laikago"))
    rec = dataclasses.asdict(cfg)
    old = _old_names(rec, ControllerConfig)
    old["timings"] = {g: _old_names(t, GaitTiming) for g, t in rec["timings"].items()}
    assert "max_lead" in old and "period" in old["timings"]["walk"]
    assert upgrade_keys(old, ControllerConfig) == rec


OLD_PRIMITIVE_CONFIG = REPO / "checkpoints" / "primitive" / "v3_shipped" / "config.yaml"


def test_old_primitive_config_yaml_sim_section_loads():
    """The previously shipped primitive's config.yaml predates the rename; its sim section builds today's
    SimConfig."""
    sim = yaml.safe_load(OLD_PRIMITIVE_CONFIG.read_text())["task"]["sim"]
    assert "max_joint_vel" in sim and "timestep" in sim["physics"] and "kp" in sim["pd"]  # the file is not rewritten
    up = upgrade_keys(sim, SimConfig)
    cfg = SimConfig(
        **{k: v for k, v in up.items() if k not in ("physics", "pd", "foot_friction_range")},
        foot_friction_range=tuple(up["foot_friction_range"]),
        physics=PhysicsConfig(**up["physics"]),
        pd=PDConfig(**up["pd"]),
    )
    assert cfg == dataclasses.replace(primitive_sim_config(), num_envs=cfg.num_envs, num_workers=cfg.num_workers)
    assert upgrade_keys(dataclasses.asdict(cfg), SimConfig) == dataclasses.asdict(cfg)  # new files unchanged


def test_optional_nested_sensor_configs_are_upgraded():
    rec = dataclasses.asdict(SensorConfig.all())
    old = _old_names(rec, SensorConfig)
    old["height_map"] = _old_names(rec["height_map"], HeightMapConfig)
    old["depth"] = _old_names(rec["depth"], DepthConfig)
    old["rays"] = _old_names(rec["rays"], RayRingConfig)
    assert upgrade_keys(old, SensorConfig) == rec
    assert upgrade_keys({"height_map": None}, SensorConfig) == {"height_map": None}


def test_a_field_named_both_ways_is_refused():
    with pytest.raises(QuadinspectError, match="max_lead_m"):
        upgrade_keys({"max_lead": 0.1, "max_lead_m": 0.1}, ControllerConfig)


def test_unknown_keys_pass_through():
    assert upgrade_keys({"extra": 1, "period": 0.3}, GaitTiming) == {"extra": 1, "period_s": 0.3}


def _saved_sim(path: Path) -> dict:
    """The sim section of a committed config.yaml or of a checkpoint's saved config."""
    if path.suffix == ".yaml":
        return yaml.safe_load(path.read_text())["task"]["sim"]
    from quadinspect.rl.checkpoint import load_checkpoint

    d = load_checkpoint(path)
    return (d.get("config") or {}).get("task", d.get("task", {}))["sim"]


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: str(p.relative_to(p.parents[2])))
def test_committed_configs_and_checkpoints_give_todays_pd_and_physics(path: Path):
    """Committed configs and checkpoints name the PD gains and torque limits without units (older runs) or
    with them (runs since the rename); through upgrade_keys both build today's PDConfig (the paper's
    gains) and PhysicsConfig."""
    sim = _saved_sim(path)
    assert set(sim["pd"]) in (
        {"kp", "kd", "hip_thigh_torque_limit", "calf_torque_limit"},
        {"kp_nm_per_rad", "kd_nm_s_per_rad", "hip_thigh_torque_limit_nm", "calf_torque_limit_nm"},
    )
    up = upgrade_keys(sim, SimConfig)
    assert PDConfig(**up["pd"]) == PDConfig()
    assert PhysicsConfig(**up["physics"]) == PhysicsConfig()


def test_flat_config_from_record_restores_tuples_and_old_names() -> None:
    """Saved records (lists for tuples, an old unit-less name) rebuild the same configs."""
    from quadinspect.config_keys import flat_config_from_record
    from quadinspect.policies.vqvae import VQVAEConfig

    net = VQVAEConfig()
    rec = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(net).items()}
    assert any(isinstance(v, list) for v in rec.values())
    back = flat_config_from_record(VQVAEConfig, rec)
    assert back == net and all(not isinstance(v, list) for v in dataclasses.asdict(back).values())
    rays = dataclasses.asdict(RayRingConfig(max_range_m=7.5))
    rays["max_range"] = rays.pop("max_range_m")
    assert flat_config_from_record(RayRingConfig, rays) == RayRingConfig(max_range_m=7.5)
    with pytest.raises(QuadinspectError, match="not_a_field"):
        flat_config_from_record(RayRingConfig, dict(rays, not_a_field=1))
    assert flat_config_from_record(RayRingConfig, dict(rays, not_a_field=1), drop_unknown=True).max_range_m == 7.5
