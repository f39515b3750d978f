"""Particle likelihood with adaptive feature weights (PAPER.md 4.1-4.3).

For each particle (x, y):

1. **Depth at the particle.** The registered depth at the pixel; when it is NaN, the valid
   depth nearest to the pixel within ``windows.depth_search_radius_px`` (sensor holes are small and
   the surface around them is usually the same one). When there is none, the particle sits
   on a large hole (out of range, absorbing surface, sensor shadow): its window takes the
   model's middle reference scale, and its depth histogram is whatever valid depth the window
   holds (none: the zero histogram, at distance 1 from every reference). Such a particle is
   thus scored *with* a maximal depth distance rather than without the depth term: skipping
   the term would favour particles on invalid depth over particles on real surfaces. When a
   whole frame lacks depth, every depth distance is 1 and eq. 5 turns the depth weight down.
2. **Window size** ``size_px = f_px * size_m / z`` (width with fx, height with fy), clipped to
   [``windows.min_window_px``, ``max_window_px``] (section 4.2).
3. **Scale**: the reference scale whose capture pixel size is nearest (in log ratio) to the
   window's size (section 4.2).
4. **Distances**: Bhattacharyya distances of the window's colour, texture and depth
   histograms to every view's reference of that scale. Parts (section 4.3): the whole
   window is compared with part 0 (the whole reference); a half-size window centred at the
   particle is compared with every other part (a 2 x 2 grid: the quarters). Per feature the
   smallest distance over all (view, part) references is kept. With ``windows.part_matching``
   "layout" instead, each grid part of the particle's window is compared with the same
   part of the same view, and per view the root mean square of the whole's and the parts'
   distances is taken before the minimum over views.
5. **Weights** (eq. 5): ``w_f = min(1 / min_n(lambda_f D_f,n^2), 1)`` over the current
   particles, recomputed at every call.
6. **Likelihood** (eq. 3): ``P_n = exp(-sum_f w_f lambda_f D_f,n^2)``.

``fixed-scale`` configurations (``windows.depth_window`` False) evaluate every particle at every
reference scale's own window size and keep, per particle, the scale with the smallest
unweighted sum ``sum_f lambda_f D_f^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pfmf.detector.config import FEATURES, DetectorConfig
from pfmf.detector.features import bhattacharyya_from_sqrt
from pfmf.detector.windows.histograms import window_histograms

from pfmf.errors import InputError


# --- references ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class References:
    """Square roots of one model's reference histograms, grouped for the distance products."""

    whole: dict[str, np.ndarray]
    """Feature -> (S, V, M) sqrt of the part-0 (whole reference) histograms."""
    parts: dict[str, np.ndarray]
    """Feature -> (S, V * (P - 1), M) sqrt of the other parts' histograms (P - 1 may be 0)."""
    scales_px: np.ndarray
    """(S,) reference window size of each scale (pixels, the model's ``scales_px``)."""


def references(model, features: tuple[str, ...]) -> References:
    """Regroup ``model``'s (V, S, P, M) arrays for ``features`` (once per detection query)."""
    whole, parts = {}, {}
    for f in features:
        arr = np.asarray(getattr(model, f), dtype=np.float32)  # (V, S, P, M)
        v, s, p, m = arr.shape
        whole[f] = np.sqrt(np.ascontiguousarray(arr[:, :, 0].transpose(1, 0, 2)))
        rest = arr[:, :, 1:].transpose(1, 0, 2, 3).reshape(s, v * (p - 1), m)
        parts[f] = np.sqrt(np.ascontiguousarray(rest))
    return References(whole=whole, parts=parts,
                      scales_px=np.asarray(model.scales_px, dtype=np.float64))


# --- depth and windows -----------------------------------------------------------------------
def _ring_offsets(radius: int) -> np.ndarray:
    """(K, 2) integer offsets (dx, dy) of the square neighbourhood, nearest first."""
    r = np.arange(-radius, radius + 1)
    dx, dy = np.meshgrid(r, r)
    off = np.stack([dx.ravel(), dy.ravel()], axis=1)
    order = np.lexsort((off[:, 1], off[:, 0], (off**2).sum(axis=1)))
    return off[order]


