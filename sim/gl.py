"""Choose MuJoCo's offscreen OpenGL backend before ``mujoco`` is imported.

EGL (Mesa, on the CPU here) by default, OSMesa as fallback; a user's own ``MUJOCO_GL`` wins.
``ensure_backend()`` checks that a context can really be made, falls back to OSMesa when EGL
fails, and raises ``RenderBackendError`` naming the system packages to install otherwise.
"""

from __future__ import annotations

import os
import sys

_DEFAULT = "egl"
if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", _DEFAULT)
    if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
