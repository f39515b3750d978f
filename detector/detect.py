"""Detection with the particle filter: iterations, the eq. 6 probability map, candidates.

``detect`` runs, for one object model on one frame (the configuration's sections in
``detector.config``):

1. particles uniformly over the image (PAPER.md "Detection");
2. ``particles.n_iterations`` rounds of weighting (eq. 3 with the eq. 5 weights of the
   round), resampling, diffusion (annealed from ``particles.diffusion_px`` to
   ``diffusion_final_px``), and re-drawing ``uniform_fraction`` of the particles uniformly.
   Resampling is a mixture (our choice): a ``local_fraction`` of the slots is resampled
   inside the particle's own ``mode_cell_px`` image cell, the rest over the whole image, so
   that a second instance keeps particles instead of losing them all to the best one;
3. the eq. 6 probability map over the particles of the rounds from
   ``candidates.map_first_iteration`` on: particle n adds ``(P_n - P_min) / (P_max -
   P_min)`` over its support, the central ``map_support`` fraction of its window. The 1 /
   P_max factor of eq. 6 is one constant over the map; we divide by the map's peak instead,
   so the map lies in [0, 1] and the threshold is a fraction of the peak. With
   ``map_density_prior`` the sum is divided by the (shrunk) number of supports covering each
   pixel, so the map reads likelihood, not particle count (a weaker instance with few
   particles still forms a region);
4. candidates: connected components of the map above ``candidates.map_threshold``
   (``cv2.connectedComponentsWithStats``); the 2 x ``max_detections`` regions with the
   highest peaks are re-scored at 12 positions (best particle, weighted mean, map peak, a
   3 x 3 grid around the best); the position where the whole window fits best wins and the
   box is the depth-sized model window there (not the blob's extent);
5. the score is a weighted geometric mean (``candidates.score_relative_weight``) of
   ``candidates.detection_score`` (eq. 3 with the weights normalised to sum 1: how well
   the box matches) and ``likelihood.relative_score`` (how far its distances lie below the
   frame's background, the ``score_background_quantile`` of the first round's uniform
   particles: whether it stands out of the scene);
   candidates below ``candidates.min_score`` (or the object's calibrated threshold,
   ``calibration.object_min_scores``) are dropped, overlaps merged by non-maximum
   suppression; with ``rivals`` (the database's other objects) a candidate is dropped when
   another object's model fits its box better by more than ``candidates.rival_margin``
   (weight-normalised eq. 3 exponent, each model with its own window: a box is claimed by
   the object it looks most like); with a ``room`` bank (``detector.room``: the object's
   windows on the room in the calibration frames) a candidate is dropped when a bank window
   fits its box better than the object's model by more than ``room_margin`` (the room is
   one more rival); at most ``max_detections`` kept. Candidate boxes try the model window,
   the same turned by 90 degrees and a square of its area (``candidates.box_shapes``; lying
   objects) and keep the best whole-window fit.

``detect_many`` runs several models in lock-step; with ``likelihood.scene_weights`` eq. 5
takes its minimum over all their particles.

The frame checks and the frame preparation are in ``detector.frame_input``, the map and the
candidates in ``detector.candidates``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pfmf.detector import likelihood as lk
from pfmf.detector import particle_filter as pf
from pfmf.detector.candidates import (
    Candidate,
    _candidates,
    _support_boxes,
    nms,
    probability_map,
)
from pfmf.detector.config import DetectorConfig
from pfmf.detector.frame_input import (
    check_frame,
    features_key,
    frame_features,
    prepare_colour,
    shared_frame_features,
)
from pfmf.detector.room import room_verdicts

from pfmf.errors import InputError, UnknownNameError

__all__ = [
    "Detection", "IterationTrace", "Trace", "detect", "detect_many", "fits_at", "select_models",
    "suppress_across_objects",
]


@dataclass(frozen=True)
class Detection:
    """One detected object instance."""

    object: str
    """Object name."""
    box_xywh: tuple[int, int, int, int]
    """Box x, y (top-left), width, height in reference-CCD pixels."""
    score: float
    """Detection score of the box with the final round's weights (in [0, 1]; module doc,
    step 5)."""


@dataclass(frozen=True, eq=False)
class IterationTrace:
    """One round of the filter, before resampling."""

    particles_xy: np.ndarray
    """(N, 2) particle positions, pixels."""
    likelihoods: np.ndarray
    """(N,) eq. 3 likelihoods."""
    window_wh: np.ndarray
    """(N, 2) window width, height, pixels."""
    weights: dict[str, float]
    """Feature -> eq. 5 weight (0 for disabled features)."""
    distances: dict[str, np.ndarray]
    """Enabled feature -> (N,) best Bhattacharyya distance."""
    ess: float
    """Effective sample size of the round's normalised likelihoods (particles)."""


