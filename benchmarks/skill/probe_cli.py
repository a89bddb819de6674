"""The command line the skill probes share: ``--checkpoint --envs --seed --json``, JSON to stdout."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path


def run_probe(
    doc: str, probe: Callable[[argparse.Namespace], dict], extra: Callable[[argparse.ArgumentParser], None]
) -> None:
    """Parse the shared options plus the probe's own (``extra`` adds them), run ``probe`` and print its
    result as JSON (also written to ``--json FILE`` when given)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--checkpoint", default="", help="skill checkpoint; empty = the shipped skill")
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--json", default="")
    extra(ap)
    args = ap.parse_args()
    out = probe(args)
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
