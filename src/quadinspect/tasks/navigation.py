"""Skill level: reach a target 15–20 m away in a modular scenario (paper Sec. II.C.2, Table II).

Each env lives in a scenario instance (``holes``, ``hurdles``, ``rough``, ``cubes``, or ``flat``: a plane
with the target at a random bearing, for learning to walk and turn); when an episode ends the env keeps
its instance and replays it with a new speed command and friction, and with probability
``world_refresh_prob`` moves into a freshly sampled instance instead (a compile costs ≈ 50 ms, so a new
world per episode would be ≈ a quarter of the step time at 256 envs, ``../shared/facts.md``).

Observation groups (flat float32, layout in :func:`observation_layout`):

* ``proprio`` — s_t^p exactly as the primitive level (:mod:`quadinspect.tasks.proprio`), root height
  measured above the terrain under the robot;
* ``command`` — s_t^c: target position in the heading frame (x, y, m) and the desired speed v* (m/s);
* ``height_map`` ``[17·11]``, ``depth`` ``[12·16]``, ``rays`` ``[72]`` — the simulator's sensors;
* ``privileged`` (critic only) — foot friction, time left in the episode (s), d_t / d_0.

Action: PD targets ``[N, 12]`` (:meth:`NavigationEnv.step_targets`). The skill policy's action is a
codebook index, decoded by the frozen primitive with s_t^p into those targets; that wrapper lives in
:mod:`quadinspect.rl.skill` (tasks never import policies).

Reward (w = 0.2, 0.2, 1.0, Table II). As written the table teaches standing still (``../shared/facts.md``):
r_dis ≈ 1 at every step and r_vel pays only at the target, after which the episode ends. The
``"progress"`` reading (default) keeps each term's form and makes it mean what the text says:

* r_dir = exp(−5 (1 − cos(ψ − θ_target))²) — as written;
* r_dis = exp(−10 (1 − x)²), x = (d_{t−w} − d_t) / (v* · w · Δt): progress over the last
  ``progress_window_s`` relative to the progress the commanded speed would make (1 = on pace);
* r_vel = exp(−4 (v_along − v*)²) every step, v_along = root velocity toward the target, and at arrival
  (d_t < ε) the paper's exp(−4 (v̄ − v*)²) with v̄ the episode's average speed toward the target, paid
  ``arrival_bonus_steps`` times, so arriving at v* is worth more than any way of not arriving.

``"paper"`` is Table II verbatim (r_vel only at arrival, once). Time-outs are truncations (bootstrapped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from tensordict import TensorDict

from quadinspect.errors import QuadinspectError
from quadinspect.sim.batch import BatchedSim, SimConfig, skill_sim_config
from quadinspect.sim.sensors import SensorConfig
from quadinspect.sim.world import World
from quadinspect.tasks import quat as Q
from quadinspect.tasks.proprio import ProprioHistory, proprio_frame, proprio_layout, read_robot_state
from quadinspect.terrain.curriculum import space_at
from quadinspect.terrain.scenario import SCENARIOS, make_scenario

SCENARIO_KINDS: tuple[str, ...] = ("flat", *SCENARIOS)
CURRICULUM_KEY = "curriculum_levels"
"""Checkpoint key of the env levels of a terrain curriculum (:meth:`NavigationEnv.curriculum_state`)."""


@dataclass(kw_only=True)
class NavigationRewards:
    """Table II weights (Sec. III.B)."""

    direction: float = 0.2
    distance: float = 0.2
    speed: float = 1.0


@dataclass(kw_only=True)
class CurriculumConfig:
    """A terrain curriculum (legged_gym's terrain levels; the levels are :mod:`quadinspect.terrain.curriculum`'s).

    Each env has a difficulty level in [0, 1] (0: the family's easy space, 1: the full space C). An
    arrival moves its level up ``step``; an episode that ends (fall or time-out) having covered less than
    ``demote_below`` of its start distance moves it down ``step``; and with the curriculum on, every
    ending episode moves into a new instance sampled at its env's level (``world_refresh_prob`` is not
    used). Off by default; evaluation always samples the full space.
    """

    enabled: bool = False
    init_min_level: float = 0.0
    init_max_level: float = 0.0
    """Levels start uniform in [``init_min_level``, this]."""
    step: float = 0.1
    """Level change per episode; 0 keeps every env at its starting level (a fixed-difficulty evaluation)."""
    demote_below: float = 0.5
    """Fraction of the start distance below which a failed episode lowers its env's level."""