@dataclass(frozen=True, eq=False)
class Trace:
    """What one detection query did (the observer sees the same)."""

    object: str
    """Object name."""
    iterations: tuple[IterationTrace, ...]
    """Every round, in order."""
    probability_map: np.ndarray
    """(H, W) float32 eq. 6 map normalised to its peak, in [0, 1]."""
    candidates: tuple[Candidate, ...]
    """Regions above the threshold, before the score cut and NMS."""


def _cells(xy: np.ndarray, cell_px: int, width: int) -> np.ndarray:
    """(N,) index of the square image cell of side ``cell_px`` holding each particle."""
    cols = -(-width // cell_px)
    c = np.floor(xy / cell_px).astype(np.int64)
    return c[:, 1] * cols + c[:, 0]



# --- the query -----------------------------------------------------------------------------
def detect(frame, model, *, config: DetectorConfig, rng: np.random.Generator,
           observer=None, features=None, rivals=None,
           rival_features=None, room=None) -> tuple[list[Detection], Trace]:
    """Detect every instance of ``model`` in ``frame`` -> (detections, trace).

    ``features``: a ``precompute`` result for this frame and the model's CCT parameters,
    to share between queries (``detect_many`` does); computed here when None. ``rivals``:
    the other objects' models (e.g. the rest of the database; ``model`` itself is skipped),
    against which each detection is checked (``config.candidates.rival_margin``);
    ``rival_features`` their ``precompute`` results, in the same order (computed when None).
    ``room``: the object's ``room.RoomBank`` (``config.candidates.room_margin``; None: no
    room check). Features passed in must be ``query_features`` of the frame for ``config``.
    """
    colour, depth, K = check_frame(frame, need_depth=config.windows.depth_window)
    if features is None or (rivals and rival_features is None):
        colour = prepare_colour(colour, config)
    smooth = config.frame.colour_smooth_px
    if features is None:
        features = frame_features(colour, depth, model, colour_smooth=smooth)
    pairs = _rival_pairs(colour, depth, model, features, rivals, rival_features,
                         colour_smooth=smooth)
    (dets, trace), = _run(depth, K, [model], [features], config=config, rng=rng,
                          observer=observer, scene_weights=False, rivals=[pairs],
                          rooms=[room])
    return dets, trace


def _rival_pairs(colour, depth, model, features, rivals, rival_features, *,
                 colour_smooth: float) -> list:
    """[(rival model, its frame features)] for ``rivals`` other than ``model`` (by name);
    features shared with ``model``'s when their CCT parameters agree."""
    if not rivals:
        return []
    rivals = list(rivals)
    if rival_features is None:
        rival_features = shared_frame_features(colour, depth, rivals,
                                               known={features_key(model): features},
                                               colour_smooth=colour_smooth)
    elif len(rival_features) != len(rivals):
        raise InputError(f"rival_features has {len(rival_features)} entries for "
                         f"{len(rivals)} rivals")
    return [(m, ff) for m, ff in zip(rivals, rival_features, strict=True)
            if m.name != model.name]


def fits_at(pairs, depth, K, xy: np.ndarray, weights: dict[str, float],
            config: DetectorConfig) -> np.ndarray:
    """(M, N) weight-normalised eq. 3 exponent ``-sum_f w_f lambda_f D_f^2 / sum_f w_f`` of
    each (model, frame features) of ``pairs`` at positions xy (N, 2), each model with its
    own depth-sized window (higher: fits better)."""
    out = []
    for m, ff in pairs:
        ev = lk.evaluate(ff, depth, K, m, lk.references(m, config.likelihood.features), xy, config)
        out.append(lk.normalised_log_likelihood(ev.distances, weights, config.likelihood.lambdas))
    return np.stack(out) if out else np.zeros((0, len(xy)))


def _claimed_elsewhere(own, rivals, room, depth, K, cands, weights, config
                       ) -> tuple[np.ndarray, np.ndarray]:
    """((K,) bool, (K,) bool): candidates whose box another object's model fits better
    than ``own``'s by more than ``config.candidates.rival_margin``, and those a window of the
    ``room`` bank fits better by more than ``config.candidates.room_margin`` (all False without
    rivals and room, or their margins)."""
    check_rivals = config.candidates.rival_margin is not None and bool(rivals)
    check_room = config.candidates.room_margin is not None and room is not None and len(room) > 0
    by_rival, by_room = np.zeros(len(cands), bool), np.zeros(len(cands), bool)
    if not cands or not (check_rivals or check_room):
        return by_rival, by_room
    xy = np.array([c.centre_xy for c in cands], dtype=np.float64)
    if check_room:
        model, ff = own
        by_room, mine = room_verdicts(ff, depth, K, model, xy, weights, room, config)
    else:
        mine = fits_at([own], depth, K, xy, weights, config)[0]
    if check_rivals:
        by_rival = fits_at(rivals, depth, K, xy, weights, config).max(axis=0) - mine > (
            config.candidates.rival_margin)
    return by_rival, by_room


def _scene_eq5(evs, config) -> dict[str, float]:
    """Eq. 5 over the particles of every query of the frame (all objects together)."""
    lc = config.likelihood
    joint = {f: np.concatenate([ev.distances[f] for ev in evs]) for f in lc.features}
    return lk.adaptive_weights(joint, lc.lambdas, adaptive=lc.adaptive_weights)


def _run(depth, K, models, features, *, config, rng, observer, scene_weights: bool,
         rivals=None, rooms=None):
    """The filter for one or several models in lock-step -> [(detections, trace)] per model.

    With ``scene_weights`` the eq. 5 weights of a round are computed over the particles of
    all models (the scene's particles) and shared; otherwise per model. Random draws go
    model by model within each round (one model: the plain single-query order).
    ``rivals``: per model, the [(model, features)] its detections are checked against;
    ``rooms``: per model, its room bank or None.
    """
    h, w = depth.shape
    cc = config.candidates
    lam = config.likelihood.lambdas
    n = config.particles.n_particles
    refs = [lk.references(m, config.likelihood.features) for m in models]
    xys = [pf.init_uniform(rng, n, width=w, height=h) for _ in models]
    iters = [[] for _ in models]
    pooled = [([], [], [], []) for _ in models]  # supports, likelihoods, positions, sizes
    weights = [{} for _ in models]
    for it in range(config.particles.n_iterations):
        evs = [lk.evaluate(ff, depth, K, m, r, xy, config)
               for ff, m, r, xy in zip(features, models, refs, xys, strict=True)]
        shared = _scene_eq5(evs, config) if scene_weights else None
        for q, (m, ev) in enumerate(zip(models, evs, strict=True)):
            xy = xys[q]
            wq = shared if shared is not None else lk.adaptive_weights(
                ev.distances, lam, adaptive=config.likelihood.adaptive_weights)
            weights[q] = wq
            p = lk.likelihood(ev.distances, wq, lam)
            tr = IterationTrace(particles_xy=xy, likelihoods=p,
                                window_wh=ev.boxes_xywh[:, 2:].astype(np.float64),
                                weights=wq, distances=ev.distances,
                                ess=pf.effective_sample_size(p))
            iters[q].append(tr)
            if observer is not None:
                observer.on_iteration(object_name=m.name, iteration=it, particles_xy=xy,
                                      likelihoods=p, window_wh=tr.window_wh, weights=wq,
                                      distances=ev.distances)
            if it >= cc.map_first_iteration:
                for lst, v in zip(pooled[q], (_support_boxes(ev.boxes_xywh, cc.map_support),
                                              p, xy, tr.window_wh), strict=True):
                    lst.append(v)
            if it < config.particles.n_iterations - 1:
                xys[q] = _next_particles(rng, xy, p, it, config, w, h)
    out = []
    for q, m in enumerate(models):
        sup, ps, xy_all, wh_all = (np.concatenate(v) for v in pooled[q])
        pmap = probability_map(sup, ps, width=w, height=h, density_prior=cc.map_density_prior,
                               stride=cc.map_stride_px)
        if observer is not None:
            observer.on_map(object_name=m.name, probability_map=pmap,
                            threshold=cc.map_threshold)
        bq = cc.score_background_quantile
        background = None if bq is None else {
            f: float(np.quantile(d, bq)) for f, d in iters[q][0].distances.items()}
        cands = _candidates(features[q], depth, K, m, refs[q], config, pmap, xy_all, ps,
                            wh_all, weights[q], background)
        floor = config.min_score_for(m.name)
        verdict = ["below threshold" if c.score < floor else "overlap" for c in cands]
        kept = [i for i, c in enumerate(cands) if c.score >= floor]
        dets: list[Detection] = []
        if kept:
            keep = nms(np.array([cands[i].box_xywh for i in kept]),
                       np.array([cands[i].score for i in kept]), iou=cc.nms_iou)
            survivors = [kept[i] for i in keep]  # indices into cands, best score first
            by_rival, by_room = _claimed_elsewhere(
                (m, features[q]), rivals[q] if rivals else None, rooms[q] if rooms else None,
                depth, K, [cands[i] for i in survivors], weights[q], config)
            for i, rival, room in zip(survivors, by_rival, by_room, strict=True):
                verdict[i] = "rival" if rival else "room" if room else "over the cap"
            survivors = [i for i in survivors if verdict[i] == "over the cap"]
            for i in survivors[:cc.max_detections]:
                verdict[i] = "kept"
            dets = [Detection(object=m.name, box_xywh=cands[i].box_xywh, score=cands[i].score)
                    for i in survivors[:cc.max_detections]]
        cands = [replace(c, verdict=v) for c, v in zip(cands, verdict, strict=True)]
        if observer is not None:
            observer.on_detections(object_name=m.name, candidates=cands, detections=dets)
        out.append((dets, Trace(object=m.name, iterations=tuple(iters[q]),
                                probability_map=pmap, candidates=tuple(cands))))
    return out


def _next_particles(rng, xy, p, it, config, w, h):
    """Resample (mixture of in-cell and global), diffuse, re-draw a uniform fraction."""
    n = len(xy)
    pc = config.particles
    if pc.local_fraction > 0:
        idx = pf.resample_mixture(rng, p, _cells(xy, pc.mode_cell_px, w),
                                  local_fraction=pc.local_fraction, scheme=pc.resampling)
    else:
        idx = pf.resample(rng, p, scheme=pc.resampling)
    sigma = pf.annealed_sigma(pc.diffusion_px, pc.diffusion_final_px, it, pc.n_iterations - 1)
    xy = pf.diffuse(rng, xy[idx], sigma_px=sigma, width=w, height=h)
    k = int(round(pc.uniform_fraction * n))
    if k:
        which = rng.choice(n, size=k, replace=False)
        xy[which] = pf.init_uniform(rng, k, width=w, height=h)
    return xy


def select_models(models, names=None) -> list:
    """The models named in ``names`` (all when None); an unknown name lists the known ones."""
    by_name = {m.name: m for m in (models.values() if isinstance(models, dict) else models)}
    if names is None:
        return list(by_name.values())
    names = [names] if isinstance(names, str) else list(names)
    for nm in names:
        if nm not in by_name:
            raise UnknownNameError("object", nm, by_name)
    return [by_name[nm] for nm in names]


def detect_many(frame, models, *, config: DetectorConfig, rng: np.random.Generator,
                observer=None, rivals=None, rooms=None
                ) -> tuple[list[Detection], dict[str, Trace]]:
    """``detect`` for several models on one frame, sharing the per-frame precompute.

    With ``config.likelihood.scene_weights`` the models' filters run in lock-step and eq. 5
    takes its minimum over the particles of all of them: a feature is turned down when it matches
    badly *everywhere in the scene for every object* (colour in the dark), not merely
    because the object queried is absent (PAPER.md 4.1: "the distances of all particles").

    Each detection is checked against the other models queried and ``rivals`` (more
    models, e.g. the rest of the database; ``config.candidates.rival_margin``) and, with
    ``rooms`` (object name -> ``room.RoomBank``), its object's room bank. Boxes of different
    objects overlapping more than ``candidates.cross_object_iou`` keep only the best one (one
    place holds one object). Returns (detections sorted by score descending, object ->
    trace).
    """
    models = select_models(models)
    colour, depth, K = check_frame(frame, need_depth=config.windows.depth_window)
    colour = prepare_colour(colour, config)
    names = {m.name for m in models}
    pool = models + [r for r in dict((r.name, r) for r in rivals or ()).values()
                     if r.name not in names]
    pool_ff = shared_frame_features(colour, depth, pool,
                                    colour_smooth=config.frame.colour_smooth_px)
    pairs = [[(r, ff) for r, ff in zip(pool, pool_ff, strict=True) if r.name != m.name]
             for m in models]
    res = _run(depth, K, models, pool_ff[:len(models)], config=config, rng=rng,
               observer=observer, scene_weights=config.likelihood.scene_weights, rivals=pairs,
               rooms=[(rooms or {}).get(m.name) for m in models])
    dets = [d for ds, _ in res for d in ds]
    traces = {m.name: tr for m, (_, tr) in zip(models, res, strict=True)}
    return suppress_across_objects(dets, iou=config.candidates.cross_object_iou), traces


def suppress_across_objects(detections: list[Detection], *, iou: float) -> list[Detection]:
    """Detections sorted by score (descending); of boxes of any objects overlapping more
    than ``iou``, only the best-scoring is kept (``iou`` >= 1 keeps all)."""
    dets = sorted(detections, key=lambda d: -d.score)
    if iou >= 1 or len(dets) < 2:
        return dets
    keep = nms(np.array([d.box_xywh for d in dets]), np.array([d.score for d in dets]), iou=iou)
    return [dets[i] for i in sorted(keep)]
