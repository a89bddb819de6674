"""The arrays the simulator's processes share: one typed record over one anonymous shared mapping.

Forked worker processes inherit the mapping, so every field is the same memory in every process.
The parent writes the inputs (``ctrl`` and, for a reset, ``reset_*``/``foot_friction``/``reset_mask``);
each process writes the outputs of its own envs' rows.
"""

from __future__ import annotations

import mmap
from dataclasses import dataclass, fields

import numpy as np


def shared_arrays(layout: dict[str, tuple[tuple[int, ...], type] | None]) -> dict[str, np.ndarray | None]:
    """Numpy arrays of the given shapes/dtypes over one anonymous shared mapping (64-byte aligned)."""
    present = {k: v for k, v in layout.items() if v is not None}
    offsets, total = {}, 0
    for k, (shape, dtype) in present.items():
        offsets[k] = total
        total += (int(np.prod(shape)) * np.dtype(dtype).itemsize + 63) // 64 * 64
    buf = mmap.mmap(-1, max(total, 64))
    out: dict[str, np.ndarray | None] = {k: None for k in layout}
    for k, (shape, dtype) in present.items():
        out[k] = np.ndarray(shape, dtype=dtype, buffer=buf, offset=offsets[k])
    return out


@dataclass(kw_only=True)
class SimArrays:
    """State, inputs and read-outs of all envs, ``[num_envs, …]``, in shared memory."""

    ctrl: np.ndarray
    """[N, nu] actuator setpoints (PD joint targets, rad) in model actuator order."""
    qpos: np.ndarray
    """[N, nq] generalized positions after the last step."""
    qvel: np.ndarray
    """[N, nv] generalized velocities after the last step."""
    foot_sensors: np.ndarray
    """[N, FOOT_SENSOR_DIM] trunk contact, 4 foot contacts, 4 foot positions (see ``add_foot_sensors``)."""
    actuator_force: np.ndarray
    """[N, nu] actuator torques of the last physics step (N m)."""
    diverged: np.ndarray
    """[N] bool: the env diverged in the last step and was put back to its reset state."""
    reset_mask: np.ndarray
    """[N] bool: envs the pending reset applies to."""
    reset_qpos: np.ndarray
    """[N, nq] state each env was last reset to (and is put back to on divergence)."""
    reset_qvel: np.ndarray
    """[N, nv]."""
    foot_friction: np.ndarray
    """[N] foot sliding friction of the current episode, written onto the env's model at reset."""
    ground_z: np.ndarray
    """[N] terrain height under each root (m, obstacles excluded), refreshed every step and reset."""
    height_map: np.ndarray | None = None
    """[N, L, W] float32 height map (sensor on), surface height minus root height (m)."""
    depth: np.ndarray | None = None
    """[N, H, W] float32 depth image (m)."""
    rays: np.ndarray | None = None
    """[N, R] float32 horizontal ray distances (m)."""

    @classmethod
    def allocate(
        cls,
        num_envs: int,
        nq: int,
        nv: int,
        nu: int,
        foot_sensor_dim: int,
        *,
        height_map_shape: tuple[int, ...] | None = None,
        depth_shape: tuple[int, int] | None = None,
        num_rays: int | None = None,
    ) -> SimArrays:
        """Allocate every array in one shared mapping; sensor arrays only where the sensor is on."""
        n, f64, f32 = num_envs, np.float64, np.float32
        layout: dict[str, tuple[tuple[int, ...], type] | None] = {
            "ctrl": ((n, nu), f64),
            "qpos": ((n, nq), f64),
            "qvel": ((n, nv), f64),
            "foot_sensors": ((n, foot_sensor_dim), f64),
            "actuator_force": ((n, nu), f64),
            "diverged": ((n,), np.bool_),
            "reset_mask": ((n,), np.bool_),
            "reset_qpos": ((n, nq), f64),
            "reset_qvel": ((n, nv), f64),
            "foot_friction": ((n,), f64),
            "ground_z": ((n,), f64),
            "height_map": ((n, *height_map_shape), f32) if height_map_shape is not None else None,
            "depth": ((n, *depth_shape), f32) if depth_shape is not None else None,
            "rays": ((n, num_rays), f32) if num_rays is not None else None,
        }
        assert set(layout) == {f.name for f in fields(cls)}
        return cls(**shared_arrays(layout))  # type: ignore[arg-type]
