"""Pure helpers of the rerun observer: styling, subsampling, boxes (numpy / OpenCV), and
the rerun archetypes and entity-path parts it builds from arrays and names."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
import rerun as rr
from pfmf.sim.frame import Frame

#: Depth colour-map range, metres (the TOF's working range).
DEPTH_RANGE_M = (0.3, 5.0)


def _transform(T: np.ndarray) -> rr.Transform3D:
    T = np.asarray(T, np.float64)
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def _depth_image(depth_m: np.ndarray) -> rr.DepthImage:
    d = np.array(depth_m, dtype=np.float32, order="C", copy=True)
    cv2.patchNaNs(d, 0.0)  # 0 = no data in rerun; in place, one pass
    return rr.DepthImage(d, meter=1.0, depth_range=DEPTH_RANGE_M)


def _part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def subsample_indices(n: int, max_n: int | None) -> np.ndarray:
    """(k,) evenly strided indices of ``n`` items, k = min(n, max_n) (systematic sampling)."""
    if max_n is None or n <= max_n:
        return np.arange(n)
    return np.ceil(np.arange(max_n) * (n / max_n)).astype(np.int64)


def likelihood_style(
    likelihoods: np.ndarray, *, radius_px: tuple[float, float] = (1.5, 7.0)
) -> tuple[np.ndarray, np.ndarray]:
    """(N,) likelihoods -> (N,) radii in pixels and (N, 3) uint8 RGB (viridis), min-max scaled."""
    lk = np.asarray(likelihoods, np.float64).ravel()
    if lk.size == 0:
        return np.zeros(0, np.float32), np.zeros((0, 3), np.uint8)
    lo, hi = float(np.min(lk)), float(np.max(lk))
    t = (lk - lo) / (hi - lo) if hi > lo else np.full(lk.shape, 0.5)
    radii = (radius_px[0] + (radius_px[1] - radius_px[0]) * t).astype(np.float32)
    u8 = np.round(t * 255.0).astype(np.uint8).reshape(-1, 1)
    rgb = cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS).reshape(-1, 3)[:, ::-1]
    return radii, np.ascontiguousarray(rgb)


def colourise_map(probability_map: np.ndarray) -> np.ndarray:
    """(H, W) float map in [0, 1] -> (H, W, 3) uint8 BGR, OpenCV's viridis (NaN -> 0)."""
    m = np.nan_to_num(np.asarray(probability_map, np.float32), nan=0.0)
    u8 = np.round(np.clip(m, 0.0, 1.0) * 255.0).astype(np.uint8)
    return cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS)


