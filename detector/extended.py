"""The ``extended`` method (ours, beyond the paper): the paper's filter and candidates, each
candidate then scored by the verifier (``detector.verifier``), and the depth's own object
proposals (``detector.proposals``) beside them.

``detect_extended`` runs ``detect`` as the paper's method does (its filter, map, candidates,
calibrated thresholds, rival and room checks), then gives every candidate the verifier's
probability p that its box shows the queried object. A candidate is a detection when the
paper's decision keeps it and p is at least ``verifier.veto``, or when p is at least
``verifier.rescue`` whatever that decision was. Its score is ``p^(1-a) s^a`` (s the
filter's score, a ``verifier.filter_weight``).

With ``verifier.proposals``, the frame's depth proposals are candidates too (``source``
``depth``; no filter score): one is a detection when the verifier names the queried object
as the most likely of its classes with p at least ``verifier.proposal_min_p``, and it
overlaps no filter candidate kept (IoU ``candidates.nms_iou``); its score is ``p^(1-a)
min_score^a``, ``min_score`` the filter's calibrated threshold for the object
(``DetectorConfig.min_score_for``), so a proposal ranks as a filter detection at the
threshold would.

The detections go through non-maximum suppression up to ``candidates.max_detections``. Why a
veto and a rescue rather than the verifier alone, and what the proposals add:
``docs/results/extended.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pfmf.detector.candidates import Candidate, iou_matrix, nms
from pfmf.detector.config import DetectorConfig
from pfmf.detector.detect import Detection, Trace, detect
from pfmf.detector.frame_input import check_frame
from pfmf.detector.proposals import depth_proposals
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


def colour_camera_pose(frame) -> np.ndarray | None:
    """The colour camera's (4, 4) pose in the world of a rig frame (``frame.cameras
    ["ccd_left"].T_world_cam``), or None for a frame that does not carry it."""
    cam = (getattr(frame, "cameras", None) or {}).get("ccd_left")
    pose = getattr(cam, "T_world_cam", None)
    return None if pose is None else np.asarray(pose, np.float64)


@dataclass(eq=False)
class FrameEvidence:
    """The per-frame part of the extended queries, made once for every object queried on
    the frame (``frame_evidence``)."""

    cues: FrameCues
    """The verifier's per-frame cues."""
    proposals: np.ndarray
    """(N, 4) depth proposals [x, y, w, h], pixels (empty when ``verifier.proposals`` is
    off)."""
    _probabilities: dict = field(default_factory=dict, repr=False)

    def proposal_probabilities(self, verifier: Verifier) -> np.ndarray:
        """(N, classes) the verifier's probabilities of the proposals (computed once per
        verifier)."""
        if verifier not in self._probabilities:
            self._probabilities[verifier] = (
                verifier.probabilities(describe(self.cues, self.proposals)) if len(self.proposals)
                else np.zeros((0, len(verifier.classes))))
        return self._probabilities[verifier]


def frame_evidence(frame, config: DetectorConfig) -> FrameEvidence:
    """The verifier's cues of ``frame`` and, with ``config.verifier.proposals``, its depth
    proposals (``detector.proposals``; above-support regions only when the frame carries
    the camera's pose)."""
    colour, depth, K = check_frame(frame, need_depth=False)
    boxes = (depth_proposals(depth, K, colour_camera_pose(frame))
             if config.verifier.proposals else np.zeros((0, 4)))
    return FrameEvidence(cues=frame_cues(colour, depth, K), proposals=boxes)


def detect_extended(frame, model, verifier: Verifier, *, config: DetectorConfig,
                    rng: np.random.Generator, observer=None, features=None, rivals=None,
                    rival_features=None, room=None, evidence: FrameEvidence | None = None
                    ) -> tuple[list[Detection], Trace]:
    """Detect ``model`` in ``frame`` with the extended method -> (detections, trace).

    ``features``, ``rivals``, ``rival_features`` and ``room`` as for ``detect`` (with
    ``config`` calibrated as ``verifier.calibration_of``); ``evidence``: the frame's
    ``frame_evidence``, to share between queries (made when None). The trace's candidates
    carry their ``verifier_score`` and a verdict of what became of them; the depth
    proposals follow the filter's, with ``source`` ``depth``.
    """
    vc = config.verifier
    if not vc.enabled:
        raise InputError("detect_extended needs a configuration with verifier.enabled")
    check_frame(frame, need_depth=config.windows.depth_window)
    if evidence is None:
        evidence = frame_evidence(frame, config)
    _, trace = detect(frame, model, config=config, rng=rng,
                      observer=None if observer is None else _Forward(observer),
                      features=features, rivals=rivals, rival_features=rival_features,
                      room=room)
    cands = list(trace.candidates)
    p = (verifier.score(describe(evidence.cues, [c.box_xywh for c in cands]), model.name)
         if cands else np.zeros(0))
    s = np.array([c.score for c in cands], np.float64)
    scores = p ** (1.0 - vc.filter_weight) * s ** vc.filter_weight
    passed = np.array([c.verdict in PASSED for c in cands], bool)
    ok = (passed & (p >= vc.veto)) | (p >= vc.rescue)
    verdict = ["not verified" if c.verdict in PASSED else c.verdict for c in cands]
    if len(evidence.proposals) and model.name in verifier.classes:
        kept_boxes = [c.box_xywh for c, k in zip(cands, ok, strict=True) if k]
        extra, p_extra, ok_extra = _proposals(evidence, verifier, model.name, config, kept_boxes)
        cands += extra
        p = np.concatenate([p, p_extra])
        scores = np.concatenate([scores, p_extra ** (1.0 - vc.filter_weight)
                                 * config.min_score_for(model.name) ** vc.filter_weight])
        ok = np.concatenate([ok, ok_extra])
        verdict += ["not verified"] * len(extra)
    if not cands:
        if observer is not None:
            observer.on_detections(object_name=model.name, candidates=[], detections=[])
        return [], trace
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


def _proposals(evidence: FrameEvidence, verifier: Verifier, name: str,
               config: DetectorConfig, kept_boxes) -> tuple[list[Candidate], np.ndarray,
                                                            np.ndarray]:
    """The frame's depth proposals as candidates of object ``name`` -> (candidates, p,
    accepted): accepted when the verifier's most likely class is ``name`` at p >=
    ``verifier.proposal_min_p`` and the box overlaps none of ``kept_boxes``."""
    probs = evidence.proposal_probabilities(verifier)
    j = verifier.classes.index(name)
    p = probs[:, j].astype(np.float64)
    ok = (probs.argmax(axis=1) == j) & (p >= config.verifier.proposal_min_p)
    if len(kept_boxes) and ok.any():
        ok &= iou_matrix(evidence.proposals, np.asarray(kept_boxes, np.float64)).max(axis=1) \
            < config.candidates.nms_iou
    cands = []
    for b in evidence.proposals:
        x, y, w, h = (int(round(v)) for v in b)
        cands.append(Candidate(region_xywh=(x, y, w, h), centre_xy=(x + w / 2, y + h / 2),
                               box_xywh=(x, y, w, h), score=0.0, peak=0.0, distances={},
                               verdict="not verified", source="depth"))
    return cands, p, ok
