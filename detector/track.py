"""Tracking with the same filter (PAPER.md 4.5): one predict / update / resample per frame.

``track_step`` is a pure function of (state, frame, rng); ``Tracker`` only holds the state.

- **predict**: the particles shifted by the box's smoothed motion of the previous frames
  (``tracker.velocity_smoothing``; a constant-velocity prior, our addition: without it the
  estimate lags a moving target by about its per-frame motion), except a random
  ``tracker.still_share`` of them that stay put (a target that stops or turns back), then
  Gaussian diffusion (``tracker.diffusion_px``);
- **update**: the likelihood of ``detector.likelihood`` (whole window only unless
  ``tracker.parts``) with the eq. 5 weights recomputed over this frame's particles (so the
  weights follow the light); features are computed only in a region around the particles
  (``tracker.roi_margin``), which keeps a step cheap;
- **estimate**: the box centre is the weighted mean of the particles, weights the eq. 3
  likelihood raised to ``tracker.sharpness`` (eq. 3's lambdas are set for detection, where
  a broad likelihood lets particles find the object; a frame-to-frame estimate needs a
  sharper one), its size the target's physical size at the depth there (``f * size_m / z``;
  with ``tracker.box_from_init`` the physical size is the initial box's at the depth of its
  centre, so a tracker started on a box keeps that box's shape, else the model's
  ``size_m``); with ``tracker.shape_search`` the window turned a quarter (width and
  height swapped) is scored there too and kept, with a grey template taken anew, when it
  scores ``tracker.shape_margin`` better (a bottle that fell over);
- **resample** (``particles.resampling`` scheme) with those weights.
- **running appearance** (``tracker.online_rate`` a > 0, our addition): the tracker also
  keeps the histograms of its own estimated boxes, h <- (1 - a) h + a h_box after each
  frame not scored as a miss, and adds to the exponent a second eq. 3 term comparing each
  particle's window with them (its eq. 5 weights over those distances). The database was
  learnt in normal light; as the light fades, the particles' distances to it flatten (in
  the dark every window is about as far from the references, ``docs/results/tracker.md``),
  while the target of the last frames still stands out of its neighbourhood. The reported
  weights stay the database's (eq. 5 as in the paper).
- **grey template** (``tracker.template_weight`` > 0, our addition, ``detector.template``):
  each particle's exponent also gains ``-weight * (1 - c)``, c the normalised correlation
  coefficient of the target's grey template centred at the particle, the template taken
  from the raw frame at the initial box (or a re-detection's) and, with
  ``tracker.template_rate`` > 0, following the boxes (at the default 0 it stays the
  first). Histograms do not say where in a window the target lies; the correlation does,
  and it ignores the light's gain and offset.

**camera motion** (``camera_motion``, optional; ``detector.ego_motion``): a (3, 3)
homography taking the previous frame's pixels to this frame's, e.g. the pure rotation of a
head that turned between the two captures. Ahead of the prediction, the particles and the previous
box's centre are mapped by it, so the search region moves with the image and the
constant-velocity prior measures the target's own image motion, not the camera's. Without
it (None) a step is exactly the one described above.

A frame whose estimate scores below ``tracker.lost_score`` (``candidates.detection_score``)
is a miss; after ``tracker.lost_after`` consecutive misses the target is *lost*: from the
next frame on, the step runs a detection over the whole image, and a detection
re-initialises the particles around it (*re-found*).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pfmf.detector import ego_motion as ego
from pfmf.detector import likelihood as lk
from pfmf.detector import particle_filter as pf
from pfmf.detector import template as tm
from pfmf.detector import white_balance as wb
from pfmf.detector.candidates import detection_score
from pfmf.detector.cct import cct_class_table
from pfmf.detector.config import FEATURES, DetectorConfig, with_overrides
from pfmf.detector.detect import Detection, detect
from pfmf.detector.features import bhattacharyya_from_sqrt
from pfmf.detector.frame_input import balance_params, check_frame, frame_features
from pfmf.detector.windows.histograms import window_histograms

from pfmf.errors import InputError


@dataclass(frozen=True, eq=False)
class TrackState:
    """Everything the tracker carries from one frame to the next."""

    particles_xy: np.ndarray
    """(N, 2) particle positions, pixels."""
    box_xywh: tuple[int, int, int, int] | None
    """Last estimated box, pixels (None while lost)."""
    size_px: tuple[float, float]
    """Last known window width, height (pixels), used for the region and re-detection."""
    misses: int
    """Consecutive frames scored below ``tracker.lost_score`` (frames)."""
    lost: bool
    """True once ``tracker.lost_after`` consecutive misses happened, until re-found."""
    frame_index: int
    """Frames processed so far (frames)."""
    velocity_px: tuple[float, float] = (0.0, 0.0)
    """Smoothed motion of the box centre per frame (pixels / frame)."""
    size_m: tuple[float, float] | None = None
    """Physical window width, height of the target (metres); None: not yet measured (the
    first step takes it from the initial box with ``tracker.box_from_init``, else from the
    model)."""
    appearance: dict[str, np.ndarray] | None = None
    """Feature -> (M,) square root of the target's running histogram in this sequence
    (``tracker.online_rate``); None before the first estimate, after a loss, or when off."""
    white_reference: tuple[float, float, float] | None = None
    """White points (B, G, R) the frames are balanced to (``tracker.white_balance``
    "initial"): those of the first frame after its own white balance; None before it."""
    template: np.ndarray | None = None
    """(h, w) float32 running grey template of the target (``detector.template``,
    ``tracker.template_weight``); None before the first frame, after a loss, or when off."""


@dataclass(frozen=True, eq=False)
class StepResult:
    """What one tracking step reports."""

    frame_index: int
    """Index of the frame just processed (0-based)."""
    box_xywh: tuple[int, int, int, int] | None
    """Estimated box, pixels; None while lost."""
    score: float
    """``detection_score`` of the estimated box (0 while lost), in [0, 1]."""
    weights: dict[str, float]
    """Feature -> eq. 5 weight this frame (0 for disabled features)."""
    lost: bool
    """The target is lost after this frame."""
    refound: bool
    """The target was lost and a re-detection found it this frame."""
    particles_xy: np.ndarray
    """(N, 2) particles evaluated this frame (before resampling), pixels."""
    likelihoods: np.ndarray
    """(N,) their eq. 3 likelihoods."""
    template_ncc: float | None = None
    """Correlation coefficient of the grey template with the frame where the filter looks:
    the mean over the particles weighted by their posterior, in [-1, 1]; None when no
    template term was applied this frame."""


def init_state(box_xywh, *, config: DetectorConfig, rng: np.random.Generator, width: int,
               height: int) -> TrackState:
    """A state with ``tracker.n_particles`` particles around the centre of ``box_xywh`` (or a
    ``Detection``), spread by a sixth of the box size."""
    if isinstance(box_xywh, Detection):
        box_xywh = box_xywh.box_xywh
    b = np.asarray(box_xywh, dtype=np.float64).ravel()
    if b.shape != (4,) or not np.isfinite(b).all() or b[2] <= 0 or b[3] <= 0:
        raise InputError(f"initial box must be x, y, w, h with w, h > 0, got {box_xywh}")
    centre = b[:2] + b[2:] / 2
    if not (0 <= centre[0] < width and 0 <= centre[1] < height):
        raise InputError(f"initial box centre ({centre[0]:g}, {centre[1]:g}) lies outside the "
                         f"{width} x {height} image")
    sigma = float(min(b[2], b[3])) / 6.0
    xy = pf.init_around(rng, config.tracker.n_particles, centre, sigma_px=sigma, width=width,
                        height=height)
    box = tuple(int(round(v)) for v in b)
    return TrackState(particles_xy=xy, box_xywh=box, size_px=(float(b[2]), float(b[3])),
                      misses=0, lost=False, frame_index=0)


def _target_size_m(state: TrackState, depth, K, model, config) -> np.ndarray:
    """(2,) physical window size of the target, metres: with ``tracker.box_from_init`` the
    state's box (pixels) times the depth at its centre over the focal length, else (or
    without a valid depth there) the model's ``size_m``."""
    if config.tracker.box_from_init and state.box_xywh is not None:
        b = np.asarray(state.box_xywh, dtype=np.float64)
        z = lk.depth_at(depth, (b[:2] + b[2:] / 2)[None, :],
                        radius_px=config.windows.depth_search_radius_px)[0]
        if np.isfinite(z) and z > 0:
            return b[2:] * z / np.array([K[0, 0], K[1, 1]])
    return np.asarray(model.size_m, dtype=np.float64)