@dataclass(kw_only=True)
class NavigationConfig:
    """The navigation task of one skill."""

    scenario: str = "flat"
    """Scenario family: flat, holes, hurdles, rough or cubes."""
    num_envs: int = 256
    speed_range: tuple[float, float] = (0.5, 3.0)
    """Desired speed v* ~ U(lo, hi) (m/s), constant per episode (Sec. III.A)."""
    focus_speed_fraction: float = 0.0
    """Training only: the share of episodes whose v* is drawn from ``focus_speed_range`` instead (0 =
    Sec. III.A's uniform draw). The held-out evaluation always draws from ``speed_range`` alone."""
    focus_speed_range: tuple[float, float] = (0.5, 1.0)
    """Where the focused episodes draw v* (m/s): by default the slow commands, where a student that walks
    slower than its teacher stalls (docs/skill_log.md, "Slow commands")."""
    flat_target_range: tuple[float, float] = (15.0, 20.0)
    """Target distance on ``flat`` (m); the other scenarios place their own target 15–20 m away."""
    flat_bearing_range: float = math.pi
    """Target bearing on ``flat`` ~ U(−b, b) relative to the start heading (rad)."""
    success_radius_m: float = 0.5
    """ε: the target is reached when the root is this close (horizontal)."""
    time_factor: float = 2.0
    """Episode time limit = time_factor · d_0 / v* + time_extra_s."""
    time_extra_s: float = 5.0
    reward_variant: Literal["progress", "paper"] = "progress"
    rewards: NavigationRewards = field(default_factory=NavigationRewards)
    progress_window_s: float = 0.2
    """Window of the progress term (s): a gait cycle's sway averages out."""
    arrival_bonus_steps: float = 100.0
    """How many per-step speed rewards the arrival term is worth (``progress`` reading)."""
    max_tilt_rad: float = math.radians(60.0)
    """Fall: trunk tilted further than this from upright."""
    world_refresh_prob: float = 0.1
    """Chance that an ending episode's env moves into a newly sampled scenario instance."""
    history: int = 3
    scenario_seed_offset: int = 0
    """Added to every scenario seed: evaluation uses seeds no training run draws (training: seed · 1e6 + k)."""
    seed: int = 0
    sim: SimConfig = field(default_factory=skill_sim_config)
    sensors: SensorConfig = field(default_factory=SensorConfig.all)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)


def observation_layout(cfg: NavigationConfig) -> dict[str, list[list]]:
    hm = cfg.sensors.height_map.shape if cfg.sensors.height_map else (0, 0)
    dp = (cfg.sensors.depth.height, cfg.sensors.depth.width) if cfg.sensors.depth else (0, 0)
    nr = cfg.sensors.rays.num_rays if cfg.sensors.rays else 0
    return {
        "proprio": proprio_layout(cfg.history),
        "command": [["target_x_heading", 0, 1], ["target_y_heading", 1, 2], ["speed_command", 2, 3]],
        "height_map": [[f"height_map[{hm[0]}x{hm[1]}] (surface − root, m)", 0, hm[0] * hm[1]]],
        "depth": [[f"depth[{dp[0]}x{dp[1]}] (m)", 0, dp[0] * dp[1]]],
        "rays": [[f"rays[{nr}] (m, ccw from ahead)", 0, nr]],
        "privileged": [["foot_friction", 0, 1], ["time_left_s", 1, 2], ["distance_fraction", 2, 3]],
    }


# --- reward terms (Table II), pure functions ------------------------------------------------------------
def reward_direction(yaw: torch.Tensor, target_bearing: torch.Tensor) -> torch.Tensor:
    """r_dir = exp(−5 (1 − cos(ψ − θ_target))²)."""
    return torch.exp(-5.0 * (1.0 - torch.cos(yaw - target_bearing)).square())


def reward_distance_paper(d_t: torch.Tensor, d_prev: torch.Tensor, d0: torch.Tensor) -> torch.Tensor:
    """r_dis as written: exp(−10 ((d_t − d_{t−1}) / d_0)²)."""
    return torch.exp(-10.0 * ((d_t - d_prev) / d0).square())


def reward_distance_progress(
    progress: torch.Tensor, v_cmd: torch.Tensor, window_s: torch.Tensor | float
) -> torch.Tensor:
    """r_dis = exp(−10 (1 − x)²), x = progress over the window / (v* · window)."""
    x = progress / (v_cmd * window_s)
    return torch.exp(-10.0 * (1.0 - x).square())


