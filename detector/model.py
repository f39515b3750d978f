"""Object models: the learning phase's result, and how it is built.

An ``ObjectModel`` holds, per object, the three feature histograms of V views x S scales x
P parts of a reference window, with the window's physical size and the learned depth extent.

How a model is built from learning images (colour, depth, mask, K, capture distance):

- Depth range (PAPER.md: z_bar = mean object depth, k = max |z - z_bar|), made robust,
  because a registered TOF depth has flying pixels on silhouettes and background samples
  seen through gaps between the object's samples: per view, the object's depths are those
  of the mask eroded by one pixel within the object's largest image-plane size (mask box at
  the median depth) of the median; z_bar is their mean and k the ``k_percentile``-th
  percentile (default 99; 100 = the paper's maximum) of |z - z_bar|. The model's
  ``depth_extent_m`` is the median 2k over the views.
- Reference window: ``size_m`` is the median over views of the mask's bounding box in metres
  (pixels times the object's median depth over f). Each view's window is that physical size
  at the view's median object depth, centred on the mask's box: the same window a particle
  at the object's centre gets at detection time (``f * size_m / z``).
- Scales: one per distinct capture distance; optionally more by shrinking every capture
  with ``cv2.resize`` (``INTER_AREA`` for colour, ``INTER_NEAREST`` for depth and mask,
  so depth values never blend across edges), each factor f standing for distance d / f.
  The CCT is computed on the (resized) image around the window, as detection computes it
  on the frame. ``scales_px`` is the geometric mean of the window's width and height.
- Parts: part 0 is the whole window, then a gx x gy grid in row-major order.
- Colour and texture histograms of a part count the object's pixels (mask) in it. Depth
  histograms (``depth_reference`` "window", the default) are made exactly as
  ``windows.window_histograms`` makes a detection window's: every valid depth of the part,
  the range anchored as ``depth_anchor`` says (default "centre": half the extent either
  side of the central third's median depth), the rest in the trailing beyond bin. The
  other rule ("object", "floor": the object's depths from their floor, every background
  pixel in the beyond bin, valid or not) reads differently from scene windows, whose floor
  is the table in front of the object (``docs/results/depth.md``).
- The CCT threshold has a part relative to local intensity (``cct_relative``) and the grey
  image is smoothed before the census (``cct_smooth``); the references and
  ``windows.sampling.precompute`` use the same ones.

The database file that holds the models (``save_database``, ``load_database``) is
``detector.database``'s; the learning images and what is read off each (``LearningImage``,
the per-view checks, statistics and rescaling) are ``detector.learning_image``'s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.detector.cct import (
    DEFAULT_CCT_RADIUS,
    DEFAULT_CCT_RELATIVE,
    DEFAULT_CCT_SMOOTH,
    DEFAULT_CCT_THRESHOLD,
    N_CCT,
    cct_class_table,
    check_cct_smooth,
)
from pfmf.detector.features import DEFAULT_DEPTH_FLOOR_QUANTILE, DEFAULT_N_DEPTH_BINS, N_HS
from pfmf.detector.learning_image import _as_image, _resize, _view_stats, _ViewStats
from pfmf.detector.reference_windows import (
    DEPTH_REFERENCE_MODES,
    part_boxes_unit,
    reference_histograms,
)
from pfmf.detector.windows.depth import FOREGROUND_MODES, foreground_mode
from pfmf.detector.windows.histograms import DEPTH_ANCHORS

from pfmf.errors import InputError


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """The learned references of one object: V views x S scales x P parts."""

    name: str
    """Object name."""
    size_m: np.ndarray
    """(2,) float64 width, height of the reference window, metres."""
    depth_extent_m: float
    """Learned depth extent 2k: the detection-time background filter range, metres."""
    n_depth_bins: int
    """HOD bins inside the range (the depth arrays have one more: the beyond bin)."""
    view_deg: np.ndarray
    """(V, 2) float64 (azimuth, elevation) of each view, degrees (NaN unknown)."""
    scales_px: np.ndarray
    """(S,) float64 reference window size of each scale: sqrt(w * h), pixels."""
    scale_wh_px: np.ndarray
    """(S, 2) float64 mean reference window width, height of each scale, pixels."""
    scale_distance_m: np.ndarray
    """(S,) float64 capture distance each scale stands for, metres."""
    parts_grid: tuple[int, int]
    """(gx, gy) grid of parts after the whole window (count)."""
    parts_unit: np.ndarray
    """(P, 4) float64 part boxes (x, y, w, h) in units of the window; part 0 = (0, 0, 1, 1)."""
    colour: np.ndarray
    """(V, S, P, 320) float32 L1-normalised HS histograms (rows of zeros: no object pixel)."""
    texture: np.ndarray
    """(V, S, P, 834) float32 L1-normalised CCT histograms."""
    depth: np.ndarray
    """(V, S, P, n_depth_bins + 1) float32 L1-normalised HOD, last column beyond the range."""
    cct_radius: float
    """CCT radius, pixels."""
    cct_threshold: float
    """CCT ternary threshold, 8-bit intensity units."""
    object_fraction: np.ndarray
    """(V, S, P) float32 fraction of each part's pixels that belong to the object."""
    depth_floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE
    """Quantile of a window's valid depths taken as its near end (pass it to
    ``window_histograms``; 0 = the paper's minimum), fraction."""
    query_foreground: bool = False
    """Compare with foreground windows (``window_histograms(..., foreground=
    foreground_mode)``) when True, whole windows when False (default): the foreground makes
    off-centre windows look like the object (``docs/results/depth.md``). Only possible for
    references of object pixels from a segmentation mask (not a box)."""
    foreground_mode: str = "floor"
    """The foreground mode meant when ``query_foreground`` (``windows.depth.FOREGROUND_MODES``)."""
    depth_region: float = 1.0
    """Central fraction of a window's side whose depths make its depth histogram (pass it
    to ``window_histograms``; the references were made with it), fraction."""
    depth_reference: str = "window"
    """How the depth references were made (``reference_windows.DEPTH_REFERENCE_MODES``): "object"
    the object's depths plus background in the beyond bin, "window" every valid depth of
    the reference window exactly as detection reads a window."""
    cct_relative: float = DEFAULT_CCT_RELATIVE
    """CCT threshold part relative to local grey (``cct.cct_raw_codes``; pass it to
    ``precompute`` as ``cct_relative``), fraction."""
    cct_smooth: float = DEFAULT_CCT_SMOOTH
    """Std of the Gaussian smoothing of the grey image before the CCT
    (``cct.cct_raw_codes``; pass it to ``precompute`` as ``cct_smooth``), pixels."""
    depth_anchor: str = "centre"
    """Where the depth range of a window (and of the references) starts
    (``windows.DEPTH_ANCHORS``; pass it to ``window_histograms``)."""

    def __post_init__(self) -> None:
        v, s, p = self.colour.shape[:3] if self.colour.ndim == 4 else (0, 0, 0)
        expect = {"size_m": (2,), "view_deg": (v, 2), "scales_px": (s,), "scale_wh_px": (s, 2),
                  "scale_distance_m": (s,), "parts_unit": (p, 4), "colour": (v, s, p, N_HS),
                  "texture": (v, s, p, N_CCT), "depth": (v, s, p, int(self.n_depth_bins) + 1),
                  "object_fraction": (v, s, p)}
        for name, shape in expect.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.shape != shape or min(shape) == 0:
                got = getattr(arr, "shape", type(arr).__name__)
                raise InputError(f"ObjectModel {self.name!r}: {name} must have shape {shape}, "
                                 f"got {got}")
            if not np.isfinite(arr).all() and name != "view_deg":
                raise InputError(f"ObjectModel {self.name!r}: {name} has non-finite values")
        if self.foreground_mode not in FOREGROUND_MODES[1:]:
            raise InputError(f"ObjectModel {self.name!r}: foreground_mode must be one of "
                             f"{', '.join(FOREGROUND_MODES[1:])}, got {self.foreground_mode!r}")
        if (self.depth_reference not in DEPTH_REFERENCE_MODES or not 0 < self.depth_region <= 1
                or self.depth_anchor not in DEPTH_ANCHORS):
            raise InputError(f"ObjectModel {self.name!r}: depth_reference must be one of "
                             f"{', '.join(DEPTH_REFERENCE_MODES)}, depth_region in (0, 1], "
                             f"depth_anchor one of {', '.join(DEPTH_ANCHORS)}, got "
                             f"{self.depth_reference!r}, {self.depth_region}, "
                             f"{self.depth_anchor!r}")
        if p != 1 + self.parts_grid[0] * self.parts_grid[1]:
            raise InputError(f"ObjectModel {self.name!r}: {p} parts for grid {self.parts_grid}")
        if not (self.depth_extent_m > 0 and self.cct_radius > 0 and self.cct_threshold >= 0):
            raise InputError(f"ObjectModel {self.name!r}: depth_extent_m and cct_radius must "
                             "be > 0, cct_threshold >= 0")

    n_views = property(lambda self: int(self.colour.shape[0]), doc="V, count.")
    n_scales = property(lambda self: int(self.colour.shape[1]), doc="S, count.")
    n_parts = property(lambda self: int(self.colour.shape[2]), doc="P (whole + grid), count.")


