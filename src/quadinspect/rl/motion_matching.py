"""A scripted skill teacher: motion matching over the reference library, through the primitive encoder.

A categorical over 256 codes trained from scratch only jitters in place for millions of steps
(``../shared/facts.md``), so the skill policy starts from a prior that already walks toward a target
at a commanded speed. This teacher provides it, blind (no exteroception), from the library alone:

1. **Choose a clip** from the command (target bearing β in the heading frame, desired speed v*):
   |β| > ``spin_bearing_rad`` → turn on the spot (the spin clip; its mirror for clockwise only with
   ``mirror_spin``);
   else → the forward clip (walk, run, fast_run) whose speed is nearest v*, **steered** by bending its
   reference path at a yaw rate proportional to β (or, with ``use_turn_clips``, the turn clips).
   A choice is held for at least ``min_dwell_s`` so the gait does not chatter.
2. **Match the phase**: on a switch, start the new clip at the frame whose joint angles (and, weighted,
   velocities) are nearest the robot's now — classic motion matching.
3. **Synthesise the reference** the primitive was trained to track: the clip's next frames (the
   primitive's look-ahead offsets) expressed relative to the clip's own current heading and anchored at
   the robot (position, heading, and height above the ground), in exactly the imitation task's layout.
4. **Encode** (proprioception, reference) with the primitive's encoder and quantise: a code index.

The code is the teacher's action (decoded like any other); the skill network learns to predict it
from proprioception, command and perception (DAgger, :mod:`quadinspect.rl.skill`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import torch

from quadinspect.errors import QuadinspectError
from quadinspect.policies.vqvae import VQVAEPolicy
from quadinspect.rl.clip_bank import CATEGORIES, MIRRORED, ClipBank
from quadinspect.rl.detour import DetourCue
from quadinspect.rl.gap import RayGapCue
from quadinspect.rl.hurdle_timing import LeapTiming
from quadinspect.rl.overhead import LeapCue, OverheadCue, StepOverCue
from quadinspect.rl.slope import ground_gradient
from quadinspect.rl.stall import StallWatch
from quadinspect.tasks import quat as Q

WALK_LEVEL_MPS = 0.5
"""Speed level of the ramp's start (m/s): the forward gait nearest it is a walk."""


LabelScale = Literal["mean", "median"]
"""Statistics of the batch's squared nearest-code distances that set the soft labels' τ."""
LABEL_SCALES: tuple[str, ...] = get_args(LabelScale)


def soft_labels(
    z_e: torch.Tensor, codebook: torch.Tensor, temperature: float, scale: LabelScale = "mean"
) -> torch.Tensor:
    """[N, K] q_k ∝ exp(−‖z_e − e_k‖² / τ) over the codebook [K, D], τ = ``temperature`` × the batch's
    ``scale`` ("mean" or "median") squared distance to the nearest code (:meth:`MotionMatchingTeacher.act_soft`).

    Why the median exists: a few envs whose latent lies far from every code (a robot stranded in a
    hurdles ditch while its reference walks on: squared distances to 5000 against a median of 2.6)
    raise the mean by up to 200× and blur every other env's label towards uniform; the median ignores
    them (``benchmarks/skill/label_scale.py``)."""
    if scale not in LABEL_SCALES:
        raise QuadinspectError(f"label scale must be one of {LABEL_SCALES}, got {scale!r}")
    d = torch.cdist(z_e, codebook).square()
    nearest = d.min(-1).values
    tau = temperature * (nearest.mean() if scale == "mean" else nearest.median()).clamp(min=1e-6)
    return torch.softmax(-d / tau, dim=-1)


