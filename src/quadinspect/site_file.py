"""The site files' names and the one reader of ``site.json`` (plain JSON, no simulator, so the planner
and the report read sites with it too). The full record, with its world, is
:class:`quadinspect.terrain.site.Site`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from quadinspect.errors import QuadinspectError

SITE_FILE = "site.json"
HEIGHTMAP_FILE = "heightmap.npy"


def site_json_path(site: Path) -> Path:
    """``site`` may be the site directory (the usual case) or its site.json itself."""
    site = Path(site)
    return site / SITE_FILE if site.is_dir() or site.suffix != ".json" else site


def read_site_json(path: Path) -> dict[str, Any]:
    """The metadata of ``site.json`` at ``path`` (a file or its site directory), as a dict."""
    path = site_json_path(path)
    try:
        meta = json.loads(path.read_text(), parse_constant=_no_constant)
    except FileNotFoundError:
        raise QuadinspectError(f"{path}: site file not found (run 'quadinspect site build' first)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise QuadinspectError(f"{path}: cannot read site file ({e})") from None
    except json.JSONDecodeError as e:
        raise QuadinspectError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    except ValueError as e:  # a NaN/Infinity constant
        raise QuadinspectError(f"{path}: {e}") from None
    if not isinstance(meta, dict):
        raise QuadinspectError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    return meta


def heightmap_path(site_json: Path, meta: dict[str, Any]) -> Path:
    """The height map a site.json names (``heightmap_file``, default ``heightmap.npy``)."""
    return Path(site_json).parent / str(meta.get("heightmap_file", HEIGHTMAP_FILE))


def _no_constant(name: str) -> float:
    raise ValueError(f"non-standard JSON number {name}")
