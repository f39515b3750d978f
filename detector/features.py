"""The three features of the detector and the Bhattacharyya distance (arrays in, arrays out).

- Colour: hue-saturation histogram, OpenCV 8-bit HSV (H in [0, 180), S in [0, 256)),
  32 x 10 = ``N_HS`` = 320 bins, bin = h_bin * 10 + s_bin (the order of ``cv2.calcHist``
  with ``[32, 10]`` flattened).
- Texture: circular census transform (CCT), ``N_CCT`` = 834 rotation-invariant classes. The
  texture feature lives in ``detector.cct``.
- Depth: histogram of depth (HOD), the learning-phase range ``hod`` and the detection-time
  window version ``hod_window`` (depths from the window's near end to that plus the
  object's learned extent), with an optional trailing "beyond the range" bin. The near end
  is a low quantile (2 %) of the window's valid depths rather than the paper's minimum:
  rendered TOF frames put a few isolated samples well in front of the object, and the
  minimum follows them. The detector's windows anchor the range on the window's centre
  instead (``windows.DEFAULT_DEPTH_ANCHOR``): in scenes the table top in front of an object
  is the nearest thing in its window, so any floor rule slides the object's depths out of
  range. 8 bins (``DEFAULT_N_DEPTH_BINS``) rather than 16: a window has ~400 samples.
  Evidence: ``docs/results/depth.md``.

Conventions for degenerate input (never NaN): a histogram over zero pixels (empty mask,
all-NaN depth) is the all-zero vector. Its Bhattacharyya distance to any histogram is 1, the
maximum, so "no evidence" reads as "as far as possible". All-black images are ordinary input
(HS bin 0, CCT class 0). Wrong dtype or shape raises ``InputError``.

The input checks and the histogram normalisation shared with ``detector.cct`` are in
``detector.feature_input``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pfmf.detector.feature_input import _check_bgr, _check_depth, _check_mask, _normalise

from pfmf.errors import InputError

N_H = 32
"""Hue bins over [0, 180)."""
N_S = 10
"""Saturation bins over [0, 256)."""
N_HS = N_H * N_S
"""Length of the colour histogram."""
DEFAULT_N_DEPTH_BINS = 8
"""Default number of HOD bins inside the range (the beyond bin comes on top): a window's
~400 samples fill fewer bins more reliably (``docs/results/depth.md``)."""
DEFAULT_DEPTH_FLOOR_QUANTILE = 0.02
"""Default quantile of a window's valid depths taken as its near end (0 = the minimum)."""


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
