"""White-patch colour constancy: the frame's channels rescaled so that its brightest pixels
are white, before any feature is computed, when the frame shows a colour cast.

A coloured illuminant multiplies each channel of every surface by its own factor (a diagonal
cast). White patch (max-RGB, Land's retinex) estimates those factors from the brightest
pixels of each channel and divides them out. The white point of a channel is a high
percentile of its values rather than its maximum, so that a few saturated or noisy pixels do
not set it. All channels are stretched alike so that the brightest white point reaches 255.

The references are learnt under the normal lamps, which are not white either, and a frame
need not hold anything white: equalising every frame would recolour normal ones (a warm
close-up of the sweep stage is far from grey). So the chromatic part is applied by the
ratio r of the largest to the smallest white point: not at all below ``DEFAULT_RATIO_FROM``
(above the ratios of normal frames), fully from ``DEFAULT_RATIO_FULL`` (below those of cast
scenes), log-linearly between, so that a gradual sweep into a cast is corrected gradually.

The ratios measured, and what the correction does to colour identification
(``studies/colour_constancy.py``): ``docs/results/white_balance.md``.
"""

from __future__ import annotations

import cv2
import numpy as np

from pfmf.errors import InputError

DEFAULT_PERCENTILE = 99.9
"""Percentile of each channel's values taken as its white point (percent)."""
DEFAULT_MAX_GAIN = 64.0
"""Largest gain applied to a channel (a channel with almost no light stays dark)."""
DEFAULT_RATIO_FROM = 2.0
"""White points differing by less than this factor are left as they are (the lamps' own
tint, under which the references were learnt)."""
DEFAULT_RATIO_FULL = 2.5
"""White points differing by this factor or more are fully equalised (a colour cast)."""
SUBSAMPLE = 2
"""White points are read from every SUBSAMPLE-th pixel in each direction."""


def _check(bgr: np.ndarray) -> np.ndarray:
    a = np.asarray(bgr)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise InputError(f"white balance needs an (H, W, 3) uint8 image, got shape {a.shape} "
                         f"dtype {a.dtype}")
    return a


def _check_max_gain(max_gain: float) -> None:
    if not max_gain >= 1:
        raise InputError(f"max_gain must be >= 1, got {max_gain}")


def _at_least_one(wp) -> np.ndarray:
    """(3,) float64 white points, each at least 1 (a channel with no light)."""
    return np.maximum(np.asarray(wp, np.float64).reshape(3), 1.0)


