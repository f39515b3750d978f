"""Scoring of detections and tracks against ground truth (pure functions, numpy only).

Detection (Table 1): detections of one object in one scene are matched to that object's
ground-truth boxes greedily in descending score. A detection is a *true detection* when it
meets the rule with a ground-truth box that is not yet matched:

- ``iou``: intersection over union >= 0.5 (the paper's "belongs to a true region");
- ``centre``: the detection's centre lies inside the true box (the looser rule).

Among the eligible boxes the one with the highest IoU is taken (ties: the lower index).
Difficult boxes count neither way: a detection that meets the rule only with a difficult
box (or with an already matched one that is difficult) is *ignored* (neither true nor false),
and difficult boxes are not counted among the true regions. ``score_query_in_range``
counts one apparent-size range alone (``SIZE_RANGES``, COCO's convention).

Tracking (sweeps): success rate = fraction of frames with IoU >= 0.5; the success plot is
the fraction of frames with IoU > t for t in [0, 1] and its AUC the mean over the thresholds
(the OTB convention).

Boxes are ``box_xywh`` = (x, y, w, h) in pixels, x/y the top-left corner.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from pfmf.errors import InputError, UnknownNameError

MATCH_RULES = ("iou", "centre")
IOU_THRESHOLD = 0.5

TRUE = 1
FALSE = 0
IGNORED = -1


def _boxes(a: object, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4))
    arr = arr.reshape(-1, 4) if arr.ndim == 1 else arr
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise InputError(f"{name} must be (N, 4) boxes [x, y, w, h]; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr[:, 2:] < 0):
        raise InputError(f"{name} must be finite with w, h >= 0; got {arr.tolist()}")
    return arr


def _difficult_flags(difficult: object, n: int) -> np.ndarray:
    """The difficult flags as (n,)-or-given bool (empty: none difficult)."""
    return np.zeros(n, bool) if np.size(difficult) == 0 else np.asarray(difficult, bool)


def iou_matrix(a_xywh: object, b_xywh: object) -> np.ndarray:
    """IoU of every box of ``a`` (N, 4) with every box of ``b`` (M, 4) -> (N, M) in [0, 1]."""
    a = _boxes(a_xywh, "a_xywh")
    b = _boxes(b_xywh, "b_xywh")
    ax0, ay0 = a[:, 0:1], a[:, 1:2]
    ax1, ay1 = ax0 + a[:, 2:3], ay0 + a[:, 3:4]
    bx0, by0 = b[:, 0], b[:, 1]
    bx1, by1 = bx0 + b[:, 2], by0 + b[:, 3]
    iw = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0.0, None)
    ih = np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0.0, None)
    inter = iw * ih
    union = (a[:, 2:3] * a[:, 3:4]) + (b[:, 2] * b[:, 3]) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return out


def iou(a_xywh: object, b_xywh: object) -> float:
    """IoU of two single boxes (0 when either is None)."""
    if a_xywh is None or b_xywh is None:
        return 0.0
    return float(iou_matrix(a_xywh, b_xywh)[0, 0])


def centre_inside_matrix(det_xywh: object, gt_xywh: object) -> np.ndarray:
    """(N, M) bool: the centre of detection n lies inside gt box m (edges included)."""
    d = _boxes(det_xywh, "det_xywh")
    g = _boxes(gt_xywh, "gt_xywh")
    cx = (d[:, 0] + d[:, 2] / 2)[:, None]
    cy = (d[:, 1] + d[:, 3] / 2)[:, None]
    return (
        (cx >= g[:, 0]) & (cx <= g[:, 0] + g[:, 2]) & (cy >= g[:, 1]) & (cy <= g[:, 1] + g[:, 3])
    )


def match_detections(
    det_xywh: object,
    scores: object,
    gt_xywh: object,
    difficult: object = (),
    *,
    rule: str = "iou",
    iou_threshold: float = IOU_THRESHOLD,
) -> np.ndarray:
    """Status of each detection: 1 true, 0 false, -1 ignored (met a difficult box only).

    det_xywh (N, 4), scores (N,), gt_xywh (M, 4), difficult (M,) bool (empty = none).
    Greedy in descending score (stable for equal scores). Returns (N,) int8 in input order.
    """
    if rule not in MATCH_RULES:
        raise UnknownNameError("match rule", rule, MATCH_RULES)
    d = _boxes(det_xywh, "det_xywh")
    g = _boxes(gt_xywh, "gt_xywh")
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if s.shape[0] != d.shape[0]:
        raise InputError(f"scores has {s.shape[0]} values for {d.shape[0]} detections")
    diff = _difficult_flags(difficult, g.shape[0])
    if diff.shape != (g.shape[0],):
        raise InputError(f"difficult has {diff.size} flags for {g.shape[0]} ground-truth boxes")
    status = np.full(d.shape[0], FALSE, dtype=np.int8)
    if d.shape[0] == 0 or g.shape[0] == 0:
        return status
    ious = iou_matrix(d, g)
    ok = ious >= iou_threshold if rule == "iou" else centre_inside_matrix(d, g)
    matched = np.zeros(g.shape[0], bool)
    for n in np.argsort(-s, kind="stable"):
        free = ok[n] & ~matched & ~diff
        if free.any():
            m = int(np.argmax(np.where(free, ious[n], -1.0)))
            matched[m] = True
            status[n] = TRUE
        elif (ok[n] & diff).any():
            status[n] = IGNORED
    return status


@dataclass(frozen=True)
class Counts:
    """Detection counts; recall/precision/F follow from them. Adds with ``+``."""

    true_detected: int = 0
    """Detections that are true (matched a non-difficult true region), count."""
    detected: int = 0
    """Detections that count (true + false; ignored ones excluded), count."""
    true_regions: int = 0
    """Non-difficult ground-truth boxes, count."""

    def __add__(self, other: Counts) -> Counts:
        return Counts(
            self.true_detected + other.true_detected,
            self.detected + other.detected,
            self.true_regions + other.true_regions,
        )

    @property
    def recall(self) -> float:
        """true_detected / true_regions (0 when there are no true regions)."""
        return self.true_detected / self.true_regions if self.true_regions else 0.0

    @property
    def precision(self) -> float:
        """true_detected / detected (0 when nothing was detected, as in the paper's Table 1)."""
        return self.true_detected / self.detected if self.detected else 0.0

    @property
    def f_measure(self) -> float:
        """Harmonic mean of precision and recall (0 when both are 0)."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else 0.0

    def to_dict(self) -> dict:
        """The table1.json cell: recall, precision, f_measure and the three counts."""
        return {
            "recall": self.recall,
            "precision": self.precision,
            "f_measure": self.f_measure,
            "true_detected": self.true_detected,
            "detected": self.detected,
            "true_regions": self.true_regions,
        }


def counts_from_status(status: object, difficult: object) -> Counts:
    """Counts of one (scene, object) query from match statuses and the difficult flags."""
    st = np.asarray(status).reshape(-1)
    diff = np.asarray(difficult, bool).reshape(-1)
    return Counts(
        true_detected=int(np.sum(st == TRUE)),
        detected=int(np.sum(st != IGNORED)),
        true_regions=int(np.sum(~diff)),
    )


def score_query(
    det_xywh: object,
    scores: object,
    gt_xywh: object,
    difficult: object = (),
    *,
    rule: str = "iou",
) -> tuple[Counts, np.ndarray]:
    """Match one query and count it -> (Counts, status (N,))."""
    g = _boxes(gt_xywh, "gt_xywh")
    diff = _difficult_flags(difficult, g.shape[0])
    status = match_detections(det_xywh, scores, g, diff, rule=rule)
    return counts_from_status(status, diff), status


SIZE_RANGES: dict[str, tuple[float, float]] = {
    "small": (0.0, 32.0**2), "medium": (32.0**2, 96.0**2), "large": (96.0**2, math.inf)}
"""Apparent-size ranges of a box, by area in pixels (COCO's small / medium / large edges:
32^2 and 96^2); a box of area a is in [lo, hi) of exactly one."""


def box_areas(xywh: object) -> np.ndarray:
    """(N, 4) boxes -> (N,) areas w * h in pixels."""
    b = _boxes(xywh, "boxes")
    return b[:, 2] * b[:, 3]


def score_query_in_range(
    det_xywh: object, scores: object, gt_xywh: object, difficult: object = (), *,
    area_range: tuple[float, float], rule: str = "iou",
) -> Counts:
    """One query counted over the boxes of one apparent-size range only (COCO's rule).

    True boxes whose area lies outside ``area_range`` [lo, hi) are treated like difficult
    ones (a detection that meets one counts neither way, and they are not true regions);
    then a detection left unmatched counts as false only when its own area lies in the
    range. Over the ranges of ``SIZE_RANGES`` the true regions add up to those of
    ``score_query``."""
    lo, hi = area_range
    g = _boxes(gt_xywh, "gt_xywh")
    diff = _difficult_flags(difficult, g.shape[0])
    ga = box_areas(g)
    ignore = diff | (ga < lo) | (ga >= hi)
    status = match_detections(det_xywh, scores, g, ignore, rule=rule)
    da = box_areas(det_xywh)
    status = np.where((status == FALSE) & ((da < lo) | (da >= hi)), IGNORED, status)
    return counts_from_status(status, ignore)


def sum_counts(items: Iterable[Counts]) -> Counts:
    total = Counts()
    for c in items:
        total = total + c
    return total


def pr_curve(
    scores: object, status: object, true_regions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precision and recall as the score threshold falls through every detection's score.

    scores (N,), status (N,) from ``match_detections`` over any number of queries (pooled),
    true_regions the pooled count. Greedy matching in score order makes the top-k matching
    the matching of the top-k alone, so the cumulative sums are exact.
    Returns (thresholds (K,), precision (K,), recall (K,)), thresholds descending, one per
    distinct score (detections with score >= threshold kept); ignored detections skipped.
    """
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    st = np.asarray(status).reshape(-1)
    if s.shape != st.shape:
        raise InputError(f"scores ({s.size}) and status ({st.size}) differ in length")
    keep = st != IGNORED
    s, st = s[keep], st[keep]
    order = np.argsort(-s, kind="stable")
    s, tp = s[order], (st[order] == TRUE).astype(np.float64)
    if s.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    ctp = np.cumsum(tp)
    cdet = np.arange(1, s.size + 1, dtype=np.float64)
    last = np.r_[s[1:] != s[:-1], True]  # last index of each run of equal scores
    precision = ctp[last] / cdet[last]
    recall = ctp[last] / true_regions if true_regions else np.zeros(int(last.sum()))
    return s[last], precision, recall


def success_curve(
    ious: object, thresholds: object | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Success plot: fraction of frames with IoU > t, for t in ``thresholds`` (default 101
    values over [0, 1]). ious (T,), NaN frames skipped. -> (thresholds (K,), success (K,))."""
    x = np.asarray(ious, dtype=np.float64).reshape(-1)
    x = x[np.isfinite(x)]
    t = np.linspace(0.0, 1.0, 101) if thresholds is None else np.asarray(thresholds, float)
    if x.size == 0:
        return t, np.zeros_like(t)
    return t, (x[None, :] > t[:, None]).mean(axis=1)


def success_auc(ious: object) -> float:
    """Area under the success plot (mean over the 101 thresholds in [0, 1])."""
    _, s = success_curve(ious)
    return float(s.mean())


def tightness(ious: object) -> float | None:
    """Mean IoU over the frames where the box overlaps the true box (IoU > 0; NaN frames
    skipped): how tight the boxes are while the target is held, apart from how often it is;
    None without such frames."""
    x = np.asarray(ious, dtype=np.float64).reshape(-1)
    x = x[np.isfinite(x) & (x > 0)]
    return float(x.mean()) if x.size else None


def success_rate(ious: object, threshold: float = IOU_THRESHOLD) -> float:
    """Fraction of frames with IoU >= threshold (NaN frames skipped; 0 when none)."""
    x = np.asarray(ious, dtype=np.float64).reshape(-1)
    x = x[np.isfinite(x)]
    return float(np.mean(x >= threshold)) if x.size else 0.0


def tracking_summary(ious: object) -> dict:
    """{"success_rate", "auc", "frames"} of one tracker over a run."""
    x = np.asarray(ious, dtype=np.float64).reshape(-1)
    return {
        "success_rate": success_rate(x),
        "auc": success_auc(x),
        "frames": int(np.isfinite(x).sum()),
    }


def table_cells(counts: Mapping[str, Mapping[str, Counts]]) -> dict:
    """{condition: {method: Counts}} -> the table1.json ``conditions`` mapping."""
    return {c: {m: v.to_dict() for m, v in per.items()} for c, per in counts.items()}
