"""The skills shipped inside the package: ``quadinspect/pretrained/skills/<name>/skill.pt``.

Each folder holds the skill network's weights (``skill.pt``: a PPO ``actor_state_dict`` or a DAgger
prior's ``student_state_dict``, with the fingerprint of the primitive it decodes through), the resolved
training ``config.yaml``, the held-out ``eval.json`` with its figures, the ONNX export and a README
with the commands that produced them (``scripts/ship_skill.py`` writes the folder). Commands that take
a skill checkpoint (``eval skill``, ``export skill``, ``inspect --controller go2-skill``) fall back to
the shipped one when none is given.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from quadinspect.errors import QuadinspectError

SKILL_FILE = "skill.pt"
MISSION_SKILL = "flat"
"""The shipped skill the ``go2-skill`` mission controller drives when no ``--model`` is given."""


def shipped_skills_dir() -> Path:
    """Folder of the shipped skills inside the installed package."""
    return Path(str(importlib.resources.files("quadinspect").joinpath("pretrained", "skills")))


def shipped_skills() -> list[str]:
    """Names of the skills shipped with the package (those whose folder holds a ``skill.pt``), sorted."""
    root = shipped_skills_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / SKILL_FILE).is_file())


def shipped_skill_path(name: str) -> Path:
    """``skill.pt`` of the shipped skill ``name``; a clear error naming the shipped ones when it is not."""
    path = shipped_skills_dir() / name / SKILL_FILE
    if not path.is_file():
        have = ", ".join(shipped_skills()) or "none"
        raise QuadinspectError(
            f"no shipped skill {name!r} (shipped: {have}); pass a skill checkpoint, e.g. one of "
            f"'quadinspect train skill {name}'"
        )
    return path


def checkpoint_label(name: str, checkpoint: Path | None, policy: str = "skill") -> str | None:
    """What an output records as its checkpoint: the given file, else (for a network, not the teacher)
    the shipped skill ``name``, named the same on every machine."""
    if checkpoint is not None:
        return str(checkpoint)
    return f"shipped: quadinspect/pretrained/skills/{name}/{SKILL_FILE}" if policy != "teacher" else None


__all__ = [
    "MISSION_SKILL",
    "SKILL_FILE",
    "checkpoint_label",
    "shipped_skill_path",
    "shipped_skills",
    "shipped_skills_dir",
]
