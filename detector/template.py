"""The tracker's grey template: normalised cross-correlation with the target's own look.

The histograms of ``detector.likelihood`` say *what* a window holds, not *where* in it: a
window shifted by a tenth of its size holds about the same colours, codes and depths, so
the estimate can slide over the target, most as the light fades and every distance
flattens. A template of the target's grey image, compared by the normalised correlation
coefficient (``cv2.matchTemplate`` with ``TM_CCOEFF_NORMED``), is placed to the pixel, and
it does not depend on the light's level: the coefficient is unchanged when the image is
scaled by a gain and shifted by an offset, so a template taken in normal light still fits
the same target in a dim frame (down to where noise and 8-bit steps drown its structure).

The template is taken from the raw frame (no white balance: the correlation needs none),
grey smoothed by ``SMOOTH_SIGMA_PX``, from the initial box on the first frame, and follows
the tracker's boxes at a rate (``tracker_template_rate``).
"""

from __future__ import annotations

import cv2
import numpy as np

SMOOTH_SIGMA_PX = 1.0
"""Gaussian smoothing of the grey image before the correlation (pixels): takes the edge off
sensor noise and 8-bit steps in dim frames."""
MIN_SIDE_PX = 4
"""Smallest template side used (pixels); smaller targets get no template term."""
MIN_STD = 1e-3
"""Grey standard deviation (in grey levels) under which a template is flat: no term."""


def grey(colour: np.ndarray) -> np.ndarray:
    """(H, W) float32 grey image of a BGR uint8 image, smoothed by ``SMOOTH_SIGMA_PX``."""
    g = cv2.cvtColor(np.ascontiguousarray(colour), cv2.COLOR_BGR2GRAY).astype(np.float32)
    return cv2.GaussianBlur(g, (0, 0), SMOOTH_SIGMA_PX) if SMOOTH_SIGMA_PX > 0 else g


def patch(grey_image: np.ndarray, box_xywh) -> np.ndarray | None:
    """The (h, w) float32 patch of ``grey_image`` under box x, y, w, h (pixels), or None
    when the box is not wholly inside the image or smaller than ``MIN_SIDE_PX``."""
    x, y, w, h = (int(v) for v in box_xywh)
    gh, gw = grey_image.shape
    if w < MIN_SIDE_PX or h < MIN_SIDE_PX or x < 0 or y < 0 or x + w > gw or y + h > gh:
        return None
    return np.array(grey_image[y:y + h, x:x + w], dtype=np.float32)


def resized(template: np.ndarray, size_wh) -> np.ndarray:
    """``template`` resized to ``size_wh`` (w, h) pixels (area interpolation when
    shrinking, linear when growing)."""
    w, h = (max(int(round(v)), 1) for v in size_wh)
    if template.shape == (h, w):
        return template
    shrink = w * h < template.shape[0] * template.shape[1]
    return cv2.resize(template, (w, h), interpolation=cv2.INTER_AREA if shrink
                      else cv2.INTER_LINEAR)


def correlation_at(grey_image: np.ndarray, template: np.ndarray, xy: np.ndarray
                   ) -> np.ndarray | None:
    """(N,) normalised correlation coefficient, in [-1, 1], of ``template`` (h, w) centred
    at each of the positions xy (N, 2) (pixels of ``grey_image``); a position whose window
    leaves the image takes the nearest one inside. None when the template is flat
    (``MIN_STD``), smaller than ``MIN_SIDE_PX``, or does not fit in the image."""
    th, tw = template.shape
    gh, gw = grey_image.shape
    if min(th, tw) < MIN_SIDE_PX or th > gh or tw > gw or float(template.std()) < MIN_STD:
        return None
    r = cv2.matchTemplate(grey_image, template, cv2.TM_CCOEFF_NORMED)
    # a flat image window has no defined coefficient: OpenCV gives a huge value or NaN there
    r = np.where(np.isfinite(r), np.clip(r, -1.0, 1.0), 0.0)
    ix = np.clip(np.rint(xy[:, 0] - tw / 2).astype(np.intp), 0, r.shape[1] - 1)
    iy = np.clip(np.rint(xy[:, 1] - th / 2).astype(np.intp), 0, r.shape[0] - 1)
    return r[iy, ix].astype(np.float64)


def blend(old: np.ndarray | None, new: np.ndarray | None, rate: float) -> np.ndarray | None:
    """The running template ``(1 - rate) old + rate new`` at ``new``'s size (``old``
    resized to it); ``new`` when there is no ``old``, ``old`` when there is no ``new``."""
    if new is None:
        return old
    if old is None:
        return new
    old = resized(old, (new.shape[1], new.shape[0]))
    return ((1.0 - rate) * old + rate * new).astype(np.float32)