def _roi(xy: np.ndarray, size_px, margin: float, width: int, height: int):
    m = np.asarray(size_px) * (0.5 + margin)
    x0 = int(max(0, np.floor(xy[:, 0].min() - m[0])))
    y0 = int(max(0, np.floor(xy[:, 1].min() - m[1])))
    x1 = int(min(width, np.ceil(xy[:, 0].max() + m[0]) + 1))
    y1 = int(min(height, np.ceil(xy[:, 1].max() + m[1]) + 1))
    return x0, y0, x1, y1


def _redetect(state, frame, model, config, rng, observer):
    dets, _ = detect(frame, model, config=config, rng=rng, observer=observer)
    if not dets:
        return None
    best = max(dets, key=lambda d: d.score)
    h, w = np.asarray(frame.depth).shape
    return init_state(best.box_xywh, config=config, rng=rng, width=w, height=h), best


def _prepared_crop(colour: np.ndarray, roi, config: DetectorConfig, reference
                   ) -> tuple[np.ndarray, tuple[float, float, float] | None]:
    """The frame's colour cut to ``roi`` (x0, y0, x1, y1) and white-balanced with gains taken
    from the whole frame -> (crop, white reference to carry on).

    ``tracker.white_balance`` "frame": each frame balanced on its own (``detect.
    prepare_colour``). "initial": the first frame so, and every later one brought towards
    the first's balanced white points (``reference``; ``white_balance.gains_to_reference``),
    so that a scene with nothing white in it keeps the look it had when tracking started
    while the light changes."""
    x0, y0, x1, y1 = roi
    crop = np.ascontiguousarray(colour[y0:y1, x0:x1])
    if not config.frame.white_balance:
        return crop, None
    wp = wb.white_points(colour, config.frame.white_point_percentile)
    kw = balance_params(config)
    if reference is None or config.tracker.white_balance == "frame":
        g = wb.gains_from_white_points(wp, **kw)  # the frame on its own (detect.colour_gains)
        if config.tracker.white_balance == "initial":
            reference = tuple(float(v) for v in np.maximum(wp, 1.0) * g)
    else:
        g = wb.gains_to_reference(wp, reference, **kw)
    return wb.apply_gains(crop, g), reference


