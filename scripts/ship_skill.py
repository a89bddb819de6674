"""Ship a trained skill into the package: ``src/quadinspect/pretrained/skills/<name>/``.

    .venv/bin/python scripts/ship_skill.py cubes --checkpoint checkpoints/skill/cubes_rays/prior/prior.pt \
        --seed 2 --trials 200

Writes, next to each other: ``skill.pt`` (the network's weights only, with the primitive fingerprint,
task config and observation layout the loaders need), ``config.yaml`` (the run's resolved config),
``eval.json`` + figures from ``quadinspect eval skill NAME`` run on the shipped file (held-out scenario
seeds), ``onnx/`` from ``quadinspect export skill`` (parity-checked), and ``README.md`` with the
commands, the result and the training lineage (each warm start's run and its wall time, read from the
runs' ``progress.jsonl``). The folder is swapped in whole, so a failed step leaves the old one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import torch
import tyro
import yaml

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import save_npz, write_json, write_text
from quadinspect.policies.checkpoint import load_checkpoint
from quadinspect.policies.primitive import shipped_primitive_path
from quadinspect.policies.shipped_skills import SKILL_FILE, checkpoint_label, shipped_skills_dir
from quadinspect.report.skill import skill_figures
from quadinspect.rl.codebook_env import PRIMITIVE_KEY, SKILL_WEIGHT_KEYS
from quadinspect.rl.eval_skill import SkillEvalConfig, evaluate_skill
from quadinspect.rl.export_skill import export_skill
from quadinspect.tasks.navigation import NavigationConfig

REPO = Path(__file__).resolve().parents[1]
PAPER = {"holes": (74.3, 1.79), "hurdles": (90.2, 2.02), "rough": (81.7, 1.69), "cubes": (83.0, 2.36)}
"""Paper Table III per scenario: (success %, average speed m/s)."""
KEEP_KEYS = ("kind", "config", "obs_layout", PRIMITIVE_KEY, "iter", *SKILL_WEIGHT_KEYS)


@dataclass(kw_only=True)
class ShipConfig:
    checkpoint: Path
    """Skill checkpoint to ship (a prior's prior.pt, PPO's skill.pt or model_N.pt)."""
    trials: int = 200
    seed: int = 1
    """Evaluation seed (held-out scenario instances either way)."""
    command: str = ""
    """Training command to record in the README (default: rebuilt from the checkpoint's config)."""


def _lineage_note(trained_on: str | None) -> str:
    """How the shipped primitive relates to the one the skill was trained on (README wording)."""
    from quadinspect.policies.primitive import load_primitive

    prims = load_primitive().code_fingerprints()
    if trained_on == prims[0]:
        return " (the same)"
    return (
        f" (`{prims[0]}`, fine-tuned from it with its codebook frozen and its decoder anchored to it: "
        "`pretrained/primitive/README.md`)"
    )


def lineage(checkpoint: Path) -> list[dict]:
    """The checkpoint's chain of warm starts (``prior.init_checkpoint`` / ``ppo.init_checkpoint``), newest
    first: each link's run directory, iterations and wall seconds (None where its progress log is gone).
    A ``runs/`` path recorded at training time is looked up under ``checkpoints/`` where it was committed."""
    out, seen = [], set()
    path: Path | None = checkpoint
    while path is not None and path.resolve() not in seen:
        seen.add(path.resolve())
        d = load_checkpoint(path, ("config",))
        cfg = d["config"]
        stage = "ppo" if "actor_state_dict" in d else "prior"
        progress = path.parent / "progress.jsonl"
        if not progress.is_file():
            progress = path.parents[1] / "progress.jsonl"  # a checkpoints/model_N.pt inside the stage
        rows = [json.loads(r) for r in progress.read_text().splitlines()] if progress.is_file() else []
        last = rows[-1] if rows else {}
        if "iter" in d:  # a checkpoint taken before the run's end: the wall time up to its iteration
            last = next((r for r in rows if r.get("iter") == int(d["iter"])), last)
        out.append(
            {
                "checkpoint": str(_rel(path)),
                "stage": stage,
                "scenario": cfg["task"]["scenario"],
                "iterations": int(d.get("iter", last.get("iter", 0))),
                "wall_s": float(last["wall_s"]) if "wall_s" in last else None,
                "fingerprint": d.get(PRIMITIVE_KEY),
            }
        )
        init = (cfg.get(stage) or {}).get("init_checkpoint")
        path = _find(Path(init)) if init else None
    return out


def _find(path: Path) -> Path | None:
    """The recorded warm-start file inside this repository first: a path recorded as absolute on the
    training machine (``/somewhere/checkpoints/skill/...``) is looked up by its ``checkpoints/`` or
    ``runs/`` suffix, so the lineage reads the same in any clone."""
    parts = path.parts
    tails = [Path(*parts[i:]) for i, part in enumerate(parts) if part in ("checkpoints", "runs")]
    for tail in [*tails, path]:
        for p in (REPO / tail, REPO / str(tail).replace("runs/", "checkpoints/", 1)):
            if p.is_file():
                return p
    return path if path.is_file() else None


def _rel(path: Path) -> Path:
    try:
        return path.resolve().relative_to(REPO)
    except ValueError:
        return path


def _readme(name: str, src: dict, doc: dict, links: list[dict], onnx: dict, cfg: ShipConfig) -> str:
    known = [x["wall_s"] for x in links if x["wall_s"] is not None]
    rows = "\n".join(
        f"| {x['checkpoint']} | {x['stage']} | {x['scenario']} | {x['iterations']} | "
        + (f"{x['wall_s'] / 3600:.2f}" if x["wall_s"] is not None else "unknown")
        + " |"
        for x in links
    )
    eval_cmd = f"quadinspect eval skill {name} --trials {cfg.trials} --seed {cfg.seed} --out DIR"
    per_v = sorted(doc["per_trial"], key=lambda t: t["speed_cmd_mps"])
    half = len(per_v) // 2
    lo = sum(t["success"] for t in per_v[:half]) / max(1, half)
    hi = sum(t["success"] for t in per_v[half:]) / max(1, len(per_v) - half)
    paper = PAPER.get(name)
    target = (
        f"Issue target: success >= 95% at an average speed >= {paper[1]} m/s (paper: {paper[0]}% at {paper[1]} m/s); "
        + ("**met**." if doc["success_rate"] >= 0.95 and doc["avg_speed_mps"] >= paper[1] else "**not met**.")
        if paper
        else "Development skill (flat ground): no paper target."
    )
    return f"""# Shipped skill: {name}

{target}

- `skill.pt`: skill network (Sec. III.B) weights from `{_rel(cfg.checkpoint)}` ({src["stage"]},
  iteration {src["iterations"]}), trained on the primitive with fingerprint `{src["fingerprint"]}` and
  decoded through the shipped one{_lineage_note(src["fingerprint"])}. Load it with
  `quadinspect.policies.shipped_skills.shipped_skill_path("{name}")`; `quadinspect eval skill {name}`
  uses it when no `--checkpoint` is given.
- `config.yaml`: the run's resolved config. Trained with:

      {cfg.command}

- `eval.json` + figures: `{eval_cmd}` ({doc["trials"]} held-out scenario instances):
  **success {doc["success_rate"]:.1%}**, {doc["falls"]} falls, {doc["timeouts"]} time-outs, average
  speed of the successes {doc["avg_speed_mps"]:.2f} m/s for a mean command of {doc["speed_cmd_mps"]:.2f} m/s;
  success {lo:.0%} in the slower half of the speed commands, {hi:.0%} in the faster half.
- `onnx/`: `quadinspect export skill --checkpoint {_rel(cfg.checkpoint)} --out onnx` (the same weights;
  skill network + frozen decoder,
  LSTM state in/out; onnxruntime vs torch over {onnx.get("check", {}).get("steps", "?")} steps: logits
  rel. diff {onnx.get("check", {}).get("logits_max_rel_diff", float("nan")):.1e}, actions abs. diff
  {onnx.get("check", {}).get("actions_max_abs_diff", float("nan")):.1e}).

Training lineage (warm starts, newest first; wall time on the 2-core development machine, the
simulator and the update sharing both cores): **{sum(known) / 3600:.2f} h** in the links with a log.

| checkpoint | stage | scenario | iterations | wall h |
|---|---|---|---|---|
{rows}
"""


def ship(name: str, cfg: ShipConfig) -> Path:
    """Build the shipped folder of skill ``name`` from ``cfg.checkpoint``; returns the folder."""
    d = load_checkpoint(cfg.checkpoint, ("config", "obs_layout"))
    if not any(isinstance(d.get(k), dict) for k in SKILL_WEIGHT_KEYS):
        raise QuadinspectError(f"{cfg.checkpoint}: not a skill checkpoint (none of {list(SKILL_WEIGHT_KEYS)})")
    scenario = d["config"]["task"]["scenario"]
    if scenario != name:
        raise QuadinspectError(f"{cfg.checkpoint}: trained on {scenario!r}, not {name!r}")
    links = lineage(cfg.checkpoint)
    if not cfg.command:
        stage = links[0]["stage"]
        cfg = dataclasses.replace(
            cfg, command=f"quadinspect train skill {name} --stage {stage} (resolved values in config.yaml)"
        )
    dest = shipped_skills_dir() / name
    stage_dir = dest.with_name(f".{name}.staging")
    shutil.rmtree(stage_dir, ignore_errors=True)
    stage_dir.mkdir(parents=True)
    try:
        torch.save({k: d[k] for k in KEEP_KEYS if k in d}, stage_dir / SKILL_FILE)
        write_text(stage_dir / "config.yaml", yaml.safe_dump(d["config"], sort_keys=False))
        ev = SkillEvalConfig(trials=cfg.trials, seed=cfg.seed)
        doc, raw = evaluate_skill(NavigationConfig(scenario=name), ev, stage_dir / SKILL_FILE, None, "skill")
        doc["checkpoint"] = checkpoint_label(name, None)
        write_json(stage_dir / "eval.json", doc)
        save_npz(stage_dir / "eval_raw.npz", compressed=True, **raw)
        skill_figures(stage_dir)
        # from the source checkpoint (same weights), so the ONNX metadata names where they came from, and
        # through the shipped primitive, as evaluated (the checkpoint may record a run folder's copy of it)
        with contextlib.chdir(REPO):  # so the metadata records the checkpoint relative to the repository
            onnx = export_skill(Path(_rel(cfg.checkpoint)), stage_dir / "onnx", shipped_primitive_path())
        write_text(stage_dir / "README.md", _readme(name, links[0], doc, links, onnx, cfg))
    except BaseException:
        shutil.rmtree(stage_dir, ignore_errors=True)
        raise
    old = dest.with_name(f".{name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        dest.rename(old)
    stage_dir.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest


def main(
    name: Annotated[Literal["flat", "holes", "hurdles", "rough", "cubes"], tyro.conf.Positional],
    cfg: Annotated[ShipConfig, tyro.conf.arg(name="")],
) -> int:
    """Ship a skill checkpoint into src/quadinspect/pretrained/skills/NAME/ (weights, config, eval, ONNX)."""
    try:
        dest = ship(name, cfg)
    except QuadinspectError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print((dest / "README.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(tyro.cli(main))
