"""Detection with the particle filter: iterations, the eq. 6 probability map, candidates.

``detect`` runs, for one object model on one frame:

1. particles uniformly over the image (PAPER.md "Detection");
2. ``n_iterations`` rounds of weighting (eq. 3 with the eq. 5 weights of the round),
   resampling, diffusion (annealed from ``diffusion_px`` to ``diffusion_final_px``), and
   re-drawing ``uniform_fraction`` of the particles uniformly. Resampling is a mixture
   (our choice): a ``local_fraction`` of the slots is resampled inside the particle's own
   ``mode_cell_px`` image cell, the rest over the whole image, so that a second instance
   keeps particles instead of losing them all to the best one;
3. the eq. 6 probability map over the particles of the rounds from ``map_first_iteration``
   on: particle n adds ``(P_n - P_min) / (P_max - P_min)`` over its support, the central
   ``map_support`` fraction of its window. The 1 / P_max factor of eq. 6 is one constant
   over the map; we divide by the map's peak instead, so the map lies in [0, 1] and the
   threshold is a fraction of the peak. With ``map_density_prior`` the sum is divided by the
   (shrunk) number of supports covering each pixel, so the map reads likelihood, not
   particle count (a weaker instance with few particles still forms a region);
4. candidates: connected components of the map above ``map_threshold``
   (``cv2.connectedComponentsWithStats``); the 2 x ``max_detections`` regions with the
   highest peaks are re-scored at 12 positions (best particle, weighted mean, map peak, a
   3 x 3 grid around the best); the position where the whole window fits best wins and the
   box is the depth-sized model window there (not the blob's extent);
5. the score is a weighted geometric mean (``score_relative_weight``) of
   ``detection_score`` (eq. 3 with the weights normalised to sum 1: how well the box
   matches) and ``likelihood.relative_score`` (how far its distances lie below the
   frame's background, the ``score_background_quantile`` of the first round's uniform
   particles: whether it stands out of the scene);
   candidates below ``min_score`` (or the object's calibrated threshold,
   ``object_min_scores``) are dropped, overlaps merged by non-maximum suppression;
   with ``rivals`` (the database's other objects) a candidate is dropped when another
   object's model fits its box better by more than ``rival_margin`` (weight-normalised
   eq. 3 exponent, each model with its own window: a box is claimed by the object it
   looks most like); at most ``max_detections`` kept. Candidate boxes try the model
   window, the same turned by 90 degrees and a square of its area (``box_shapes``; lying
   objects) and keep the best whole-window fit.

``detect_many`` runs several models in lock-step; with ``scene_weights`` eq. 5 takes its
minimum over all their particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from detector import likelihood as lk
from detector import particle_filter as pf
from detector import white_balance as wb
from detector.config import DetectorConfig
from detector.errors import InputError, UnknownNameError
from detector.windows import precompute


@dataclass(frozen=True)
class Detection:
    """One detected object instance."""

    object: str
    """Object name."""
    box_xywh: tuple[int, int, int, int]
    """Box x, y (top-left), width, height in reference-CCD pixels."""
    score: float
    """Detection score of the box with the final round's weights (in [0, 1]; module doc,
    step 5)."""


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


@dataclass(frozen=True, eq=False)
class IterationTrace:
    """One round of the filter, before resampling."""

    particles_xy: np.ndarray
    """(N, 2) particle positions, pixels."""
    likelihoods: np.ndarray
    """(N,) eq. 3 likelihoods."""
    window_wh: np.ndarray
    """(N, 2) window width, height, pixels."""
    weights: dict[str, float]
    """Feature -> eq. 5 weight (0 for disabled features)."""
    distances: dict[str, np.ndarray]
    """Enabled feature -> (N,) best Bhattacharyya distance."""
    ess: float
    """Effective sample size of the round's normalised likelihoods (particles)."""


@dataclass(frozen=True, eq=False)
class Trace:
    """What one detection query did (the observer sees the same)."""

    object: str
    """Object name."""
    iterations: tuple[IterationTrace, ...]
    """Every round, in order."""
    probability_map: np.ndarray
    """(H, W) float32 eq. 6 map normalised to its peak, in [0, 1]."""
    candidates: tuple[Candidate, ...]
    """Regions above the threshold, before the score cut and NMS."""