def prepared_colour(colour: np.ndarray, state: TrackState, config: DetectorConfig
                    ) -> np.ndarray:
    """The whole colour frame as the tracker's features see it after ``state``'s step (its
    white balance towards ``state.white_reference``; unchanged with ``frame.white_balance`` off):
    for review, e.g. in a recording."""
    h, w = np.asarray(colour).shape[:2]
    out, _ = _prepared_crop(np.asarray(colour), (0, 0, w, h), config, state.white_reference)
    return out


def track_step(state: TrackState, frame, model, *, config: DetectorConfig,
               rng: np.random.Generator, observer=None, class_table: np.ndarray | None = None,
               camera_motion=None) -> tuple[TrackState, StepResult]:
    """One frame of tracking -> (new state, what happened). ``class_table``: a
    ``cct.cct_class_table()`` to reuse (``Tracker`` keeps one; built each step when
    None). ``camera_motion``: (3, 3) homography from the previous frame's pixels to this
    frame's (``detector.ego_motion``, pixel centres at integers), or None."""
    colour, depth, K = check_frame(frame)
    h, w = depth.shape
    index = state.frame_index
    lam = config.likelihood.lambdas
    refound = False
    white_reference = state.white_reference
    if state.lost:
        found = _redetect(state, frame, model, config, rng, observer)
        if found is None:
            new = replace(state, frame_index=index + 1)
            res = StepResult(frame_index=index, box_xywh=None, score=0.0,
                             weights={f: 0.0 for f in FEATURES}, lost=True, refound=False,
                             particles_xy=state.particles_xy,
                             likelihoods=np.zeros(len(state.particles_xy)))
            _notify(observer, model, res)
            return new, res
        state, refound = found[0], True
        xy = state.particles_xy
    else:
        prior_xy = state.particles_xy
        if camera_motion is not None:
            state, prior_xy = _moved_with_camera(state, camera_motion)
        step = config.tracker.motion_gain * np.asarray(state.velocity_px)[None, :]
        if config.tracker.still_share > 0:  # those particles keep their place
            step = step * (rng.random(len(prior_xy)) >= config.tracker.still_share)[:, None]
        moved = prior_xy + step
        xy = pf.diffuse(rng, moved, sigma_px=config.tracker.diffusion_px, width=w, height=h)
    size_m = state.size_m if state.size_m is not None else _target_size_m(
        state, depth, K, model, config)
    region = state.size_px
    if config.tracker.shape_search:  # room for the turned window too
        region = (max(state.size_px),) * 2
    x0, y0, x1, y1 = _roi(xy, region, config.tracker.roi_margin, w, h)
    crop_depth = depth[y0:y1, x0:x1]
    crop, white_reference = _prepared_crop(colour, (x0, y0, x1, y1), config, white_reference)
    ff = frame_features(crop, np.ascontiguousarray(crop_depth), model,
                        colour_smooth=config.tracker.colour_smooth_px, class_table=class_table)
    K_crop = K.copy()
    K_crop[0, 2] -= x0
    K_crop[1, 2] -= y0
    refs = lk.references(model, config.likelihood.features)
    local = xy - np.array([x0, y0], dtype=np.float64)
    step_cfg = with_overrides(
        config, {"windows.use_parts": config.windows.use_parts and config.tracker.parts})
    ev = lk.evaluate(ff, crop_depth, K_crop, model, refs, local, step_cfg, size_m=size_m)
    weights = lk.adaptive_weights(ev.distances, lam, adaptive=config.likelihood.adaptive_weights)
    p = lk.likelihood(ev.distances, weights, lam)
    # the filter's posterior weights: the eq. 3 likelihood sharpened by an exponent
    logp = lk.log_likelihood(ev.distances, weights, lam)
    online = state.appearance if config.tracker.online_rate > 0 and not refound else None
    if online is not None:
        d_on = _online_distances(_histograms(ev, ff, model, config.likelihood.features), online)
        w_on = lk.adaptive_weights(d_on, lam, adaptive=config.likelihood.adaptive_weights)
        logp = logp + lk.log_likelihood(d_on, w_on, lam)
    template, grey_crop, ncc = state.template, None, None
    if config.tracker.template_weight > 0:
        grey_crop = tm.grey(colour[y0:y1, x0:x1])
        if template is None and state.box_xywh is not None:  # first frame, or re-found
            b = state.box_xywh
            template = tm.patch(grey_crop, (b[0] - x0, b[1] - y0, b[2], b[3]))
        if template is not None:
            ncc = tm.correlation_at(grey_crop, tm.resized(template, state.size_px), local)
            if ncc is not None:
                logp = logp - config.tracker.template_weight * (1.0 - ncc)
    logp = logp * config.tracker.sharpness
    pn = pf.normalise(np.exp(logp - logp.max()))
    template_ncc = None if ncc is None else float(np.clip((pn * ncc).sum(), -1.0, 1.0))
    centre = (pn[:, None] * local).sum(axis=0)
    whole_cfg = with_overrides(config, {"windows.use_parts": False})
    if config.tracker.depth_centring > 0 and config.windows.depth_window:
        boxes, _, z = lk.depth_windows(crop_depth, K_crop, model, refs, centre[None, :],
                                       whole_cfg, size_m=size_m)
        moved = _depth_centred(centre, boxes[0], z[0], crop_depth, model,
                               config.tracker.depth_centring)
        centre = centre if moved is None else moved
    est = lk.evaluate(ff, crop_depth, K_crop, model, refs, centre[None, :], whole_cfg,
                      size_m=size_m)
    score = float(detection_score(est.distances, weights, lam)[0])
    turned = False
    if config.tracker.shape_search:
        turn = np.asarray(size_m, dtype=np.float64)[::-1]
        est_t = lk.evaluate(ff, crop_depth, K_crop, model, refs, centre[None, :], whole_cfg,
                            size_m=turn)
        score_t = float(detection_score(est_t.distances, weights, lam)[0])
        if score_t >= score + config.tracker.shape_margin:
            est, score, size_m, turned = est_t, score_t, turn, True
    bx, by, bw, bh = (int(v) for v in est.boxes_xywh[0])
    box = (bx + x0, by + y0, bw, bh)
    # the estimated box may be clipped by the crop: keep the unclipped size for the next ROI
    z = est.depth_m[0]
    size = state.size_px
    if np.isfinite(z):
        size = tuple(float(v) for v in lk.window_size_px(
            np.array([z]), K=K, size_m=size_m, fallback_px=np.array(size),
            min_px=config.windows.min_window_px, max_px=config.windows.max_window_px)[0])
    misses = 0 if score >= config.tracker.lost_score else state.misses + 1
    lost = misses >= config.tracker.lost_after
    appearance = None
    if config.tracker.online_rate > 0 and not lost:
        now = {f: np.sqrt(np.asarray(h[0], dtype=np.float64))
               for f, h in _histograms(est, ff, model, config.likelihood.features).items()}
        a = config.tracker.online_rate
        old = state.appearance if (state.appearance is not None and not refound) else None
        if misses:  # a frame scored as a miss does not teach the appearance
            appearance = old
        elif old is None:
            appearance = now
        else:
            appearance = {f: np.sqrt((1 - a) * old[f] ** 2 + a * now[f] ** 2) for f in now}
    if grey_crop is None or lost:
        template = None
    elif turned:  # the target's look has turned with it: take it anew
        template = tm.patch(grey_crop, (bx, by, bw, bh))
    elif not misses:  # a frame scored as a miss does not teach it
        template = tm.blend(template, tm.patch(grey_crop, (bx, by, bw, bh)),
                            config.tracker.template_rate)
    xy_next = xy[pf.resample(rng, pn, scheme=config.particles.resampling)]
    velocity = (0.0, 0.0)
    if state.box_xywh is not None and not refound and not lost:
        moved_px = (np.array(box[:2]) + np.array(box[2:]) / 2
                    - np.array(state.box_xywh[:2]) - np.array(state.box_xywh[2:]) / 2)
        a = config.tracker.velocity_smoothing
        velocity = tuple(float(v) for v in a * np.asarray(state.velocity_px) + (1 - a) * moved_px)
    new = TrackState(particles_xy=xy_next, box_xywh=None if lost else box, size_px=size,
                     misses=misses, lost=lost, frame_index=index + 1, velocity_px=velocity,
                     size_m=tuple(float(v) for v in size_m), appearance=appearance,
                     white_reference=white_reference, template=template)
    res = StepResult(frame_index=index, box_xywh=None if lost else box, score=score,
                     weights=weights, lost=lost, refound=refound, particles_xy=xy,
                     likelihoods=p, template_ncc=template_ncc)
    _notify(observer, model, res)
    return new, res


