"""Headless offscreen rendering of a MuJoCo model, for ``quadinspect play primitive``.

The renderer makes its own GL context with EGL (Mesa's software EGL works without a GPU; Debian
packages ``libegl1 libegl-mesa0 libgl1-mesa-dri``, see ``scripts/setup.sh``), falling back to OSMesa
(``libosmesa6``). ``MUJOCO_GL=egl|osmesa`` picks one.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from quadinspect.errors import QuadinspectError

BACKENDS: tuple[str, ...] = ("egl", "osmesa")


def _context_class(backend: str):
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise QuadinspectError(f"MUJOCO_GL={backend!r}: offscreen rendering needs 'egl' or 'osmesa'")
    return GLContext


def open_gl_context(width: int, height: int) -> tuple[Any, str]:
    """A current offscreen GL context and its backend: ``$MUJOCO_GL`` if set, else EGL, else OSMesa."""
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = (wanted,) if wanted in BACKENDS else BACKENDS
    errors = []
    for backend in order:
        try:
            ctx = _context_class(backend)(width, height)
            ctx.make_current()
            return ctx, backend
        except Exception as e:  # ImportError, OSError, EGL/OSMesa errors: try the next backend
            errors.append(f"{backend}: {type(e).__name__}: {e}".splitlines()[0])
    raise QuadinspectError(
        "no headless OpenGL backend works (" + "; ".join(errors) + "); install Debian's "
        "libegl1 libegl-mesa0 libgl1-mesa-dri (scripts/setup.sh), or libosmesa6 and run with MUJOCO_GL=osmesa "
        "(one process cannot switch from EGL to OSMesa once OpenGL is loaded)"
    )


def gl_available() -> str | None:
    """The backend that can render here (a 16×16 probe), or None."""
    try:
        ctx, backend = open_gl_context(16, 16)
    except QuadinspectError:
        return None
    ctx.free()
    return backend


class OffscreenRenderer:
    """MuJoCo's offscreen renderer on a context from :func:`open_gl_context` (so the backend does not
    depend on ``MUJOCO_GL`` having been set before ``mujoco`` was first imported)."""

    def __init__(self, model, width: int, height: int):
        import mujoco

        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self.ctx, self.backend = open_gl_context(width, height)
        self.model, self.width, self.height = model, width, height
        self.con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.scene = mujoco.MjvScene(model, maxgeom=2000)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 1  # robot geoms live in group 3, hidden by default
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, data) -> np.ndarray:
        """RGB frame ``[H, W, 3]`` uint8 of ``data`` seen from :attr:`camera`."""
        import mujoco

        self.ctx.make_current()
        mujoco.mjv_updateScene(
            self.model, data, self.option, mujoco.MjvPerturb(), self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene
        )
        mujoco.mjr_render(self.rect, self.scene, self.con)
        mujoco.mjr_readPixels(self._buf, None, self.rect, self.con)
        return np.flipud(self._buf).copy()

    def close(self) -> None:
        """Free the GL resources (safe to call twice)."""
        if self.ctx is not None:
            self.ctx.make_current()
            self.con.free()
            self.ctx.free()
            self.ctx = None
