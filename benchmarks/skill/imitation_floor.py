"""Why does DAgger's cross-entropy stop at ≈ 4.4 nats? What the student cannot see of the teacher.

    .venv/bin/python benchmarks/skill/imitation_floor.py [--checkpoint FILE] [--envs 64] [--seed 3]
        [--scenario holes] [--steps 1500] [--json FILE]

The teacher (the holes runs' settings) drives every env; the skill network (the shipped one of
``--scenario`` by default) follows on the same observations, as on a teacher-driven DAgger turn. Each
step records the student's cross-entropy to the teacher's soft label (the DAgger loss), the label's
own entropy (the least that loss can be), the student's entropy and whether its argmax is the
teacher's code, with the teacher's hidden state: its clip kind, the time since it last matched its
clip phase (a clip switch), and the lead of its reference (metres and heading from the robot); and,
decoded by the primitive, how far the student's code's action lies from the teacher's.

Then the steps are split by env (three quarters to fit, a quarter held out) and a small MLP head is
fitted to correct the student's logits (logits + head(x), cross-entropy to the soft labels) from
(a) what the student already sees (proprioception and command), and
(b) the same plus the teacher's hidden state (clip one-hot, phase, lead, heading error, speed level).
The held-out loss of (b) below (a) is information the labels carry that the student never observes; a
loss of (a) well below the student's own means it under-fits what it does see.
"""

from __future__ import annotations

import argparse

import torch
import torch.nn.functional as F
from probe_cli import probe_policies, run_probe, teacher_step

from quadinspect.policies.primitive import load_primitive
from quadinspect.rl.codebook_env import CodebookEnv
from quadinspect.tasks import quat as Q
from quadinspect.tasks.navigation import NavigationConfig, NavigationEnv

SINCE_BINS_S = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 1e9)
"""Edges of the time-since-phase-match bins (s)."""
LEAD_BINS_M = (0.0, 0.05, 0.1, 0.2, 0.35, 1e9)
"""Edges of the reference-lead bins (m)."""


def _entropy(p: torch.Tensor) -> torch.Tensor:
    return -(p * p.clamp(min=1e-12).log()).sum(-1)


def collect(args: argparse.Namespace) -> dict[str, torch.Tensor]:
    """Teacher-driven steps of all envs: student logits, soft labels, teacher codes, the student's
    proprioception + command, and the teacher's hidden state."""
    torch.set_num_threads(1)
    n = args.envs
    task = NavigationConfig(scenario=args.scenario, num_envs=n, seed=args.seed, world_refresh_prob=1.0)
    env = CodebookEnv(NavigationEnv(task), load_primitive(None))
    rec: dict[str, list[torch.Tensor]] = {
        k: [] for k in ("logits", "soft", "label", "seen", "hidden", "since", "lead", "kind", "env")
    }
    try:
        e, obs = env.env, env.get_observations()
        model, teacher = probe_policies(env, obs, args.checkpoint, args.scenario)
        b = teacher.bank
        kinds = sorted(set(b.category))
        kind_of = torch.tensor([kinds.index(c) for c in b.category])
        n_clips = len(b.names)
        since = torch.zeros(n)
        with torch.inference_mode():
            for _ in range(args.steps):
                logits = model.logits(obs)
                label, soft = teacher.act_soft(obs, e, 0.1)  # advances the teacher (phase, anchor) by one step
                since = torch.where(teacher.dwell == 1, 0.0, since + e.dt)
                lead_w = teacher.anchor_xy - e.root_pos[:, :2]
                yaw = Q.yaw_of(e.root_quat)
                c, s = torch.cos(yaw), torch.sin(yaw)
                lead = torch.stack([c * lead_w[:, 0] + s * lead_w[:, 1], -s * lead_w[:, 0] + c * lead_w[:, 1]], -1)
                now = b.start[teacher.clip] + teacher.phase
                err = yaw - (b.yaw[now] + teacher.anchor_yaw)
                err = torch.atan2(torch.sin(err), torch.cos(err))
                frac = teacher.phase.float() / b.length[teacher.clip].float()
                hidden = torch.cat(
                    [
                        F.one_hot(teacher.clip, n_clips).float(),
                        torch.stack([torch.sin(6.2832 * frac), torch.cos(6.2832 * frac), frac], -1),
                        lead,
                        torch.stack([err, teacher.level, since.clamp(max=2.0)], -1),
                    ],
                    -1,
                )
                rec["logits"].append(logits.clone())
                rec["soft"].append(soft.clone())
                rec["label"].append(label.clone())
                rec["seen"].append(torch.cat([obs["proprio"], obs["command"]], -1).clone())
                rec["hidden"].append(hidden)
                rec["since"].append(since.clone())
                rec["lead"].append(lead.norm(dim=-1))
                rec["kind"].append(kind_of[teacher.clip])
                rec["env"].append(torch.arange(n))
                obs = teacher_step(env, label, model, teacher)
    finally:
        env.close()
    out = {k: torch.cat(v) for k, v in rec.items()}
    out["kinds"] = kinds  # type: ignore[assignment]
    return out