def _moved_with_camera(state: TrackState, H) -> tuple[TrackState, np.ndarray]:
    """``state`` with its previous box's centre mapped by the camera-motion homography
    ``H`` (size kept, rounded to whole pixels as boxes are), and the (N, 2) particles
    mapped by it."""
    xy = ego.apply_homography(H, state.particles_xy, offset=0.5)
    if state.box_xywh is None:
        return state, xy
    b = np.asarray(state.box_xywh, dtype=np.float64)
    c = ego.apply_homography(H, (b[:2] + b[2:] / 2)[None, :], offset=0.5)[0]
    box = (int(round(c[0] - b[2] / 2)), int(round(c[1] - b[3] / 2)), int(b[2]), int(b[3]))
    return replace(state, box_xywh=box), xy


def _depth_centred(centre, box_xywh, z, depth, model, gain):
    """``centre`` (2,) moved ``gain`` of the way to the centroid of the pixels of its window
    ``box_xywh`` within half the model's depth extent of the window's depth ``z`` (metres);
    None without such pixels (or without ``z``)."""
    if not np.isfinite(z):
        return None
    x, y, w, h = (int(v) for v in box_xywh)
    win = depth[y:y + h, x:x + w]
    near = np.abs(win - z) <= model.depth_extent_m / 2  # NaN compares False
    if near.sum() < 0.1 * win.size:
        return None
    ys, xs = np.nonzero(near)
    target = np.array([x + xs.mean(), y + ys.mean()])
    return centre + gain * (target - centre)


