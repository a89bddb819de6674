"""One policy step of the learned skill controller as a pure function, and its ONNX Runtime session.

:func:`observation_step` builds ``proprio`` and ``command`` exactly as ``NavigationEnv`` does;
:func:`onnx_step` traces observation, network and primitive decoder into one in-memory ONNX graph,
which costs about a tenth of torch's per-operator overhead for a batch of one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from quadinspect.mission.learned import SkillController

EXTERO: tuple[str, ...] = ("height_map", "depth", "rays")
STATE_INPUTS: tuple[str, ...] = (
    "root_pos",
    "root_quat",
    "lin_vel",
    "ang_vel",
    "joint_pos",
    "joint_vel",
    "ground_z",
    "last_targets",
    "history",
    "fresh",
    "target_xy",
    "speed",
)
"""Inputs of :func:`observation_step` (float32, batch of one)."""


def onnx_step(ctrl: SkillController, threads: int):
    """An ONNX Runtime session of one whole policy step: :func:`observation_step`, the skill network
    (its features, LSTM and head; the most likely code) and the primitive's public ``joint_targets`` on
    that code's vector, traced from the very torch modules and functions the torch backend runs and
    exported in memory. Inputs: :meth:`SkillController._inputs` + LSTM state ``h``, ``c``; outputs:
    code, targets, ``h``, ``c``, the new history and the ``proprio`` and ``command`` groups.
    One call costs ≈ 10× less than torch's per-operator overhead for a batch of one."""
    import io
    import warnings

    import onnxruntime as ort

    model, primitive, stand = ctrl.model, ctrl.primitive, ctrl.stand
    names = [*STATE_INPUTS, *EXTERO]

    class Step(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.m = model
            self.register_buffer("codebook", primitive.codebook)
            self.register_buffer("stand", stand.clone())

        def forward(self, *args):
            x = dict(zip([*names, "h", "c"], args, strict=True))
            proprio, command, history = observation_step(self.stand, **{k: x[k] for k in STATE_INPUTS})
            obs = {"proprio": proprio, "command": command, **{g: x[g] for g in EXTERO}}
            out, (h2, c2) = self.m.rnn.rnn(self.m._features(obs).unsqueeze(0), (x["h"], x["c"]))
            code = self.m.distribution.deterministic_output(self.m.head(out.squeeze(0))).reshape(-1).long()
            targets = primitive.joint_targets(self.codebook[code], proprio, x["joint_pos"])
            return code, targets, h2, c2, history, proprio, command

    shapes = _input_shapes(ctrl)
    example = tuple(torch.zeros(shapes[k]) for k in [*names, "h", "c"])
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            Step().eval(),
            example,
            buf,
            input_names=[*names, "h", "c"],
            output_names=["code", "targets", "h_out", "c_out", "history_out", "proprio", "command"],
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
    frame = ctrl._dims["proprio"] // ctrl.history_len
    return {
        "root_pos": (1, 3),
        "root_quat": (1, 4),
        "lin_vel": (1, 3),
        "ang_vel": (1, 3),
        "joint_pos": (1, 12),
        "joint_vel": (1, 12),
        "ground_z": (1,),
        "last_targets": (1, 12),
        "history": (1, ctrl.history_len, frame),
        "fresh": (1,),
        "target_xy": (1, 2),
        "speed": (1,),
        **{g: (1, ctrl._dims[g]) for g in EXTERO},
        "h": (1, 1, hidden),
        "c": (1, 1, hidden),
    }


def observation_step(
    stand: torch.Tensor,
    *,
    root_pos: torch.Tensor,
    root_quat: torch.Tensor,
    lin_vel: torch.Tensor,
    ang_vel: torch.Tensor,
    joint_pos: torch.Tensor,
    joint_vel: torch.Tensor,
    ground_z: torch.Tensor,
    last_targets: torch.Tensor,
    history: torch.Tensor,
    fresh: torch.Tensor,
    target_xy: torch.Tensor,
    speed: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``proprio`` ``[1, H·46]``, ``command`` ``[1, 3]`` and the new history ``[1, H, 46]`` of one step,
    as ``NavigationEnv`` builds them: the frame of this state (PD targets of the last step; on a
    ``fresh`` start the joint angles, and every history slot gets the frame, as at an episode start),
    pushed into the history; the target in the heading frame and the speed. Pure (no state), so that
    the torch backend and the traced ONNX step compute the same thing."""
    from quadinspect.tasks import quat as Q
    from quadinspect.tasks.proprio import ProprioHistory, proprio_frame

    start = fresh > 0.5
    targets = torch.where(start[:, None], joint_pos, last_targets)
    frame = proprio_frame(root_pos[:, 2] - ground_z, root_quat, joint_pos, lin_vel, ang_vel, joint_vel, targets, stand)
    pushed = ProprioHistory(1, history.shape[1])
    pushed.buf = history.clone()
    pushed.push(frame)
    filled = ProprioHistory(1, history.shape[1])
    filled.fill(torch.zeros(1, dtype=torch.long), frame)
    new = torch.where(start[:, None, None], filled.buf, pushed.buf)
    rel = torch.cat((target_xy - root_pos[:, :2], torch.zeros_like(target_xy[:, :1])), dim=-1)
    local = Q.quat_rotate_inv(Q.heading_quat(root_quat), rel)
    command = torch.stack((local[:, 0], local[:, 1], speed), dim=-1)
    return new.flatten(1), command, new
