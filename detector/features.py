"""The three features of the detector and the Bhattacharyya distance (arrays in, arrays out).

- Colour: hue-saturation histogram, OpenCV 8-bit HSV (H in [0, 180), S in [0, 256)),
  32 x 10 = ``N_HS`` = 320 bins, bin = h_bin * 10 + s_bin (the order of ``cv2.calcHist``
  with ``[32, 10]`` flattened).
- Texture: circular census transform (CCT), P = 8 bilinear neighbours at radius R, ternary
  threshold T, ``N_CCT`` = 834 rotation-invariant classes ordered by their smallest rotation's
  code. The paper fixes T in intensity units; we make it T = T_abs + r * (local mean grey)
  with T_abs = 0 and r = 0.015 by default (``DEFAULT_CCT_RELATIVE``): a fixed T turns
  dimmed or shadowed texture into "flat" codes, while d and a relative T scale together
  (texture AUC of ``benchmarks/feature_auc.py`` on the tuning scenes, normal / different
  colour / dark: 0.77 / 0.71 / 0.53 with T = 3, 0.88 / 0.83 / 0.78 relative).
- Texture noise: the detector smooths the grey image with a Gaussian of
  ``DEFAULT_CCT_SMOOTH`` pixels before the census (``smooth`` of ``cct_raw_codes``; the
  feature functions themselves default to 0, the paper's CCT on raw pixels). In a dark
  frame the CCD's shot and read noise, amplified by the gain, is larger than any relative
  threshold and turns the codes into noise: the texture distance of one window between
  normal light and dark (same scene and pose) was 0.585, as far as random windows
  (0.575); with sigma 1.5 it is 0.298 against 0.605 (AUC 0.51 -> 0.99; different colour
  0.302 -> 0.193, AUC 0.97 -> 0.997; normal light unchanged at 1.0), measured by
  ``benchmarks/texture_light.py`` on the tuning scenes.
- Depth: histogram of depth (HOD), the learning-phase range ``hod`` and the detection-time
  window version ``hod_window`` (depths from the window's near end to that plus the
  object's learned extent), with an optional trailing "beyond the range" bin. The near end
  is a low quantile (2 %) of the window's valid depths rather than the paper's minimum:
  rendered TOF frames put a few isolated samples well in front of the object, and the
  minimum follows them (measured: one view's histogram fell 99.8 % into the beyond bin).
  The detector itself now anchors the range on the window's centre instead
  (``windows.DEFAULT_DEPTH_ANCHOR``): in scenes the table top in front of an object is the
  nearest thing in its window, so any floor rule slid the object's depths out of range.
  8 bins (``DEFAULT_N_DEPTH_BINS``) rather than 16: a window has ~400 samples.

Conventions for degenerate input (never NaN): a histogram over zero pixels (empty mask,
all-NaN depth) is the all-zero vector. Its Bhattacharyya distance to any histogram is 1, the
maximum, so "no evidence" reads as "as far as possible". All-black images are ordinary input
(HS bin 0, CCT class 0). Wrong dtype or shape raises ``InputError``.

CCT bilinear weights are rounded to multiples of 1/256 (as OpenCV's own fixed-point
interpolation does, at finer resolution). With 8-bit intensities every difference
``I(p) - I(c)`` is then exact in float32, so the codes are exactly invariant under
``np.rot90`` and under adding a constant, and a flat region gives d = 0 exactly.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from detector.errors import InputError

N_H = 32
"""Hue bins over [0, 180)."""
N_S = 10
"""Saturation bins over [0, 256)."""
N_HS = N_H * N_S
"""Length of the colour histogram."""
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
threshold is relative to the local intensity alone, ``DEFAULT_CCT_RELATIVE``). Before, an
absolute T = 3 (own-object nearest by texture alone on the learning views: 87 % at T = 3,
81 % at 4, 72 % at 6) but on rendered scenes it lost texture as light dimmed: AUC of the
texture distance (``benchmarks/feature_auc.py``, tuning set) 0.77 normal / 0.53 dark at
T = 3, 0.81 / 0.56 at T = 2."""
DEFAULT_CCT_SMOOTH = 1.5
"""Std (pixels) of the Gaussian the detector and the learning phase apply to the grey image
before the CCT (module doc, "Texture noise"); ``cct_raw_codes`` itself defaults to 0."""
DEFAULT_CCT_RELATIVE = 0.015
"""Default CCT threshold part relative to local intensity: a fraction of the mean grey of
the (2 ceil(R) + 1)^2 box around the pixel (0 = the absolute threshold alone, the paper's
fixed T). Read at call time when ``relative=None``. A brightness-relative threshold keeps
the same codes when the light dims or a shadow falls (d and T scale together). Texture AUC
on the tuning scenes (normal / different colour / dark), T = 0 and relative 0.01: 0.87 /
0.83 / 0.76; 0.015: 0.88 / 0.83 / 0.78; 0.02: 0.86 / 0.81 / 0.77; 0.03: 0.82 / 0.77 / 0.76
(absolute T = 3: 0.77 / 0.71 / 0.53)."""
DEFAULT_N_DEPTH_BINS = 8
"""Default number of HOD bins inside the range (the beyond bin comes on top). Depth AUC on
the tuning scenes (normal / different colour / dark, centre-anchored window references):
16 bins 0.77 / 0.79 / 0.76, 8 bins 0.80 / 0.81 / 0.78, 6 bins 0.80 / 0.80 / 0.79, 4 bins
0.77 / 0.78 / 0.77 (the window's ~400 samples fill fewer bins more reliably)."""
DEFAULT_DEPTH_FLOOR_QUANTILE = 0.02
"""Default quantile of a window's valid depths taken as its near end (0 = the minimum)."""
_WEIGHT_QUANTUM = 256
"""CCT bilinear weights are multiples of 1 / _WEIGHT_QUANTUM."""