def _histograms(ev, ff, model, features) -> dict[str, np.ndarray]:
    """Feature -> (N, M) histograms of the whole windows of ``ev``: those ``evaluate``
    built, or (fixed-scale search) built here with the same rules."""
    wh = ev.histograms
    if wh is None:
        wh = window_histograms(ff, ev.boxes_xywh, **lk.window_rules(model),
                               features=tuple(features))
    return {f: getattr(wh, f) for f in features}


def _online_distances(hists: dict[str, np.ndarray], appearance) -> dict[str, np.ndarray]:
    """Feature -> (N,) Bhattacharyya distance of each window's histogram to the running
    appearance (square roots)."""
    return {f: bhattacharyya_from_sqrt(np.sqrt(np.asarray(h, dtype=np.float32)),
                                       appearance[f][None, :].astype(np.float32))[:, 0]
            for f, h in hists.items()}


def _notify(observer, model, res: StepResult) -> None:
    if observer is not None:
        observer.on_track_step(object_name=model.name, frame_index=res.frame_index,
                               particles_xy=res.particles_xy, likelihoods=res.likelihoods,
                               box_xywh=res.box_xywh, weights=res.weights, lost=res.lost)


class Tracker:
    """Holds one target's tracking state; ``step`` calls ``track_step``."""

    def __init__(self, model, init_box_xywh, *, config: DetectorConfig,
                 rng: np.random.Generator, width: int, height: int, observer=None):
        self.model = model
        self.config = config
        self.rng = rng
        self.observer = observer
        self.state = init_state(init_box_xywh, config=config, rng=rng, width=width,
                                height=height)
        self.history: list[StepResult] = []
        self.class_table = cct_class_table()  # the CCT's constant code -> class table

    def step(self, frame, camera_motion=None) -> StepResult:
        """Track into ``frame`` (the next one of the sequence); ``camera_motion``: the
        (3, 3) homography of the camera's own motion since the previous frame, or None
        (``track_step``)."""
        if camera_motion is not None:
            camera_motion = ego.check_homography(camera_motion)
        self.state, res = track_step(self.state, frame, self.model, config=self.config,
                                     rng=self.rng, observer=self.observer,
                                     class_table=self.class_table, camera_motion=camera_motion)
        self.history.append(res)
        return res
