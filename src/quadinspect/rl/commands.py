"""Command-line entry points of the learning stages (wired in :mod:`quadinspect.cli`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated, Literal

import tyro

from quadinspect.fileio import ensure_dir, save_npz, staged_dir
from quadinspect.rl.eval_skill import SkillEvalConfig
from quadinspect.rl.evaluate import EvalConfig
from quadinspect.rl.primitive import PrimitiveTrainConfig
from quadinspect.rl.skill import SkillTrainConfig


def train_primitive_command(
    cfg: Annotated[PrimitiveTrainConfig, tyro.conf.arg(name="")],
    resume: bool = False,
) -> int:
    """Train the primitive level (teacher PPO, then DAgger into the VQ-VAE); resumable with --resume.

    Args:
        cfg: Training configuration; every field is a flag (e.g. --task.num-envs 256).
        resume: Continue from the newest checkpoint in the run directory.
    """
    from quadinspect.rl.primitive import train_primitive

    summary = train_primitive(cfg, resume=resume)
    print(json.dumps(summary, indent=1))
    return 0


def eval_primitive_command(
    out: Path,
    checkpoint: Path | None = None,
    clip: tuple[Path, ...] = (),
    cfg: Annotated[EvalConfig, tyro.conf.arg(name="")] = EvalConfig(),  # noqa: B008 - tyro reads the default
    progress: tuple[Path, ...] = (),
    teacher: Path | None = None,
) -> int:
    """Evaluate a primitive on every library clip (or on --clip files): eval.json + figures.

    Args:
        out: Output directory (eval.json, eval_raw.npz, PNG figures).
        checkpoint: Primitive checkpoint (default: the shipped primitive).
        clip: Evaluate these clip files (.npz, Go2) instead of the library.
        cfg: Evaluation settings.
        progress: Training progress.jsonl files to draw learning curves from (default: the run's own,
            found next to the checkpoint, or the shipped curves).
        teacher: Evaluate this PPO imitation teacher (``teacher.pt`` or ``model_<iter>.pt`` of a primitive
            run's teacher stage) instead of a primitive, on the same episodes: what a specialist tracks
            before it is distilled. No codes, so no codebook or t-SNE figure.
    """
    from quadinspect.errors import QuadinspectError
    from quadinspect.policies.primitive import load_vqvae, shipped_primitive_path
    from quadinspect.report.primitive import primitive_figures
    from quadinspect.rl.evaluate import evaluate, vqvae_policy, write_json

    _check_out_dir(out)
    for p in progress:  # before the (long) evaluation, not silently skipped in the figure afterwards
        from quadinspect.report.primitive import read_progress

        if not p.is_file():
            raise QuadinspectError(f"--progress {p}: not a progress.jsonl file")
        try:
            rows = read_progress(p)
        except QuadinspectError as e:
            raise QuadinspectError(f"--progress {e}") from None
        if not rows:
            raise QuadinspectError(f"--progress {p}: holds no progress rows")
    if teacher is not None:
        if checkpoint is not None:
            raise QuadinspectError("give --checkpoint (a primitive) or --teacher (a PPO teacher), not both")
        policy, task = _teacher_for_eval(teacher)
        ckpt, num_codes, label = teacher, 0, str(teacher)  # no codebook
    else:
        net, meta = load_vqvae(checkpoint)
        ckpt = Path(checkpoint) if checkpoint else shipped_primitive_path()
        policy, task, num_codes = vqvae_policy(net), _imitation_config(meta["task"]), net.cfg.num_codes
        label = str(checkpoint) if checkpoint else "shipped: quadinspect/pretrained/primitive/primitive.pt"
    found = _progress_files(ckpt, progress)
    doc, raw = evaluate(policy, task, cfg, tuple(str(c) for c in clip), num_codes)
    doc["checkpoint"] = label
    doc["policy"] = "teacher" if teacher is not None else "primitive"
    doc["config"] = dataclasses.asdict(cfg)
    # eval.json, eval_raw.npz and the figures drawn from them change together (fresh folder, swapped in).
    with staged_dir(out, "--out") as stage:
        write_json(stage / "eval.json", doc)
        save_npz(stage / "eval_raw.npz", compressed=True, **raw)
        figs = primitive_figures(stage, found, tsne=cfg.tsne and teacher is None, codebook=teacher is None)
    _print_eval(doc)
    print(f"wrote {out / 'eval.json'} and {len(figs)} figures")
    return 0


def _teacher_for_eval(path: Path):
    """(policy, task config) of a PPO imitation teacher checkpoint, from the run config it records."""
    from quadinspect.config_keys import flat_config_from_record
    from quadinspect.errors import QuadinspectError
    from quadinspect.policies.checkpoint import load_checkpoint
    from quadinspect.rl.evaluate import teacher_policy
    from quadinspect.rl.primitive_config import PPOConfig

    d = load_checkpoint(path, ("actor_state_dict",))
    run = d.get("config")
    if not isinstance(run, dict) or not isinstance(run.get("task"), dict) or not isinstance(run.get("ppo"), dict):
        raise QuadinspectError(f"--teacher {path}: records no run config (task, ppo); not a primitive run's teacher")
    ppo = flat_config_from_record(PPOConfig, run["ppo"], drop_unknown=True)
    return teacher_policy(path, ppo), _imitation_config(run["task"])


def _check_out_dir(out: Path) -> None:
    """Fail before the (long) evaluation when OUT cannot become a directory."""
    from quadinspect.errors import QuadinspectError

    if out.exists() and not out.is_dir():
        raise QuadinspectError(f"--out {out}: exists and is not a directory")
    ensure_dir(out.parent, "--out")


def _imitation_config(d: dict):
    """The ImitationConfig a checkpoint's task record describes, for an evaluation: its own fields (old
    names upgraded, lists back to tuples), its reward weights, the primitive level's simulator and no
    clip selection (the evaluation names its clips)."""
    from quadinspect.config_keys import flat_config_from_record
    from quadinspect.sim.config import primitive_sim_config
    from quadinspect.tasks.imitation import ImitationConfig, RewardWeights

    flat = {k: v for k, v in d.items() if k not in ("rewards", "sim")}  # the nested configs, rebuilt below
    cfg = flat_config_from_record(ImitationConfig, flat, drop_unknown=True)
    rewards = flat_config_from_record(RewardWeights, d["rewards"]) if "rewards" in d else cfg.rewards
    return dataclasses.replace(cfg, rewards=rewards, sim=primitive_sim_config(), clips=(), clip_files=(), library="")


def _progress_files(ckpt: Path, given: tuple[Path, ...]) -> dict[str, Path]:
    if given:
        # named by their folder (…/teacher/progress.jsonl), else by their own name: two files of one
        # folder (progress_teacher.jsonl, progress_student.jsonl) must not overwrite each other's curve
        names = [p.parent.name if p.stem == "progress" and p.parent.name else p.stem for p in given]
        return {n if names.count(n) == 1 else f"{n}{i}": p for i, (n, p) in enumerate(zip(names, given, strict=True))}
    for root in (ckpt.parent.parent, ckpt.parent):  # runs/primitive/X/student/student.pt or pretrained/
        files = {s: root / s / "progress.jsonl" for s in ("teacher", "student")}
        files = {s: p for s, p in files.items() if p.is_file()}
        if files:
            return files
        shipped = {s: root / f"progress_{s}.jsonl" for s in ("teacher", "student")}
        shipped = {s: p for s, p in shipped.items() if p.is_file()}
        if shipped:
            return shipped
    return {}


def _print_eval(doc: dict) -> None:
    print(
        f"{'clip':20s} {'gait':9s} {'success':>7s} {'compl':>6s} {'fall':>5s} {'joint':>6s} {'root':>6s} "
        f"{'toe':>6s} {'v/ref':>11s} {'yaw/ref':>11s} {'flight':>6s}"
    )
    for name, c in doc["clips"].items():
        print(
            f"{name:20s} {c['gait']:9s} {c['success_rate']:7.2f} {c['completion']:6.3f} {c['fall_rate']:5.2f} "
            f"{c['joint_error_rad']:6.3f} {c['root_pos_error_m']:6.3f} {c['toe_error_m']:6.3f} "
            f"{c['speed_mps']:5.2f}/{c['ref_speed_mps']:5.2f} {c['yaw_rate_radps']:5.2f}/{c['ref_yaw_rate_radps']:5.2f}"
            f" {c['flight_fraction']:6.3f}"
        )
    print(f"codes in use: {doc['codes_in_use']}  summary: {json.dumps(doc['summary'])}")


def train_skill_command(
    scenario: Annotated[Literal["flat", "holes", "hurdles", "rough", "cubes"], tyro.conf.Positional],
    cfg: Annotated[SkillTrainConfig, tyro.conf.arg(name="")],
    resume: bool = False,
) -> int:
    """Train a skill in a scenario: DAgger prior from the motion-matching teacher, then PPO.

    Args:
        scenario: Scenario family to train in.
        cfg: Training configuration; every field is a flag (e.g. --task.num-envs 256).
        resume: Continue from the newest checkpoint in the run directory.
    """
    from quadinspect.rl.skill import train_skill

    cfg.task.scenario = scenario
    print(json.dumps(train_skill(cfg, resume=resume), indent=1))
    return 0


def eval_skill_command(
    scenario: Annotated[Literal["flat", "holes", "hurdles", "rough", "cubes"], tyro.conf.Positional],
    out: Path,
    checkpoint: Path | None = None,
    policy: Literal["skill", "prior", "average", "teacher"] = "skill",
    primitive: Path | None = None,
    cfg: Annotated[SkillEvalConfig, tyro.conf.arg(name="")] = SkillEvalConfig(),  # noqa: B008 - tyro reads the default
) -> int:
    """Evaluate a skill on held-out scenario instances: eval.json + figures (Table III, Figs. 11–12).

    Args:
        scenario: Scenario family.
        out: Output directory.
        checkpoint: skill.pt (policy skill) or prior.pt / model_N.pt (policy prior or average); not
            needed for the teacher.
            Default with policy skill: the skill shipped for this scenario (quadinspect/pretrained/skills/).
        policy: The trained skill, its DAgger prior, the Polyak average of that prior (where its run kept
            one, --prior.ema-decay), or the blind motion-matching teacher as a baseline.
        primitive: Frozen primitive the skill decodes through (default: the shipped one).
        cfg: Evaluation settings.
    """
    from quadinspect.policies.shipped_skills import checkpoint_label
    from quadinspect.report.skill import skill_figures
    from quadinspect.rl.eval_skill import evaluate_skill
    from quadinspect.rl.evaluate import write_json
    from quadinspect.tasks.navigation import NavigationConfig

    _check_out_dir(out)
    doc, raw = evaluate_skill(
        NavigationConfig(scenario=scenario), cfg, checkpoint, str(primitive) if primitive else None, policy
    )
    doc["checkpoint"] = checkpoint_label(scenario, checkpoint, policy)
    with staged_dir(out, "--out") as stage:
        write_json(stage / "eval.json", doc)
        save_npz(stage / "eval_raw.npz", compressed=True, **raw)
        figs = skill_figures(stage)
    print(
        f"{scenario} ({policy}): success {doc['success_rate']:.3f} over {doc['trials']} trials, avg speed"
        f" {doc['avg_speed_mps']:.2f} m/s (command {doc['speed_cmd_mps']:.2f}), falls {doc['falls']}"
        f" ({doc['off_course']} off the course), timeouts {doc['timeouts']}, {doc['codes_in_use']} codes;"
        f" wrote {out / 'eval.json'} + {len(figs)} figures"
    )
    return 0
