import pfmf.sim.gl  # noqa: F401  (offscreen backend before MuJoCo)
import pytest


@pytest.fixture(scope="module")
def calib():
    """The calibration room compiled with the default rig at its first built-in view."""
    from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.world import build_world

    views = calibration_viewpoints()
    return build_world(calibration_room(), rig=RigConfig(), T_world_rig=views[0][1])


@pytest.fixture(scope="module")
def calib_ideal():
    """A noise-free rig on the calibration room (world, rig); closed after the module."""
    from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
    from pfmf.sim.rig import RigConfig, SensorRig
    from pfmf.sim.world import build_world

    views = calibration_viewpoints()
    world = build_world(calibration_room(), rig=RigConfig(noise=False), T_world_rig=views[0][1])
    rig = SensorRig(world)
    yield world, rig
    rig.close()
