"""Frame input for the detector and tracker: the frame checks, the colour frame the features
are computed on (white balance), and the per-frame precompute shared between models and
configurations."""

from __future__ import annotations

import numpy as np
from pfmf.detector import white_balance as wb
from pfmf.detector.config import DetectorConfig
from pfmf.detector.windows.sampling import precompute

from pfmf.errors import InputError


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
    return {"max_gain": config.frame.white_balance_max_gain,
            "ratio_from": config.frame.white_balance_ratio_from,
            "ratio_full": config.frame.white_balance_ratio_full}


def colour_gains(colour: np.ndarray, config: DetectorConfig) -> np.ndarray | None:
    """(3,) white-balance gains of a raw colour frame for ``config``
    (``detector.white_balance.gains``), or None when ``config.frame.white_balance`` is off."""
    if not config.frame.white_balance:
        return None
    wp = wb.white_points(colour, config.frame.white_point_percentile)
    return wb.gains_from_white_points(wp, **balance_params(config))


def prepare_colour(colour: np.ndarray, config: DetectorConfig) -> np.ndarray:
    """The colour frame the features are computed on: white-balanced when
    ``config.frame.white_balance`` (``colour_gains``), else ``colour`` itself."""
    g = colour_gains(colour, config)
    return colour if g is None else wb.apply_gains(colour, g)


def colour_key(config: DetectorConfig) -> tuple:
    """What a frame's features depend on in ``config`` (``prepare_colour`` and the colour
    smoothing): configurations sharing a key share the per-frame precompute."""
    balance = ((True, float(config.frame.white_point_percentile),
                *(float(v) for v in balance_params(config).values()))
               if config.frame.white_balance else (False,))
    return (*balance, float(config.frame.colour_smooth_px))


def features_key(model) -> tuple[float, float, float, float]:
    """What the per-frame precompute depends on: ``model``'s CCT radius, threshold,
    relative threshold and smoothing (models sharing a key share one ``frame_features``)."""
    return (float(model.cct_radius), float(model.cct_threshold), float(model.cct_relative),
            float(model.cct_smooth))


def frame_features(colour: np.ndarray, depth_m: np.ndarray, model, *,
                   colour_smooth: float = 0.0, class_table: np.ndarray | None = None):
    """Per-frame precompute for ``model``'s CCT parameters (as its references were made);
    ``colour_smooth``: the configuration's ``frame.colour_smooth_px``; ``class_table``: a
    ``cct.cct_class_table()`` to reuse (built here, once per call, when None)."""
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
                                 colour_smooth=config.frame.colour_smooth_px)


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