# ----------------------------------------------------------------------------- checks
def _check_bgr(bgr: np.ndarray) -> np.ndarray:
    bgr = np.asarray(bgr)
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise InputError(
            f"colour image must be (H, W, 3) uint8 BGR, got shape {bgr.shape} dtype {bgr.dtype}"
        )
    return bgr


def _check_gray(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise InputError(
            "grey image must be (H, W) uint8, uint16, float32 or float64, "
            f"got shape {gray.shape} dtype {gray.dtype}"
        )
    return gray


def _check_depth(depth: np.ndarray) -> np.ndarray:
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.dtype not in (np.float32, np.float64):
        raise InputError(
            "depth must be (H, W) float32 or float64 metres (NaN invalid), "
            f"got shape {depth.shape} dtype {depth.dtype}"
        )
    return depth


def _check_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    if mask is None:
        return None
    mask = np.asarray(mask)
    if mask.shape != tuple(shape) or mask.dtype not in (np.bool_, np.uint8):
        raise InputError(
            f"mask must be {tuple(shape)} bool or uint8 (the image's shape), "
            f"got shape {mask.shape} dtype {mask.dtype}"
        )
    return mask.astype(bool, copy=False)


def _normalise(counts: np.ndarray) -> np.ndarray:
    """L1-normalise the last axis; all-zero rows stay zero (never NaN)."""
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum(axis=-1, keepdims=True)
    return np.divide(counts, total, out=np.zeros_like(counts), where=total > 0)


# ----------------------------------------------------------------------------- colour
def _uniform_lut(n_bins: int, hi: float) -> np.ndarray:
    """Bin of each 8-bit value as cv2.calcHist computes it (floor(v * n / hi), range [0, hi))."""
    v = np.arange(256, dtype=np.float64)
    idx = np.clip(np.floor(v * (n_bins / hi)), 0, n_bins - 1)
    return idx.astype(np.uint8)


def hs_bin_index(bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR -> (H, W) int16 colour bin h_bin * 10 + s_bin in [0, 320)."""
    bgr = _check_bgr(bgr)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)  # 8-bit: H in [0, 180)
    h = cv2.LUT(hsv[..., 0], _uniform_lut(N_H, 180.0)).astype(np.int16)
    s = cv2.LUT(hsv[..., 1], _uniform_lut(N_S, 256.0)).astype(np.int16)
    return h * np.int16(N_S) + s


def hs_histogram(bgr: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(320,) float64 L1-normalised HS histogram of the (masked) pixels; zeros if none."""
    bins = hs_bin_index(bgr)
    m = _check_mask(mask, bins.shape)
    sel = bins.ravel() if m is None else bins[m]
    return _normalise(np.bincount(sel, minlength=N_HS))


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
    half = math.ceil(radius)
    kernels = []
    for dx, dy in cct_offsets(radius):
        k = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
        for ix, iy, w in _bilinear_taps(float(dx), float(dy)):
            k[half + iy, half + ix] += w
        k[half, half] -= 1.0
        kernels.append(k)
    return kernels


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
    for p, k in enumerate(cct_kernels(radius)):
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


# ----------------------------------------------------------------------------- depth
def _check_bins(n_bins: int) -> int:
    if int(n_bins) != n_bins or not 1 <= n_bins <= 1024:
        raise InputError(f"n_bins must be an integer in [1, 1024], got {n_bins}")
    return int(n_bins)


def hod_bin_index(z: np.ndarray, z_lo: np.ndarray | float, extent_m: float, n_bins: int) -> np.ndarray:
    """int64 HOD bin of each finite depth z over [z_lo, z_lo + extent]; n_bins = beyond it.

    bin = floor((z - z_lo) * (n_bins / extent)), the top edge z_lo + extent falling in the
    last bin; depths below z_lo or above the top get n_bins. ``z_lo`` broadcasts with z
    (per-window floors). The one kernel shared by ``hod_window`` and ``window_histograms``.
    """
    rel = _hod_rel(z, z_lo, extent_m, n_bins)
    inside = (rel >= 0) & (rel <= n_bins)
    with np.errstate(invalid="ignore"):  # NaN / inf casts land outside ``inside``
        b = rel.astype(np.int64)  # truncation = floor where inside (rel >= 0)
    np.minimum(b, n_bins - 1, out=b)
    b[~inside] = n_bins
    return b


def hod_in_range(z: np.ndarray, z_lo: np.ndarray | float, extent_m: float, n_bins: int
                 ) -> np.ndarray:
    """bool: depth z inside [z_lo, z_lo + extent] exactly as ``hod_bin_index`` decides it."""
    rel = _hod_rel(z, z_lo, extent_m, n_bins)
    return (rel >= 0) & (rel <= n_bins)


def _hod_rel(z, z_lo, extent_m: float, n_bins: int) -> np.ndarray:
    rel = np.subtract(np.asarray(z, np.float64), z_lo)  # a new float64 array, then in place
    rel *= n_bins / extent_m
    return rel


def hod_counts(
    z: np.ndarray, z_lo: float, extent_m: float, n_bins: int, *, beyond_bin: bool
) -> np.ndarray:
    """Counts of the finite depths z (any shape) over [z_lo, z_lo + extent] in n_bins.

    With ``beyond_bin`` the result has n_bins + 1 entries and the last counts the finite
    depths outside the range; without it those are dropped. (n_bins[+1],) float64.
    """
    z = np.asarray(z, dtype=np.float64).ravel()
    b = hod_bin_index(z[np.isfinite(z)], z_lo, extent_m, n_bins)
    if not beyond_bin:
        b = b[b < n_bins]
    return np.bincount(b, minlength=n_bins + (1 if beyond_bin else 0)).astype(np.float64)


def hod(
    depth: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    z_min: float,
    z_max: float,
    n_bins: int = DEFAULT_N_DEPTH_BINS,
) -> np.ndarray:
    """(n_bins,) float64 HOD of the paper's learning phase; zeros if no valid pixel.

    bin = floor(N_d (z - z_min) / (z_max - z_min)) clipped to [0, N_d - 1]; NaN ignored.
    """
    depth = _check_depth(depth)
    n_bins = _check_bins(n_bins)
    if not (np.isfinite(z_min) and np.isfinite(z_max) and z_max > z_min):
        raise InputError(f"HOD range needs finite z_min < z_max, got [{z_min}, {z_max}]")
    m = _check_mask(mask, depth.shape)
    z = depth.ravel() if m is None else depth[m]
    z = z[np.isfinite(z)].astype(np.float64)
    b = np.clip(np.floor(n_bins * (z - z_min) / (z_max - z_min)), 0, n_bins - 1)
    return _normalise(np.bincount(b.astype(np.intp), minlength=n_bins))


def depth_range(depth: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, float]:
    """(z_bar, k) of the learning phase: mean depth and largest |z - z_bar| (metres).

    Raises InputError when no pixel has a valid depth (the object cannot be learned).
    """
    depth = _check_depth(depth)
    m = _check_mask(mask, depth.shape)
    z = depth.ravel() if m is None else depth[m]
    z = z[np.isfinite(z)].astype(np.float64)
    if z.size == 0:
        raise InputError("no valid depth under the mask: the depth range is undefined")
    z_bar = float(z.mean())
    return z_bar, float(np.abs(z - z_bar).max())


def floor_index(n_valid: np.ndarray | int, floor_quantile: float) -> np.ndarray | int:
    """Index into the sorted valid depths of the window's floor: floor(q * n_valid)."""
    return np.floor(floor_quantile * np.asarray(n_valid, np.float64)).astype(np.int64)


def depth_floor(z_valid: np.ndarray, floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE) -> float:
    """The window's near end: the floor(q n)-th smallest of n valid depths (q = 0: the
    minimum, the paper's rule), metres. A few flying or noisy TOF samples in front of the
    object would otherwise move the whole range."""
    z = np.sort(np.asarray(z_valid).ravel())
    if z.size == 0:
        raise InputError("no valid depth: the window's floor is undefined")
    return float(z[int(floor_index(z.size, floor_quantile))])


def hod_window(
    depth: np.ndarray,
    *,
    extent_m: float,
    n_bins: int = DEFAULT_N_DEPTH_BINS,
    mask: np.ndarray | None = None,
    beyond_bin: bool = True,
    floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE,
) -> np.ndarray:
    """(n_bins + 1,) (or (n_bins,) without ``beyond_bin``) float64 detection-time HOD.

    Keeps depths in [z_lo, z_lo + extent_m], z_lo the window's floor (``depth_floor``: the
    q-quantile of its valid depths, q = ``floor_quantile``; 0 = the minimum), and
    histograms them over that range; the trailing bin counts the valid pixels outside it
    (background behind, the few outliers in front), so a window of wall differs from an
    object before a wall. Zeros if no valid pixel.
    """
    depth = _check_depth(depth)
    n_bins = _check_bins(n_bins)
    if not (np.isfinite(extent_m) and extent_m > 0):
        raise InputError(f"extent_m must be a positive finite depth extent, got {extent_m}")
    m = _check_mask(mask, depth.shape)
    z = depth.ravel() if m is None else depth[m]
    z = z[np.isfinite(z)]
    n_out = n_bins + (1 if beyond_bin else 0)
    if z.size == 0:
        return np.zeros(n_out)
    _check_quantile(floor_quantile)
    lo = depth_floor(z, floor_quantile)
    return _normalise(hod_counts(z, lo, float(extent_m), n_bins, beyond_bin=beyond_bin))


def _check_quantile(q: float) -> None:
    if not (np.isfinite(q) and 0.0 <= q < 0.5):
        raise InputError(f"floor_quantile must be in [0, 0.5), got {q}")


# ----------------------------------------------------------------------------- distance
def bhattacharyya(h1: np.ndarray, h2: np.ndarray) -> float:
    """D = sqrt(max(0, 1 - sum sqrt(h1 h2))) after L1-normalising both (as cv2.compareHist).

    A zero histogram (no pixels) is at distance 1 from everything.
    """
    h1 = np.asarray(h1, dtype=np.float64)
    h2 = np.asarray(h2, dtype=np.float64)
    if h1.ndim != 1 or h1.shape != h2.shape:
        raise InputError(f"histograms must be 1-D of one length, got {h1.shape} and {h2.shape}")
    if (h1 < 0).any() or (h2 < 0).any():
        raise InputError("histograms must be non-negative")
    bc = float(np.sqrt(_normalise(h1) * _normalise(h2)).sum())
    return math.sqrt(max(0.0, 1.0 - bc))


def bhattacharyya_from_sqrt(sqrt_a: np.ndarray, sqrt_b: np.ndarray) -> np.ndarray:
    """(N, M), (K, M) element-wise square roots of normalised histograms -> (N, K) distances.

    One matrix product; use it when the square roots of the references are kept.
    """
    bc = sqrt_a @ sqrt_b.T
    return np.sqrt(np.maximum(0.0, 1.0 - bc))


def bhattacharyya_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) x (K, M) L1-normalised histograms -> (N, K) Bhattacharyya distances.

    The inputs are taken as normalised (rows of ``window_histograms`` and model arrays
    are); zero rows give distance 1. The dtype of the inputs is kept (float32 is faster).
    """
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise InputError(f"need (N, M) and (K, M) histograms, got {a.shape} and {b.shape}")
    return bhattacharyya_from_sqrt(np.sqrt(a), np.sqrt(b))
