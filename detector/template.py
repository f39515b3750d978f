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
grey smoothed by ``SMOOTH_SIGMA_PX``, from the initial box on the first frame (or the box a
re-detection found), and with ``tracker.template_rate`` > 0 follows the tracker's boxes; at
the default 0 it stays the first frame's (a following template learns the boxes' errors).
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
MAX_SIDE_PX = 64
"""Longest template side the correlation is computed at (pixels): a larger template and the
image are shrunk alike first (area interpolation), and the coefficients are read between
the shrunk positions bilinearly. ``cv2.matchTemplate`` grows with the template's area
times the image's, so a close target would cost more than the rest of the step; at 64
pixels the tracking stays as good as at full size (``docs/results/tracker.md``)."""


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
    leaves the image takes the nearest one inside. Templates longer than ``MAX_SIDE_PX``
    are correlated at a reduced scale. None when the template is flat (``MIN_STD``),
    smaller than ``MIN_SIDE_PX``, or does not fit in the image."""
    th, tw = template.shape
    gh, gw = grey_image.shape
    if min(th, tw) < MIN_SIDE_PX or th > gh or tw > gw or float(template.std()) < MIN_STD:
        return None
    scale = min(1.0, MAX_SIDE_PX / max(th, tw))
    img, tmpl = grey_image, template
    if scale < 1.0:
        img = cv2.resize(grey_image, (max(int(round(gw * scale)), 1),
                                      max(int(round(gh * scale)), 1)),
                         interpolation=cv2.INTER_AREA)
        tmpl = cv2.resize(template, (max(int(round(tw * scale)), MIN_SIDE_PX),
                                     max(int(round(th * scale)), MIN_SIDE_PX)),
                          interpolation=cv2.INTER_AREA)
        if tmpl.shape[0] > img.shape[0] or tmpl.shape[1] > img.shape[1] \
                or float(tmpl.std()) < MIN_STD:
            return None
    r = cv2.matchTemplate(img, tmpl, cv2.TM_CCOEFF_NORMED)
    # a flat image window has no defined coefficient: OpenCV gives a huge value or NaN there
    r = np.where(np.isfinite(r), np.clip(r, -1.0, 1.0), 0.0)
    # the window's top-left corner in the (shrunk) map, clipped to it
    sx, sy = tmpl.shape[1] / tw, tmpl.shape[0] / th
    u = np.clip((xy[:, 0] - tw / 2) * sx, 0, r.shape[1] - 1)
    v = np.clip((xy[:, 1] - th / 2) * sy, 0, r.shape[0] - 1)
    if scale >= 1.0:
        return r[np.rint(v).astype(np.intp), np.rint(u).astype(np.intp)].astype(np.float64)
    u0 = np.minimum(np.floor(u).astype(np.intp), max(r.shape[1] - 2, 0))
    v0 = np.minimum(np.floor(v).astype(np.intp), max(r.shape[0] - 2, 0))
    u1 = np.minimum(u0 + 1, r.shape[1] - 1)
    v1 = np.minimum(v0 + 1, r.shape[0] - 1)
    fu, fv = np.clip(u - u0, 0, 1), np.clip(v - v0, 0, 1)
    top = (1 - fu) * r[v0, u0] + fu * r[v0, u1]
    bottom = (1 - fu) * r[v1, u0] + fu * r[v1, u1]
    return ((1 - fv) * top + fv * bottom).astype(np.float64)


def blend(old: np.ndarray | None, new: np.ndarray | None, rate: float) -> np.ndarray | None:
    """The running template ``(1 - rate) old + rate new`` at ``old``'s size (``new`` resized
    to it: the template keeps the resolution it was first taken at); ``new`` when there is
    no ``old``, ``old`` itself when there is no ``new`` or ``rate`` is 0."""
    if new is None or (old is not None and rate == 0):
        return old
    if old is None:
        return new
    new = resized(new, (old.shape[1], old.shape[0]))
    return ((1.0 - rate) * old + rate * new).astype(np.float32)
