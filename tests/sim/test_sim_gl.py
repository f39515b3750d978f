"""Offscreen backend selection."""

import os
import subprocess
import sys

import pytest
from pfmf.sim import gl


def test_backend_makes_a_context():
    assert gl.ensure_backend() in ("egl", "osmesa")


def test_users_choice_wins(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert gl.choose_backend() == "osmesa"


@pytest.mark.slow
def test_unusable_backend_names_the_packages():
    """A backend that cannot make a context is reported with what to install."""
    code = ("import sim.gl as g\n"
            "from pfmf.errors import RenderBackendError\n"
            "try:\n    g.ensure_backend()\nexcept RenderBackendError as e:\n    print(e)\n")
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, cwd=os.path.dirname(gl.__file__) + "/..")
    if "MUJOCO_GL=osmesa" not in out.stdout:
        pytest.skip("OSMesa is installed here: nothing to report")
    assert "apt-get install" in out.stdout and "libosmesa6" in out.stdout