def _means(cols: dict[str, torch.Tensor], m: torch.Tensor) -> dict[str, float]:
    return {k: round(float(v[m].mean()), 3) for k, v in cols.items()}


def _binned(x: torch.Tensor, edges: tuple[float, ...], cols: dict[str, torch.Tensor]) -> list[dict]:
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (x >= lo) & (x < hi)
        if m.any():
            rows.append(
                {
                    "from": lo,
                    "to": hi,
                    "steps": int(m.sum()),
                    **{k: round(float(v[m].mean()), 3) for k, v in cols.items()},
                }
            )
    return rows


def action_distances(d: dict[str, torch.Tensor], seed: int, samples: int = 4000) -> dict[str, float]:
    """Median distance (decoder action units) from the teacher's code's decoded action to that of the
    student's argmax, of the label's second most likely code and of a random code, on ``samples`` steps."""
    prim = load_primitive(None)
    g = torch.Generator().manual_seed(seed)
    idx = torch.randperm(len(d["label"]), generator=g)[:samples]
    proprio = d["seen"][idx, : prim.proprio_dim]
    teacher = prim.decode(d["label"][idx], proprio)
    codes = {
        "student_argmax": d["logits"][idx].argmax(-1),
        "label_second_code": d["soft"][idx].topk(2, -1).indices[:, 1],
        "random_code": torch.randint(0, d["soft"].shape[1], (len(idx),), generator=g),
    }
    out = {"teacher_action_norm": round(float(teacher.norm(dim=-1).median()), 3)}
    for k, c in codes.items():
        out[k] = round(float((prim.decode(c, proprio) - teacher).norm(dim=-1).median()), 3)
    return out


def fit_head(x: torch.Tensor, logits: torch.Tensor, soft: torch.Tensor, train: torch.Tensor, epochs: int) -> float:
    """Held-out cross-entropy of logits + MLP(x) fitted on the ``train`` rows (inputs standardised)."""
    torch.manual_seed(0)
    mu, sd = x[train].mean(0), x[train].std(0).clamp(min=1e-3)
    x = (x - mu) / sd
    head = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 256), torch.nn.ELU(), torch.nn.Linear(256, logits.shape[1]))
    torch.nn.init.zeros_(head[2].weight)
    torch.nn.init.zeros_(head[2].bias)
    opt = torch.optim.Adam(head.parameters(), lr=1e-3)
    idx = train.nonzero().flatten()
    for _ in range(epochs):
        for chunk in idx[torch.randperm(len(idx))].split(1024):
            loss = F.cross_entropy(logits[chunk] + head(x[chunk]), soft[chunk])
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        test = ~train
        return float(F.cross_entropy(logits[test] + head(x[test]), soft[test]))


def probe(args: argparse.Namespace) -> dict:
    """Collect, bin, fit the two heads; returns the summary (see the module docstring)."""
    d = collect(args)
    p = torch.softmax(d["logits"], -1)
    ce = -(d["soft"] * torch.log_softmax(d["logits"], -1)).sum(-1)
    cols = {
        "cross_entropy": ce,
        "label_entropy": _entropy(d["soft"]),
        "student_entropy": _entropy(p),
        "agreement": (d["logits"].argmax(-1) == d["label"]).float(),
    }
    kinds = d.pop("kinds")
    by_kind = []
    for i, k in enumerate(kinds):
        m = d["kind"] == i
        if m.any():
            by_kind.append(
                {"kind": k, "steps": int(m.sum()), **{c: round(float(v[m].mean()), 3) for c, v in cols.items()}}
            )
    actions = action_distances(d, args.seed)
    torch.set_num_threads(2)
    train = d["env"] % 4 != 0
    test = ~train
    seen = d["seen"]
    both = torch.cat([seen, d["hidden"]], -1)
    return {
        "scenario": args.scenario,
        "checkpoint": args.checkpoint or "shipped",
        "envs": args.envs,
        "steps": args.steps,
        "seed": args.seed,
        "overall": {c: round(float(v.mean()), 3) for c, v in cols.items()},
        "by_time_since_phase_match_s": _binned(d["since"], SINCE_BINS_S, cols),
        "by_reference_lead_m": _binned(d["lead"], LEAD_BINS_M, cols),
        "by_clip_kind": by_kind,
        "action_distance_to_teacher_median": actions,
        "held_out_cross_entropy": {
            "student": round(float(ce[test].mean()), 3),
            "label_entropy": round(float(cols["label_entropy"][test].mean()), 3),
            "head_on_seen": round(fit_head(seen, d["logits"], d["soft"], train, args.epochs), 3),
            "head_on_seen_and_teacher_state": round(fit_head(both, d["logits"], d["soft"], train, args.epochs), 3),
        },
    }


def _extra(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", default="holes")
    ap.add_argument("--steps", type=int, default=1500, help="policy steps per env (10 ms each)")
    ap.add_argument("--epochs", type=int, default=8, help="passes of the head fits")


if __name__ == "__main__":
    run_probe(__doc__, probe, _extra)
