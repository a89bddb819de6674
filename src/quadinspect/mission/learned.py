"""The learned Go2 skill policy as a mission controller (``--controller go2-skill --model SKILL.pt``).

Every policy step (10 ms) the controller builds the observation the skill network was trained on in
:mod:`quadinspect.tasks.navigation` — with that module's own building blocks, so the two cannot drift:

* ``proprio`` — :func:`~quadinspect.tasks.proprio.proprio_frame` of the current state (root height
  above the terrain under the base, obstacles excluded, as ``BatchedSim.ground_z``; last PD targets
  − stand pose), stacked newest first in a :class:`~quadinspect.tasks.proprio.ProprioHistory` that a
  (re)spawn fills with the spawn frame, exactly as ``NavigationEnv`` does at an episode start;
* ``command`` — the mission's target point in the heading frame (x, y) and the speed command;
* ``height_map``, ``depth``, ``rays`` — the sensors the runner computes from :attr:`sensors`, which is
  the checkpoint's own sensor configuration (the depth image refreshes at its 20 Hz, the phase of the
  refresh is the runner's).

The network (:func:`quadinspect.rl.skill.make_skill_model`, the checkpoint's actor weights and
observation normaliser) takes the most likely code (``sample=True`` draws one instead) and keeps its
LSTM state from step to step; a respawn clears it (a new episode). The frozen primitive of the
checkpoint (:func:`quadinspect.policies.primitive.load_primitive`) decodes the code with s^p into PD
targets. One robot is a batch of one, where torch's per-operator overhead is the cost (≈ 2.5 ms of
CPU per step for this small net, single-threaded under ``inference_mode``), so by default the network
and the decoder run as one ONNX Runtime call (≈ 0.26 ms), exported in memory from the same torch
modules when the controller is built; ``backend="torch"`` runs the torch modules themselves (the
reference, and the way to sample codes). The two agree to ~1e-6 in the targets.

:meth:`SkillController.timing` says where the controller's time goes (observation, network, decode).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from quadinspect.config_keys import upgrade_keys
from quadinspect.errors import QuadinspectError
from quadinspect.mission.controllers import Command, MissionSim, Observation
from quadinspect.robots.go2 import go2_robot
from quadinspect.sim.sensors import DepthConfig, HeightMapConfig, RayRingConfig, SensorConfig

SKILL_CONTROLLER = "go2-skill"
BACKENDS: tuple[str, ...] = ("onnx", "torch")
"""How the network runs: ONNX Runtime (default, fast) or torch (the reference; needed to sample codes)."""


def sensor_config_from_record(rec: dict[str, Any] | None) -> SensorConfig:
    """The :class:`SensorConfig` of a saved ``asdict`` record (old unit-less field names accepted)."""
    if not rec:
        raise QuadinspectError("the skill checkpoint's task config records no sensors")
    rec = upgrade_keys(rec, SensorConfig)

    def sub(cls, key):
        r = rec.get(key)
        if r is None:
            return None
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in r.items()})

    return SensorConfig(
        height_map=sub(HeightMapConfig, "height_map"),
        depth=sub(DepthConfig, "depth"),
        rays=sub(RayRingConfig, "rays"),
        march_step_m=float(rec.get("march_step_m", SensorConfig().march_step_m)),
    )


def _same_layout(a: Any, b: Any) -> bool:
    return json.loads(json.dumps(a)) == json.loads(json.dumps(b))


class SkillController:
    """The skill network + frozen primitive driving Go2 toward the mission's target (see module doc)."""

    def __init__(
        self,
        checkpoint: Path,
        *,
        primitive: Path | None = None,
        sample: bool = False,
        backend: str = "onnx",
        threads: int = 1,
    ):
        from quadinspect.policies.checkpoint import load_checkpoint
        from quadinspect.policies.primitive import load_primitive
        from quadinspect.rl.skill import ACTOR_GROUPS, make_skill_model
        from quadinspect.tasks.navigation import NavigationConfig, observation_layout

        checkpoint = Path(checkpoint)
        if not checkpoint.is_file():
            raise QuadinspectError(f"--model {checkpoint}: no such skill checkpoint file")
        try:
            d = load_checkpoint(checkpoint, ("actor_state_dict", "config", "obs_layout"))
        except QuadinspectError as e:
            raise QuadinspectError(f"--model: {e}") from None
        task = (d.get("config") or {}).get("task") or {}
        self.sensors: SensorConfig = sensor_config_from_record(task.get("sensors"))
        self.history_len = int(task.get("history", 3))
        nav = NavigationConfig(history=self.history_len, sensors=self.sensors)
        self.layout = observation_layout(nav)
        saved = d["obs_layout"]
        if not all(_same_layout(saved.get(g), self.layout[g]) for g in ACTOR_GROUPS):
            raise QuadinspectError(
                f"--model {checkpoint}: its observation layout differs from the navigation task's "
                f"({', '.join(g for g in ACTOR_GROUPS if not _same_layout(saved.get(g), self.layout[g]))})"
            )
        self.groups = list(ACTOR_GROUPS)
        self._dims = {g: int(self.layout[g][-1][2]) for g in self.groups}
        prim_path = primitive or ((d.get("config") or {}).get("primitive") or None)
        self.primitive = load_primitive(prim_path)
        self.robot = go2_robot()
        if tuple(self.primitive.joint_names) != tuple(self.robot.joint_names):
            raise QuadinspectError(f"{prim_path or 'shipped primitive'}: joint names differ from the Go2 model's")
        if self.primitive.proprio_dim != self._dims["proprio"]:
            raise QuadinspectError(
                f"--model {checkpoint}: s^p has {self._dims['proprio']} values, the primitive reads "
                f"{self.primitive.proprio_dim}"
            )
        template = {g: torch.zeros(1, self._dims[g]) for g in self.groups}
        self.model = make_skill_model(template)
        try:
            self.model.load_state_dict(d["actor_state_dict"])
        except (RuntimeError, KeyError, TypeError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise QuadinspectError(f"--model {checkpoint}: weights do not fit the skill network ({first[:200]})") from e
        self.model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        if backend not in BACKENDS:
            raise QuadinspectError(f"skill controller backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if backend == "onnx" and sample:
            raise QuadinspectError("sampled codes need the torch backend (the ONNX step takes the most likely code)")
        self.checkpoint = checkpoint
        self.iteration = d.get("iter")
        self.sample = sample
        self.backend = backend
        self.threads = threads
        self._session = _onnx_step(self.model, self.primitive, self._dims, threads) if backend == "onnx" else None
        self._h = np.zeros((1, 1, self.model.rnn.rnn.hidden_size), dtype=np.float32)
        self._c = np.zeros_like(self._h)
        self.stand = torch.tensor(self.robot.stand_pose, dtype=torch.float32)
        self._sim: MissionSim | None = None
        self._history = None
        self._last_targets = self.stand[None].clone()
        self._fresh = True
        self._joint_pos = self.stand[None].clone()
        self.last_code = -1
        self._t = {"observation": 0.0, "network": 0.0, "decode": 0.0}
        self._calls = 0

    # --- the controller protocol ------------------------------------------------------------------------
    def reset(self, sim: MissionSim) -> None:
        from quadinspect.tasks.proprio import ProprioHistory

        self._sim = sim
        self._history = ProprioHistory(1, self.history_len)
        self._fresh = True
        self.model.reset()  # zero LSTM state: a respawn starts a new episode
        self._h[:] = 0.0
        self._c[:] = 0.0

    def observation(self, obs: Observation, command: Command) -> dict[str, torch.Tensor]:
        """The actor's observation groups ``{name: [1, dim] float32}`` for this state and command, as
        ``NavigationEnv`` builds them; advances the proprioceptive history (call once per step)."""
        from quadinspect.tasks import quat as Q
        from quadinspect.tasks.proprio import proprio_frame

        assert self._sim is not None and self._history is not None, "reset() before act()"
        pos = torch.from_numpy(np.asarray(obs.root_pos, dtype=np.float64)).float()[None]
        quat = torch.from_numpy(np.asarray(obs.root_quat, dtype=np.float64)).float()[None]
        joint_pos = torch.from_numpy(np.asarray(obs.joint_pos, dtype=np.float64)).float()[None]
        ground = self._sim.world.ground_height(np.array(float(obs.root_pos[0])), np.array(float(obs.root_pos[1])))
        ground_z = torch.tensor([float(ground)], dtype=torch.float64).float()
        self._joint_pos = joint_pos
        targets = joint_pos if self._fresh else self._last_targets
        frame = proprio_frame(
            pos[:, 2] - ground_z,
            quat,
            joint_pos,
            torch.from_numpy(np.asarray(obs.lin_vel, dtype=np.float64)).float()[None],
            torch.from_numpy(np.asarray(obs.ang_vel, dtype=np.float64)).float()[None],
            torch.from_numpy(np.asarray(obs.joint_vel, dtype=np.float64)).float()[None],
            targets,
            self.stand,
        )
        if self._fresh:
            self._history.fill(torch.zeros(1, dtype=torch.long), frame)
            self._fresh = False
        else:
            self._history.push(frame)
        rel = torch.zeros(1, 3)
        rel[:, :2] = torch.from_numpy(np.asarray(command.target_xy, dtype=np.float64)).float()[None] - pos[:, :2]
        local = Q.quat_rotate_inv(Q.heading_quat(quat), rel)
        speed = torch.tensor([float(command.speed)], dtype=torch.float64).float()
        out = {
            "proprio": self._history.flat(),
            "command": torch.stack((local[:, 0], local[:, 1], speed), dim=-1),
        }
        for g in ("height_map", "depth", "rays"):
            a = obs.sensors.get(g)
            if a is None:
                raise QuadinspectError(f"{SKILL_CONTROLLER}: the runner gave no {g!r} reading")
            out[g] = torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32)).reshape(1, -1)
        return out

    def act(self, obs: Observation, command: Command) -> np.ndarray:
        nthreads = torch.get_num_threads()
        if nthreads != self.threads:
            torch.set_num_threads(self.threads)
        try:
            with torch.inference_mode():
                t0 = time.perf_counter()
                o = self.observation(obs, command)
                t1 = time.perf_counter()
                if self._session is not None:
                    feed = {g: o[g].numpy() for g in self.groups}
                    feed |= {"joint_pos": self._joint_pos.numpy(), "h": self._h, "c": self._c}
                    code_np, targets_np, self._h, self._c = self._session.run(None, feed)
                    t2 = time.perf_counter()
                    code = int(code_np[0])
                    targets = torch.from_numpy(targets_np)
                else:
                    code_t = self.model(o, stochastic_output=self.sample).reshape(-1).long()
                    t2 = time.perf_counter()
                    code = int(code_t[0])
                    targets = self.primitive.joint_targets(code_t, o["proprio"], self._joint_pos)
                t3 = time.perf_counter()
        finally:
            if nthreads != self.threads:
                torch.set_num_threads(nthreads)
        self._t["observation"] += t1 - t0
        self._t["network"] += t2 - t1
        self._t["decode"] += t3 - t2
        self._calls += 1
        self.last_code = code
        self._last_targets = targets
        return targets[0].double().numpy()

    # --- accounting --------------------------------------------------------------------------------------
    def timing(self) -> dict[str, Any]:
        """Wall time inside :meth:`act` so far: total seconds and ms per call, per part."""
        n = max(self._calls, 1)
        return {
            "calls": self._calls,
            "backend": self.backend,
            "threads": self.threads,
            "parts": "observation: s^p, command, sensor copies (torch); "
            + (
                "network: skill net + primitive decoder in one ONNX Runtime call; decode: result copy"
                if self._session is not None
                else "network: skill net; decode: primitive decoder"
            ),
            **{f"{k}_s": round(v, 3) for k, v in self._t.items()},
            "per_call_ms": {k: round(1000.0 * v / n, 4) for k, v in self._t.items()},
        }

    def describe(self) -> dict[str, Any]:
        """What drives the robot: checkpoint, iteration, primitive, code choice."""
        return {
            "checkpoint": str(self.checkpoint),
            "iteration": self.iteration,
            "primitive": self.primitive.meta.get("kind", "quadinspect.primitive"),
            "codes": "sampled" if self.sample else "argmax",
            "backend": self.backend,
            "history": self.history_len,
            "num_codes": self.primitive.num_codes,
            "note": "joint targets = joint_pos + action_scale · decode(code, s^p)",
        }


