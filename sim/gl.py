"""Choose MuJoCo's offscreen OpenGL backend before ``mujoco`` is imported.

EGL (Mesa, on the CPU here) by default, OSMesa when no EGL library can be loaded; a user's
own ``MUJOCO_GL`` wins. ``ensure_backend()`` checks that a context can really be made and
raises ``RenderBackendError`` naming the system packages to install otherwise.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

from pfmf.errors import RenderBackendError

PACKAGES_HINT = ("install Mesa's offscreen OpenGL: on Debian/Ubuntu "
                 "`apt-get install libegl1 libgl1 libgl1-mesa-dri` (EGL) or "
                 "`apt-get install libosmesa6` (OSMesa, then set MUJOCO_GL=osmesa)")


def _loadable(name: str) -> bool:
    path = ctypes.util.find_library(name)
    for candidate in (path, f"lib{name}.so.1", f"lib{name}.so"):
        if not candidate:
            continue
        try:
            ctypes.CDLL(candidate)
            return True
        except OSError:
            continue
    return False


def choose_backend() -> str:
    """The backend to use: ``MUJOCO_GL`` if set, else ``egl`` if libEGL loads, else
    ``osmesa`` if libOSMesa loads, else ``egl`` (``ensure_backend`` then explains)."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if _loadable("EGL"):
        return "egl"
    if _loadable("OSMesa"):
        return "osmesa"
    return "egl"


def ensure_backend() -> str:
    """Make and free a tiny offscreen context; returns the backend name, or raises
    RenderBackendError saying what to install."""
    backend = os.environ.get("MUJOCO_GL", "?")
    try:
        import mujoco

        ctx = mujoco.GLContext(8, 8)
        ctx.make_current()
        ctx.free()
    except Exception as exc:  # noqa: BLE001  (any failure means: no usable backend)
        raise RenderBackendError(
            f"no offscreen OpenGL context with MUJOCO_GL={backend} ({exc}); {PACKAGES_HINT}"
        ) from None
    return backend


if "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = choose_backend()
    if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
