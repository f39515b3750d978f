"""Candidates of a detection query: the eq. 6 probability map, its regions above the threshold,
their re-scored boxes (``detect`` module doc, steps 3-5), IoU and non-maximum suppression."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pfmf.detector import likelihood as lk
from pfmf.detector.config import with_overrides


@dataclass(frozen=True)
class Candidate:
    """A connected region of the probability map above the threshold."""

    region_xywh: tuple[int, int, int, int]
    """Bounding box of the region, pixels."""
    centre_xy: tuple[float, float]
    """Position re-scored for the candidate, pixels."""
    box_xywh: tuple[int, int, int, int]
    """Model window at that position, sized from depth, pixels."""
    score: float
    """Detection score there (in [0, 1]; module doc, step 5)."""
    peak: float
    """Largest map value in the region (in (0, 1])."""
    distances: dict[str, float]
    """Enabled feature -> Bhattacharyya distance of the box (with parts)."""
    verdict: str = "kept"
    """What became of it (``VERDICTS``): kept as a detection, or the step that dropped it."""
    verifier_score: float | None = None
    """The extended method's verifier probability for the box (None: not verified)."""
    source: str = "filter"
    """Where it comes from: ``filter`` (the probability map) or ``depth`` (the extended
    method's depth proposals, ``detector.proposals``: no map region, filter score 0)."""


#: Candidate.verdict values, in the order of the steps (``detect`` module doc, step 5)
VERDICTS = ("below threshold", "not verified", "overlap", "rival", "room", "over the cap",
            "kept")


