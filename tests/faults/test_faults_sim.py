"""Simulator edges: what BatchedSim is given (states, friction, env ids, targets, config, lifetime)."""

from __future__ import annotations

import numpy as np
import pytest

from quadinspect.errors import QuadinspectError
from quadinspect.sim.batch import BatchedSim, SimConfig, SimInputError
from quadinspect.sim.world import World


@pytest.fixture(scope="module")
def sim():
    with BatchedSim(World(), SimConfig(num_envs=2, num_workers=0)) as s:
        s.reset()
        yield s


def test_the_error_is_both_a_value_error_and_a_user_error():
    assert issubclass(SimInputError, ValueError) and issubclass(SimInputError, QuadinspectError)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("field", ["qpos", "qvel"])
def test_non_finite_reset_states_are_refused(sim, field, value):
    q, v = sim.qpos.copy(), np.zeros((2, sim.nv))
    (q if field == "qpos" else v)[1, 8] = value
    with pytest.raises(SimInputError, match=f"reset {field} of env 1 contains NaN or Inf"):
        sim.reset(qpos=q, qvel=v)


@pytest.mark.parametrize(
    ("index", "value", "match"),
    [("quat", 0.0, "zero root quaternion"), (0, 1e6, "envelope"), (2, 1e3, "envelope"), (2, -500.0, "envelope"),
     ("joint", 100.0, "beyond ±2π")],
)  # fmt: skip
def test_out_of_envelope_reset_states_are_refused(sim, index, value, match):
    q = sim.qpos.copy()
    jm = sim.jmap
    if index == "quat":
        q[0, jm.root_quat_index] = value
    elif index == "joint":
        q[0, jm.qpos[3]] = value
    else:
        q[0, jm.root_pos_index.start + index] = value
    before = sim.qpos.copy()
    with pytest.raises(SimInputError, match=match):
        sim.reset(qpos=q)
    np.testing.assert_array_equal(sim.qpos, before)  # nothing half-applied


def test_reset_states_of_the_wrong_shape_are_named(sim):
    with pytest.raises(SimInputError, match=r"reset qpos must be \[2, "):
        sim.reset(qpos=np.zeros(5))
    with pytest.raises(SimInputError, match=r"reset qvel must be \[1, "):
        sim.reset([0], qvel=np.zeros((2, sim.nv)))


def test_a_reset_faster_than_the_divergence_limits_is_flagged_at_once(sim):
    sim.take_diverged()
    v = np.zeros((2, sim.nv))
    v[0, sim.jmap.root_qvel + 2] = 100.0
    sim.reset(qpos=sim.qpos.copy(), qvel=v)
    assert sim.take_diverged().tolist() == [True, False]
    assert sim.step(np.tile(sim.robot.stand_pose, (2, 1))).tolist() == [True, False]
    sim.reset()


@pytest.mark.parametrize("mu", [np.nan, np.inf, 0.0, -0.5, 100.0, [0.5, np.nan]])
def test_bad_foot_friction_is_refused(sim, mu):
    with pytest.raises(SimInputError, match="foot friction of env"):
        sim.reset(foot_friction=mu)


def test_foot_friction_of_the_wrong_length(sim):
    with pytest.raises(SimInputError, match="one value or one per env"):
        sim.reset(foot_friction=[0.5, 0.6, 0.7])


@pytest.mark.parametrize("ids", [[-1], [2], [0, 5], [0.5], [True, False]])
def test_env_ids_are_range_checked(sim, ids):
    with pytest.raises(SimInputError, match="env id"):
        sim.reset(ids)
    with pytest.raises(SimInputError, match="env id"):
        sim.set_worlds(ids, [World()] * len(ids))


@pytest.mark.parametrize("shape", [(12,), (1, 12), (2, 11), (3, 12)])
def test_joint_targets_of_the_wrong_shape_are_refused(sim, shape):
    with pytest.raises(SimInputError, match="joint targets must be"):
        sim.step(np.zeros(shape))


def test_nan_joint_targets_are_flagged_and_counted_not_raised(sim):
    sim.reset()
    count = sim.divergence_count
    t = np.tile(sim.robot.stand_pose, (2, 1))
    t[1, 0] = np.nan
    assert sim.step(t).tolist() == [False, True]
    assert sim.divergence_count == count + 1


@pytest.mark.parametrize(
    ("cfg", "match"),
    [({"substeps": 0}, "substeps"), ({"substeps": -3}, "substeps"), ({"num_envs": 0}, "num_envs"),
     ({"foot_friction_range": (1.0, 0.5)}, "foot_friction_range"),
     ({"foot_friction_range": (np.nan, 0.5)}, "foot_friction_range"),
     ({"foot_friction_range": (0.0, 0.5)}, "foot_friction_range"),
     ({"max_root_vel_mps": 0.0}, "max_root_vel_mps"), ({"max_joint_vel_radps": np.inf}, "max_joint_vel_radps")],
)  # fmt: skip
def test_configs_the_simulator_cannot_run(cfg, match):
    with pytest.raises(SimInputError, match=match):
        BatchedSim(World(), SimConfig(num_workers=0, **{"num_envs": 1, **cfg}))


def test_every_call_after_close_raises():
    s = BatchedSim(World(), SimConfig(num_envs=1, num_workers=0))
    s.reset()
    s.close()
    s.close()  # closing twice is fine
    for call in (lambda: s.step(np.zeros((1, 12))), s.reset, lambda: s.set_worlds([0], [World()])):
        with pytest.raises(RuntimeError, match="after close"):
            call()


def test_an_env_friction_in_the_world_is_validated():
    for mu in (np.nan, 0.0, -1.0, np.inf, 50.0):
        with pytest.raises(QuadinspectError, match="friction"):
            World(friction=mu)