def reward_speed(v: torch.Tensor, v_cmd: torch.Tensor) -> torch.Tensor:
    """exp(−4 (v − v*)²) — the speed-following form of r_vel."""
    return torch.exp(-4.0 * (v - v_cmd).square())


@dataclass
class _Episode:
    """Per-env scenario geometry of the current instance."""

    start: np.ndarray  # [N, 3]
    start_yaw: np.ndarray  # [N]
    target: np.ndarray  # [N, 2]


def outside(xy: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
    """[N] bool: points ``xy`` [N, 2] outside their boxes ``bounds`` [N, 4] (xmin, ymin, xmax, ymax)."""
    return (xy < bounds[:, :2]).any(-1) | (xy > bounds[:, 2:]).any(-1)


class NavigationEnv:
    """Batched navigation task with rsl-rl's VecEnv interface."""

    def __init__(self, cfg: NavigationConfig):
        if cfg.scenario not in SCENARIO_KINDS:
            raise QuadinspectError(f"unknown scenario {cfg.scenario!r}; choose one of {', '.join(SCENARIO_KINDS)}")
        lo, hi = cfg.speed_range
        if not (0 < lo <= hi):
            raise QuadinspectError(f"speed_range must satisfy 0 < lo <= hi, got {cfg.speed_range}")
        flo, fhi = cfg.focus_speed_range
        if not (0.0 <= cfg.focus_speed_fraction <= 1.0 and 0 < flo <= fhi):
            raise QuadinspectError(
                "focus_speed_fraction must be in [0, 1] and focus_speed_range satisfy 0 < lo <= hi, got "
                f"{cfg.focus_speed_fraction} and {cfg.focus_speed_range}"
            )
        cur = cfg.curriculum
        if cur.enabled:
            if cfg.scenario == "flat":
                raise QuadinspectError("the terrain curriculum needs a scenario with terrain, not flat")
            levels_ok = 0.0 <= cur.init_min_level <= cur.init_max_level <= 1.0
            if not (levels_ok and 0.0 <= cur.step <= 1.0 and 0.0 <= cur.demote_below <= 1.0):
                raise QuadinspectError(
                    "curriculum: need 0 <= init_min_level <= init_max_level <= 1 and step, demote_below in "
                    f"[0, 1], got {cur.init_min_level}, {cur.init_max_level}, {cur.step}, {cur.demote_below}"
                )
        self.cfg = cfg
        n = self.num_envs = cfg.num_envs
        self.num_actions = 12
        self.device = "cpu"
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self._scenario_counter = cfg.seed * 1_000_003 + cfg.scenario_seed_offset
        self.scenario_params: list[dict] = [{} for _ in range(cfg.num_envs)]
        """The parameter vector c of each env's current scenario instance."""
        self._flat_world = World(bounds=(-30.0, -30.0, 30.0, 30.0))  # one object: one compile, one raster
        self.levels = self.rng.uniform(cur.init_min_level, cur.init_max_level, n) if cur.enabled else np.ones(n)
        """Curriculum level of each env (1 = the full space; all 1 without a curriculum)."""
        worlds, geo = [], []
        for i in range(n):
            w, g = self._new_instance(i)
            worlds.append(w)
            geo.append(g)
            self.scenario_params[i] = self._last_params
        self.episode_geo = _Episode(
            start=np.array([g[0] for g in geo]),
            start_yaw=np.array([g[1] for g in geo]),
            target=np.array([g[2] for g in geo]),
        )
        sim_cfg = SimConfig(**{**cfg.sim.__dict__, "num_envs": n, "seed": cfg.seed})
        self.sim = BatchedSim(worlds, sim_cfg, sensors=cfg.sensors)
        self.dt = sim_cfg.physics.timestep_s * sim_cfg.substeps
        self.window = max(1, round(cfg.progress_window_s / self.dt))
        self.stand = torch.tensor(self.sim.robot.stand_pose, dtype=torch.float32)
        self.history = ProprioHistory(n, cfg.history)
        self.targets = torch.zeros(n, 12)
        self.target_xy = torch.zeros(n, 2)
        self.v_cmd = torch.zeros(n)
        self.d0 = torch.ones(n)
        self.dist_hist = torch.zeros(n, self.window + 1)  # d_t, d_{t-1}, …, d_{t-w}
        self.closest = torch.zeros(n)
        """Nearest the robot has come to the target this episode (m): a time-out with this below a metre or
        two and ``done_distance_m`` above it circled the target instead of stopping short of it."""
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.time_limit = torch.ones(n, dtype=torch.long)
        slowest = min(lo, flo) if cfg.focus_speed_fraction > 0.0 else lo
        self.max_episode_length = int(round((cfg.time_factor * 20.0 / slowest + cfg.time_extra_s) / self.dt))
        self.layout = observation_layout(cfg)
        self._bounds = torch.zeros(n, 4)
        self._reset_envs(torch.arange(n), refresh=False)
        self._obs = self._observe()

    # --- scenario instances -----------------------------------------------------------------------------
    def _new_instance(self, env: int) -> tuple[World, tuple[np.ndarray, float, np.ndarray]]:
        """A freshly sampled world for env ``env`` (at its curriculum level) and its (start position, start
        yaw, target); its parameters go to ``self._last_params``."""
        self._scenario_counter += 1
        self._last_params: dict = {"seed": self._scenario_counter}
        if self.cfg.scenario == "flat":
            yaw = float(self.rng.uniform(-math.pi, math.pi))
            d = float(self.rng.uniform(*self.cfg.flat_target_range))
            b = yaw + float(self.rng.uniform(-self.cfg.flat_bearing_range, self.cfg.flat_bearing_range))
            return self._flat_world, (np.array([0.0, 0.0, 0.0]), yaw, np.array([d * math.cos(b), d * math.sin(b)]))
        space = space_at(self.cfg.scenario, float(self.levels[env])) if self.cfg.curriculum.enabled else None
        sc = make_scenario(self.cfg.scenario, self._scenario_counter, space)
        self._last_params = {"seed": self._scenario_counter, **sc.params}
        return sc.world, (np.asarray(sc.start_pos), float(sc.start_yaw), np.asarray(sc.target))

    def _start_qpos(self, ids: np.ndarray) -> np.ndarray:
        q = np.stack(
            [
                self.sim.stand_qpos(
                    self.sim.env_worlds[i], tuple(self.episode_geo.start[i, :2]), float(self.episode_geo.start_yaw[i])
                )
                for i in ids
            ]
        )
        return q

    @property
    def bounds(self) -> torch.Tensor:
        """[N, 4] walkable area (xmin, ymin, xmax, ymax) of each env's world (m)."""
        return self._bounds

    def _reset_envs(self, ids: torch.Tensor, refresh: bool = True) -> None:
        if len(ids) == 0:
            return
        idn = ids.numpy()
        if self.cfg.scenario == "flat":  # same plane: a new start heading and target every episode
            for i in idn:
                _, (st, y, t) = self._new_instance(i)
                self.scenario_params[i] = self._last_params
                self.episode_geo.start[i], self.episode_geo.start_yaw[i], self.episode_geo.target[i] = st, y, t
        elif refresh and (self.cfg.world_refresh_prob > 0 or self.cfg.curriculum.enabled):
            p = 1.0 if self.cfg.curriculum.enabled else self.cfg.world_refresh_prob
            moved = idn[self.rng.random(len(idn)) < p]
            if len(moved):
                new = []
                for i in moved:
                    new.append(self._new_instance(i))
                    self.scenario_params[i] = self._last_params
                for i, (_, (s, y, t)) in zip(moved, new, strict=True):
                    self.episode_geo.start[i], self.episode_geo.start_yaw[i], self.episode_geo.target[i] = s, y, t
                self.sim.set_worlds(moved, [w for w, _ in new], qpos=self._start_qpos(moved))
        self.sim.reset(idn, qpos=self._start_qpos(idn))
        self._bounds[ids] = torch.tensor([self.sim.env_worlds[i].bounds for i in idn], dtype=torch.float32)
        self.target_xy[ids] = torch.as_tensor(self.episode_geo.target[idn], dtype=torch.float32)
        self.v_cmd[ids] = self._draw_speed(len(ids))
        self._read_state()
        d = (self.target_xy[ids] - self.root_pos[ids, :2]).norm(dim=-1)
        self.d0[ids] = d.clamp(min=1e-3)
        self.dist_hist[ids] = d[:, None]
        self.closest[ids] = d
        limit = (self.cfg.time_factor * d / self.v_cmd[ids] + self.cfg.time_extra_s) / self.dt
        self.time_limit[ids] = limit.round().long()
        self.targets[ids] = self.joint_pos[ids]
        self.episode_length_buf[ids] = 0
        self.history.fill(ids, self._proprio_frame()[ids])

    def _draw_speed(self, n: int) -> torch.Tensor:
        """v* for ``n`` new episodes: U(speed_range), or U(focus_speed_range) for a ``focus_speed_fraction``
        share of them (drawn only when that share is set, so a run without it keeps its random stream)."""
        lo, hi = self.cfg.speed_range
        v = lo + (hi - lo) * torch.rand(n, generator=self.gen)
        if self.cfg.focus_speed_fraction > 0.0:
            flo, fhi = self.cfg.focus_speed_range
            focus = torch.rand(n, generator=self.gen) < self.cfg.focus_speed_fraction
            v = torch.where(focus, flo + (fhi - flo) * torch.rand(n, generator=self.gen), v)
        return v

    def _update_levels(self, ids: np.ndarray, arrived: np.ndarray, covered: np.ndarray) -> None:
        """Curriculum: up a step for an arrival, down a step for an episode that covered less than
        ``demote_below`` of its start distance (:class:`CurriculumConfig`)."""
        cur = self.cfg.curriculum
        delta = np.where(arrived, cur.step, np.where(covered < cur.demote_below, -cur.step, 0.0))
        self.levels[ids] = np.clip(self.levels[ids] + delta, 0.0, 1.0)

    def curriculum_state(self) -> dict:
        """What a checkpoint keeps of the curriculum (the env levels), empty without one."""
        return {CURRICULUM_KEY: torch.from_numpy(self.levels.copy())} if self.cfg.curriculum.enabled else {}

    def restore_curriculum(self, d: dict) -> None:
        """Resume the levels of :meth:`curriculum_state` (drawn from them where the env count changed);
        without a curriculum or saved levels, nothing changes. The instances already built keep their
        worlds until their episodes end; the next ones are drawn at the restored levels."""
        if not (self.cfg.curriculum.enabled and CURRICULUM_KEY in d):
            return
        saved = torch.as_tensor(d[CURRICULUM_KEY]).double().numpy().clip(0.0, 1.0)
        self.levels[:] = saved if len(saved) == self.num_envs else self.rng.choice(saved, self.num_envs)

    def cut_episodes(self, max_steps: torch.Tensor) -> None:
        """End each env's current episode by age ``max_steps`` [N] (steps) at the latest, as a time-out
        (truncation); later episodes get their own time limits. Desynchronises the episodes of a fresh
        batch, which all start together (legged_gym's random initial episode length, but with the robots
        really where their age puts them)."""
        self.time_limit = torch.minimum(self.time_limit, max_steps.to(self.time_limit).clamp(min=1))

    # --- state and observations -------------------------------------------------------------------------
    def _read_state(self) -> None:
        for k, v in read_robot_state(self.sim).items():
            setattr(self, k, v)
        self.ground_z = torch.from_numpy(self.sim.ground_z).float()

    def _proprio_frame(self) -> torch.Tensor:
        return proprio_frame(
            self.root_pos[:, 2] - self.ground_z,
            self.root_quat,
            self.joint_pos,
            self.lin_vel_world,
            self.ang_vel_body,
            self.joint_vel,
            self.targets,
            self.stand,
        )

    def _command(self) -> torch.Tensor:
        hq = Q.heading_quat(self.root_quat)
        rel = torch.zeros(self.num_envs, 3)
        rel[:, :2] = self.target_xy - self.root_pos[:, :2]
        local = Q.quat_rotate_inv(hq, rel)
        return torch.stack((local[:, 0], local[:, 1], self.v_cmd), dim=-1)

    def _observe(self) -> TensorDict:
        s = self.sim
        n = self.num_envs
        fr = torch.from_numpy(s.foot_friction).float()
        left = (self.time_limit - self.episode_length_buf).float() * self.dt
        frac = self.dist_hist[:, 0] / self.d0
        return TensorDict(
            {
                "proprio": self.history.flat(),
                "command": self._command(),
                "height_map": torch.from_numpy(s.height_map).reshape(n, -1).clone(),
                "depth": torch.from_numpy(s.depth).reshape(n, -1).clone(),
                "rays": torch.from_numpy(s.rays).clone(),
                "privileged": torch.stack((fr, left, frac), dim=-1),
            },
            batch_size=[n],
        )

    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self) -> TensorDict:
        """Start a new episode in every env (each keeps its world); returns the observations."""
        self._reset_envs(torch.arange(self.num_envs), refresh=False)
        self._obs = self._observe()
        return self._obs

    # --- stepping ---------------------------------------------------------------------------------------
    def step_targets(self, targets: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """One policy step with PD targets ``[N, 12]`` (rad, canonical joint order); returns obs, reward,
        done, extras (``time_outs`` = truncations to bootstrap)."""
        cfg = self.cfg
        self.targets = targets.detach().float().clone()
        self.sim.step(self.targets.double().numpy())
        diverged = torch.from_numpy(self.sim.take_diverged())
        self._read_state()
        self.episode_length_buf += 1
        to_target = self.target_xy - self.root_pos[:, :2]
        d = to_target.norm(dim=-1)
        self.dist_hist = torch.roll(self.dist_hist, 1, dims=1)
        self.dist_hist[:, 0] = d
        torch.minimum(self.closest, d, out=self.closest)
        bearing = torch.atan2(to_target[:, 1], to_target[:, 0])
        yaw = Q.yaw_of(self.root_quat)
        unit = to_target / d.clamp(min=1e-6)[:, None]
        v_along = (self.lin_vel_world[:, :2] * unit).sum(-1)
        elapsed = self.episode_length_buf.float() * self.dt
        v_bar = (self.d0 - d) / elapsed
        arrived = d < cfg.success_radius_m
        r_dir, r_dis, r_vel = self._reward_terms(d, yaw, bearing, v_along, v_bar, arrived)
        off_course = self._off_course()
        fell = self._tilted() | off_course
        terminated = fell | diverged | arrived
        w = cfg.rewards
        reward = w.direction * r_dir + w.distance * r_dis + w.speed * r_vel
        reward = torch.where(fell | diverged, torch.zeros_like(reward), reward)
        time_out = (self.episode_length_buf >= self.time_limit) & ~terminated
        done = terminated | time_out
        self.history.push(self._proprio_frame())
        extras = {
            "time_outs": time_out,
            "success": arrived,
            "fell": fell,
            "diverged": diverged,
            "terms": {"direction": r_dir, "distance": r_dis, "speed": r_vel},
            "v_along": v_along,
        }
        ids = done.nonzero().flatten()
        if len(ids):
            extras["done_ids"] = ids
            extras["done_v_bar"] = v_bar[ids].clone()
            extras["done_v_cmd"] = self.v_cmd[ids].clone()
            extras["done_success"] = arrived[ids].clone()
            extras["done_fell"] = (fell | diverged)[ids].clone()
            extras["done_distance_m"] = d[ids].clone()  # left to the target (where a failure stopped)
            extras["done_duration_s"] = elapsed[ids].clone()
            extras["done_closest_m"] = self.closest[ids].clone()
            extras["done_off_course"] = off_course[ids]  # of the falls: walked out of the course
            if self.cfg.curriculum.enabled:
                self._update_levels(ids.numpy(), arrived[ids].numpy(), ((self.d0 - d) / self.d0)[ids].numpy())
            self._reset_envs(ids)
        if self.cfg.curriculum.enabled:
            extras["curriculum_level"] = float(self.levels.mean())
        self._obs = self._observe()
        return self._obs, reward, done, extras

    def _reward_terms(
        self,
        d: torch.Tensor,
        yaw: torch.Tensor,
        bearing: torch.Tensor,
        v_along: torch.Tensor,
        v_bar: torch.Tensor,
        arrived: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Table II's (r_dir, r_dis, r_vel) as ``cfg.reward_variant`` reads them (see the module docstring)."""
        cfg = self.cfg
        r_dir = reward_direction(yaw, bearing)
        r_arrive = torch.where(arrived, reward_speed(v_bar, self.v_cmd), torch.zeros_like(d))
        if cfg.reward_variant == "paper":
            return r_dir, reward_distance_paper(d, self.dist_hist[:, 1], self.d0), r_arrive
        # the window is shorter right after a reset: use what there is
        k = torch.clamp(self.episode_length_buf, max=self.window)
        d_back = self.dist_hist.gather(1, k[:, None]).squeeze(1)
        r_dis = reward_distance_progress(d_back - d, self.v_cmd, k.float() * self.dt)
        return r_dir, r_dis, reward_speed(v_along, self.v_cmd) + cfg.arrival_bonus_steps * r_arrive

    def _tilted(self) -> torch.Tensor:
        """[N] bool: tilted past ``max_tilt_rad``. A fall is this, or leaving the scenario's walkable area
        (:meth:`_off_course`; the ground may end there)."""
        return Q.tilt_angle(self.root_quat) > self.cfg.max_tilt_rad

    def _off_course(self) -> torch.Tensor:
        """[N] bool: the root is outside the scenario's walkable area (an ending counted as a fall)."""
        return outside(self.root_pos[:, :2], self.bounds)

    def close(self) -> None:
        self.sim.close()