def _box_sum(boxes_xywh: np.ndarray, values: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) float64: sum of ``values`` (N,) over each box (N, 4), by a summed-area table."""
    b = np.asarray(boxes_xywh, dtype=np.int64)
    x0 = np.clip(b[:, 0], 0, width)
    y0 = np.clip(b[:, 1], 0, height)
    x1 = np.clip(b[:, 0] + b[:, 2], 0, width)
    y1 = np.clip(b[:, 1] + b[:, 3], 0, height)
    stride = width + 1
    flat = np.concatenate([y0 * stride + x0, y0 * stride + x1, y1 * stride + x0,
                           y1 * stride + x1])
    vals = np.concatenate([values, -values, -values, values])
    acc = np.bincount(flat, weights=vals, minlength=(height + 1) * stride)
    acc = acc.reshape(height + 1, stride)
    return np.cumsum(np.cumsum(acc, axis=0), axis=1)[:height, :width]


def probability_map(boxes_xywh: np.ndarray, likelihoods: np.ndarray, *, width: int,
                    height: int, density_prior: float | None = None,
                    stride: int = 1) -> np.ndarray:
    """Eq. 6 map (H, W) float32 in [0, 1] from particle supports (N, 4) and likelihoods (N,).

    Each particle adds its min-max normalised likelihood ``(P_n - P_min) / (P_max - P_min)``
    over its support; the sum is divided by its peak. With ``density_prior`` c, the sum at
    each pixel is first divided by (number of supports covering it + c): the map is then the
    (shrunk) mean normalised likelihood there, and a mode holding few particles weighs as
    much as one holding many. ``stride`` > 1 computes the map on a grid of that many pixels
    (support corners rounded to it) and repeats each cell over its pixels.
    """
    p = np.asarray(likelihoods, dtype=np.float64)
    span = p.max() - p.min()
    v = (p - p.min()) / span if span > 0 else np.ones_like(p)
    s = max(int(stride), 1)
    b = np.asarray(boxes_xywh, dtype=np.float64)
    if s > 1:  # supports on a coarser grid: corners rounded to multiples of the stride
        x0, y0 = np.rint(b[:, 0] / s), np.rint(b[:, 1] / s)
        x1, y1 = np.rint((b[:, 0] + b[:, 2]) / s), np.rint((b[:, 1] + b[:, 3]) / s)
        b = np.stack([x0, y0, np.maximum(x1 - x0, 1), np.maximum(y1 - y0, 1)], axis=1)
    gw, gh = -(-width // s), -(-height // s)
    m = _box_sum(b, v, gw, gh)
    if density_prior is not None:
        m = m / (_box_sum(b, np.ones_like(v), gw, gh) + density_prior)
    peak = m.max()
    if peak <= 0:
        return np.zeros((height, width), dtype=np.float32)
    m = np.clip(m / peak, 0.0, 1.0).astype(np.float32)
    if s > 1:
        m = np.repeat(np.repeat(m, s, axis=0), s, axis=1)[:height, :width]
    return np.ascontiguousarray(m)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU (N, M) of boxes a (N, 4) and b (M, 4), x, y, w, h."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    ix = np.maximum(0, np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
                    - np.maximum(a[:, None, 0], b[None, :, 0]))
    iy = np.maximum(0, np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
                    - np.maximum(a[:, None, 1], b[None, :, 1]))
    inter = ix * iy
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def nms(boxes_xywh: np.ndarray, scores: np.ndarray, *, iou: float) -> np.ndarray:
    """Indices of the boxes kept by greedy non-maximum suppression, best score first."""
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    ious = iou_matrix(boxes_xywh, boxes_xywh)
    keep: list[int] = []
    for i in order:
        if all(ious[i, j] <= iou for j in keep):
            keep.append(int(i))
    return np.asarray(keep, dtype=np.intp)


def _support_boxes(boxes: np.ndarray, fraction: float) -> np.ndarray:
    b = boxes.astype(np.float64)
    cx, cy = b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2
    w, h = np.maximum(b[:, 2] * fraction, 1), np.maximum(b[:, 3] * fraction, 1)
    return np.rint(np.stack([cx - w / 2, cy - h / 2, w, h], axis=1)).astype(np.int64)


def detection_score(distances: dict[str, np.ndarray], weights: dict[str, float],
                    lambdas: dict[str, float]) -> np.ndarray:
    """Score (N,) in (0, 1] of boxes: the eq. 3 likelihood with the weights normalised to
    sum to one, ``exp(-sum_f w_f lambda_f D_f^2 / sum_f w_f)`` -- the eq. 5-weighted
    geometric mean of the per-feature similarities ``exp(-lambda_f D_f^2)``.

    With one feature it is that feature's eq. 3 likelihood. The normalisation makes scores
    of frames with different weights comparable (one threshold, ``candidates.min_score``): a
    feature eq. 5 turned down counts for less, and does not multiply the score by a
    constant. A geometric rather than arithmetic mean, so that depth and texture, similar
    everywhere in a room, do not lift every box (``docs/results/detector_config.md``).
    """
    if sum(weights[f] for f in distances) <= 0:
        return np.zeros(len(next(iter(distances.values()))))
    cost = {f: lambdas[f] * np.asarray(d, dtype=np.float64) ** 2 for f, d in distances.items()}
    return np.exp(-lk.weighted_mean(cost, weights))


def _refine_positions(best: np.ndarray, mean: np.ndarray, peak: np.ndarray,
                      wh: np.ndarray) -> np.ndarray:
    """(12, 2) positions tried for a candidate: its best particle, the likelihood-weighted
    mean of its particles, the map's peak, and a 3 x 3 grid of quarter-window steps around
    the best particle."""
    g = np.array([-0.25, 0.0, 0.25])
    gx, gy = np.meshgrid(g, g)
    grid = best[None, :] + np.stack([gx.ravel(), gy.ravel()], axis=1) * wh[None, :]
    return np.concatenate([best[None], mean[None], peak[None], grid])


def _shapes(model, config) -> list[np.ndarray]:
    """Physical window shapes (2,) tried for candidate boxes: the model's, and with
    ``candidates.box_shapes`` the same turned by 90 degrees and a square of the same area."""
    size = np.asarray(model.size_m, dtype=np.float64)
    if not config.candidates.box_shapes:
        return [size]
    sq = np.full(2, np.sqrt(size[0] * size[1]))
    return [size, size[::-1].copy(), sq]


def _candidates(ff, depth, K, model, refs, config, pmap, xy, p, wh, weights,
                background=None):
    """Candidates of the thresholded map. A candidate's position is, among its refinement
    positions, the one where the *whole* window fits best (eq. 3 without parts: parts let
    particles find partial views, but half-window matches are offset from the centre), over
    the window shapes of ``_shapes``; its score (module doc, step 5) uses the distances of
    the full configuration there."""
    thr = config.candidates.map_threshold
    binary = (pmap >= thr).astype(np.uint8)
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n_lab <= 1:
        return []
    h, w = pmap.shape
    # the regions with the highest peaks only: at most 2 x max_detections are re-scored
    peak_of = np.zeros(n_lab)
    for lab in range(1, n_lab):
        x, y, bw, bh = (int(v) for v in stats[lab, :4])
        peak_of[lab] = pmap[y:y + bh, x:x + bw][labels[y:y + bh, x:x + bw] == lab].max()
    cap = 2 * config.candidates.max_detections
    keep_labels = 1 + np.argsort(-peak_of[1:], kind="stable")[:cap]
    ix = np.clip(np.rint(xy[:, 0]).astype(np.intp), 0, w - 1)
    iy = np.clip(np.rint(xy[:, 1]).astype(np.intp), 0, h - 1)
    lab_of = labels[iy, ix]
    tries, regions, peaks = [], [], []
    for lab in sorted(int(v) for v in keep_labels):
        x, y, bw, bh = (int(v) for v in stats[lab, :4])
        sub = np.where(labels[y:y + bh, x:x + bw] == lab, pmap[y:y + bh, x:x + bw], -1.0)
        pk = np.unravel_index(int(np.argmax(sub)), sub.shape)
        peak_xy = np.array([x + pk[1], y + pk[0]], dtype=np.float64)
        inside = np.flatnonzero(lab_of == lab)
        if inside.size == 0:  # region made only by supports
            best, mean, size = peak_xy, peak_xy, np.median(wh, axis=0)
        else:
            pw = p[inside]
            j = inside[np.argmax(pw)]
            best, size = xy[j], wh[j]
            mean = (pw[:, None] * xy[inside]).sum(axis=0) / max(pw.sum(), 1e-300)
        tries.append(_refine_positions(best, mean, peak_xy, size))
        regions.append((x, y, bw, bh))
        peaks.append(float(sub.max()))
    pos = np.concatenate(tries)
    lam = config.likelihood.lambdas
    whole_cfg = (with_overrides(config, {"windows.use_parts": False})
                 if config.windows.use_parts else config)
    shapes = _shapes(model, config)
    evs = [lk.evaluate(ff, depth, K, model, refs, pos, whole_cfg, size_m=sz) for sz in shapes]
    # (shape, position) pairs of each candidate, flattened shape-major
    fit = np.stack([lk.log_likelihood(e.distances, weights, lam) for e in evs])
    per = len(tries[0])
    chosen = []
    for k in range(len(tries)):
        blk = fit[:, k * per:(k + 1) * per]
        si, pi = np.unravel_index(int(np.argmax(blk)), blk.shape)
        chosen.append((int(si), k * per + int(pi)))
    boxes = np.array([evs[si].boxes_xywh[j] for si, j in chosen])
    if whole_cfg is config:
        dist = {f: np.array([evs[si].distances[f][j] for si, j in chosen])
                for f in config.likelihood.features}
    else:  # the full configuration (parts) at the chosen position and shape
        dist = {f: np.zeros(len(chosen)) for f in config.likelihood.features}
        for si in {si for si, _ in chosen}:
            ks = [k for k, (s_, _) in enumerate(chosen) if s_ == si]
            ev = lk.evaluate(ff, depth, K, model, refs, pos[[chosen[k][1] for k in ks]],
                             config, size_m=shapes[si])
            for f in config.likelihood.features:
                dist[f][ks] = ev.distances[f]
    score = detection_score(dist, weights, lam)
    if background is not None:  # how well it matches x how far it stands out of the frame
        a = config.candidates.score_relative_weight
        score = score ** (1 - a) * lk.relative_score(dist, background, weights) ** a
    out = []
    for k, (reg, peak) in enumerate(zip(regions, peaks, strict=True)):
        c = pos[chosen[k][1]]
        out.append(Candidate(region_xywh=reg, centre_xy=(float(c[0]), float(c[1])),
                             box_xywh=tuple(int(v) for v in boxes[k]),
                             score=float(score[k]), peak=peak,
                             distances={f: float(d[k]) for f, d in dist.items()}))
    return out
