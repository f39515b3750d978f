"""pfmf: a simulation-in-the-loop testbed for multi-feature particle-filter object detection
and tracking under changing light.

The public API, importable from here (each name lives in, and is documented by, the module
named in ``_PUBLIC``)::

    import numpy as np
    import pfmf

    rng, config = np.random.default_rng(0), pfmf.preset("proposed")
    room = pfmf.living_room().merged(  # a tea box on the coffee table
        pfmf.get_object("tea_box").world_fragment(1, (-0.75, 0.0, 0.57)))
    world = pfmf.build_world(room, rig=pfmf.RigConfig(),
                             T_world_rig=pfmf.get_viewpoint("table_close").T_world_rig)
    model = pfmf.load_database("db.npz")["tea_box"]  # made by ``pfmf learn``
    with pfmf.SensorRig(world) as rig:
        frame = rig.capture(rng, lighting=pfmf.lighting_preset("normal", room.lamps))
        detections, trace = pfmf.detect(frame, model, config=config, rng=rng)

Subpackages, one per layer (each imports only from those before it):
``pfmf.scenes`` describes what is in the room, ``pfmf.sim`` compiles and renders it,
``pfmf.detector`` is the pure numpy/OpenCV detector and tracker, ``pfmf.experiments`` runs
the protocols and the ``pfmf`` command. ``pfmf.errors`` and ``pfmf.fileio`` are the base
that every layer may use.

Importing pfmf keeps BLAS and OpenMP on one thread unless the environment says otherwise:
the detector's matrix products are small, a process pool is the parallelism, and a fixed
thread count keeps float sums (hence particles, detections and tables) the same on any
machine and for any ``--workers``. Names are loaded on first use, so ``import pfmf.detector``
does not pull in MuJoCo or rerun.
"""

from __future__ import annotations

import importlib as _importlib
import os as _os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

# public name -> (module, attribute in that module)
_PUBLIC: dict[str, tuple[str, str]] = {
    # errors
    "PfmfError": ("pfmf.errors", "PfmfError"),
    "InputError": ("pfmf.errors", "InputError"),
    "UnknownNameError": ("pfmf.errors", "UnknownNameError"),
    "FileFormatError": ("pfmf.errors", "FileFormatError"),
    "RenderBackendError": ("pfmf.errors", "RenderBackendError"),
    # scenes: what is in the room
    "OBJECT_NAMES": ("pfmf.scenes.catalogue", "OBJECT_NAMES"),
    "get_object": ("pfmf.scenes.catalogue", "get_object"),
    "living_room": ("pfmf.scenes.room", "living_room"),
    "get_viewpoint": ("pfmf.scenes.viewpoints", "get_viewpoint"),
    "CONDITIONS": ("pfmf.scenes.conditions", "CONDITIONS"),
    "SceneSpec": ("pfmf.scenes.spec", "SceneSpec"),
    "synthesise_spec": ("pfmf.scenes.synthesis", "synthesise_spec"),
    "Lighting": ("pfmf.scenes.lighting", "Lighting"),
    "lighting_preset": ("pfmf.scenes.lighting", "preset"),
    "lighting_ramp": ("pfmf.scenes.lighting", "ramp"),
    "light_level": ("pfmf.scenes.lighting", "light_level"),
    # sim: the world, the rig, the robot
    "build_world": ("pfmf.sim.world", "build_world"),
    "RigConfig": ("pfmf.sim.rig", "RigConfig"),
    "SensorRig": ("pfmf.sim.rig", "SensorRig"),
    "Frame": ("pfmf.sim.frame", "Frame"),
    "RobotConfig": ("pfmf.sim.robot", "RobotConfig"),
    "build_robot_world": ("pfmf.sim.robot", "build_robot_world"),
    "robot_at_viewpoint": ("pfmf.sim.robot", "robot_at_viewpoint"),
    # detector: detection and tracking
    "DetectorConfig": ("pfmf.detector.config", "DetectorConfig"),
    "PRESETS": ("pfmf.detector.config", "PRESETS"),
    "preset": ("pfmf.detector.config", "preset"),
    "with_overrides": ("pfmf.detector.config", "with_overrides"),
    "ObjectModel": ("pfmf.detector.model", "ObjectModel"),
    "load_database": ("pfmf.detector.database", "load_database"),
    "save_database": ("pfmf.detector.database", "save_database"),
    "Detection": ("pfmf.detector.detect", "Detection"),
    "detect": ("pfmf.detector.detect", "detect"),
    "detect_many": ("pfmf.detector.detect", "detect_many"),
    "Tracker": ("pfmf.detector.track", "Tracker"),
    "TrackerConfig": ("pfmf.detector.config", "TrackerConfig"),
    "Observer": ("pfmf.detector.observer", "Observer"),
    # experiments: your own tracker or detector in the testbed (docs/plugins.md)
    "PluginFrame": ("pfmf.experiments.plugins", "PluginFrame"),
    "TrackerPlugin": ("pfmf.experiments.plugins", "TrackerPlugin"),
    "DetectorPlugin": ("pfmf.experiments.plugins", "DetectorPlugin"),
    "load_factory": ("pfmf.experiments.plugins", "load_factory"),
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    try:
        module, attribute = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'pfmf' has no attribute {name!r}") from None
    value = getattr(_importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