def subsampled(a: np.ndarray) -> np.ndarray:
    """``a[::SUBSAMPLE, ::SUBSAMPLE]`` as a contiguous array. When both sides are multiples
    of SUBSAMPLE, ``cv2.resize`` with nearest-neighbour picks exactly those pixels (source
    index ``floor(SUBSAMPLE * i)``), much faster than numpy's strided copy
    (``docs/results/white_balance.md``)."""
    h, w = a.shape[:2]
    if h and w and h % SUBSAMPLE == 0 and w % SUBSAMPLE == 0:
        return cv2.resize(a, (w // SUBSAMPLE, h // SUBSAMPLE), interpolation=cv2.INTER_NEAREST)
    return np.ascontiguousarray(a[::SUBSAMPLE, ::SUBSAMPLE])


def white_points(bgr: np.ndarray, percentile: float = DEFAULT_PERCENTILE) -> np.ndarray:
    """(3,) float64: per channel the smallest value v such that at least ``percentile`` % of
    the (subsampled) pixels are <= v (``np.percentile(..., method="inverted_cdf")``)."""
    a = _check(bgr)
    if not 0 < percentile <= 100:
        raise InputError(f"white-point percentile must be in (0, 100], got {percentile}")
    sub = subsampled(a)
    n = sub.shape[0] * sub.shape[1]
    if n == 0:
        raise InputError("white balance of an empty image")
    need = np.ceil(percentile / 100.0 * n - 1e-9)
    out = np.empty(3)
    for ch in range(3):
        hist = cv2.calcHist([sub], [ch], None, [256], [0, 256]).ravel()
        out[ch] = float(np.searchsorted(np.cumsum(hist), max(need, 1)))
    return out


def cast_strength(wp: np.ndarray, *, ratio_from: float = DEFAULT_RATIO_FROM,
                  ratio_full: float = DEFAULT_RATIO_FULL) -> float:
    """How much of the chromatic correction to apply, in [0, 1], from the ratio r of the
    largest to the smallest of ``wp`` (white points, or their ratios to a reference's; > 0):
    0 up to ``ratio_from``, 1 from ``ratio_full`` on, linear in log r between."""
    wp = np.asarray(wp, np.float64)
    r = float(np.max(wp)) / max(float(np.min(wp)), 1e-12)
    if ratio_full <= ratio_from:
        return float(r >= ratio_from)
    return float(np.clip(np.log(r / ratio_from) / np.log(ratio_full / ratio_from), 0.0, 1.0))


def gains(bgr: np.ndarray, *, percentile: float = DEFAULT_PERCENTILE,
          max_gain: float = DEFAULT_MAX_GAIN, ratio_from: float = DEFAULT_RATIO_FROM,
          ratio_full: float = DEFAULT_RATIO_FULL) -> np.ndarray:
    """(3,) float64 per-channel gains in [1, ``max_gain``]: the brightest white point
    stretched to 255 (all channels alike), times the chromatic correction
    (max white point / white point) ** ``cast_strength``."""
    return gains_from_white_points(white_points(bgr, percentile), max_gain=max_gain,
                                   ratio_from=ratio_from, ratio_full=ratio_full)


def gains_from_white_points(wp: np.ndarray, *, max_gain: float = DEFAULT_MAX_GAIN,
                            ratio_from: float = DEFAULT_RATIO_FROM,
                            ratio_full: float = DEFAULT_RATIO_FULL) -> np.ndarray:
    """``gains`` of a frame whose white points (``white_points``) are ``wp``."""
    _check_max_gain(max_gain)
    if not 1 <= ratio_from:
        raise InputError(f"ratio_from must be >= 1, got {ratio_from}")
    wp = _at_least_one(wp)
    s = cast_strength(wp, ratio_from=ratio_from, ratio_full=ratio_full)
    return np.clip(255.0 / wp.max() * (wp.max() / wp) ** s, 1.0, max_gain)


def gains_to_reference(wp: np.ndarray, reference: np.ndarray, *,
                       max_gain: float = DEFAULT_MAX_GAIN, ratio_from: float = DEFAULT_RATIO_FROM,
                       ratio_full: float = DEFAULT_RATIO_FULL) -> np.ndarray:
    """(3,) per-channel gains taking white points ``wp`` towards ``reference`` (von Kries
    adaptation to a known frame: the tracker's first), in [1 / ``max_gain``, ``max_gain``].

    The brightest white point is brought to the reference's brightest (all channels alike);
    the channels' ratios to the reference's, gated as ``gains`` gates a frame's own
    (``cast_strength`` of wp / reference): a dimmed frame, whose few levels make its white
    points' ratios noisy, is only stretched; a cast one is brought to the reference."""
    _check_max_gain(max_gain)
    wp, ref = _at_least_one(wp), _at_least_one(reference)
    s = cast_strength(wp / ref, ratio_from=ratio_from, ratio_full=ratio_full)
    common = ref.max() / wp.max()
    chroma = (wp.max() / wp) / (ref.max() / ref)
    return np.clip(common * chroma ** s, 1.0 / max_gain, max_gain)


def apply_gains(bgr: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``bgr`` with channel c multiplied by ``g[c]``, rounded and clipped to uint8."""
    a = _check(bgr)
    g = np.asarray(g, np.float64).reshape(3)
    lut = np.clip(np.rint(np.arange(256.0)[:, None] * g[None, :]), 0, 255).astype(np.uint8)
    return cv2.LUT(a, lut.reshape(256, 1, 3))


def white_patch(bgr: np.ndarray, *, percentile: float = DEFAULT_PERCENTILE,
                max_gain: float = DEFAULT_MAX_GAIN, ratio_from: float = DEFAULT_RATIO_FROM,
                ratio_full: float = DEFAULT_RATIO_FULL) -> np.ndarray:
    """``bgr`` white-balanced by its own white points (``gains`` then ``apply_gains``)."""
    return apply_gains(bgr, gains(bgr, percentile=percentile, max_gain=max_gain,
                                  ratio_from=ratio_from, ratio_full=ratio_full))
