"""The learned Go2 skill policy as a mission controller (``--controller go2-skill --model SKILL.pt``).

Every policy step (10 ms) the controller builds the observation the skill network was trained on in
:mod:`quadinspect.tasks.navigation` (:func:`~quadinspect.mission.learned_step.observation_np`: the
formulas of :mod:`quadinspect.tasks.proprio` in float32 numpy for one robot; the tests hold it equal to
the env's observation, step by step, on flat and rough ground):

* ``proprio`` — the frame of the current state (root height above the terrain under the base,
  obstacles excluded, as ``BatchedSim.ground_z``; last PD targets − stand pose), stacked newest first
  in an s^p history that a (re)spawn fills with the spawn frame, exactly as ``NavigationEnv`` does at an
  episode start;
* ``command`` — the mission's target point in the heading frame (x, y) and the speed command;
* ``height_map``, ``depth``, ``rays`` — the sensors the runner computes from :attr:`sensors`, which is
  the checkpoint's own sensor configuration (the depth image refreshes at its 20 Hz, the phase of the
  refresh is the runner's).

The network (:func:`quadinspect.rl.codebook_env.make_skill_model`, the checkpoint's actor weights — a
PPO checkpoint's actor or a DAgger prior's student — and observation normaliser) takes the most
likely code (``sample=True`` draws one instead) and keeps its LSTM state from step to step; a respawn
clears it (a new episode). The frozen primitive of the checkpoint
(:func:`quadinspect.policies.primitive.load_primitive`) decodes the code with s^p into PD targets. One
robot is a batch of one, where torch's per-operator overhead is the cost (≈ 2.5 ms of CPU per step for
the network alone, single-threaded under ``inference_mode``), so by default the network and the
decoder run as one ONNX Runtime call, traced from the same torch modules when the controller is
built; ``backend="torch"`` runs them in torch (the reference, and the way to sample codes). The two
agree to float32 rounding (~1e-6).

:meth:`SkillController.timing` says where the controller's time goes (inputs, network, decode).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from quadinspect.config_keys import flat_config_from_record, upgrade_keys
from quadinspect.errors import QuadinspectError
from quadinspect.mission.controllers import Command, MissionSim, Observation
from quadinspect.mission.learned_step import EXTERO, observation_np, onnx_step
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
        return flat_config_from_record(cls, r)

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
        clock: Callable[[], float] = time.perf_counter,
    ):
        from quadinspect.policies.primitive import load_primitive
        from quadinspect.rl.codebook_env import ACTOR_GROUPS, check_primitive

        checkpoint = Path(checkpoint)
        d = self._read_checkpoint(checkpoint)
        self.groups = list(ACTOR_GROUPS)
        self._dims = {g: int(self.layout[g][-1][2]) for g in self.groups}
        prim_path = primitive or ((d.get("config") or {}).get("primitive") or None)
        self.primitive = load_primitive(prim_path)
        self.robot = go2_robot()
        if tuple(self.primitive.joint_names) != tuple(self.robot.joint_names):
            raise QuadinspectError(f"{prim_path or 'shipped primitive'}: joint names differ from the Go2 model's")
        check_primitive(d, self.primitive.code_fingerprints(), f"--model {checkpoint}")
        if self.primitive.proprio_dim != self._dims["proprio"]:
            raise QuadinspectError(
                f"--model {checkpoint}: s^p has {self._dims['proprio']} values, the primitive reads "
                f"{self.primitive.proprio_dim}"
            )
        self.model = self._network(d, checkpoint)
        if backend not in BACKENDS:
            raise QuadinspectError(f"skill controller backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if backend == "onnx" and sample:
            raise QuadinspectError("sampled codes need the torch backend (the ONNX step takes the most likely code)")
        self.checkpoint = checkpoint
        self.iteration = d.get("iter")
        self.sample = sample
        self.backend = backend
        self.threads = threads
        self.clock = clock
        self.stand = torch.tensor(self.robot.stand_pose, dtype=torch.float32)
        hidden = self.model.rnn.rnn.hidden_size
        self._session = onnx_step(self, threads) if backend == "onnx" else None
        self._h = np.zeros((1, 1, hidden), dtype=np.float32)
        self._c = np.zeros_like(self._h)
        self._stand_np = self.stand.numpy()
        self._hist = np.zeros((1, self.history_len, self._dims["proprio"] // self.history_len), dtype=np.float32)
        self._last_targets = self._stand_np.copy()
        self._fresh = True
        self._sim: MissionSim | None = None
        self.last_code = -1
        self.last_observation: dict[str, np.ndarray] = {}
        """The actor's observation groups ``[1, dim]`` float32 of the last :meth:`act` (for tests, logs)."""
        self._t = {"inputs": 0.0, "network": 0.0, "decode": 0.0}
        self._calls = 0

    def _read_checkpoint(self, checkpoint: Path) -> dict:
        """Load the checkpoint; set ``sensors``, ``history_len`` and ``layout`` from its task config and
        refuse an observation layout that differs from the navigation task's."""
        from quadinspect.policies.checkpoint import load_checkpoint
        from quadinspect.rl.codebook_env import ACTOR_GROUPS, SKILL_WEIGHT_KEYS
        from quadinspect.tasks.navigation import NavigationConfig, observation_layout

        if not checkpoint.is_file():
            raise QuadinspectError(f"--model {checkpoint}: no such skill checkpoint file")
        try:
            d = load_checkpoint(checkpoint, ("config", "obs_layout"))
        except QuadinspectError as e:
            raise QuadinspectError(f"--model: {e}") from None
        # A PPO checkpoint's actor or a DAgger prior's student: the same network.
        self._weights = next((d[k] for k in SKILL_WEIGHT_KEYS if isinstance(d.get(k), dict)), None)
        if self._weights is None:
            raise QuadinspectError(
                f"--model {checkpoint}: not a skill checkpoint (none of {', '.join(SKILL_WEIGHT_KEYS)})"
            )
        task = (d.get("config") or {}).get("task") or {}
        self.sensors: SensorConfig = sensor_config_from_record(task.get("sensors"))
        self.history_len = int(task.get("history", 3))
        self.layout = observation_layout(NavigationConfig(history=self.history_len, sensors=self.sensors))
        saved = d["obs_layout"]
        differ = [g for g in ACTOR_GROUPS if not _same_layout(saved.get(g), self.layout[g])]
        if differ:
            raise QuadinspectError(
                f"--model {checkpoint}: its observation layout differs from the navigation task's ({', '.join(differ)})"
            )
        return d

    def _network(self, d: dict, checkpoint: Path):
        """The skill network with the checkpoint's actor (or prior student) weights, frozen, in eval mode."""
        from quadinspect.rl.codebook_env import make_skill_model

        model = make_skill_model({g: torch.zeros(1, self._dims[g]) for g in self.groups})
        try:
            model.load_state_dict(self._weights)
        except (RuntimeError, KeyError, TypeError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise QuadinspectError(f"--model {checkpoint}: weights do not fit the skill network ({first[:200]})") from e
        model.eval()
        for p in model.parameters():
            p.requires_grad_(False)
        return model

    # --- the controller protocol ------------------------------------------------------------------------
    def reset(self, sim: MissionSim) -> None:
        self._sim = sim
        self._fresh = True  # the next step fills the history with its frame (an episode start)
        self.model.reset()  # zero LSTM state: a respawn starts a new episode
        self._h[:] = 0.0
        self._c[:] = 0.0

    def _inputs(self, obs: Observation, command: Command) -> dict[str, np.ndarray]:
        """The actor's observation groups ``[1, dim]`` float32 (:func:`observation_np` on the state, the
        command and the terrain height under the base; the sensors as the runner read them) and
        ``joint_pos``; advances the s^p history."""
        assert self._sim is not None, "reset() before act()"
        f32 = np.float32
        ground = self._sim.world.ground_height(np.array(float(obs.root_pos[0])), np.array(float(obs.root_pos[1])))
        joint_pos = np.asarray(obs.joint_pos, f32)
        proprio, cmd, self._hist = observation_np(
            self._stand_np,
            self._hist,
            self._fresh,
            root_pos=np.asarray(obs.root_pos, f32),
            root_quat=np.asarray(obs.root_quat, f32),
            lin_vel=np.asarray(obs.lin_vel, f32),
            ang_vel=np.asarray(obs.ang_vel, f32),
            joint_pos=joint_pos,
            joint_vel=np.asarray(obs.joint_vel, f32),
            ground_z=f32(ground),
            last_targets=self._last_targets,
            target_xy=np.asarray(command.target_xy, f32),
            speed=f32(command.speed),
        )
        x = {"proprio": proprio, "command": cmd, "joint_pos": joint_pos[None]}
        for g in EXTERO:
            a = obs.sensors.get(g)
            if a is None:
                raise QuadinspectError(f"{SKILL_CONTROLLER}: the runner gave no {g!r} reading")
            x[g] = np.asarray(a, f32).reshape(1, -1)
        return x

    def act(self, obs: Observation, command: Command) -> np.ndarray:
        clock = self.clock
        t0 = clock()
        x = self._inputs(obs, command)
        t1 = clock()
        if self._session is not None:
            code, targets, self._h, self._c = self._session.run(None, x | {"h": self._h, "c": self._c})
            t2 = t3 = clock()
        else:
            nthreads = torch.get_num_threads()
            if nthreads != self.threads:
                torch.set_num_threads(self.threads)
            try:
                with torch.inference_mode():
                    o = {g: torch.from_numpy(x[g]) for g in self.groups}
                    code_t = self.model(o, stochastic_output=self.sample).reshape(-1).long()
                    t2 = clock()
                    targets_t = self.primitive.joint_targets(code_t, o["proprio"], torch.from_numpy(x["joint_pos"]))
                    t3 = clock()
            finally:
                if nthreads != self.threads:
                    torch.set_num_threads(nthreads)
            code, targets = code_t.numpy(), targets_t.numpy()
        self._last_targets = targets[0].astype(np.float32)
        self._fresh = False
        self.last_code = int(code[0])
        self.last_observation = {g: x[g] for g in self.groups}
        self._t["inputs"] += t1 - t0
        self._t["network"] += t2 - t1
        self._t["decode"] += t3 - t2
        self._calls += 1
        return targets[0].astype(np.float64)

    # --- accounting --------------------------------------------------------------------------------------
    def timing(self) -> dict[str, Any]:
        """Time inside :meth:`act` so far (``clock``: wall by default): seconds and ms per call, per part."""
        n = max(self._calls, 1)
        return {
            "calls": self._calls,
            "backend": self.backend,
            "threads": self.threads,
            "parts": "inputs: the observation (s^p history, command; numpy) from the state, the terrain height "
            "under the base and the sensor arrays; "
            + (
                "network: one ONNX Runtime call = skill net + primitive decoder; decode: 0 (inside network)"
                if self._session is not None
                else "network: skill net (torch); decode: primitive decoder (torch)"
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
            "primitive_fingerprint": self.primitive.fingerprint(),
            "codes": "sampled" if self.sample else "argmax",
            "backend": self.backend,
            "history": self.history_len,
            "num_codes": self.primitive.num_codes,
            "note": "joint targets = joint_pos + action_scale · decode(code, s^p)",
        }


def make_skill_controller(model_path: Path | None) -> SkillController:
    """Factory of ``--controller go2-skill``: ``--model`` is the skill checkpoint (.pt); without one, the
    shipped skill :data:`~quadinspect.policies.shipped_skills.MISSION_SKILL`."""
    from quadinspect.policies.shipped_skills import MISSION_SKILL, shipped_skill_path

    return SkillController(Path(model_path) if model_path is not None else shipped_skill_path(MISSION_SKILL))


__all__ = [
    "SKILL_CONTROLLER",
    "SkillController",
    "make_skill_controller",
    "observation_np",
    "sensor_config_from_record",
]
