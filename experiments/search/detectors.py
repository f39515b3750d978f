"""The detector a search runs on each frame, by name: a detector preset of the database
(``proposed``, ``colour_only``, and any other preset ``pfmf.detector.config.PRESETS``
holds; each with its calibrated thresholds, room bank and every database object as
rivals, as Table 1 queries it) or a user detector ``package.module:factory``
(``experiments.plugins``, docs/plugins.md).
"""

from __future__ import annotations

import numpy as np
from pfmf.detector.calibration import calibrated, room_banks
from pfmf.detector.config import PRESETS, preset
from pfmf.detector.detect import detect
from pfmf.detector.extended import detect_extended
from pfmf.experiments.executor.database_cache import query_verifier, worker_database
from pfmf.experiments.plugins import plugin_detector, plugin_frame, run_plugin_detector

from pfmf.errors import UnknownNameError


def is_plugin(name: str) -> bool:
    """Whether ``name`` names a user detector (``package.module:factory``)."""
    return ":" in name


def check_detector(name: str) -> str:
    """``name`` if it is a preset or a plugin path (UnknownNameError naming the presets)."""
    if not is_plugin(name) and name not in PRESETS:
        err = UnknownNameError("detector", name, PRESETS)
        err.args = (f"unknown detector {name!r}; valid detectors: {', '.join(PRESETS)} or "
                    "package.module:factory",)
        raise err
    return name


class SearchDetector:
    """``detect(frame, object_name, rng) -> [(box_xywh, score), ...]`` best first."""

    def __init__(self, name: str, db_path: str, *, seed: int = 0):
        self.name = check_detector(name)
        self.db_path = str(db_path)
        self.models, cals = worker_database(self.db_path)
        if is_plugin(name):
            self._plugin = plugin_detector(name, object_names=tuple(sorted(self.models)),
                                           seed=int(seed), database=self.db_path)
        else:
            self._plugin = None
            base = preset(name)
            own = base.verifier.calibration_of if base.verifier.enabled else name
            self.config = calibrated(base, own, cals)
            self.rooms = room_banks(own, cals)
            self.rivals = list(self.models.values())
            self.verifier = (query_verifier(self.db_path, base.verifier.name, name)
                             if base.verifier.enabled else None)

    def detect(self, frame, object_name: str, rng: np.random.Generator) -> list:
        if object_name not in self.models:
            raise UnknownNameError("database object", object_name, sorted(self.models))
        if self._plugin is not None:
            dets = run_plugin_detector(self._plugin, self.name, self.name, plugin_frame(frame),
                                       object_name, where="a search frame")
            out = [(tuple(d["box"]), float(d["score"])) for d in dets]
        elif not np.isfinite(np.asarray(frame.depth, float)).any():
            out = []  # nothing within the TOF's range (a wall too close, say): nothing found
        else:
            query = dict(config=self.config, rng=rng, rivals=self.rivals,
                         room=self.rooms.get(object_name))
            if self.verifier is not None:  # extended: the paper's query, then its verifier
                dets, _ = detect_extended(frame, self.models[object_name], self.verifier,
                                          **query)
            else:
                dets, _ = detect(frame, self.models[object_name], **query)
            out = [(tuple(float(v) for v in d.box_xywh), float(d.score)) for d in dets]
        return sorted(out, key=lambda d: -d[1])
