"""One policy step of the learned skill controller: the observation in numpy, the network in ONNX Runtime.

:func:`observation_np` builds ``proprio`` and ``command`` as ``NavigationEnv`` does (the formulas of
:mod:`quadinspect.tasks.proprio` and :mod:`quadinspect.tasks.quat`, in float32 numpy, for one robot);
``tests/mission/test_learned.py`` holds it equal to the env's observation step by step, so the two
cannot drift. It is numpy (Python floats for the rotations) because, traced into ONNX, those ~150
tiny torch operators (quaternion rotations, atan2, the history shift) cost more than the whole skill
network (≈ 60% of the ONNX call, ORT profile, 2026-12-15). :func:`onnx_step` traces the network
and the primitive decoder into one in-memory ONNX graph, which costs about a tenth of torch's
per-operator overhead for a batch of one.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import torch

from quadinspect.tasks.proprio import PROPRIO_FRAME, PROPRIO_FRAME_DIM

if TYPE_CHECKING:
    from quadinspect.mission.learned import SkillController

EXTERO: tuple[str, ...] = ("height_map", "depth", "rays")
NET_INPUTS: tuple[str, ...] = ("proprio", "command", "joint_pos", *EXTERO)
"""Inputs of the ONNX step besides the LSTM state (float32, batch of one)."""


def onnx_step(ctrl: SkillController, threads: int):
    """An ONNX Runtime session of the network part of one policy step: the skill network (its features,
    LSTM and head; the most likely code) and the primitive's public ``joint_targets`` on that code's
    vector, traced from the very torch modules the torch backend runs and exported in memory.
    Inputs: :data:`NET_INPUTS` + LSTM state ``h``, ``c``; outputs: code, targets, ``h``, ``c``."""
    import io
    import warnings

    import onnxruntime as ort

    model, primitive = ctrl.model, ctrl.primitive

    class Step(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.m = model
            self.register_buffer("codebook", primitive.codebook)

        def forward(self, *args):
            x = dict(zip([*NET_INPUTS, "h", "c"], args, strict=True))
            obs = {g: x[g] for g in ("proprio", "command", *EXTERO)}
            out, (h2, c2) = self.m.rnn.rnn(self.m._features(obs).unsqueeze(0), (x["h"], x["c"]))
            code = self.m.distribution.deterministic_output(self.m.head(out.squeeze(0))).reshape(-1).long()
            targets = primitive.joint_targets(self.codebook[code], x["proprio"], x["joint_pos"])
            return code, targets, h2, c2

    shapes = _input_shapes(ctrl)
    example = tuple(torch.zeros(shapes[k]) for k in [*NET_INPUTS, "h", "c"])
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            Step().eval(),
            example,
            buf,
            input_names=[*NET_INPUTS, "h", "c"],
            output_names=["code", "targets", "h_out", "c_out"],
            dynamo=False,
            opset_version=17,
        )
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(buf.getvalue(), so, providers=["CPUExecutionProvider"])


def _input_shapes(ctrl: SkillController) -> dict[str, tuple[int, ...]]:
    """Shapes of the ONNX step's inputs (a batch of one)."""
    hidden = ctrl.model.rnn.rnn.hidden_size
    return {
        "proprio": (1, ctrl._dims["proprio"]),
        "command": (1, ctrl._dims["command"]),
        "joint_pos": (1, 12),
        **{g: (1, ctrl._dims[g]) for g in EXTERO},
        "h": (1, 1, hidden),
        "c": (1, 1, hidden),
    }


def _frame_slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, n in PROPRIO_FRAME:
        out[name] = slice(i, i + n)
        i += n
    return out


_FRAME = _frame_slices()


def _body_from_world(q: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    """Rows of Rᵀ for the unit wxyz quaternion ``q`` (R: body → world), in Python floats: for one robot
    this is ~10× cheaper than numpy on 3-vectors, and equals :func:`quadinspect.tasks.quat.
    quat_rotate_inv` for a unit quaternion (MuJoCo keeps the free joint's normalised)."""
    w, x, y, z = q.tolist()
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        (2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def observation_np(
    stand: np.ndarray,
    history: np.ndarray,
    fresh: bool,
    *,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    lin_vel: np.ndarray,
    ang_vel: np.ndarray,
    joint_pos: np.ndarray,
    joint_vel: np.ndarray,
    ground_z: float,
    last_targets: np.ndarray,
    target_xy: np.ndarray,
    speed: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``proprio`` ``[1, H·46]``, ``command`` ``[1, 3]`` and the new history ``[1, H, 46]`` of one step,
    as ``NavigationEnv`` builds them (every input float32, one robot): the frame of this state
    (:data:`~quadinspect.tasks.proprio.PROPRIO_FRAME`: height above the ground, projected gravity,
    joints, body-frame velocities, PD targets of the last step − stand; on a ``fresh`` start the joint
    angles, and every history slot gets the frame, as at an episode start) pushed newest first into
    ``history``; the target in the heading frame (:func:`~quadinspect.tasks.quat.heading_quat`) and the
    speed. Pure: ``history`` is not modified."""
    rt = _body_from_world(root_quat)
    vx, vy, vz = lin_vel.tolist()
    f, frame = _FRAME, np.empty(PROPRIO_FRAME_DIM, np.float32)
    frame[f["root_height"]] = root_pos[2] - ground_z
    frame[f["projected_gravity"]] = (-rt[0][2], -rt[1][2], -rt[2][2])  # Rᵀ (0, 0, −1)
    frame[f["joint_pos"]] = joint_pos
    frame[f["root_lin_vel_body"]] = [r[0] * vx + r[1] * vy + r[2] * vz for r in rt]
    frame[f["root_ang_vel_body"]] = ang_vel
    frame[f["joint_vel"]] = joint_vel
    frame[f["last_target_minus_stand"]] = (joint_pos if fresh else last_targets) - stand
    new = np.empty_like(history)
    if fresh:
        new[0] = frame
    else:
        new[0, 1:] = history[0, :-1]
        new[0, 0] = frame
    w, x, y, z = root_quat.tolist()
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = float(target_xy[0] - root_pos[0]), float(target_xy[1] - root_pos[1])
    command = np.array(((c * dx + s * dy, -s * dx + c * dy, speed),), np.float32)
    return new.reshape(1, -1), command, new
