"""The simulator: SceneSpec/world description -> MuJoCo model (MjSpec), physics settling,
run-time lighting, and the TOF + twin-CCD SensorRig that renders Frames.

Import ``sim.gl`` (done here) before MuJoCo so the offscreen backend is chosen first.
"""

from pfmf.sim import gl as _gl  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
