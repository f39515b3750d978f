"""The ``extended`` method (ours, beyond the paper): the paper's filter and candidates, each
candidate then scored by the verifier (``detector.verifier``).

``detect_extended`` runs ``detect`` as the paper's method does (its filter, map, candidates,
calibrated thresholds, rival and room checks), then gives every candidate the verifier's
probability p that its box shows the queried object. A candidate is a detection when the
paper's decision keeps it and p is at least ``verifier.veto``, or when p is at least
``verifier.rescue`` whatever that decision was. Its score is ``p^(1-a) s^a`` (s the
filter's score, a ``verifier.filter_weight``); the detections go through non-maximum
suppression up to ``candidates.max_detections``. Why a veto and a rescue rather than the
verifier alone: ``docs/results/extended.md``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pfmf.detector.candidates import nms
from pfmf.detector.config import DetectorConfig
from pfmf.detector.detect import Detection, Trace, detect
from pfmf.detector.frame_input import check_frame
from pfmf.detector.verifier import FrameCues, Verifier, describe, frame_cues

from pfmf.errors import InputError


class _Forward:
    """Passes a query's filter hooks on to ``observer``, holding back its detections (the
    extended method reports its own)."""

    def __init__(self, observer):
        self.observer = observer

    def on_iteration(self, **kw) -> None:
        self.observer.on_iteration(**kw)

    def on_map(self, **kw) -> None:
        self.observer.on_map(**kw)

    def on_detections(self, **kw) -> None:
        pass


PASSED = ("kept", "over the cap")
"""Verdicts of candidates the paper's decision keeps (before its cap)."""


def detect_extended(frame, model, verifier: Verifier, *, config: DetectorConfig,
                    rng: np.random.Generator, observer=None, features=None, rivals=None,
                    rival_features=None, room=None, cues: FrameCues | None = None
                    ) -> tuple[list[Detection], Trace]:
    """Detect ``model`` in ``frame`` with the extended method -> (detections, trace).

    ``features``, ``rivals``, ``rival_features`` and ``room`` as for ``detect`` (with
    ``config`` calibrated as ``verifier.calibration_of``); ``cues``: the frame's
    ``verifier.frame_cues``, to share between queries (computed when None). The trace's
    candidates carry their ``verifier_score`` and a verdict of what became of them.
    """
    vc = config.verifier
    if not vc.enabled:
        raise InputError("detect_extended needs a configuration with verifier.enabled")
    colour, depth, K = check_frame(frame, need_depth=config.windows.depth_window)
    if cues is None:
        cues = frame_cues(colour, depth, K)
    _, trace = detect(frame, model, config=config, rng=rng,
                      observer=None if observer is None else _Forward(observer),
                      features=features, rivals=rivals, rival_features=rival_features,
                      room=room)
    cands = list(trace.candidates)
    if not cands:
        if observer is not None:
            observer.on_detections(object_name=model.name, candidates=[], detections=[])
        return [], trace
    p = verifier.score(describe(cues, [c.box_xywh for c in cands]), model.name)
    s = np.array([c.score for c in cands], np.float64)
    scores = p ** (1.0 - vc.filter_weight) * s ** vc.filter_weight
    passed = np.array([c.verdict in PASSED for c in cands])
    ok = (passed & (p >= vc.veto)) | (p >= vc.rescue)
    verdict = ["not verified" if c.verdict in PASSED else c.verdict for c in cands]
    kept = np.flatnonzero(ok)
    dets: list[Detection] = []
    if len(kept):
        keep = nms(np.array([cands[i].box_xywh for i in kept]), scores[kept],
                   iou=config.candidates.nms_iou)
        survivors = [int(kept[i]) for i in keep]
        for i in survivors:
            verdict[i] = "over the cap"
        for i in survivors[:config.candidates.max_detections]:
            verdict[i] = "kept"
        dets = [Detection(object=model.name, box_xywh=cands[i].box_xywh, score=float(scores[i]))
                for i in survivors[:config.candidates.max_detections]]
    for i in np.flatnonzero(ok):
        if verdict[i] not in ("kept", "over the cap"):
            verdict[i] = "overlap"
    cands = [replace(c, verdict=v, verifier_score=float(pi))
             for c, v, pi in zip(cands, verdict, p, strict=True)]
    if observer is not None:
        observer.on_detections(object_name=model.name, candidates=cands, detections=dets)
    return dets, replace(trace, candidates=tuple(cands))