@dataclass(kw_only=True)
class MotionMatchingConfig:
    """Rules of the scripted teacher."""

    spin_bearing_rad: float = 0.9
    """Target further off the heading than this: turn on the spot."""
    turn_bearing_rad: float = 0.25
    """Further than this (and within the spin bearing): walk while turning."""
    min_dwell_s: float = 0.3
    """Shortest time a chosen clip is kept."""
    velocity_weight: float = 0.003
    """Weight of joint-velocity distance (rad²/s² → rad²) in the phase match."""
    steer_gain: float = 2.0
    """Forward gaits are steered by bending their reference: yaw rate = gain · bearing (1/s)…"""
    steer_max_rate: float = 0.6
    """…clamped to this (rad/s; the turn clips the primitive learned turn at 0.5)."""
    accel_mps2: float = 0.5
    """> 0: forward gaits step up gradually — the clip is chosen for a speed level that rises from a walk
    toward v* at this rate (back to a walk when turning on the spot); 0: chosen by v* at once. On 50 flat
    trials (spins counter-clockwise): 0 → 35 successes (11 time-outs: a run entered from a stand or a spin
    shuffled at 0.3–0.5 m/s), 0.5 → 40, 1.0 → 37. Holes (rails 2–4 m apart, 50 held-out trials): 0.5 →
    70%, 1.0 → 84%, 2.0 → 86% (90% with ``crawl_slow_m`` 0); rough 34% at 0.5 and 2.0, cubes (rays) 78% /
    76%: the holes runs pass 2.0."""
    mirror_spin: bool = False
    """Where the bank has no clockwise spin of the library's own (``spin_cw``, used whenever the primitive
    tracks it): turn clockwise with a mirrored spin; False: every turn on the spot is counter-clockwise
    (the long way round for a target on the right). The primitive never learned a mirrored spin: on 50
    flat trials the teacher fell in 13 with it (all with the target on the right, 9 of them during the
    mirrored spin) against 4 turning counter-clockwise."""
    anchored: bool = True
    """Place the chosen clip in the world at the robot once (on a switch) and let it run ahead as in the
    imitation task, so a robot that lags sees the position and heading error the primitive learned to
    close; False re-anchors the reference at the robot every step (no error is ever seen: on flat ground
    the runs then reached 0.3–0.7 m/s of their 1.6). Steering turns the path about the current reference
    point."""
    max_lead_m: float = 0.35
    """Anchored mode: re-anchor at the robot when the reference is further ahead than this (the primitive
    was trained with episodes ending at 0.5 m)."""
    max_heading_error_rad: float = 0.6
    """Anchored mode: re-anchor when the reference heading is further off the robot's than this."""
    rematch_every_step: bool = False
    """Re-match the phase to the robot's pose at every step instead of only on a clip switch: the teacher's
    code is then a function of what the student observes (proprioception + command), with no hidden clock."""
    resync_every_step: bool = False
    """Re-enter the wanted clip at the frame nearest the robot's pose and re-anchor it at the robot at every
    step (as a teacher taking over would): no clip clock, no accumulated lead, so the code is a function of
    the robot's state, the command and the cues alone. Measured, it does not walk: 50 held-out holes
    trials (holes settings; 90% without): root lead 0.1 s 6% (42 time-outs), 0.25 s 16%; pose and root
    0.05 or 0.15 s ahead 0% (49 falls each). Off."""
    anchor_lead_s: float = 0.0
    """Enter a clip this far ahead of the robot instead of level with it: at the matched frame + this
    much, its root where the clip carries it from the robot's place in that time (the lag a tracking
    robot keeps behind its reference). 0 = level with it (the default: see ``resync_every_step``)."""
    min_primitive_success: float = 0.9
    """Leave out clips the primitive completes in fewer than this share of its evaluation episodes
    (``eval.json`` beside the primitive checkpoint; all clips when there is none): a clip it cannot track
    only makes the teacher fall (the shipped primitive: A1 and Spirit40 fast runs, 0/6)."""
    fast_runs: bool = False
    """Let the teacher drive the ``fast_run`` clips the primitive tracks. Off: the shipped primitive
    tracks Spirit40's (2.07 m/s) and Laikago's (1.69 m/s) fast runs 6 of 6 from their first frames (A1's
    3.19 m/s 3 of 6) since they were recorded in their steady cycle, but entered from the other gaits
    and steered they fall. 50 held-out trials (seed 1) of each scenario's teacher, without / with them:
    holes 94 / 68% (0 / 10 falls), cubes (rays) 78 / 60% (13 falls), rough (stall cue) 68 / 54% (11
    falls); flat at v* 2.5–3 (40) 100 / 90% (0 / 4 falls)."""
    exclude_clips: tuple[str, ...] = ("laikago_run", "a1_run")
    """Library clips the teacher never uses, by name (besides those the primitive does not track; names
    not in the library are ignored). Laikago's run: the primitive tracks it from frame 0 (6/6), but
    entered mid-gait and steered it fell in 17 of 100 flat episodes (v* 0.9–1.3, where it is the
    nearest-speed clip); without it 2 of 100 fell there
    (``quadinspect eval skill flat --policy teacher --teacher.exclude-clips``). A1's run (1.6 m/s) beside
    Spirit40's (1.55): on 50 flat trials with it 40 successes and 2 falls, without it 41 and none."""
    crawl_lookahead_m: float = 0.5
    """Crawl (the library's crawl clip, steered like a forward gait) while an overhead obstacle lower than
    ``crawl_clearance_m`` lies above the base or within this distance ahead (:mod:`quadinspect.rl.overhead`,
    privileged: the world's obstacles); 0 = never crawl. Holes, 50 held-out trials (with the slow-down):
    0.8 m 26% (2 falls, 35 time-outs), 0.5 m 32% (0, 34)."""
    crawl_slow_m: float = 0.5
    """With the speed ramp (``accel_mps2`` > 0): drop to a walk this far before the crawl zone (and
    while crawling), so a run does not turn into a crawl at once; 0 = no slow-down. Holes, 50 held-out
    trials, crawling from 0.8 m ahead: without it 16% (16 falls, 26 time-outs), 0.8 m 26% (2, 35); from
    0.5 m ahead 0.5 m: 32% (0, 34). All its time-outs had v* ≥ 1.5 m/s (none of 20 at v* ≥ 2 arrived):
    the crawl clips' 0.34–0.44 m/s under 2–5 rails does not fit the time limit 2·d/v* + 5 s. With the
    fast crawl (0.85 m/s, faster than the walk) and ``accel_mps2`` 2.0: 0.5 m 86%, 0.25 m 88%, 0 m 90%
    (0 falls each)."""
    step_lookahead_m: float = 0.6
    """Step high (the library's high_step clip, steered; the forward gait capped at a walk) while a bar
    lower than ``step_max_top_m`` lies under the base or within this distance ahead (privileged); 0 =
    never. Used where the library has the clip and the primitive tracks it."""
    step_max_top_m: float = 0.25
    """Top (m above the ground) below which a bar standing on the ground is stepped over."""
    leap_lookahead_m: float = 0.0
    """Leap (the library's leap clip nearest the commanded speed, steered; the speed capped at a walk)
    while a bar lower than ``step_max_top_m`` or a ditch lies under the base or within this distance
    ahead (:class:`~quadinspect.rl.overhead.LeapCue`, privileged); it takes the bars over from the high
    step. 0 = never (the default: other scenarios have neither). Used where the library has the clip
    and the primitive tracks it."""
    leap_timing: bool = False
    """With the leap cue: time each take-off (:class:`~quadinspect.rl.hurdle_timing.LeapTiming`): while a
    hurdle is within ``leap_lookahead_m`` keep walking, and enter the leap at the first step where its
    feet, over the next ``leap_timing_horizon_s``, stay out of every ditch and above every bar (or once
    the hurdle is nearer than ``leap_commit_m``); False: leap from the moment the cue fires."""
    leap_timing_horizon_s: float = 2.0
    """How far ahead (s) the leap's feet are checked: two to three hops, the hind feet past the hurdle."""
    leap_timing_margin_m: float = 0.03
    """Each hurdle is widened by this on both sides (m) for the check: the primitive's feet land near the
    clip's, not on them."""
    leap_commit_m: float = 0.3
    """Leap anyway once the nearest hurdle edge is this close ahead of the root (m): the walking front
    feet, ≈ 0.2 m ahead of it, would step into it next."""
    detour_lookahead_m: float = 1.0
    """Steer toward the point this far along the shortest path around the obstacles that stand in the
    way (:mod:`quadinspect.rl.detour`, privileged: the world's obstacles) instead of straight at the
    target; 0 = straight at the target. Cubes, 50 held-out trials: straight 16% (16 falls, 26
    time-outs); 1.0 m ahead with clearance 0.3 58% (9, 12), 0.4 84% (0, 8), 0.45 86% (1, 6); 1.5 m
    ahead with 0.3 72%, with 0.4 80%."""
    detour_from: Literal["world", "rays"] = "world"
    """What the detour reads: ``"world"`` — the world's obstacles (:mod:`quadinspect.rl.detour`,
    privileged); ``"rays"`` — only the ray ring the student sees (:mod:`quadinspect.rl.gap`), so that
    its steering is a function of the student's observation. Rays cannot tell a rail to crawl under
    from a wall: use it where every obstacle is to be walked around (cubes). Cubes teacher, 50 held-out
    trials, seeds 1 / 2: world 84% / 84%, rays 80% (1 fall, 9 time-outs) / 78% (0, 11); rays with a
    0.35 m half width 72%, with a 3 m corridor 76% (seed 1)."""
    gap_half_width_m: float = 0.3
    """``"rays"``: half width of the corridor that must be free of ray hits (m; the cubes lane: 0.5)."""
    gap_length_m: float = 2.0
    """``"rays"``: how far ahead that corridor must be free (m), or to the target if nearer. Longer starts
    the detour earlier, with a gentler turn: the cubes teacher (the cubes skills' other flags) replaying
    the shipped skill's 200 held-out trials (seed 2; ``benchmarks/skill/course_time.py``) arrives in 159
    at 2.0 m, 170 at 3.0, 172 at 4.0, 179 at 5.0 (the ray range) — as many as the world detour (179), which plans over
    the world's obstacles; at v* 2.2–3.0 (50, seed 1) 28 / 37 / 38 / 39 of 50 at 2 / 3 / 4 / 5 m, spins
    7% → 4% of the time (`benchmarks/skill/results/course_time/`). The students: at 5 m
    (``checkpoints/skill/cubes_v21_gap5/``) 76.5% of those 200 trials, at 3 m (the shipped cubes skill,
    ``checkpoints/skill/cubes_v24_gap3/``, whose command sets 3.0) 78.5%, and 79.3% of 550 over seeds 1–4
    against 76.4% for its 2 m start. The default stays 2.0, which the other skills' commands used."""
    gap_max_speed_mps: float = 1.2
    """``"rays"``: cap the speed level at this (m/s) while the line to the target is blocked (the cue
    steers round what the rays see), so that the flying trot (2.35 m/s) does not run into the obstacle;
    0 = no cap. Cubes, 50 held-out trials (seed 1): no cap 70% (6 falls, 9 time-outs), 1.6 m/s 76% (2,
    10), 1.2 m/s 78% (0, 11) and 84% (0, 8) on seed 2, 0.9 m/s 60% (0, 20)."""
    detour_clearance_m: float = 0.4
    """The detour keeps the base at least this far from an obstacle (Go2 half width 0.165 m; the cubes
    scenario keeps a lane 0.5 m to either side of its centre line free)."""
    crawl_clearance_m: float = 0.40
    """Underside height (m above the ground) below which an obstacle blocks a standing Go2 (its top: 0.366)."""
    crawl_margin_m: float = 0.45
    """The crawl zone is an overhead obstacle's footprint grown by this much (m) on every side, plus
    ``crawl_lookahead_m`` ahead of the base: behind a rail it keeps the crouch until the trunk's rear
    (0.19 m behind the base) and the hind legs are out from under it."""
    follow_slope: bool = True
    """Tilt the reference onto the terrain's slope along the heading (:mod:`quadinspect.rl.slope`,
    privileged: the terrain without obstacles, ±0.8 m as the height map): the trunk pitched with the
    ground, the future path and velocity rising with it. The clips were all captured on flat ground, and
    a level reference on a ramp asks the primitive for flat-ground legs. Rough, 50 held-out trials,
    seeds 1 / 2: level 26% / 38% (2 and 4 falls), tilted 34% / 48% (6, 2). On ramps of 9° or more 1 of
    the 46 tilted trials arrives: the gaits climb a metre and slide back down (flat-ground primitive)."""
    slope_pitch_gain: float = 1.0
    """With ``follow_slope``: the reference trunk's pitch as a multiple of the ground's (1: parallel to it,
    as the primitive imitated on inclines; < 1 leans the trunk forward of the slope). Rough teacher, 50
    held-out trials (seed 1): 0.5 and 1.5 both 64%, as 1."""
    slope_gait: Literal["none", "walk", "cap", "crawl", "high_step"] = "none"
    """On ground steeper than ``slope_gait_deg`` along the heading: ``"walk"`` caps the speed level at a
    walk, ``"cap"`` at ``slope_cap_mps``, ``"crawl"`` / ``"high_step"`` take that clip (where the library
    has it); ``"none"``: the command's gait. Rough, 50 held-out trials (seed 1), flat-ground primitive:
    crawl above 5° 32%, walk 20%, none 34%: the gaits stall at the foot of climbs above ≈ 7° whichever
    (``benchmarks/skill/ramp_climb.py``)."""
    slope_gait_deg: float = 5.0
    """Slope (degrees, along the heading, ``follow_slope``'s gradient) above which ``slope_gait`` applies."""
    slope_cap_mps: float = 1.5
    """Speed level (m/s) ``slope_gait="cap"`` holds the forward gait to on steep ground. Rough teacher
    through the climbing primitive, 50 held-out trials (seed 1): 1.5 m/s 58%, 1.0 m/s 62% (0 falls, 19
    time-outs), a walk 56%, none 64%: slower climbs fall less and run out of time."""
    stall_walk_s: float = 0.0
    """Cap the speed level at a walk while the robot got less than ``stall_walk_progress_m`` nearer its
    target over the last this many seconds (the ramp then climbs again from a walk); 0 = off. Why: the
    rough failures at a good friction margin stop at the foot of the hill, the fast gait asked for
    again and again while the robot slides back (``benchmarks/skill/rough_stall.py``). The rough teacher
    with 1.0 s: 71.0% of 200 held-out trials (seed 2; 3 falls, 55 time-outs) against 67.0% (21, 45)
    without (`checkpoints/skill/teacher_v5_rough/`). A student continued on it with 0.3 m per 1.0 s
    learned to walk: the cue also labels a slow student "walk" (rough v11, 38% of 50 against its
    start's 40%, the time-outs up). With 0.1 m per 1.5 s (a stall that stands still) the shipped rough
    skill (v12): 58.5% of 200 with 11 falls, against 56.0% with 36 for the same run without the cue."""
    stall_walk_progress_m: float = 0.3
    """Progress (m) toward the target over ``stall_walk_s`` below which the teacher walks."""
    use_turn_clips: bool = False
    """Use the turn_left/right clips between the turn and spin bearings instead of steering the
    forward gait (switching between a 0.5 m/s turn and a 1.5 m/s run made the robot fall)."""
    approach_walk_m: float = 0.0
    """With the speed ramp (``accel_mps2`` > 0): cap the speed level at a walk while the target is nearer
    than this (m), so the last metres are walked and a heading error near the target is turned out of
    instead of run past; 0 = off. Why: 20 of the 23 "falls" of the shipped holes skill (200 held-out
    trials, seed 2) are exits of the corridor's far end, 2.0–2.7 m from the target (the corridor runs
    2 m past it): the student passed the target outside ε = 0.5 m at speed."""


