"""The learning phase's images of an object and what each says about it.

``LearningImage`` is one capture (colour, registered depth, object mask, intrinsics,
distance, view); ``_as_image`` checks one (or the plain tuple form), ``_view_stats`` reads
its mask box, median depth, depth extent and physical size, and ``_resize`` shrinks it for
an extra reference scale (intrinsics moved with the pixel centres). ``detector.model``
builds the object model from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from pfmf.detector.feature_input import _check_bgr, _check_depth

from pfmf.errors import InputError


@dataclass(frozen=True)
class LearningImage:
    """One learning-phase image of an object (a tuple of the first five fields also works)."""

    colour: np.ndarray
    """(H, W, 3) uint8 BGR."""
    depth_m: np.ndarray
    """(H, W) float32 depth registered to ``colour``, metres, NaN invalid."""
    mask: np.ndarray
    """(H, W) bool: pixels of the object."""
    K: np.ndarray
    """(3, 3) intrinsics of ``colour``, pixels."""
    distance_m: float
    """Nominal capture distance (groups images into scales), metres."""
    view_deg: tuple[float, float] = (math.nan, math.nan)
    """(azimuth, elevation) of the view, degrees (NaN unknown)."""
    lying: bool = False
    """The object lies on its side in this view: its reference window is the model window
    turned by 90 degrees, and the view does not count towards the physical size."""


@dataclass(frozen=True)
class _ViewStats:
    """What one learning image says about the object."""

    box_xywh: np.ndarray
    """(4,) int mask bounding box, pixels."""
    z_med: float
    """Median valid object depth, metres."""
    extent: float
    """2k of the view, metres."""
    size_m: np.ndarray
    """(2,) mask box width, height at z_med, metres."""


def _as_image(view, i: int) -> LearningImage:
    if isinstance(view, LearningImage):
        img = view
    else:
        try:
            img = LearningImage(*view)
        except TypeError:
            raise InputError(f"view {i}: expected (colour, depth_m, mask, K, distance_m"
                             "[, view_deg]) or a LearningImage") from None
    colour = _check_bgr(img.colour)
    depth = _check_depth(img.depth_m)
    mask = np.asarray(img.mask)
    K = np.asarray(img.K, dtype=np.float64)
    if depth.shape != colour.shape[:2] or mask.shape != colour.shape[:2]:
        raise InputError(f"view {i}: colour {colour.shape[:2]}, depth {depth.shape} and mask "
                         f"{mask.shape} must share one (H, W)")
    if mask.dtype != np.bool_:
        raise InputError(f"view {i}: mask must be bool, got {mask.dtype}")
    if K.shape != (3, 3) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"view {i}: K must be (3, 3) with positive focal lengths")
    if not (np.isfinite(img.distance_m) and img.distance_m > 0):
        raise InputError(f"view {i}: distance_m must be positive, got {img.distance_m}")
    return LearningImage(colour, depth, mask, K, float(img.distance_m),
                         tuple(float(a) for a in np.broadcast_to(img.view_deg, (2,))),
                         bool(img.lying))


def _view_stats(img: LearningImage, i: int, min_pixels: int, k_percentile: float
                ) -> _ViewStats:
    mask = img.mask
    n = int(mask.sum())
    if n < min_pixels:
        raise InputError(f"view {i}: object mask has {n} pixels, need at least {min_pixels} "
                         "(is the object in the image?)")
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    use = inner if inner.sum() >= max(min_pixels // 2, 1) else mask
    z = img.depth_m[use]
    z = z[np.isfinite(z)].astype(np.float64)
    ys, xs = np.nonzero(mask)
    box = np.array([xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1])
    f = np.array([img.K[0, 0], img.K[1, 1]])
    if z.size < max(min_pixels // 4, 1):  # too little depth: sized later from the others
        return _ViewStats(box, math.nan, math.nan, np.full(2, math.nan))
    z_med = float(np.median(z))
    size_m = box[2:] * z_med / f
    inliers = z[np.abs(z - z_med) <= size_m.max()]
    dev = np.abs(inliers - inliers.mean())
    return _ViewStats(box, z_med, float(2 * np.percentile(dev, k_percentile)), size_m)


def _resize(img: LearningImage, factor: float) -> LearningImage:
    """The image shrunk by ``factor`` (<= 1): colour INTER_AREA, depth and mask nearest."""
    if factor == 1.0:
        return img
    H, W = img.mask.shape
    size = (max(round(W * factor), 1), max(round(H * factor), 1))
    sx, sy = size[0] / W, size[1] / H
    K = img.K.copy()
    K[0, :] *= sx  # pixel centres: x' + 0.5 = s (x + 0.5)
    K[1, :] *= sy
    K[0, 2] += 0.5 * sx - 0.5
    K[1, 2] += 0.5 * sy - 0.5
    return LearningImage(
        cv2.resize(img.colour, size, interpolation=cv2.INTER_AREA),
        cv2.resize(img.depth_m, size, interpolation=cv2.INTER_NEAREST),
        cv2.resize(img.mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0,
        K, img.distance_m / factor, img.view_deg, img.lying,
    )