def depth_at(depth_m: np.ndarray, xy: np.ndarray, *, radius_px: int) -> np.ndarray:
    """Depth (N,) metres at particles xy (N, 2): the pixel's, else the nearest valid one
    within ``radius_px`` (Chebyshev), else NaN."""
    h, w = depth_m.shape
    ix = np.clip(np.rint(xy[:, 0]).astype(np.intp), 0, w - 1)
    iy = np.clip(np.rint(xy[:, 1]).astype(np.intp), 0, h - 1)
    z = depth_m[iy, ix].astype(np.float64)
    bad = ~np.isfinite(z)
    if radius_px <= 0 or not bad.any():
        return z
    off = _ring_offsets(radius_px)[1:]
    bx = np.clip(ix[bad, None] + off[None, :, 0], 0, w - 1)
    by = np.clip(iy[bad, None] + off[None, :, 1], 0, h - 1)
    zz = depth_m[by, bx]
    ok = np.isfinite(zz) & (zz > 0)
    first = np.argmax(ok, axis=1)
    found = ok[np.arange(first.size), first]
    z[bad] = np.where(found, zz[np.arange(first.size), first], np.nan)
    return z


def window_size_px(z_m: np.ndarray, *, K: np.ndarray, size_m: np.ndarray,
                   fallback_px: np.ndarray, min_px: int, max_px: int) -> np.ndarray:
    """Window (N, 2) width, height in pixels: f * size_m / z, ``fallback_px`` (2,) where z
    is NaN, clipped to [min_px, max_px]."""
    f = np.array([K[0, 0], K[1, 1]], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        wh = f[None, :] * np.asarray(size_m, dtype=np.float64)[None, :] / z_m[:, None]
    wh = np.where(np.isfinite(wh) & (wh > 0), wh, np.asarray(fallback_px)[None, :])
    return np.clip(wh, min_px, max_px)


def boxes_at(xy: np.ndarray, wh: np.ndarray, *, width: int, height: int) -> np.ndarray:
    """Integer boxes (N, 4) x, y, w, h centred at xy (N, 2) of size wh (N, 2), clipped to the
    image (at least 1 x 1 pixel)."""
    w = np.maximum(np.rint(wh[:, 0]), 1)
    h = np.maximum(np.rint(wh[:, 1]), 1)
    x0 = np.clip(np.rint(xy[:, 0] - w / 2), 0, width - 1)
    y0 = np.clip(np.rint(xy[:, 1] - h / 2), 0, height - 1)
    x1 = np.clip(np.rint(xy[:, 0] - w / 2) + w, x0 + 1, width)
    y1 = np.clip(np.rint(xy[:, 1] - h / 2) + h, y0 + 1, height)
    return np.stack([x0, y0, x1 - x0, y1 - y0], axis=1).astype(np.int64)


def nearest_scale(size_px: np.ndarray, scales_px: np.ndarray) -> np.ndarray:
    """Index (N,) of the reference scale nearest in log ratio to each window size (N,)."""
    d = np.abs(np.log(np.maximum(size_px, 1e-9))[:, None] - np.log(scales_px)[None, :])
    return np.argmin(d, axis=1)


def _window_size_scalar(wh: np.ndarray) -> np.ndarray:
    """The size compared with ``scales_px``: the geometric mean of width and height."""
    return np.sqrt(wh[:, 0] * wh[:, 1])


# --- distances -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Evaluation:
    """The features of a set of particles against one model."""

    boxes_xywh: np.ndarray
    """(N, 4) int whole windows, pixels."""
    scale: np.ndarray
    """(N,) int reference scale used."""
    depth_m: np.ndarray
    """(N,) depth at each particle (NaN: none near)."""
    distances: dict[str, np.ndarray]
    """Enabled feature -> (N,) best Bhattacharyya distance over (view, part) references."""
    histograms: object = None
    """The enabled features' (N, M) histograms of the whole windows ``boxes_xywh`` (the
    ``windows.window_histograms`` rows the distances came from); None from the fixed-scale
    search, whose windows differ per scale."""


class _Rows:
    """A row range of a ``WindowHistograms``, feature arrays sliced on access."""

    def __init__(self, wh, rows: slice):
        self._wh, self._rows = wh, rows

    def __getattr__(self, f: str) -> np.ndarray:
        return getattr(self._wh, f)[self._rows]


def _hist(wh, f: str) -> np.ndarray:
    return getattr(wh, f)


def window_rules(model) -> dict:
    """Keyword arguments of ``windows.window_histograms`` that read a window as ``model``'s
    references were made: depth range and bins, floor quantile, anchor, region, foreground."""
    return dict(depth_extent_m=float(model.depth_extent_m), n_depth_bins=int(model.n_depth_bins),
                floor_quantile=float(model.depth_floor_quantile),
                depth_anchor=model.depth_anchor, depth_region=model.depth_region,
                foreground=model.foreground_mode if model.query_foreground else False)


def layout_boxes(xy: np.ndarray, wh: np.ndarray, parts_unit: np.ndarray, *, width: int,
                 height: int) -> np.ndarray:
    """(N * K, 4) boxes of the K grid parts ``parts_unit`` (K, 4) (unit x, y, w, h inside
    the window) of the windows of size wh (N, 2) centred at xy (N, 2), particle-major; laid
    out on the unclipped window, each part then clipped like ``boxes_at``."""
    u = np.asarray(parts_unit, dtype=np.float64)
    top_left = xy - wh / 2
    centres = top_left[:, None, :] + (u[None, :, :2] + u[None, :, 2:] / 2) * wh[:, None, :]
    sizes = u[None, :, 2:] * wh[:, None, :]
    return boxes_at(centres.reshape(-1, 2), sizes.reshape(-1, 2), width=width, height=height)


def _layout_distances(a_whole, a_parts, refs: References, f: str, s: int) -> np.ndarray:
    """(n,) per-view root mean square of the whole's and each part's distance to the same
    part of that view, minimum over views. a_whole (n, M), a_parts (n, K, M) square roots."""
    ref_w = refs.whole[f][s]  # (V, M)
    v = ref_w.shape[0]
    k = a_parts.shape[1]
    ref_p = refs.parts[f][s].reshape(v, k, -1)  # (V, K, M), view-major as ``references``
    sq = bhattacharyya_from_sqrt(a_whole, ref_w) ** 2  # (n, V)
    for j in range(k):
        sq = sq + bhattacharyya_from_sqrt(a_parts[:, j], ref_p[:, j]) ** 2
    return np.sqrt(sq / (k + 1)).min(axis=1)


def _best_distances(ff, model, refs: References, boxes: np.ndarray, half_boxes,
                    scale: np.ndarray, features: tuple[str, ...], *,
                    layout: bool = False) -> tuple[dict[str, np.ndarray], object]:
    """(feature -> (n,) best distance, the whole windows' histograms)."""
    # the disabled features' histograms are not built
    kw = dict(window_rules(model), features=tuple(features))
    n = boxes.shape[0]
    if layout:  # half_boxes: (n * K, 4) grid parts, particle-major
        both = window_histograms(ff, np.concatenate([boxes, half_boxes]), **kw)
        k = half_boxes.shape[0] // max(n, 1)
        out = {f: np.ones(n) for f in features}
        for f in features:
            h = np.sqrt(_hist(both, f).astype(np.float32, copy=False))
            a_w, a_p = h[:n], h[n:].reshape(n, k, -1)
            for s in np.unique(scale):
                sel = np.flatnonzero(scale == s)
                out[f][sel] = _layout_distances(a_w[sel], a_p[sel], refs, f, int(s))
        return out, _Rows(both, slice(0, n))
    if half_boxes is None:
        whole, part = window_histograms(ff, boxes, **kw), None
    else:  # one call for both window sets
        both = window_histograms(ff, np.concatenate([boxes, half_boxes]), **kw)
        whole = _Rows(both, slice(0, n))
        part = _Rows(both, slice(n, 2 * n))
    out = {f: np.ones(n) for f in features}
    sels = [(s, np.flatnonzero(scale == s)) for s in np.unique(scale)]
    for f in features:  # square roots once per window set; rows of a scale gathered from them
        a_all = np.sqrt(_hist(whole, f).astype(np.float32, copy=False))
        # part windows come only with part references (``_part_windows``)
        ap_all = None if part is None else np.sqrt(_hist(part, f).astype(np.float32, copy=False))
        for s, sel in sels:
            d = bhattacharyya_from_sqrt(a_all[sel], refs.whole[f][s]).min(axis=1)
            if ap_all is not None:
                dp = bhattacharyya_from_sqrt(ap_all[sel], refs.parts[f][s]).min(axis=1)
                d = np.minimum(d, dp)
            out[f][sel] = d
    return out, whole


def _part_windows(xy, wh, model, refs: References, config: DetectorConfig, width: int,
                  height: int):
    """(part boxes or None, layout?) for ``_best_distances``: none without ``use_parts`` or
    part references; the half-size window at the particle (``best``); the grid parts of the
    window (``layout``)."""
    if not config.windows.use_parts or not any(p.shape[1] for p in refs.parts.values()):
        return None, False
    if config.windows.part_matching == "layout":
        return layout_boxes(xy, wh, np.asarray(model.parts_unit)[1:], width=width,
                            height=height), True
    return boxes_at(xy, wh / 2, width=width, height=height), False


def depth_windows(depth_m: np.ndarray, K: np.ndarray, model, refs: References,
                  xy: np.ndarray, config: DetectorConfig, *, size_m: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth-sized windows (section 4.2) at particles xy (N, 2) -> (boxes_xywh (N, 4),
    window width, height (N, 2) pixels, depth (N,) metres, NaN where none was found: those
    windows get the middle reference scale's size)."""
    h, w = depth_m.shape
    z = depth_at(depth_m, xy, radius_px=config.windows.depth_search_radius_px)
    size_m = np.asarray(model.size_m if size_m is None else size_m, dtype=np.float64)
    aspect = size_m / np.sqrt(size_m[0] * size_m[1])
    mid = refs.scales_px[len(refs.scales_px) // 2]
    wh = window_size_px(z, K=K, size_m=size_m, fallback_px=mid * aspect,
                        min_px=config.windows.min_window_px, max_px=config.windows.max_window_px)
    return boxes_at(xy, wh, width=w, height=h), wh, z


def evaluate(ff, depth_m: np.ndarray, K: np.ndarray, model, refs: References,
             xy: np.ndarray, config: DetectorConfig, *,
             size_m: np.ndarray | None = None) -> Evaluation:
    """Windows, scales and best per-feature distances of particles xy (N, 2).

    ``size_m``: (2,) physical window width, height to use instead of ``model.size_m``
    (candidate boxes try the swapped and square shapes of a lying or turned object)."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] == 0:
        raise InputError(f"particles must be (N, 2) with N >= 1, got shape {xy.shape}")
    size_m = np.asarray(model.size_m if size_m is None else size_m, dtype=np.float64)
    feats = config.likelihood.features
    h, w = depth_m.shape
    if config.windows.depth_window:
        boxes, wh, z = depth_windows(depth_m, K, model, refs, xy, config, size_m=size_m)
        scale = nearest_scale(_window_size_scalar(wh), refs.scales_px)
        half, layout = _part_windows(xy, wh, model, refs, config, w, h)
        d, hists = _best_distances(ff, model, refs, boxes, half, scale, feats, layout=layout)
        return Evaluation(boxes_xywh=boxes, scale=scale, depth_m=z, distances=d,
                          histograms=hists)
    # fixed-scale search: every scale's own window size at every particle
    z = depth_at(depth_m, xy, radius_px=config.windows.depth_search_radius_px)
    aspect = size_m / np.sqrt(size_m[0] * size_m[1])
    lo, hi = config.windows.min_window_px, config.windows.max_window_px
    n, n_scales = xy.shape[0], refs.scales_px.size
    lam = config.likelihood.lambdas
    best_cost = np.full(n, np.inf)
    best = (np.zeros((n, 4), np.int64), np.zeros(n, np.intp), {f: np.ones(n) for f in feats})
    for s in range(n_scales):
        wh = np.clip(np.broadcast_to(refs.scales_px[s] * aspect, (n, 2)), lo, hi)
        scale = np.full(n, s, dtype=np.intp)
        boxes = boxes_at(xy, wh, width=w, height=h)
        half, layout = _part_windows(xy, wh, model, refs, config, w, h)
        d, _ = _best_distances(ff, model, refs, boxes, half, scale, feats, layout=layout)
        cost = sum(lam[f] * d[f] ** 2 for f in feats)
        better = cost < best_cost
        best_cost = np.where(better, cost, best_cost)
        best[0][better] = boxes[better]
        best[1][better] = s
        for f in feats:
            best[2][f][better] = d[f][better]
    return Evaluation(boxes_xywh=best[0], scale=best[1], depth_m=z, distances=best[2])


# --- eq. 5 and eq. 3 -------------------------------------------------------------------------
def adaptive_weights(distances: dict[str, np.ndarray], lambdas: dict[str, float], *,
                     adaptive: bool = True) -> dict[str, float]:
    """Eq. 5: feature -> ``min(1 / min_n(lambda_f D_f,n^2), 1)`` (1 when not adaptive).

    Features absent from ``distances`` (disabled) get weight 0.
    """
    out = {f: 0.0 for f in FEATURES}
    for f, d in distances.items():
        if not adaptive:
            out[f] = 1.0
            continue
        best = float(lambdas[f] * np.min(np.asarray(d, dtype=np.float64) ** 2))
        out[f] = 1.0 if best <= 1.0 else 1.0 / best
    return out


def weighted_mean(values: dict[str, np.ndarray], weights: dict[str, float]) -> np.ndarray:
    """(N,) eq. 5-weighted mean over the features of per-feature values (N,):
    ``sum_f w_f v_f / sum_f w_f``; zeros when every weight is 0."""
    num, den = 0.0, 0.0
    for f, v in values.items():
        num = num + weights[f] * np.asarray(v, dtype=np.float64)
        den += weights[f]
    if den <= 0:
        return np.zeros(len(next(iter(values.values()))))
    return np.asarray(num) / den


def log_likelihood(distances: dict[str, np.ndarray], weights: dict[str, float],
                   lambdas: dict[str, float]) -> np.ndarray:
    """Eq. 3 exponent: ``-sum_f w_f lambda_f D_f,n^2`` -> (N,)."""
    total = None
    for f, d in distances.items():
        term = weights[f] * lambdas[f] * np.asarray(d, dtype=np.float64) ** 2
        total = term if total is None else total + term
    return -total


def normalised_log_likelihood(distances: dict[str, np.ndarray], weights: dict[str, float],
                              lambdas: dict[str, float]) -> np.ndarray:
    """Eq. 3 exponent with the weights normalised to sum to one,
    ``-sum_f w_f lambda_f D_f^2 / sum_f w_f`` (any shape of distances; higher: fits
    better): the fit the rival and room checks compare."""
    wsum = sum(weights[f] for f in distances)
    return log_likelihood(distances, weights, lambdas) / max(wsum, 1e-12)


def likelihood(distances: dict[str, np.ndarray], weights: dict[str, float],
               lambdas: dict[str, float]) -> np.ndarray:
    """Eq. 3: ``P_n = exp(-sum_f w_f lambda_f D_f,n^2)`` -> (N,) in (0, 1]."""
    return np.exp(log_likelihood(distances, weights, lambdas))


def relative_score(distances: dict[str, np.ndarray], background: dict[str, float],
                   weights: dict[str, float]) -> np.ndarray:
    """Scene-relative score (N,) in [0, 1] of boxes: ``(1 + g) / 2`` with ``g`` the
    eq. 5-weighted mean over the features of ``background_f - D_f``, how far below the
    frame's background distance (a low quantile of the distances of uniformly drawn
    particles, ``background``) each box's distance lies.

    A feature that matches everywhere equally (depth and texture in a room) gives gaps
    near 0 for every box and does not lift absent objects; a feature matching nowhere
    (colour in the dark) has both a small eq. 5 weight and a background that moved with
    it, so one threshold serves lit and dark frames.
    """
    if sum(weights[f] for f in distances) <= 0:
        return np.zeros(len(next(iter(distances.values()))))
    gaps = {f: background[f] - np.asarray(d, dtype=np.float64) for f, d in distances.items()}
    return np.clip((1.0 + weighted_mean(gaps, weights)) / 2.0, 0.0, 1.0)
