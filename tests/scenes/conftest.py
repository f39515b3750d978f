import numpy as np
import pfmf.sim.gl  # noqa: F401
import pytest


@pytest.fixture(scope="session")
def synth():
    """What synthesise_spec needs for the living room with all objects and viewpoints."""
    from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
    from pfmf.scenes.placement import CameraView
    from pfmf.scenes.room import living_room, supports_of
    from pfmf.scenes.viewpoints import VIEWPOINTS
    from pfmf.sim.drops import DropSettler
    from pfmf.sim.rig import RigConfig, T_rig_cam, camera_K

    rig = RigConfig()
    room = living_room()
    objects = {n: get_object(n) for n in OBJECT_NAMES}
    K = camera_K(rig, "ccd_left")
    views = [(v.name, CameraView(K, rig.ccd.width, rig.ccd.height,
                                 v.T_world_rig @ T_rig_cam(rig, "ccd_left"))) for v in VIEWPOINTS]
    settler = DropSettler(room, rig, objects=objects,
                          viewpoints={v.name: v.T_world_rig for v in VIEWPOINTS})
    return dict(rig=rig, room=room, objects=objects,
                kwargs=dict(settle=settler, viewpoints=views, supports=supports_of(room),
                            sizes={n: o.size_m for n, o in objects.items()}, lamps=room.lamps))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