# ----------------------------------------------------------------------------- building
def build_object_model(
    name: str,
    views: Sequence,
    *,
    parts: tuple[int, int] = (2, 2),
    n_depth_bins: int = DEFAULT_N_DEPTH_BINS,
    cct_radius: float = DEFAULT_CCT_RADIUS,
    cct_threshold: float = DEFAULT_CCT_THRESHOLD,
    rescale_factors: Iterable[float] = (1.0,),
    min_pixels: int = 20,
    k_percentile: float = 99.0,
    depth_floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE,
    reference_pixels: str = "object",
    query_foreground: bool | str = False,
    depth_reference: str = "window",
    depth_region: float = 1.0,
    depth_anchor: str = "centre",
    cct_relative: float = DEFAULT_CCT_RELATIVE,
    cct_smooth: float = DEFAULT_CCT_SMOOTH,
) -> ObjectModel:
    """Build one object's model from its learning images (see the module docstring).

    ``views``: ``LearningImage``s or tuples (colour, depth_m, mask, K, distance_m[, view_deg]).
    Images are grouped by ``distance_m`` (one scale each, rounded to 1 mm); every distance
    must have the same number of views, taken in the order given. ``rescale_factors`` in
    (0, 1] add scales by shrinking every image (1.0 = the captures as they are).
    ``reference_pixels`` "object" counts the mask's pixels, "window" every pixel of the
    reference window. ``query_foreground``: False, True ("floor") or a foreground mode,
    stored as the model's ``query_foreground`` and ``foreground_mode``; it stays off for
    references of whole windows or of boxes (every mask a filled rectangle).
    """
    try:
        imgs = [_as_image(v, i) for i, v in enumerate(views)]
    except InputError as exc:
        raise InputError(f"object {name!r}: {exc}") from None
    if not imgs:
        raise InputError(f"object {name!r}: no learning images")
    factors = sorted({float(f) for f in rescale_factors}, reverse=True)
    if not factors or not all(0.05 <= f <= 1.0 for f in factors):
        raise InputError(f"rescale_factors must be in [0.05, 1], got {factors}")
    parts_unit = part_boxes_unit(parts)
    if not 50.0 <= k_percentile <= 100.0:
        raise InputError(f"k_percentile must be in [50, 100], got {k_percentile}")
    try:
        stats = [_view_stats(img, i, min_pixels, k_percentile) for i, img in enumerate(imgs)]
    except InputError as exc:
        raise InputError(f"object {name!r}: {exc}") from None
    good = [s for s in stats if np.isfinite(s.z_med)]
    if not good:
        raise InputError(f"object {name!r}: no learning image has {max(min_pixels // 4, 1)} "
                         "valid depths on the object")
    # the physical size and depth extent from the upright views (all, if every one lies)
    upright = [s for s, img in zip(stats, imgs, strict=True)
               if np.isfinite(s.z_med) and not img.lying] or good
    size_m = np.median(np.stack([s.size_m for s in upright]), axis=0)
    extent = float(max(np.median([s.extent for s in upright]), 1e-3))
    # a view without depth (dark, far, thin) takes the others' depth / distance ratio
    ratio = float(np.median([s.z_med / img.distance_m
                             for s, img in zip(stats, imgs, strict=True) if np.isfinite(s.z_med)]))
    stats = [s if np.isfinite(s.z_med) else _ViewStats(s.box_xywh, ratio * img.distance_m,
                                                       math.nan, s.size_m)
             for s, img in zip(stats, imgs, strict=True)]

    groups: dict[float, list[int]] = {}
    for i, img in enumerate(imgs):
        groups.setdefault(round(img.distance_m, 3), []).append(i)
    n_views = {len(g) for g in groups.values()}
    if len(n_views) != 1:
        raise InputError(f"object {name!r}: every capture distance needs the same number of "
                         f"views, got { {d: len(g) for d, g in groups.items()} }")
    V = n_views.pop()
    table = cct_class_table()
    scale_keys = sorted((d / f, d, f) for d in groups for f in factors)
    S, P = len(scale_keys), len(parts_unit)
    hists = [np.zeros((V, S, P, n)) for n in (N_HS, N_CCT, int(n_depth_bins) + 1)]
    frac = np.zeros((V, S, P))
    wh = np.zeros((V, S, 2))
    for s, (_, d, f) in enumerate(scale_keys):
        for v, i in enumerate(groups[d]):
            img = _resize(imgs[i], f)
            st = stats[i]
            fxy = np.array([img.K[0, 0], img.K[1, 1]])
            shape_m = size_m[::-1] if img.lying else size_m
            win_wh = np.maximum(np.rint(fxy * shape_m / st.z_med), 1).astype(np.int64)
            centre = (st.box_xywh[:2] + st.box_xywh[2:] / 2 + 0.5) * f - 0.5  # box centre
            xy0 = np.rint(centre - win_wh / 2).astype(np.int64)
            res = reference_histograms(
                img.colour, img.depth_m, img.mask, np.r_[xy0, win_wh], parts_unit, extent,
                int(n_depth_bins), cct_radius, cct_threshold, table, depth_floor_quantile,
                reference_pixels, depth_reference, depth_region, depth_anchor, cct_relative,
                cct_smooth=cct_smooth,
            )
            for arr, r in zip(hists, res[:3], strict=True):
                arr[v, s] = r
            frac[v, s] = res[3]
            wh[v, s] = win_wh
    first = groups[scale_keys[0][1]]
    lying = np.array([imgs[i].lying for i in first])
    upright_wh = np.where(lying[:, None, None], wh[..., ::-1], wh)  # the model window's shape
    fg_mode = foreground_mode(query_foreground)
    if reference_pixels != "object" or all(_is_box(i.mask) for i in imgs):
        fg_mode = "none"  # references of whole windows or boxes: compare whole windows
    return ObjectModel(
        name=str(name),
        size_m=size_m.astype(np.float64),
        depth_extent_m=extent,
        n_depth_bins=int(n_depth_bins),
        view_deg=np.array([imgs[i].view_deg for i in first], dtype=np.float64),
        scales_px=np.sqrt(wh[..., 0] * wh[..., 1]).mean(axis=0),
        scale_wh_px=upright_wh.mean(axis=0),
        scale_distance_m=np.array([k[0] for k in scale_keys], dtype=np.float64),
        parts_grid=(int(parts[0]), int(parts[1])),
        parts_unit=parts_unit,
        colour=hists[0].astype(np.float32),
        texture=hists[1].astype(np.float32),
        depth=hists[2].astype(np.float32),
        cct_radius=float(cct_radius),
        cct_threshold=float(cct_threshold),
        object_fraction=frac.astype(np.float32),
        depth_floor_quantile=float(depth_floor_quantile),
        query_foreground=fg_mode != "none",
        foreground_mode=fg_mode if fg_mode != "none" else "floor",
        depth_region=float(depth_region),
        depth_reference=str(depth_reference),
        depth_anchor=str(depth_anchor),
        cct_relative=float(cct_relative),
        cct_smooth=check_cct_smooth(cct_smooth),
    )


def _is_box(mask: np.ndarray) -> bool:
    """True when the mask is exactly its filled bounding box."""
    ys, xs = np.nonzero(mask)
    return bool(xs.size) and xs.size == (xs.max() - xs.min() + 1) * (ys.max() - ys.min() + 1)
