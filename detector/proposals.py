"""Object proposals from the registered depth: boxes where something object-sized stands
out of the room, whatever the light (the ``extended`` method's second source of
candidates, beside the paper's filter).

Depth is worked at the TOF's own resolution (the registered depth carries no more): the
frame's depth is reduced by ``ProposalSettings.scale``. Two sources, pooled:

- **above a support** (needs the camera's pose in the world, for gravity): the heights of
  the near-horizontal surfaces (normals within ``horizontal`` of vertical) are histogrammed
  by area, and each peak of at least ``min_support_m2`` is a support level (the floor, a
  table top, a shelf board, a seat). A pixel is on a support when it is within
  ``above_m`` of the highest level below it; the rest, cut at depth jumps, falls into
  connected regions;
- **closer than its surroundings**: a grey closing of the depth with squares of side
  ``closing_m`` metres (at two depths: the frame's median x 0.7 and x 1.4) fills every
  hollow narrower than the square; a pixel at least ``closer_m`` + ``closer_rel`` x depth in
  front of that filled surface belongs to a region. Needs no pose: an object before a wall
  or on a shelf board seen edge-on.

A region becomes a proposal when its 3D extent (5th to 95th percentile of its points) is
between ``size_m`` bounds: at least the smallest object's side, at most a little more than
the largest. Pooled boxes go through non-maximum suppression at ``merge_iou``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pfmf.detector.candidates import nms

from pfmf.errors import InputError


@dataclass(frozen=True)
class ProposalSettings:
    """How ``depth_proposals`` finds regions (module doc)."""

    scale: int = 4
    """Reduction of the registered depth before the search (4: 160 x 120 from 640 x 480,
    near the TOF's 176 x 144)."""
    horizontal: float = 0.85
    """A surface is horizontal when its normal's vertical component is at least this."""
    min_support_m2: float = 0.03
    """Area of horizontal surface, m^2, that makes a height a support level."""
    level_bin_m: float = 0.01
    """Height bin of the support-level histogram, metres."""
    above_m: float = 0.012
    """Height above a support level below which a pixel is on the support, metres."""
    jump: float = 0.04
    """Depth jump, as a share of the depth, that separates two regions."""
    closing_m: tuple[float, ...] = (0.2, 0.4)
    """Square sides of the depth closings, metres."""
    closer_m: float = 0.015
    """How far in front of the closed depth a pixel must be, metres ..."""
    closer_rel: float = 0.01
    """... plus this share of its depth."""
    size_m: tuple[float, float] = (0.03, 0.45)
    """Smallest largest-side and largest side of a region's 3D extent, metres."""
    min_pixels: int = 12
    """Smallest region, pixels of the reduced depth (12: about 14 x 14 of the frame's)."""
    merge_iou: float = 0.8
    """IoU above which two pooled proposals are one."""

    def __post_init__(self) -> None:
        if self.scale < 1 or not 0 < self.horizontal <= 1 or self.min_pixels < 1 \
                or not 0 < self.size_m[0] < self.size_m[1] or not self.closing_m:
            raise InputError(f"proposal settings out of range: {self}")


def _reduced(depth: np.ndarray, K: np.ndarray, scale: int, jump: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(depth at 1/scale, 0 invalid, its pinholes filled; its intrinsics) by nearest
    sampling (no mixing of depths across an edge)."""
    d = np.nan_to_num(np.asarray(depth, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    h, w = d.shape
    small = cv2.resize(d, (w // scale, h // scale), interpolation=cv2.INTER_NEAREST)
    small = np.where(small > 0, small, 0.0).astype(np.float32)
    Ks = np.asarray(K, np.float64).copy()
    Ks[:2] /= scale  # nearest sampling: reduced pixel i is pixel scale * i
    return _pinholes_filled(small, jump), Ks


def _pinholes_filled(d: np.ndarray, jump: float) -> np.ndarray:
    """``d`` with each invalid pixel among >= 3 valid 8-neighbours that agree (within
    ``jump`` x their depth) set to their mean: a sensor hole inside a surface, not the rim
    of invalid pixels a depth edge leaves."""
    valid = d > 0
    k = np.ones((3, 3), np.uint8)
    lo = cv2.erode(np.where(valid, d, np.float32(1e3)), k)
    hi = cv2.dilate(np.where(valid, d, np.float32(0.0)), k)
    n = cv2.blur(valid.astype(np.float32), (3, 3)) * 9
    mean = cv2.blur(np.where(valid, d, 0.0).astype(np.float32), (3, 3)) * 9 / np.maximum(n, 1)
    hole = ~valid & (n >= 3) & (hi - lo < jump * np.maximum(lo, 0.3))
    return np.where(hole, mean, d).astype(np.float32)


def camera_points(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 points in the camera frame (OpenCV axes) of ``depth`` (metres,
    planar z; 0 or NaN give NaN points)."""
    h, w = depth.shape
    z = np.where(depth > 0, depth, np.nan).astype(np.float32)
    u = (np.arange(w, dtype=np.float32) - np.float32(K[0, 2])) / np.float32(K[0, 0])
    v = (np.arange(h, dtype=np.float32) - np.float32(K[1, 2])) / np.float32(K[1, 1])
    return np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1)


def _jumps(d: np.ndarray, jump: float) -> np.ndarray:
    """The farther pixel of each pair of 4-neighbours whose depths differ by more than
    ``jump`` x the nearer depth (at least 0.3 m): the region in front keeps its outline."""
    tol = jump * np.maximum(d, 0.3)
    cut = np.zeros(d.shape, bool)
    for first, second in (((slice(None, -1),), (slice(1, None),)),  # vertical pairs
                          ((slice(None), slice(None, -1)), (slice(None), slice(1, None)))):
        a, b = d[first], d[second]
        step = np.abs(b - a) > np.minimum(tol[first], tol[second])
        cut[second] |= step & (b > a)
        cut[first] |= step & (a > b)
    return cut


def _regions(mask: np.ndarray, points: np.ndarray, st: ProposalSettings) -> list[tuple]:
    """Boxes (x, y, w, h, in reduced pixels) of the connected regions of ``mask`` whose 3D
    extent is object-sized."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    out = []
    lo_m, hi_m = st.size_m
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area < st.min_pixels:
            continue
        pts = points[y:y + h, x:x + w][lab[y:y + h, x:x + w] == i]
        pts = pts[np.isfinite(pts[:, 2])]
        if len(pts) < st.min_pixels:
            continue
        ext = np.percentile(pts, 95, axis=0) - np.percentile(pts, 5, axis=0)
        side = float(np.hypot(ext[0], ext[1]))
        if max(side, float(ext[2])) >= lo_m and side <= hi_m and ext[2] <= hi_m:
            out.append((x, y, w, h))
    return out


def _support_levels(d: np.ndarray, world: np.ndarray, K: np.ndarray,
                    st: ProposalSettings) -> np.ndarray:
    """Sorted heights (metres) of the support levels: peaks of the area-weighted histogram
    of the horizontal surfaces' heights."""
    k = 2
    du = np.full_like(world, np.nan)
    dv = np.full_like(world, np.nan)
    du[:, k:-k] = world[:, 2 * k:] - world[:, :-2 * k]
    dv[k:-k] = world[2 * k:] - world[:-2 * k]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        up = np.abs(n[..., 2]) / np.linalg.norm(n, axis=2)
    flat = np.isfinite(up) & (up >= st.horizontal) & np.isfinite(world[..., 2])
    if not flat.any():
        return np.zeros(0)
    area = (d / K[0, 0]) * (d / K[1, 1]) / np.maximum(up, 0.3)
    heights = world[..., 2][flat]
    edges = np.arange(heights.min() - st.level_bin_m, heights.max() + 2 * st.level_bin_m,
                      st.level_bin_m)
    hist, _ = np.histogram(heights, edges, weights=area[flat])
    smooth = np.convolve(hist, np.ones(3), "same")
    levels = []
    for i in range(len(smooth)):
        left = smooth[i - 1] if i > 0 else -1.0
        right = smooth[i + 1] if i + 1 < len(smooth) else -1.0
        if smooth[i] >= st.min_support_m2 and smooth[i] >= left and smooth[i] > right:
            near = np.abs(heights - 0.5 * (edges[i] + edges[i + 1])) <= 1.5 * st.level_bin_m
            levels.append(float(np.median(heights[near])))
    return np.array(sorted(levels))


def _above_supports(d, world, K, cut, st: ProposalSettings) -> list[tuple]:
    levels = _support_levels(d, world, K, st)
    if not len(levels):
        return []
    z = np.nan_to_num(world[..., 2], nan=-np.inf)
    below = np.searchsorted(levels, z + st.above_m, side="right") - 1
    height = np.where(below >= 0, z - levels[np.clip(below, 0, None)], np.inf)
    mask = (d > 0) & (height > st.above_m) & (height < st.size_m[1] + 0.1) & ~cut
    return _regions(mask, world, st)


def _hole_filled(d: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``d`` with each invalid pixel set to the mean of the valid ones in its 5 x 5
    neighbourhood (0 where there is none)."""
    w = cv2.blur(valid.astype(np.float32), (5, 5))
    mean = cv2.blur(np.where(valid, d, 0.0).astype(np.float32), (5, 5)) / np.maximum(w, 1e-6)
    return np.where(valid, d, np.where(w > 0, mean, 0.0)).astype(np.float32)


def _closer_than_around(d, K, points, cut, st: ProposalSettings) -> list[tuple]:
    valid = d > 0
    if not valid.any():
        return []
    # an invalid pixel takes the mean of the valid ones around it (none: it is a pit, which
    # raises no neighbour under a closing); filled higher, it would leave hollows between
    filled = _hole_filled(d, valid)
    median = float(np.median(d[valid]))
    out, seen = [], {}
    for size in st.closing_m:
        for z in (0.7 * median, 1.4 * median):
            k = max(int(round(size * K[0, 0] / z)) | 1, 5)
            if k not in seen:
                # continued past the image's edges as it runs into them (odd reflection), so
                # that a surface receding from an edge is no hollow there
                pad = k // 2 + 1
                ext = np.pad(filled, pad, mode="reflect", reflect_type="odd")
                closed = cv2.morphologyEx(ext, cv2.MORPH_CLOSE,
                                          cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
                                          )[pad:-pad, pad:-pad]
                mask = valid & (closed - d > st.closer_m + st.closer_rel * d) & ~cut
                seen[k] = _regions(mask, points, st)
            out += seen[k]
    return out


def depth_proposals(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray | None = None,
                    settings: ProposalSettings = ProposalSettings()) -> np.ndarray:
    """(N, 4) float64 boxes [x, y, w, h] in pixels of ``depth`` ((H, W) metres registered
    to the colour image, NaN invalid; intrinsics ``K``) where an object-sized thing stands
    out (module doc). ``T_world_cam``: the camera's (4, 4) pose in a world whose z is up
    (None: the pose is unknown and only the "closer than its surroundings" source runs)."""
    st = settings
    d, Ks = _reduced(depth, K, st.scale, st.jump)
    cam = camera_points(d, Ks)
    cut = _jumps(d, st.jump)
    boxes = _closer_than_around(d, Ks, cam, cut, st)
    if T_world_cam is not None:
        T = np.asarray(T_world_cam, np.float64)
        if T.shape != (4, 4):
            raise InputError(f"T_world_cam must be a (4, 4) pose, got shape {T.shape}")
        world = cam @ T[:3, :3].T.astype(np.float32) + T[:3, 3].astype(np.float32)
        boxes = _above_supports(d, world, Ks, cut, st) + boxes
    if not boxes:
        return np.zeros((0, 4))
    b = np.asarray(boxes, np.float64) * st.scale
    h, w = np.shape(depth)
    b[:, 2] = np.minimum(b[:, 0] + b[:, 2], w) - b[:, 0]
    b[:, 3] = np.minimum(b[:, 1] + b[:, 3], h) - b[:, 1]
    return b[nms(b, b[:, 2] * b[:, 3], iou=st.merge_iou)]
