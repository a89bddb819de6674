"""What the simulator is given, checked: its config, env ids, reset states and foot frictions.

Each check raises :class:`SimInputError` naming the value; MuJoCo would otherwise take such input
silently (see :mod:`quadinspect.sim.batch`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.robots.spec import JointMap
from quadinspect.sim.config import SimConfig

ROOT_ABS_MAX_M = 1.0e4
"""Largest root |x|, |y| (m) a reset state may have."""
ROOT_Z_RANGE_M: tuple[float, float] = (-100.0, 100.0)
"""Root height bounds (m) of a reset state."""
FOOT_FRICTION_MAX = 10.0
"""Largest foot friction accepted (rubber on concrete is about 1)."""


class SimInputError(QuadinspectError, ValueError):
    """Input the simulator cannot take (state, friction, env ids, config): a ValueError for the API's
    callers and a QuadinspectError the CLI prints as one line."""


def check_sim_config(cfg: SimConfig) -> None:
    """SimInputError naming the field of a config the simulator cannot run."""
    if isinstance(cfg.num_envs, bool) or not isinstance(cfg.num_envs, int) or cfg.num_envs < 1:
        raise SimInputError(f"num_envs must be >= 1, got {cfg.num_envs}")
    if isinstance(cfg.substeps, bool) or not isinstance(cfg.substeps, int) or cfg.substeps < 1:
        raise SimInputError(f"substeps must be an integer >= 1, got {cfg.substeps}")
    lo, hi = (float(v) for v in cfg.foot_friction_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= FOOT_FRICTION_MAX):
        raise SimInputError(f"foot_friction_range must be 0 < lo <= hi <= {FOOT_FRICTION_MAX:g}, got {(lo, hi)}")
    for name in ("max_joint_vel_radps", "max_root_vel_mps"):
        v = float(getattr(cfg, name))
        if not (math.isfinite(v) and v > 0):
            raise SimInputError(f"{name} must be a finite number > 0, got {v}")


def env_ids(env_ids: np.ndarray | Sequence[int], num_envs: int) -> np.ndarray:
    """``env_ids`` as int64 indices, each in [0, num_envs) (a negative id would wrap silently)."""
    raw = np.asarray(env_ids)
    if raw.size and not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.bool_)):
        if not (np.issubdtype(raw.dtype, np.floating) and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw))):
            raise SimInputError(f"env ids must be integers, got {raw.dtype} {raw.ravel()[:5].tolist()}")
    if raw.dtype == np.bool_:
        raise SimInputError("env ids must be integer indices, not a boolean mask (use np.flatnonzero)")
    ids = raw.astype(np.int64).ravel()
    bad = (ids < 0) | (ids >= num_envs)
    if bad.any():
        raise SimInputError(f"env id {int(ids[bad][0])} out of range [0, {num_envs})")
    return ids


def state_rows(x: np.ndarray, ids: np.ndarray, width: int, name: str) -> np.ndarray:
    """A reset ``qpos``/``qvel`` as ``[len(ids), width]`` finite float64 rows."""
    x = np.asarray(x, dtype=np.float64)
    if x.size != len(ids) * width:
        raise SimInputError(f"reset {name} must be [{len(ids)}, {width}] for {len(ids)} env(s), got shape {x.shape}")
    x = x.reshape(len(ids), width)
    bad = ~np.isfinite(x)
    if bad.any():
        row, col = (int(v) for v in np.argwhere(bad)[0])
        raise SimInputError(f"reset {name} of env {int(ids[row])} contains NaN or Inf (index {col})")
    return x


def check_qpos(qpos: np.ndarray, ids: np.ndarray, jm: JointMap) -> None:
    """Reset positions inside the physical envelope: a unit-able root quaternion, root and joints in range."""
    pos, quat = qpos[:, jm.root_pos_index], qpos[:, jm.root_quat_index]
    norm = np.linalg.norm(quat, axis=1)
    if np.any(norm < 1e-6):
        raise SimInputError(f"reset qpos of env {int(ids[np.argmax(norm < 1e-6)])}: zero root quaternion")
    far = np.abs(pos[:, :2]).max(axis=1) > ROOT_ABS_MAX_M
    lo, hi = ROOT_Z_RANGE_M
    far |= (pos[:, 2] < lo) | (pos[:, 2] > hi)
    if far.any():
        k = int(np.argmax(far))
        raise SimInputError(f"reset qpos of env {int(ids[k])}: root position {pos[k].tolist()} m is outside the "
                            f"envelope (|x|, |y| <= {ROOT_ABS_MAX_M:g} m, z in [{lo:g}, {hi:g}] m)")  # fmt: skip
    joints = np.abs(qpos[:, jm.qpos])
    if np.any(joints > 2 * math.pi):
        k = int(np.argmax(joints.max(axis=1) > 2 * math.pi))
        raise SimInputError(f"reset qpos of env {int(ids[k])}: joint angle {joints[k].max():.4g} rad beyond ±2π")


def too_fast(qvel: np.ndarray, jm: JointMap, cfg: SimConfig) -> np.ndarray:
    """[len] reset velocities the divergence check would flag at the next step."""
    lin = np.linalg.norm(qvel[:, jm.root_qvel : jm.root_qvel + 3], axis=1)
    joint = np.abs(qvel[:, jm.qvel]).max(axis=1) if len(jm.qvel) else np.zeros(len(qvel))
    return (lin > cfg.max_root_vel_mps) | (joint > cfg.max_joint_vel_radps)


def foot_friction(foot_friction: np.ndarray | float, ids: np.ndarray) -> np.ndarray:
    """One foot friction per env of ``ids``, each finite in (0, FOOT_FRICTION_MAX]."""
    try:
        mu = np.broadcast_to(np.asarray(foot_friction, dtype=np.float64), (len(ids),))
    except ValueError:
        raise SimInputError(f"foot_friction must be one value or one per env ({len(ids)}), "
                            f"got shape {np.shape(foot_friction)}") from None  # fmt: skip
    bad = ~(np.isfinite(mu) & (mu > 0) & (mu <= FOOT_FRICTION_MAX))
    if bad.any():
        k = int(np.argmax(bad))
        raise SimInputError(f"foot friction of env {int(ids[k])} must be in (0, {FOOT_FRICTION_MAX:g}], got {mu[k]}")
    return mu