def _onnx_step(model: torch.nn.Module, primitive, dims: dict[str, int], threads: int):
    """An ONNX Runtime session of one policy step: observation groups, LSTM state (h, c) and joint
    positions in; the most likely code, the PD targets and the new LSTM state out. Built from the same
    modules as the torch path (the network's features, LSTM and head; the primitive's public
    ``joint_targets`` on the code vector), exported in memory: ≈ 10× less per-call overhead than torch
    for a batch of one (benchmarks/missions/README.md)."""
    import io
    import warnings

    import onnxruntime as ort

    class Step(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.m = model
            self.register_buffer("codebook", primitive.codebook)

        def forward(self, proprio, command, height_map, depth, rays, h, c, joint_pos):
            obs = {"proprio": proprio, "command": command, "height_map": height_map, "depth": depth, "rays": rays}
            out, (h2, c2) = self.m.rnn.rnn(self.m._features(obs).unsqueeze(0), (h, c))
            code = self.m.distribution.deterministic_output(self.m.head(out.squeeze(0))).reshape(-1).long()
            return code, primitive.joint_targets(self.codebook[code], proprio, joint_pos), h2, c2

    hidden = model.rnn.rnn.hidden_size
    names = ["proprio", "command", "height_map", "depth", "rays"]
    example = tuple(torch.zeros(1, dims[g]) for g in names)
    example += (torch.zeros(1, 1, hidden), torch.zeros(1, 1, hidden), torch.zeros(1, 12))
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            Step().eval(),
            example,
            buf,
            input_names=[*names, "h", "c", "joint_pos"],
            output_names=["code", "targets", "h_out", "c_out"],
            dynamo=False,
            opset_version=17,
        )
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(buf.getvalue(), so, providers=["CPUExecutionProvider"])


def make_skill_controller(model_path: Path | None) -> SkillController:
    """Factory of ``--controller go2-skill``: ``--model`` is the skill checkpoint (.pt), required."""
    if model_path is None:
        raise QuadinspectError(
            f"--controller {SKILL_CONTROLLER} needs --model SKILL.pt (a skill checkpoint, e.g. "
            "checkpoints/skill/flat/ppo/checkpoints/model_175.pt)"
        )
    return SkillController(Path(model_path))


__all__ = ["SKILL_CONTROLLER", "SkillController", "make_skill_controller", "sensor_config_from_record"]