class MotionMatchingTeacher:
    """Batched scripted teacher: command + proprioception → code index (see the module docstring)."""

    def __init__(
        self,
        primitive: VQVAEPolicy | None,
        bank: ClipBank,
        num_envs: int,
        offsets: list[int],
        dt: float,
        cfg: MotionMatchingConfig | None = None,
    ):
        self.net, self.bank, self.cfg = primitive, bank, cfg or MotionMatchingConfig()
        self.offsets = torch.tensor(offsets)
        self.dt = dt
        self.clip = torch.zeros(num_envs, dtype=torch.long)
        self.phase = torch.zeros(num_envs, dtype=torch.long)
        self.dwell = torch.zeros(num_envs, dtype=torch.long)
        self.fresh = torch.ones(num_envs, dtype=torch.bool)
        self.anchor_xy = torch.zeros(num_envs, 2)
        """World position of the current reference frame (anchored mode)."""
        self.anchor_yaw = torch.zeros(num_envs)
        """Rotation from the clip's frame to the world (anchored mode)."""
        self.level = torch.full((num_envs,), WALK_LEVEL_MPS)
        """Speed level of each env's forward gait (m/s), ramping toward v*."""
        self.slope = torch.zeros(num_envs)
        """Ground gradient along the heading (rise per metre) the reference is tilted by (``follow_slope``)."""
        self.last_latent: torch.Tensor | None = None
        """[N, D] the encoder's output of the last :meth:`act_soft`, before quantising."""
        self.last_reference: torch.Tensor | None = None
        """[N, R] the reference observation the last :meth:`act_soft` encoded."""
        self._forward = torch.tensor([i for i, c in enumerate(bank.category) if c == "forward"])
        self._fixed = {c: torch.tensor([i for i, k in enumerate(bank.category) if k == c]) for c in CATEGORIES}
        self._crawl = [i for i, k in enumerate(bank.category) if k == "crawl"]
        self._crawl_ids = torch.tensor(self._crawl, dtype=torch.long)
        self._high = [i for i, k in enumerate(bank.category) if k == "high_step"]
        self._steered = torch.tensor([k in ("forward", "crawl", "high_step", "leap") for k in bank.category])
        cw = [i for i, (n, k) in enumerate(zip(bank.names, bank.category, strict=True)) if k == "spin_cw"]
        own_cw = [i for i in cw if not bank.names[i].endswith(MIRRORED)]
        # the library's clockwise spin; else a mirrored one only when asked (the primitive never learned it)
        self._cw = own_cw[0] if own_cw else cw[0] if self.cfg.mirror_spin else int(self._fixed["spin_ccw"][0])
        self._spin = torch.tensor([k.startswith("spin") for k in bank.category])
        look = self.cfg.crawl_lookahead_m if self._crawl else 0.0
        self.overhead = OverheadCue(look, self.cfg.crawl_clearance_m, margin_m=self.cfg.crawl_margin_m)
        slow = self.cfg.crawl_lookahead_m + self.cfg.crawl_slow_m if self._crawl and self.cfg.crawl_slow_m > 0 else 0.0
        self.overhead_slow = OverheadCue(slow, self.cfg.crawl_clearance_m, margin_m=self.cfg.crawl_margin_m)
        self.detour = DetourCue(self.cfg.detour_lookahead_m, self.cfg.detour_clearance_m)
        if self.cfg.approach_walk_m > 0 and self.cfg.accel_mps2 <= 0:
            raise ValueError("teacher approach_walk_m needs the speed ramp (accel_mps2 > 0)")
        if self.cfg.detour_from not in ("world", "rays"):
            raise ValueError(f"teacher detour_from must be 'world' or 'rays', got {self.cfg.detour_from!r}")
        self.gap: RayGapCue | None = None
        self.step_over = StepOverCue(self.cfg.step_lookahead_m if self._high else 0.0, self.cfg.step_max_top_m)
        self._leap_ids = torch.tensor([i for i, k in enumerate(bank.category) if k == "leap"], dtype=torch.long)
        self._is_leap = torch.tensor([k == "leap" for k in bank.category])
        self.leap = LeapCue(self.cfg.leap_lookahead_m if len(self._leap_ids) else 0.0, self.cfg.step_max_top_m)
        self.timing = (
            LeapTiming(
                bank,
                dt,
                self.cfg.leap_timing_horizon_s,
                self.cfg.leap_timing_margin_m,
                reach_m=self.cfg.leap_lookahead_m + 2.5,
                max_top_m=self.cfg.step_max_top_m,
            )
            if self.cfg.leap_timing and self.leap.lookahead_m > 0
            else None
        )
        self._lead_frames = int(round(self.cfg.anchor_lead_s / dt))
        window = max(1, round(self.cfg.stall_walk_s / dt))
        self.stall = StallWatch(num_envs, window, self.cfg.stall_walk_progress_m) if self.cfg.stall_walk_s > 0 else None
        self.age = torch.zeros(num_envs, dtype=torch.long)
        """Teacher steps since each env's last :meth:`reset` (for the stall cue)."""
        slope_ids = {"crawl": self._crawl, "high_step": self._high}.get(self.cfg.slope_gait, [])
        self._slope_pool = torch.tensor(slope_ids, dtype=torch.long)
        """Clips ``slope_gait`` picks from (empty: only the speed cap)."""

    def reset(self, ids: torch.Tensor) -> None:
        self.fresh[ids] = True
        self.level[ids] = WALK_LEVEL_MPS
        self.age[ids] = 0

    @property
    def spinning(self) -> torch.Tensor:
        """[N] bool: the env's current clip turns on the spot."""
        return self._spin[self.clip]

    def resync(self, mask: torch.Tensor) -> None:
        """Envs ``mask`` [N] bool were moved by another driver this step: at the next :meth:`advance` they
        enter the clip the rules want at the frame nearest the robot's pose, anchored at the robot, as a
        teacher taking over would (their speed level keeps ramping); otherwise the teacher's clip clock runs
        on while the student drives. Measured, that clock does not drift away from the robot, and labels
        resynced every step teach standing (:attr:`~quadinspect.rl.skill_config.SkillPriorConfig.teacher_resync`)."""
        self.fresh |= mask

    def _nearest_speed(self, ids: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
        """[N] of the bank clips ``ids``, the one whose speed is nearest each env's ``speed`` [N]."""
        return ids[(self.bank.speed[ids][None, :] - speed[:, None]).abs().argmin(-1)]

    def desired_clip(
        self, command: torch.Tensor, speed_level: torch.Tensor | None = None, override: torch.Tensor | None = None
    ) -> torch.Tensor:
        """[N] clip index the rules ask for (the first clip of each turning kind, the nearest-speed forward
        one; with a ``speed_level`` the forward gait is chosen for min(v*, level); where ``override`` [N]
        is ≥ 0 (an obstacle cue's clip, :meth:`obstacle_cues`), that clip, whatever the bearing)."""
        bearing = torch.atan2(command[:, 1], command[:, 0])
        v = command[:, 2] if speed_level is None else torch.minimum(command[:, 2], speed_level)
        fwd = self._nearest_speed(self._forward, v)
        c = self.cfg
        out = fwd.clone()
        turn = bearing.abs() > c.turn_bearing_rad
        spin = bearing.abs() > c.spin_bearing_rad
        left = bearing > 0
        if c.use_turn_clips:
            out = torch.where(turn & left, self._fixed["turn_left"][0], out)
            out = torch.where(turn & ~left, self._fixed["turn_right"][0], out)
        out = torch.where(spin & left, self._fixed["spin_ccw"][0], out)
        out = torch.where(spin & ~left, self._cw, out)
        if override is not None:
            out = torch.where(override >= 0, override, out)
        return out

    def _match(self, ids: torch.Tensor, clip: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor) -> None:
        """Enter ``clip`` for envs ``ids`` at the frame whose joint angles (and, weighted, velocities) are
        nearest the robot's (vectorised over envs: each env's clip frames padded to the longest)."""
        self.clip[ids], self.phase[ids] = clip, self.matched_frame(ids, clip, joint_pos, joint_vel)
        self.dwell[ids] = 0

    def matched_frame(
        self, ids: torch.Tensor, clip: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor
    ) -> torch.Tensor:
        """[M] the frame of ``clip`` [M] that envs ``ids`` would enter now (:meth:`_match`), without entering it."""
        b = self.bank
        margin = int(self.offsets.max()) + 2
        usable = (b.length[clip] - margin).clamp(min=1)
        frames = torch.arange(int(usable.max()))
        rows = b.start[clip][:, None] + torch.minimum(frames[None, :], usable[:, None] - 1)
        d = (b.joint_pos[rows] - joint_pos[ids][:, None]).square().sum(-1)
        d = d + self.cfg.velocity_weight * (b.joint_vel[rows] - joint_vel[ids][:, None]).square().sum(-1)
        d = torch.where(frames[None, :] < usable[:, None], d, torch.inf)
        return torch.minimum(d.argmin(-1) + self._lead_frames, usable - 1)

    def reference(self, root_height: torch.Tensor, yaw_rate: torch.Tensor | None = None) -> torch.Tensor:
        """[N, 27·k] synthetic reference in the imitation task's layout, anchored at the robot; with
        ``yaw_rate`` [N] (rad/s) the clip's path is bent: frame k ahead turned by yaw_rate · k · dt."""
        b = self.bank
        now = b.start[self.clip] + self.phase
        hq_c = Q.yaw_quat(b.yaw[now])
        parts = []
        for k in self.offsets.tolist():
            row = b.start[self.clip] + torch.minimum(self.phase + k, b.length[self.clip] - 1)
            rel = Q.quat_rotate_inv(hq_c, b.pos[row] - b.pos[now])
            rel[:, 2] = b.pos[row, 2] - root_height
            orient = Q.quat_mul(Q.quat_conj(hq_c), b.quat[row])
            vel = Q.quat_rotate_inv(hq_c, b.lin_vel[row])
            ang = b.ang_vel_body[row]
            if yaw_rate is not None:
                turn = Q.yaw_quat(yaw_rate * k * self.dt)
                half = Q.yaw_quat(0.5 * yaw_rate * k * self.dt)  # a circular arc's chord is turned by half
                z = rel[:, 2:3].clone()
                rel = Q.quat_rotate(half, rel)
                rel[:, 2:3] = z
                orient = Q.quat_mul(turn, orient)
                vel = Q.quat_rotate(turn, vel)
                # the extra yaw rate about world z, seen in the (nearly level) reference body frame
                up = torch.zeros_like(ang)
                up[:, 2] = 1.0
                ang = ang + yaw_rate[:, None] * Q.quat_rotate_inv(Q.quat_mul(turn, b.quat[row]), up)
            parts += [rel, Q.rot6d(orient), b.joint_pos[row], vel, ang]
        return torch.cat(parts, dim=-1)

    def anchored_reference(
        self, root_pos: torch.Tensor, root_quat: torch.Tensor, root_height: torch.Tensor, yaw_rate: torch.Tensor
    ) -> torch.Tensor:
        """[N, 27·k] reference of the clip placed in the world (anchor + rotation), seen from the robot's
        heading frame exactly as the imitation task shows it; future frames bent by ``yaw_rate``."""
        b = self.bank
        now = b.start[self.clip] + self.phase
        hq = Q.heading_quat(root_quat)
        # nose up on an uphill gradient: a negative rotation about the heading frame's y (left) axis
        if self.cfg.follow_slope:
            half_pitch = -0.5 * self.cfg.slope_pitch_gain * torch.atan(self.slope)
            zero = torch.zeros_like(half_pitch)
            pitch = torch.stack([torch.cos(half_pitch), zero, torch.sin(half_pitch), zero], -1)
        parts = []
        for k in self.offsets.tolist():
            row = b.start[self.clip] + torch.minimum(self.phase + k, b.length[self.clip] - 1)
            turn = self.anchor_yaw + yaw_rate * k * self.dt
            half = self.anchor_yaw + 0.5 * yaw_rate * k * self.dt  # a circular arc's chord turns by half
            disp = torch.zeros(len(row), 3)
            disp[:, :2] = b.pos[row, :2] - b.pos[now, :2]
            world = Q.quat_rotate(Q.yaw_quat(half), disp)
            world[:, :2] += self.anchor_xy - root_pos[:, :2]
            rel = Q.quat_rotate_inv(hq, world)
            rel[:, 2] = b.pos[row, 2] - root_height
            orient = Q.quat_mul(Q.quat_conj(hq), Q.quat_mul(Q.yaw_quat(turn), b.quat[row]))
            vel = Q.quat_rotate_inv(hq, Q.quat_rotate(Q.yaw_quat(turn), b.lin_vel[row]))
            if self.cfg.follow_slope:
                rel[:, 2] = rel[:, 2] + rel[:, 0] * self.slope  # the ground ahead is higher by x·gradient
                orient = Q.quat_mul(pitch, orient)
                vel = Q.quat_rotate(pitch, vel)
            up = torch.zeros_like(vel)
            up[:, 2] = 1.0
            turned = Q.quat_mul(Q.yaw_quat(turn), b.quat[row])
            ang = b.ang_vel_body[row] + yaw_rate[:, None] * Q.quat_rotate_inv(turned, up)
            parts += [rel, Q.rot6d(orient), b.joint_pos[row], vel, ang]
        return torch.cat(parts, dim=-1)

    def _anchor(self, ids: torch.Tensor, root_pos: torch.Tensor, root_quat: torch.Tensor) -> None:
        """Put the current clip frame of envs ``ids`` at the robot, facing the robot's heading (with
        ``anchor_lead_s``: the frame that long before it, so the current one lies ahead)."""
        b = self.bank
        start = b.start[self.clip[ids]]
        now = start + self.phase[ids]
        # with a lead, the robot stands where the clip was ``lead`` frames before the current one
        behind = start + (self.phase[ids] - self._lead_frames).clamp(min=0)
        self.anchor_yaw[ids] = Q.yaw_of(root_quat[ids]) - b.yaw[behind]
        disp = torch.zeros(len(ids), 3)
        disp[:, :2] = b.pos[now, :2] - b.pos[behind, :2]
        self.anchor_xy[ids] = root_pos[ids, :2] + Q.quat_rotate(Q.yaw_quat(self.anchor_yaw[ids]), disp)[:, :2]

    def _advance_anchor(self, yaw_rate: torch.Tensor) -> None:
        """Move the anchor to the next clip frame (the phase has advanced by one), turning by yaw_rate·dt."""
        b = self.bank
        prev = b.start[self.clip] + (self.phase - 1).clamp(min=0)
        now = b.start[self.clip] + self.phase
        disp = torch.zeros(len(now), 3)
        disp[:, :2] = b.pos[now, :2] - b.pos[prev, :2]
        self.anchor_yaw = self.anchor_yaw + yaw_rate * self.dt
        self.anchor_xy = self.anchor_xy + Q.quat_rotate(Q.yaw_quat(self.anchor_yaw), disp)[:, :2]

    @torch.no_grad()
    def act(self, obs, env) -> torch.Tensor:
        """[N] code indices for this step from the task's observation ``obs`` and robot state (``env``:
        a :class:`~quadinspect.tasks.navigation.NavigationEnv`); advances the teacher's clip phases."""
        return self.act_soft(obs, env)[0]

    @torch.no_grad()
    def act_soft(
        self, obs, env, temperature: float = 1.0, scale: LabelScale = "mean"
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(code indices [N], soft labels [N, K]): q_k ∝ exp(−‖z_e − e_k‖² / τ) with τ = ``temperature`` ×
        the batch's ``scale`` nearest-code distance (:func:`soft_labels`) — neighbouring codes that decode
        to nearly the same action share the label instead of one of them being "right"."""
        proprio = obs["proprio"]
        if self.cfg.follow_slope:
            grad = ground_gradient(env.sim.env_worlds, env.root_pos[:, :2].numpy(), Q.yaw_of(env.root_quat).numpy())
            self.slope = torch.from_numpy(grad).float()
        self.approach_cue(obs["command"])
        self.stall_cue(obs["command"])
        command = self.steer_command(obs["command"], env, obs["rays"] if "rays" in obs.keys() else None)
        override = self.obstacle_cues(env, command[:, 2])
        override = self.slope_cue(command[:, 2], override)
        ref = self.advance(command, proprio[:, 0], env.joint_pos, env.joint_vel, env.root_pos, env.root_quat, override)
        z_e = self.net.encode(proprio, ref)
        self.last_latent, self.last_reference = z_e, ref
        _, idx = self.net.quantize(z_e)
        return idx, soft_labels(z_e, self.net.codebook, temperature, scale)

    def approach_cue(self, command: torch.Tensor) -> None:
        """Cap the speed level at a walk where the target of ``command`` [N, 3] (heading frame, before any
        detour) is nearer than ``approach_walk_m``."""
        if self.cfg.approach_walk_m > 0:
            near = command[:, :2].norm(dim=-1) < self.cfg.approach_walk_m
            self.level = torch.where(near, self.level.clamp(max=WALK_LEVEL_MPS), self.level)

    def stall_cue(self, command: torch.Tensor) -> None:
        """Cap the speed level at a walk where the target of ``command`` [N, 3] (heading frame) came less
        than ``stall_walk_progress_m`` nearer over the last ``stall_walk_s`` (off at 0)."""
        if self.stall is None:
            return
        stalled = self.stall.update(command[:, :2].norm(dim=-1), self.age)
        self.age += 1
        self.level = torch.where(stalled, self.level.clamp(max=WALK_LEVEL_MPS), self.level)

    def slope_cue(self, speed: torch.Tensor, override: torch.Tensor | None) -> torch.Tensor | None:
        """Where the ground along the heading is steeper than ``slope_gait_deg`` (``follow_slope``'s
        gradient), ask for ``slope_gait``: the speed level capped at a walk or at ``slope_cap_mps``, the
        crawl nearest ``speed`` or the high step (an obstacle cue's clip stays). Returns the new ``override``."""
        c = self.cfg
        if c.slope_gait == "none" or not c.follow_slope:
            return override
        steep = self.slope.abs() > math.tan(math.radians(c.slope_gait_deg))
        cap = c.slope_cap_mps if c.slope_gait == "cap" else WALK_LEVEL_MPS
        self.level = torch.where(steep, self.level.clamp(max=cap), self.level)
        pool = self._slope_pool
        if not len(pool):
            return override
        clip = self._nearest_speed(pool, speed)
        out = torch.full_like(speed, -1, dtype=torch.long) if override is None else override
        return torch.where(steep & (out < 0), clip, out)

    def obstacle_cues(self, env, speed: torch.Tensor) -> torch.Tensor | None:
        """[N] the clip an obstacle ahead asks for, −1 where none does (None without any cue): the crawl
        under a low rail (:class:`~quadinspect.rl.overhead.OverheadCue`; of the library's crawls the one
        nearest the commanded speed ``speed`` [N], as for the forward gaits), the high step over a bar
        (:class:`~quadinspect.rl.overhead.StepOverCue`), the leap over a bar or a ditch
        (:class:`~quadinspect.rl.overhead.LeapCue`, before the high step). All cap the speed level at a
        walk, the crawl from ``crawl_slow_m`` before its zone on."""
        crawl = self._crawl and self.cfg.crawl_lookahead_m > 0
        if not crawl and self.step_over.lookahead_m <= 0 and self.leap.lookahead_m <= 0:
            return None
        worlds = env.sim.env_worlds
        xy, yaw = env.root_pos[:, :2].numpy(), Q.yaw_of(env.root_quat).numpy()
        out = torch.full((len(worlds),), -1, dtype=torch.long)
        slow = torch.zeros(len(worlds), dtype=torch.bool)
        if self.step_over.lookahead_m > 0:
            high = torch.from_numpy(self.step_over(worlds, xy, yaw))
            out[high], slow = self._high[0], slow | high
        if self.leap.lookahead_m > 0:
            leap = torch.from_numpy(self.leap(worlds, xy, yaw))
            clip = self._nearest_speed(self._leap_ids, speed)
            if self.timing is not None:
                clip = self._timed_leap(env, leap, clip, worlds, xy, yaw)
                leap = leap | (clip >= 0)  # a hop in the air lands before the walk takes over
            out, slow = torch.where(leap & (clip >= 0), clip, out), slow | leap
        if crawl:
            crouch = torch.from_numpy(self.overhead(worlds, xy, yaw))
            out, slow = torch.where(crouch, self._nearest_speed(self._crawl_ids, speed), out), slow | crouch
            if self.overhead_slow.lookahead_m > 0:
                slow |= torch.from_numpy(self.overhead_slow(worlds, xy, yaw))
        self.level = torch.where(slow, self.level.clamp(max=WALK_LEVEL_MPS), self.level)
        return out

    def _timed_leap(
        self, env, leap: torch.Tensor, clip: torch.Tensor, worlds: list, xy: np.ndarray, yaw: np.ndarray
    ) -> torch.Tensor:
        """[N] the leap clip each env with a hurdle ahead (``leap``) enters or keeps, −1 where it keeps
        walking until its take-off is clear (:class:`~quadinspect.rl.hurdle_timing.LeapTiming`); an env
        taking off now is marked fresh, so :meth:`advance` enters the clip at once at the frame checked.
        A leap whose hurdle is behind it keeps its clip until the clip's feet are all down (no switch to a
        walk in mid-air)."""
        out = torch.full_like(clip, -1)
        b = self.bank
        now = b.start[self.clip] + torch.minimum(self.phase, b.length[self.clip] - 1)
        airborne = ~(b.feet[now, :, 2] < b.foot_radius + 0.01).all(-1)
        leaping = self._is_leap[self.clip] & ~self.fresh & (leap | airborne)
        out[leaping] = self.clip[leaping]
        ids = (leap & ~leaping).nonzero().flatten()
        if len(ids):
            frames = self.matched_frame(ids, clip[ids], env.joint_pos, env.joint_vel)
            sub = [worlds[i] for i in ids.tolist()]
            ok, first = self.timing.clear(sub, xy[ids.numpy()], yaw[ids.numpy()], clip[ids], frames)
            go = ok | (first < self.cfg.leap_commit_m)
            out[ids[go]] = clip[ids[go]]
            self.fresh[ids[go]] = True
        return out

    def steer_command(self, command: torch.Tensor, env, rays: torch.Tensor | None = None) -> torch.Tensor:
        """``command`` with its target replaced by the detour's sub-goal (heading frame) where obstacles
        stand in the way (:class:`~quadinspect.rl.detour.DetourCue`, or with ``detour_from="rays"`` the
        :class:`~quadinspect.rl.gap.RayGapCue` of the observation's ``rays``); as it is without any."""
        if self.cfg.detour_from == "rays" and self.cfg.detour_lookahead_m > 0:
            if rays is None or rays.shape[-1] == 0:
                raise ValueError("teacher detour_from='rays' needs the ray sensor in the observation")
            if self.gap is None:
                r = env.cfg.sensors.rays
                self.gap = RayGapCue(
                    rays.shape[-1],
                    r.max_range_m,
                    self.cfg.gap_half_width_m,
                    self.cfg.gap_length_m,
                    self.cfg.detour_lookahead_m,
                )
            out = self.gap(rays, command)
            if self.cfg.gap_max_speed_mps > 0 and self.gap.blocked.numel():
                cap = self.gap.blocked
                self.level = torch.where(cap, self.level.clamp(max=self.cfg.gap_max_speed_mps), self.level)
            return out
        worlds = env.sim.env_worlds
        if self.cfg.detour_lookahead_m <= 0 or not any(w.obstacles for w in worlds):
            return command
        xy = env.root_pos[:, :2].double().numpy()
        goal = torch.from_numpy(self.detour(worlds, xy, env.target_xy.double().numpy()) - xy).float()
        yaw = Q.yaw_of(env.root_quat)
        c, s = torch.cos(yaw), torch.sin(yaw)
        out = command.clone()
        out[:, 0] = c * goal[:, 0] + s * goal[:, 1]
        out[:, 1] = -s * goal[:, 0] + c * goal[:, 1]
        return out

    @torch.no_grad()
    def advance(
        self,
        command: torch.Tensor,
        root_height: torch.Tensor,
        joint_pos: torch.Tensor,
        joint_vel: torch.Tensor,
        root_pos: torch.Tensor | None = None,
        root_quat: torch.Tensor | None = None,
        override: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Choose clips, match phases, and return this step's synthetic reference; phases advance by one.
        Anchored mode needs the robot's world ``root_pos`` and ``root_quat``; ``override`` [N] is an
        obstacle cue's clip or −1 (:meth:`desired_clip`)."""
        anchored = self.cfg.anchored and root_pos is not None and root_quat is not None
        if self.cfg.resync_every_step:
            self.fresh[:] = True
        want = self.desired_clip(command, self.level if self.cfg.accel_mps2 > 0 else None, override)
        min_dwell = max(1, round(self.cfg.min_dwell_s / self.dt))
        switch = self.fresh | ((want != self.clip) & (self.dwell >= min_dwell))
        end = self.phase + int(self.offsets.max()) + 2 >= self.bank.length[self.clip]
        switch |= end  # a clip ran out: re-enter it (or the wanted one) at the best-matching frame
        ids = switch.nonzero().flatten()
        if len(ids):
            self._match(ids, want[ids], joint_pos, joint_vel)
        if self.cfg.rematch_every_step:
            stay = (~switch).nonzero().flatten()
            if len(stay):
                dwell = self.dwell[stay].clone()
                self._match(stay, self.clip[stay], joint_pos, joint_vel)
                self.dwell[stay] = dwell
        self.fresh[:] = False
        spinning = self._spin[self.clip]
        self.level = torch.where(
            spinning, torch.full_like(self.level, WALK_LEVEL_MPS), self.level + self.cfg.accel_mps2 * self.dt
        )
        bearing = torch.atan2(command[:, 1], command[:, 0])
        steer = torch.clamp(self.cfg.steer_gain * bearing, -self.cfg.steer_max_rate, self.cfg.steer_max_rate)
        rate = torch.where(self._steered[self.clip], steer, torch.zeros_like(steer))
        if not anchored:
            ref = self.reference(root_height, rate)
            self.phase += 1
            self.dwell += 1
            return ref
        assert root_pos is not None and root_quat is not None
        lead = (self.anchor_xy - root_pos[:, :2]).norm(dim=-1)
        now = self.bank.start[self.clip] + self.phase
        err = Q.yaw_of(root_quat) - (self.bank.yaw[now] + self.anchor_yaw)
        err = torch.atan2(torch.sin(err), torch.cos(err)).abs()
        re = switch | (lead > self.cfg.max_lead_m) | (err > self.cfg.max_heading_error_rad)
        ids = re.nonzero().flatten()
        if len(ids):
            self._anchor(ids, root_pos, root_quat)
        ref = self.anchored_reference(root_pos, root_quat, root_height, rate)
        self.phase += 1
        self.dwell += 1
        self._advance_anchor(rate)
        return ref

    def next_joint_pos(self) -> torch.Tensor:
        """[N, 12] the current clips' joint angles one step ahead (after :meth:`advance`)."""
        b = self.bank
        return b.joint_pos[b.start[self.clip] + torch.minimum(self.phase, b.length[self.clip] - 1)]