def stretched_grey(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 of a float grey image stretched from its minimum to its maximum (a
    flat one: mid grey), for looking at."""
    g = np.asarray(image, np.float64)
    lo, span = float(g.min()), float(np.ptp(g))
    if span <= 1e-9:
        return np.full(g.shape, 128, np.uint8)
    return np.clip(np.rint((g - lo) * (255.0 / span)), 0, 255).astype(np.uint8)


def _box_of(item: Any) -> tuple[np.ndarray, str | None, float | None]:
    for attr in ("box_xywh", "box"):
        if hasattr(item, attr):
            label = next((getattr(item, a) for a in ("object", "object_name", "name")
                          if isinstance(getattr(item, a, None), str)), None)
            score = getattr(item, "score", None)
            return np.asarray(getattr(item, attr), np.float64).ravel()[:4], label, score
    if isinstance(item, Mapping):
        return (np.asarray(item.get("box_xywh", item.get("box")), np.float64).ravel()[:4],
                item.get("object_name"), item.get("score"))
    return np.asarray(item, np.float64).ravel()[:4], None, None


def boxes_and_labels(items: Sequence[Any], default_label: str) -> tuple[np.ndarray, list[str]]:
    """Detection-likes (``box_xywh``/``box`` attribute, mapping, or 4 numbers) -> (M, 4), labels."""
    boxes = np.zeros((len(items), 4), np.float64)
    labels: list[str] = []
    for i, item in enumerate(items):
        box, label, score = _box_of(item)
        boxes[i] = box
        text = label or default_label
        labels.append(text if score is None else f"{text} {float(score):.2f}")
    return boxes, labels


#: colour of a candidate's box per ``Candidate.verdict`` (RGB); anything else: the first
VERDICT_RGB = {"below threshold": (255, 210, 0), "overlap": (150, 150, 150),
               "rival": (190, 60, 255), "room": (255, 130, 0), "over the cap": (150, 150, 150),
               "kept": (255, 60, 40)}


def candidate_boxes(items: Sequence[Any]) -> tuple[np.ndarray, list[str], np.ndarray]:
    """Candidates -> (M, 4) boxes, labels ("candidate 0.52 room": the score and what became
    of it, ``Candidate.verdict``, when it has one) and (M, 3) uint8 colours per verdict."""
    boxes, labels = boxes_and_labels(items, "candidate")
    verdicts = [getattr(item, "verdict", None) for item in items]
    labels = [t if v is None else f"{t} {v}" for t, v in zip(labels, verdicts, strict=True)]
    first = next(iter(VERDICT_RGB.values()))
    colours = np.array([VERDICT_RGB.get(v, first) for v in verdicts], np.uint8).reshape(-1, 3)
    return boxes, labels, colours


def boxes_from_segmentation(
    segmentation: np.ndarray, instances: Mapping[int, str]
) -> tuple[np.ndarray, list[str]]:
    """Tight (x, y, w, h) pixel boxes of each listed instance visible in ``segmentation``."""
    seg = np.asarray(segmentation)
    ids = [i for i in sorted(instances) if i > 0]
    if not ids:
        return np.zeros((0, 4)), []
    h, w = seg.shape
    flat = seg.ravel()
    fg = np.flatnonzero(flat > 0)  # only foreground pixels are looked at from here on
    lut = np.full(max(ids) + 2, -1, np.int64)  # ids beyond the largest listed one -> -1
    lut[ids] = np.arange(len(ids))
    k = lut[np.minimum(flat[fg], len(lut) - 1)]
    listed = k >= 0
    fg, k = fg[listed], k[listed]
    ys, xs = np.divmod(fg, w)
    n = len(ids)
    cols = np.bincount(k * w + xs, minlength=n * w).reshape(n, w) > 0  # id x column present
    rows = np.bincount(k * h + ys, minlength=n * h).reshape(n, h) > 0
    x0, x1 = np.argmax(cols, axis=1), w - 1 - np.argmax(cols[:, ::-1], axis=1)
    y0, y1 = np.argmax(rows, axis=1), h - 1 - np.argmax(rows[:, ::-1], axis=1)
    seen = cols.any(axis=1)
    boxes = np.stack([x0, y0, x1 - x0 + 1, y1 - y0 + 1], axis=1).astype(np.float64)[seen]
    labels = [instances[i] for i, s in zip(ids, seen, strict=True) if s]
    return boxes, labels


def ground_truth_boxes(frame: Frame, gt_boxes: Any) -> tuple[np.ndarray, list[str]]:
    """(M, 4) ground-truth boxes and their labels for ``RerunObserver.log_frame``: from
    ``gt_boxes`` (mapping object name -> box(es), or Detection-likes), or when it is None
    from ``frame.segmentation``."""
    if gt_boxes is None:
        return boxes_from_segmentation(frame.segmentation, getattr(frame, "instances", {}))
    if isinstance(gt_boxes, Mapping):
        boxes, labels = [], []
        for name, b in gt_boxes.items():
            arr = np.asarray(b, np.float64).reshape(-1, 4)
            boxes.extend(arr)
            labels.extend([str(name)] * len(arr))
        return np.asarray(boxes, np.float64).reshape(-1, 4), labels
    return boxes_and_labels(list(gt_boxes), "ground truth")


def rig_pose(frame) -> np.ndarray:
    """(4, 4) T_world_rig of a frame: its TOF camera's pose (the rig's origin), or the
    reference CCD's when the frame has no TOF."""
    cams = frame.cameras
    return np.asarray((cams["tof"] if "tof" in cams else cams["ccd_left"]).T_world_cam)
