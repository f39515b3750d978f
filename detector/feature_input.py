"""Input checks and histogram normalisation shared by the feature functions
(``detector.features``, ``detector.cct``; arrays in, arrays out).

Wrong dtype or shape raises ``InputError``; a histogram over zero pixels normalises to the
all-zero vector, never NaN (``detector.features`` module doc, degenerate input).
"""

from __future__ import annotations

import numpy as np

from pfmf.errors import InputError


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
