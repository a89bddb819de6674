"""User height maps as a site: ``.npy`` metres or 16-bit PNG, several files tiled along +x."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadinspect.errors import QuadinspectError
from quadinspect.fileio import save_image
from quadinspect.sim.config import SITE_FRICTION
from quadinspect.sim.world import Heightfield, World
from quadinspect.terrain.site import MAX_VERTICES, Site, SiteComponent
from quadinspect.validate import FLOAT32_MAX


def load_heightmap(path: Path, resolution: float, elevation_range: tuple[float, float] | None = None) -> np.ndarray:
    """Read a user height map as float64 metres, [ny, nx] with row i at y = i · resolution.

    ``.npy``: a 2D float array of heights in metres, row 0 at the site's lower (south, y = 0) edge; if
    ``elevation_range`` is given the map is rescaled so its min/max land on it.
    ``.png``: 16-bit greyscale (Pillow mode I;16); 0…65535 maps linearly onto ``elevation_range``
    (required). Image row 0 is the *top* (north) edge, as an image is viewed, so rows are flipped.
    8-bit images are refused: 256 levels cannot carry a terrain's elevation.
    """
    path = Path(path)
    if not resolution > 0:
        raise QuadinspectError(f"{path}: resolution must be > 0 m/pixel, got {resolution}")
    if elevation_range is not None and not elevation_range[1] > elevation_range[0]:
        raise QuadinspectError(f"{path}: elevation range must be (min, max) with max > min, got {elevation_range}")
    if not path.is_file():
        raise QuadinspectError(f"{path}: height map file not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            h = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as e:
            raise QuadinspectError(f"{path}: not a readable .npy array ({e})") from None
        if not np.issubdtype(h.dtype, np.floating):
            raise QuadinspectError(f"{path}: height map must hold float metres, got dtype {h.dtype}")
        h = np.asarray(h, dtype=np.float64)
    elif suffix == ".png":
        h = _load_png16(path, elevation_range)
    else:
        raise QuadinspectError(f"{path}: unsupported height map format {suffix!r}; use .npy (metres) or 16-bit .png")
    if h.ndim != 2:
        raise QuadinspectError(f"{path}: height map must be 2D [rows, cols], got shape {h.shape}")
    if min(h.shape) < 2:
        raise QuadinspectError(f"{path}: height map must be at least 2×2, got shape {h.shape}")
    if h.size > MAX_VERTICES:
        raise QuadinspectError(f"{path}: {h.shape[0]}×{h.shape[1]} height map exceeds {MAX_VERTICES:,} vertices")
    if not np.all(np.isfinite(h)):
        raise QuadinspectError(f"{path}: height map contains {int(np.sum(~np.isfinite(h)))} NaN/Inf values")
    if np.abs(h).max() > FLOAT32_MAX:
        raise QuadinspectError(f"{path}: heights beyond float32 range (±{FLOAT32_MAX:.3g} m); the site stores float32")
    if suffix == ".npy" and elevation_range is not None:
        span = float(h.max() - h.min())
        lo, hi = elevation_range
        h = np.full_like(h, lo) if span == 0 else lo + (h - h.min()) * ((hi - lo) / span)
    return h


def _load_png16(path: Path, elevation_range: tuple[float, float] | None) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            mode = im.mode
            arr = np.array(im)
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise QuadinspectError(f"{path}: not a readable PNG ({e})") from None
    if mode in ("L", "P", "1", "LA", "RGB", "RGBA", "PA"):
        raise QuadinspectError(
            f"{path}: PNG mode {mode} is {'8-bit' if mode != '1' else '1-bit'} ({arr.dtype}); elevation needs a "
            "16-bit greyscale PNG (mode I;16)"
        )
    if mode not in ("I;16", "I;16B", "I;16L", "I"):
        raise QuadinspectError(f"{path}: unsupported PNG mode {mode}; use 16-bit greyscale (I;16)")
    if mode == "I" and (arr.min() < 0 or arr.max() > 65535):
        raise QuadinspectError(f"{path}: PNG values outside 0…65535; use 16-bit greyscale (I;16)")
    if elevation_range is None:
        raise QuadinspectError(f"{path}: a PNG height map needs --elevation-range MIN MAX (metres for 0 and 65535)")
    lo, hi = elevation_range
    return lo + arr[::-1].astype(np.float64) * ((hi - lo) / 65535.0)


def save_png16(path: Path, heights: np.ndarray, elevation_range: tuple[float, float]) -> None:
    """Write heights (m, row 0 at y = 0) as a 16-bit PNG that :func:`load_heightmap` reads back."""
    from PIL import Image

    lo, hi = elevation_range
    q = np.round((np.clip(heights, lo, hi) - lo) / (hi - lo) * 65535.0).astype(np.uint16)
    save_image(Image.fromarray(q[::-1].copy()), path, format="PNG")


def site_from_heightmaps(
    paths: list[Path],
    *,
    resolution: float,
    elevation_range: tuple[float, float] | None = None,
    friction: float = SITE_FRICTION,
) -> Site:
    """A site from user height maps. Several files are tiles laid side by side along +x in the order
    given (each tile's first column one ``resolution`` east of the previous tile's last); all tiles must
    have the same number of rows. No components or obstacles are added: the terrain is used as given."""
    if not paths:
        raise QuadinspectError("site build: --heightmap needs at least one file")
    tiles = [load_heightmap(p, resolution, elevation_range) for p in paths]
    rows = {t.shape[0] for t in tiles}
    if len(rows) > 1:
        shapes = ", ".join(f"{p}: {t.shape}" for p, t in zip(paths, tiles, strict=True))
        raise QuadinspectError(
            f"height map tiles must have the same number of rows to sit side by side along x ({shapes})"
        )
    h = np.concatenate(tiles, axis=1).astype(np.float32).astype(np.float64)
    if h.size > MAX_VERTICES:
        raise QuadinspectError(f"site build: tiles together make {h.shape} vertices, over {MAX_VERTICES:,}")
    hf = Heightfield(heights=h, resolution=resolution, origin=(0.0, 0.0))
    sx, sy = hf.size
    world = World(heightfield=hf, friction=friction, bounds=(0.0, 0.0, sx, sy))
    names = [Path(p).name for p in paths]
    comp = SiteComponent(
        type="user_terrain",
        name=" + ".join(names),
        position=[sx / 2, sy / 2, float(h.mean())],
        extent=[0.0, 0.0, sx, sy],
    )
    config = {
        "heightmaps": [str(p) for p in paths],
        "resolution_m": resolution,
        "elevation_range_m": list(elevation_range) if elevation_range else None,
        "friction": friction,
        "tiles": "concatenated along +x in the order given",
    }
    return Site(world=world, components=[comp], seed=None, source=", ".join(names), config=config)
