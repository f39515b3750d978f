"""Texture feature of the detector: the circular census transform (arrays in, arrays out).

- Texture: circular census transform (CCT), P = 8 bilinear neighbours at radius R, ternary
  threshold T, ``N_CCT`` = 834 rotation-invariant classes ordered by their smallest rotation's
  code. The paper fixes T in intensity units; we make it T = T_abs + r * (local mean grey)
  with T_abs = 0 and r = 0.015 by default (``DEFAULT_CCT_RELATIVE``): a fixed T turns
  dimmed or shadowed texture into "flat" codes, while d and a relative T scale together.
- Texture noise: the detector smooths the grey image with a Gaussian of
  ``DEFAULT_CCT_SMOOTH`` pixels before the census (``smooth`` of ``cct_raw_codes``; the
  feature functions themselves default to 0, the paper's CCT on raw pixels). In a dark
  frame the CCD's shot and read noise, amplified by the gain, is larger than any relative
  threshold and turns the codes into noise; smoothed first, a window's codes in the dark
  stay close to its codes in normal light.

The measurements behind both choices: ``docs/results/texture.md``.

Degenerate input as in ``detector.features`` (module doc): an empty mask gives the all-zero
histogram, an all-black image CCT class 0, wrong dtype or shape raises ``InputError``.

CCT bilinear weights are rounded to multiples of 1/256 (as OpenCV's own fixed-point
interpolation does, at finer resolution). With 8-bit intensities every difference
``I(p) - I(c)`` is then exact in float32, so the codes are exactly invariant under
``np.rot90`` and under adding a constant, and a flat region gives d = 0 exactly.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
from pfmf.detector.feature_input import _check_gray, _check_mask, _normalise

from pfmf.errors import InputError

N_CCT_CODES = 3**8
"""Number of raw ternary codes with P = 8 neighbours."""
N_CCT = 834
"""Number of rotation-invariant CCT classes (ternary necklaces of length 8)."""
CCT_P = 8
"""Number of CCT neighbours."""
DEFAULT_CCT_RADIUS = 2.0
"""Default CCT radius, pixels."""
DEFAULT_CCT_THRESHOLD = 0.0
"""Default absolute part of the CCT ternary threshold, 8-bit intensity units (0: the
threshold is relative to the local intensity alone, ``DEFAULT_CCT_RELATIVE``): an absolute
threshold loses texture as the light dims (``docs/results/texture.md``)."""
DEFAULT_CCT_SMOOTH = 1.5
"""Std (pixels) of the Gaussian the detector and the learning phase apply to the grey image
before the CCT (module doc, "Texture noise"); ``cct_raw_codes`` itself defaults to 0."""
DEFAULT_CCT_RELATIVE = 0.015
"""Default CCT threshold part relative to local intensity: a fraction of the mean grey of
the (2 ceil(R) + 1)^2 box around the pixel (0 = the absolute threshold alone, the paper's
fixed T). Read at call time when ``relative=None``. A brightness-relative threshold keeps
the same codes when the light dims or a shadow falls (d and T scale together); the value
chosen on the tuning scenes: ``docs/results/texture.md``."""
_WEIGHT_QUANTUM = 256
"""CCT bilinear weights are multiples of 1 / _WEIGHT_QUANTUM."""


# ----------------------------------------------------------------------------- texture
def cct_class_table() -> np.ndarray:
    """(6561,) int16: raw code -> rotation-invariant class in [0, 834).

    Classes are ordered by their smallest rotation's code, ascending (class 0 is code 0).
    """
    codes = np.arange(N_CCT_CODES)
    powers = 3 ** np.arange(CCT_P)
    digits = (codes[:, None] // powers[None, :]) % 3  # (6561, 8) digit_p
    idx = (np.arange(CCT_P)[None, :] + np.arange(CCT_P)[:, None]) % CCT_P  # (8 shifts, 8)
    rotated = digits[:, idx] @ powers  # (6561, 8) code of every cyclic rotation
    canonical = rotated.min(axis=1)
    _, cls = np.unique(canonical, return_inverse=True)
    return cls.astype(np.int16)


def cct_offsets(radius: float) -> np.ndarray:
    """(8, 2) float64 neighbour offsets (dx, dy) = R (cos, sin)(2 pi p / 8), x right, y down."""
    ang = 2.0 * np.pi * np.arange(CCT_P) / CCT_P
    off = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.round(off, 9)  # cos(pi/2) is 6e-17: snap it to 0 so axis neighbours are exact


def _bilinear_taps(dx: float, dy: float) -> list[tuple[int, int, float]]:
    """(ix, iy, weight) taps of bilinear sampling at (dx, dy), weights in 1/256 summing to 1."""
    x0, y0 = math.floor(dx), math.floor(dy)
    fx, fy = dx - x0, dy - y0
    raw = {
        (x0, y0): (1 - fx) * (1 - fy),
        (x0 + 1, y0): fx * (1 - fy),
        (x0, y0 + 1): (1 - fx) * fy,
        (x0 + 1, y0 + 1): fx * fy,
    }
    q = {k: round(w * _WEIGHT_QUANTUM) for k, w in raw.items()}
    big = max(q, key=lambda k: (raw[k], k))  # absorb the rounding remainder in the largest
    q[big] += _WEIGHT_QUANTUM - sum(q.values())
    return [(ix, iy, w / _WEIGHT_QUANTUM) for (ix, iy), w in q.items() if w != 0]


def cct_kernels(radius: float) -> list[np.ndarray]:
    """Eight (2r+1, 2r+1) float32 correlation kernels, kernel p gives d_p = I(p) - I(c)."""
    return [k.copy() for k in _cached_kernels(float(radius))]


@functools.lru_cache(maxsize=8)
def _cached_kernels(radius: float) -> tuple[np.ndarray, ...]:
    """``cct_kernels``, built once per radius and read-only (so that a frame does not rebuild
    them)."""
    half = math.ceil(radius)
    kernels = []
    for dx, dy in cct_offsets(radius):
        k = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
        for ix, iy, w in _bilinear_taps(float(dx), float(dy)):
            k[half + iy, half + ix] += w
        k[half, half] -= 1.0
        k.setflags(write=False)
        kernels.append(k)
    return tuple(kernels)


def _check_cct_params(radius: float, threshold: float) -> None:
    if not (np.isfinite(radius) and 0.5 <= radius <= 8.0):
        raise InputError(f"CCT radius must be in [0.5, 8] pixels, got {radius}")
    if not (np.isfinite(threshold) and threshold >= 0):
        raise InputError(f"CCT threshold must be >= 0 (intensity units), got {threshold}")


def check_cct_smooth(smooth: float) -> float:
    """``smooth`` as a float in [0, 8] pixels; raises InputError otherwise."""
    try:
        value = float(smooth)
    except (TypeError, ValueError):
        raise InputError(f"CCT smoothing must be a number of pixels, got {smooth!r}") from None
    if not (np.isfinite(value) and 0.0 <= value <= 8.0):
        raise InputError(f"CCT smoothing must be in [0, 8] pixels, got {smooth}")
    return value


def cct_raw_codes(
    gray: np.ndarray,
    *,
    radius: float = DEFAULT_CCT_RADIUS,
    threshold: float = DEFAULT_CCT_THRESHOLD,
    relative: float | None = None,
    smooth: float = 0.0,
) -> np.ndarray:
    """(H, W) grey -> (H, W) int16 raw ternary codes sum_p digit_p 3^p in [0, 6561).

    digit 0 if |d| <= T, 1 if d < -T, 2 if d > T, d = I(p) - I(c); borders replicated.
    T = threshold + relative * (mean grey of the (2 ceil(R) + 1)^2 box around the pixel)
    (``relative`` None: DEFAULT_CCT_RELATIVE), so a relative part follows dimming.
    ``smooth`` > 0: I is the grey image smoothed by ``cv2.GaussianBlur`` of that std in
    pixels (borders replicated) first (module doc, "Texture noise"); the exactness of the
    module doc then no longer holds.
    """
    gray = _check_gray(gray)
    _check_cct_params(radius, threshold)
    rel = float(DEFAULT_CCT_RELATIVE if relative is None else relative)
    if not (np.isfinite(rel) and 0.0 <= rel <= 1.0):
        raise InputError(f"CCT relative threshold must be in [0, 1], got {rel}")
    img = gray.astype(np.float32, copy=False)
    smooth = check_cct_smooth(smooth)
    if smooth > 0:
        img = cv2.GaussianBlur(img, (0, 0), sigmaX=smooth, sigmaY=smooth,
                               borderType=cv2.BORDER_REPLICATE)
    t = np.float32(threshold)
    if rel > 0:
        k = 2 * math.ceil(radius) + 1
        t = t + np.float32(rel) * cv2.blur(img, (k, k), borderType=cv2.BORDER_REPLICATE)
    code = np.zeros(img.shape, np.int16)
    for p, k in enumerate(_cached_kernels(float(radius))):
        d = cv2.filter2D(img, cv2.CV_32F, k, borderType=cv2.BORDER_REPLICATE)
        w = np.int16(3**p)
        code += (d < -t).astype(np.int16) * w
        code += (d > t).astype(np.int16) * (2 * w)
    return code


def cct_codes(
    gray: np.ndarray,
    *,
    radius: float = DEFAULT_CCT_RADIUS,
    threshold: float = DEFAULT_CCT_THRESHOLD,
    class_table: np.ndarray | None = None,
    relative: float | None = None,
    smooth: float = 0.0,
) -> np.ndarray:
    """(H, W) grey -> (H, W) int16 CCT class in [0, 834) per pixel (``smooth``: as in
    ``cct_raw_codes``).

    ``class_table`` (from ``cct_class_table()``) may be passed to skip rebuilding it.
    """
    table = cct_class_table() if class_table is None else class_table
    return table[cct_raw_codes(gray, radius=radius, threshold=threshold, relative=relative,
                               smooth=smooth)]


def cct_histogram(
    gray: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    radius: float = DEFAULT_CCT_RADIUS,
    threshold: float = DEFAULT_CCT_THRESHOLD,
    relative: float | None = None,
    smooth: float = 0.0,
) -> np.ndarray:
    """(834,) float64 L1-normalised CCT class histogram of the (masked) pixels; zeros if none.

    The codes are computed on the whole image, so masked pixels see their true neighbours.
    """
    cls = cct_codes(gray, radius=radius, threshold=threshold, relative=relative, smooth=smooth)
    m = _check_mask(mask, cls.shape)
    sel = cls.ravel() if m is None else cls[m]
    return _normalise(np.bincount(sel, minlength=N_CCT))