# --- input checks ----------------------------------------------------------------------------
def check_frame(frame, *, need_depth: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(colour, depth_m, K) of a Frame-like object, validated; raises InputError."""
    colour = getattr(frame, "colour", None)
    depth = getattr(frame, "depth", None)
    K = getattr(frame, "K", None)
    if colour is None or np.asarray(colour).ndim != 3 or np.asarray(colour).shape[2] != 3 \
            or np.asarray(colour).dtype != np.uint8:
        raise InputError("frame.colour must be an (H, W, 3) uint8 BGR image, got "
                         f"{None if colour is None else (np.shape(colour), np.asarray(colour).dtype)}")
    colour = np.asarray(colour)
    h, w = colour.shape[:2]
    if depth is None:
        raise InputError("frame has no depth: the detector needs frame.depth, (H, W) float32 "
                         "metres registered to the colour image (NaN invalid)")
    depth = np.asarray(depth)
    if depth.shape != (h, w) or depth.dtype.kind != "f":
        raise InputError(f"frame.depth must be ({h}, {w}) float metres like the colour image, "
                         f"got shape {depth.shape} dtype {depth.dtype}")
    if need_depth and not np.isfinite(depth).any():
        raise InputError("frame has no valid depth pixel (all NaN): windows are sized from "
                         "depth (use a configuration with depth_window=False to search scales)")
    if K is None or np.shape(K) != (3, 3):
        raise InputError(f"frame.K must be the (3, 3) intrinsics, got {None if K is None else np.shape(K)}")
    K = np.asarray(K, dtype=np.float64)
    cx, cy, fx, fy = K[0, 2], K[1, 2], K[0, 0], K[1, 1]
    if not (fx > 0 and fy > 0 and abs(cx - w / 2) <= w / 4 and abs(cy - h / 2) <= h / 4):
        raise InputError(
            f"frame size {w} x {h} does not match its intrinsics (fx {fx:g}, fy {fy:g}, "
            f"principal point ({cx:g}, {cy:g}); expected near ({w / 2:g}, {h / 2:g}))")
    return colour, depth.astype(np.float32, copy=False), K


def balance_params(config: DetectorConfig) -> dict[str, float]:
    """``config``'s keyword arguments of ``white_balance.gains_from_white_points`` and
    ``gains_to_reference`` (max gain and the cast gate)."""
    return {"max_gain": config.white_balance_max_gain,
            "ratio_from": config.white_balance_ratio_from,
            "ratio_full": config.white_balance_ratio_full}


def colour_gains(colour: np.ndarray, config: DetectorConfig) -> np.ndarray | None:
    """(3,) white-balance gains of a raw colour frame for ``config``
    (``detector.white_balance.gains``), or None when ``config.white_balance`` is off."""
    if not config.white_balance:
        return None
    return wb.gains_from_white_points(wb.white_points(colour, config.white_point_percentile),
                                      **balance_params(config))


def prepare_colour(colour: np.ndarray, config: DetectorConfig) -> np.ndarray:
    """The colour frame the features are computed on: white-balanced when
    ``config.white_balance`` (``colour_gains``), else ``colour`` itself."""
    g = colour_gains(colour, config)
    return colour if g is None else wb.apply_gains(colour, g)


def colour_key(config: DetectorConfig) -> tuple:
    """What a frame's features depend on in ``config`` (``prepare_colour`` and the colour
    smoothing): configurations sharing a key share the per-frame precompute."""
    balance = ((True, float(config.white_point_percentile),
                *(float(v) for v in balance_params(config).values()))
               if config.white_balance else (False,))
    return (*balance, float(config.colour_smooth_px))


def features_key(model) -> tuple[float, float, float, float]:
    """What the per-frame precompute depends on: ``model``'s CCT radius, threshold,
    relative threshold and smoothing (models sharing a key share one ``frame_features``)."""
    return (float(model.cct_radius), float(model.cct_threshold), float(model.cct_relative),
            float(model.cct_smooth))


def frame_features(colour: np.ndarray, depth_m: np.ndarray, model, *,
                   colour_smooth: float = 0.0, class_table: np.ndarray | None = None):
    """Per-frame precompute for ``model``'s CCT parameters (as its references were made);
    ``colour_smooth``: the configuration's ``colour_smooth_px``; ``class_table``: a
    ``features.cct_class_table()`` to reuse (built here when None: about 3 ms)."""
    radius, threshold, relative, smooth = features_key(model)
    return precompute(colour, depth_m, cct_radius=radius, cct_threshold=threshold,
                      cct_relative=relative, cct_smooth=smooth, colour_smooth=colour_smooth,
                      class_table=class_table)


def shared_frame_features(colour: np.ndarray, depth_m: np.ndarray, models, *,
                          known: dict | None = None, colour_smooth: float = 0.0) -> list:
    """``frame_features`` for each of ``models``, computed once per distinct
    ``features_key`` (a database's models usually share one). ``known``: features already
    computed, by ``features_key``, to reuse."""
    done: dict[tuple, object] = dict(known or {})
    out = []
    for m in models:
        key = features_key(m)
        if key not in done:
            done[key] = frame_features(colour, depth_m, m, colour_smooth=colour_smooth)
        out.append(done[key])
    return out


def query_features(colour: np.ndarray, depth_m: np.ndarray, models, config: DetectorConfig
                   ) -> list:
    """The features ``detect`` computes for ``config`` on a frame's raw ``colour``, for each
    of ``models``: ``prepare_colour`` then ``shared_frame_features`` with the
    configuration's colour smoothing. Pass them to ``detect(..., features=)``."""
    return shared_frame_features(prepare_colour(colour, config), depth_m, models,
                                 colour_smooth=config.colour_smooth_px)


class SharedQueryFeatures:
    """``query_features`` of one frame for ``models`` under several configurations, computed
    once per ``colour_key`` (methods that prepare the frame alike share them).

    ``features(config)`` -> the list, in the order of ``models``; ``of(config, name)`` -> one
    model's entry."""

    def __init__(self, colour: np.ndarray, depth_m: np.ndarray, models) -> None:
        self._colour, self._depth, self._models = colour, depth_m, list(models)
        self._index = {m.name: i for i, m in enumerate(self._models)}
        self._done: dict[tuple, list] = {}

    def features(self, config: DetectorConfig) -> list:
        key = colour_key(config)
        if key not in self._done:
            self._done[key] = query_features(self._colour, self._depth, self._models, config)
        return self._done[key]

    def of(self, config: DetectorConfig, name: str):
        return self.features(config)[self._index[name]]


# --- map, candidates, NMS --------------------------------------------------------------------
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


def _cells(xy: np.ndarray, cell_px: int, width: int) -> np.ndarray:
    """(N,) index of the square image cell of side ``cell_px`` holding each particle."""
    cols = -(-width // cell_px)
    c = np.floor(xy / cell_px).astype(np.int64)
    return c[:, 1] * cols + c[:, 0]


# --- the query -------------------------------------------------------------------------------
def detection_score(distances: dict[str, np.ndarray], weights: dict[str, float],
                    lambdas: dict[str, float]) -> np.ndarray:
    """Score (N,) in (0, 1] of boxes: the eq. 3 likelihood with the weights normalised to
    sum to one, ``exp(-sum_f w_f lambda_f D_f^2 / sum_f w_f)`` -- the eq. 5-weighted
    geometric mean of the per-feature similarities ``exp(-lambda_f D_f^2)``.

    With one feature it is that feature's eq. 3 likelihood. The normalisation makes scores
    of frames with different weights comparable (one threshold, ``min_score``): a feature
    eq. 5 turned down counts for less, and does not multiply the score by a constant.
    (Measured on a tuning scene set: against the weighted arithmetic mean of similarities,
    this form raised the normal-light F-measure from 0.09 to 0.36 with per-query weights,
    because depth and texture, similar everywhere in a room, no longer lift every box.)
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
    ``box_shapes`` the same turned by 90 degrees and a square of the same area."""
    size = np.asarray(model.size_m, dtype=np.float64)
    if not config.box_shapes:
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
    thr = config.map_threshold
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
    keep_labels = 1 + np.argsort(-peak_of[1:], kind="stable")[:2 * config.max_detections]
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
    lam = config.lambdas
    whole_cfg = config.with_(use_parts=False) if config.use_parts else config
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
                for f in config.features}
    else:  # the full configuration (parts) at the chosen position and shape
        dist = {f: np.zeros(len(chosen)) for f in config.features}
        for si in {si for si, _ in chosen}:
            ks = [k for k, (s_, _) in enumerate(chosen) if s_ == si]
            ev = lk.evaluate(ff, depth, K, model, refs, pos[[chosen[k][1] for k in ks]],
                             config, size_m=shapes[si])
            for f in config.features:
                dist[f][ks] = ev.distances[f]
    score = detection_score(dist, weights, lam)
    if background is not None:  # how well it matches x how far it stands out of the frame
        a = config.score_relative_weight
        score = score ** (1 - a) * lk.relative_score(dist, background, weights) ** a
    out = []
    for k, (reg, peak) in enumerate(zip(regions, peaks, strict=True)):
        c = pos[chosen[k][1]]
        out.append(Candidate(region_xywh=reg, centre_xy=(float(c[0]), float(c[1])),
                             box_xywh=tuple(int(v) for v in boxes[k]),
                             score=float(score[k]), peak=peak,
                             distances={f: float(d[k]) for f, d in dist.items()}))
    return out


def detect(frame, model, *, config: DetectorConfig, rng: np.random.Generator,
           observer=None, features=None, rivals=None,
           rival_features=None) -> tuple[list[Detection], Trace]:
    """Detect every instance of ``model`` in ``frame`` -> (detections, trace).

    ``features``: a ``precompute`` result for this frame and the model's CCT parameters,
    to share between queries (``detect_many`` does); computed here when None. ``rivals``:
    the other objects' models (e.g. the rest of the database; ``model`` itself is skipped),
    against which each detection is checked (``config.rival_margin``); ``rival_features``
    their ``precompute`` results, in the same order (computed when None). Features passed
    in must be ``query_features`` of the frame for ``config``.
    """
    colour, depth, K = check_frame(frame, need_depth=config.depth_window)
    if features is None or (rivals and rival_features is None):
        colour = prepare_colour(colour, config)
    if features is None:
        features = frame_features(colour, depth, model, colour_smooth=config.colour_smooth_px)
    pairs = _rival_pairs(colour, depth, model, features, rivals, rival_features,
                         colour_smooth=config.colour_smooth_px)
    (dets, trace), = _run(depth, K, [model], [features], config=config, rng=rng,
                          observer=observer, scene_weights=False, rivals=[pairs])
    return dets, trace


def _rival_pairs(colour, depth, model, features, rivals, rival_features, *,
                 colour_smooth: float) -> list:
    """[(rival model, its frame features)] for ``rivals`` other than ``model`` (by name);
    features shared with ``model``'s when their CCT parameters agree."""
    if not rivals:
        return []
    rivals = list(rivals)
    if rival_features is None:
        rival_features = shared_frame_features(colour, depth, rivals,
                                               known={features_key(model): features},
                                               colour_smooth=colour_smooth)
    elif len(rival_features) != len(rivals):
        raise InputError(f"rival_features has {len(rival_features)} entries for "
                         f"{len(rivals)} rivals")
    return [(m, ff) for m, ff in zip(rivals, rival_features, strict=True)
            if m.name != model.name]


def fits_at(pairs, depth, K, xy: np.ndarray, weights: dict[str, float],
            config: DetectorConfig) -> np.ndarray:
    """(M, N) weight-normalised eq. 3 exponent ``-sum_f w_f lambda_f D_f^2 / sum_f w_f`` of
    each (model, frame features) of ``pairs`` at positions xy (N, 2), each model with its
    own depth-sized window (higher: fits better)."""
    wsum = sum(weights[f] for f in config.features)
    out = []
    for m, ff in pairs:
        ev = lk.evaluate(ff, depth, K, m, lk.references(m, config.features), xy, config)
        out.append(lk.log_likelihood(ev.distances, weights, config.lambdas) / max(wsum, 1e-12))
    return np.stack(out) if out else np.zeros((0, len(xy)))


def _beaten_by_rivals(own, rivals, depth, K, cands, weights, config) -> np.ndarray:
    """(K,) bool: candidates whose box another object's model fits better than ``own``'s
    by more than ``config.rival_margin`` (all False without rivals or margin)."""
    if config.rival_margin is None or not rivals or not cands:
        return np.zeros(len(cands), bool)
    xy = np.array([c.centre_xy for c in cands], dtype=np.float64)
    mine = fits_at([own], depth, K, xy, weights, config)[0]
    best_rival = fits_at(rivals, depth, K, xy, weights, config).max(axis=0)
    return best_rival - mine > config.rival_margin


def _scene_eq5(evs, config) -> dict[str, float]:
    """Eq. 5 over the particles of every query of the frame (all objects together)."""
    joint = {f: np.concatenate([ev.distances[f] for ev in evs]) for f in config.features}
    return lk.adaptive_weights(joint, config.lambdas, adaptive=config.adaptive_weights)


def _run(depth, K, models, features, *, config, rng, observer, scene_weights: bool,
         rivals=None):
    """The filter for one or several models in lock-step -> [(detections, trace)] per model.

    With ``scene_weights`` the eq. 5 weights of a round are computed over the particles of
    all models (the scene's particles) and shared; otherwise per model. Random draws go
    model by model within each round (one model: the plain single-query order).
    ``rivals``: per model, the [(model, features)] its detections are checked against.
    """
    h, w = depth.shape
    lam = config.lambdas
    n = config.n_particles
    refs = [lk.references(m, config.features) for m in models]
    xys = [pf.init_uniform(rng, n, width=w, height=h) for _ in models]
    iters = [[] for _ in models]
    pooled = [([], [], [], []) for _ in models]  # supports, likelihoods, positions, sizes
    weights = [{} for _ in models]
    for it in range(config.n_iterations):
        evs = [lk.evaluate(ff, depth, K, m, r, xy, config)
               for ff, m, r, xy in zip(features, models, refs, xys, strict=True)]
        shared = _scene_eq5(evs, config) if scene_weights else None
        for q, (m, ev) in enumerate(zip(models, evs, strict=True)):
            xy = xys[q]
            wq = shared if shared is not None else lk.adaptive_weights(
                ev.distances, lam, adaptive=config.adaptive_weights)
            weights[q] = wq
            p = lk.likelihood(ev.distances, wq, lam)
            tr = IterationTrace(particles_xy=xy, likelihoods=p,
                                window_wh=ev.boxes_xywh[:, 2:].astype(np.float64),
                                weights=wq, distances=ev.distances,
                                ess=pf.effective_sample_size(p))
            iters[q].append(tr)
            if observer is not None:
                observer.on_iteration(object_name=m.name, iteration=it, particles_xy=xy,
                                      likelihoods=p, window_wh=tr.window_wh, weights=wq,
                                      distances=ev.distances)
            if it >= config.map_first_iteration:
                for lst, v in zip(pooled[q], (_support_boxes(ev.boxes_xywh, config.map_support),
                                              p, xy, tr.window_wh), strict=True):
                    lst.append(v)
            if it < config.n_iterations - 1:
                xys[q] = _next_particles(rng, xy, p, it, config, w, h)
    out = []
    for q, m in enumerate(models):
        sup, ps, xy_all, wh_all = (np.concatenate(v) for v in pooled[q])
        pmap = probability_map(sup, ps, width=w, height=h, density_prior=config.map_density_prior,
                               stride=config.map_stride_px)
        if observer is not None:
            observer.on_map(object_name=m.name, probability_map=pmap,
                            threshold=config.map_threshold)
        bq = config.score_background_quantile
        background = None if bq is None else {
            f: float(np.quantile(d, bq)) for f, d in iters[q][0].distances.items()}
        cands = _candidates(features[q], depth, K, m, refs[q], config, pmap, xy_all, ps,
                            wh_all, weights[q], background)
        floor = config.min_score_for(m.name)
        kept = [c for c in cands if c.score >= floor]
        dets: list[Detection] = []
        if kept:
            keep = nms(np.array([c.box_xywh for c in kept]), np.array([c.score for c in kept]),
                       iou=config.nms_iou)
            survivors = [kept[i] for i in keep]
            beaten = _beaten_by_rivals((m, features[q]), rivals[q] if rivals else None,
                                       depth, K, survivors, weights[q], config)
            survivors = [c for c, b in zip(survivors, beaten, strict=True) if not b]
            dets = [Detection(object=m.name, box_xywh=c.box_xywh, score=c.score)
                    for c in survivors[:config.max_detections]]
        if observer is not None:
            observer.on_detections(object_name=m.name, candidates=cands, detections=dets)
        out.append((dets, Trace(object=m.name, iterations=tuple(iters[q]),
                                probability_map=pmap, candidates=tuple(cands))))
    return out


def _next_particles(rng, xy, p, it, config, w, h):
    """Resample (mixture of in-cell and global), diffuse, re-draw a uniform fraction."""
    n = len(xy)
    if config.local_fraction > 0:
        idx = pf.resample_mixture(rng, p, _cells(xy, config.mode_cell_px, w),
                                  local_fraction=config.local_fraction, scheme=config.resampling)
    else:
        idx = pf.resample(rng, p, scheme=config.resampling)
    sigma = pf.annealed_sigma(config.diffusion_px, config.diffusion_final_px, it,
                              config.n_iterations - 1)
    xy = pf.diffuse(rng, xy[idx], sigma_px=sigma, width=w, height=h)
    k = int(round(config.uniform_fraction * n))
    if k:
        which = rng.choice(n, size=k, replace=False)
        xy[which] = pf.init_uniform(rng, k, width=w, height=h)
    return xy


def select_models(models, names=None) -> list:
    """The models named in ``names`` (all when None); an unknown name lists the known ones."""
    by_name = {m.name: m for m in (models.values() if isinstance(models, dict) else models)}
    if names is None:
        return list(by_name.values())
    names = [names] if isinstance(names, str) else list(names)
    for nm in names:
        if nm not in by_name:
            raise UnknownNameError("object", nm, by_name)
    return [by_name[nm] for nm in names]


def detect_many(frame, models, *, config: DetectorConfig, rng: np.random.Generator,
                observer=None, rivals=None) -> tuple[list[Detection], dict[str, Trace]]:
    """``detect`` for several models on one frame, sharing the per-frame precompute.

    With ``config.scene_weights`` the models' filters run in lock-step and eq. 5 takes its
    minimum over the particles of all of them: a feature is turned down when it matches
    badly *everywhere in the scene for every object* (colour in the dark), not merely
    because the object queried is absent (PAPER.md 4.1: "the distances of all particles").

    Each detection is checked against the other models queried and ``rivals`` (more
    models, e.g. the rest of the database; ``config.rival_margin``). Boxes of different
    objects overlapping more than ``cross_object_iou`` keep only the best-scoring one (one
    place holds one object). Returns (detections sorted by score descending, object ->
    trace).
    """
    models = select_models(models)
    colour, depth, K = check_frame(frame, need_depth=config.depth_window)
    colour = prepare_colour(colour, config)
    names = {m.name for m in models}
    pool = models + [r for r in dict((r.name, r) for r in rivals or ()).values()
                     if r.name not in names]
    pool_ff = shared_frame_features(colour, depth, pool, colour_smooth=config.colour_smooth_px)
    pairs = [[(r, ff) for r, ff in zip(pool, pool_ff, strict=True) if r.name != m.name]
             for m in models]
    res = _run(depth, K, models, pool_ff[:len(models)], config=config, rng=rng,
               observer=observer, scene_weights=config.scene_weights, rivals=pairs)
    dets = [d for ds, _ in res for d in ds]
    traces = {m.name: tr for m, (_, tr) in zip(models, res, strict=True)}
    return suppress_across_objects(dets, iou=config.cross_object_iou), traces


def suppress_across_objects(detections: list[Detection], *, iou: float) -> list[Detection]:
    """Detections sorted by score (descending); of boxes of any objects overlapping more
    than ``iou``, only the best-scoring is kept (``iou`` >= 1 keeps all)."""
    dets = sorted(detections, key=lambda d: -d.score)
    if iou >= 1 or len(dets) < 2:
        return dets
    keep = nms(np.array([d.box_xywh for d in dets]), np.array([d.score for d in dets]), iou=iou)
    return [dets[i] for i in sorted(keep)]
