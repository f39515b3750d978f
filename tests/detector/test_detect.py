"""Detection on synthetic RGB-D frames with planted objects (fixed seeds): the particle
filter's iterations, weights and distances, the presets, the probability map, box overlap
and scores, and the observer. Candidates and detections of several objects are in
``test_detect_candidates``, refused input and the ``pfmf detect`` command in
``test_detect_input``; both use the frames and models defined here.

Objects are drawn by code (stripes, discs, checks) with a dome-shaped depth profile in front
of a textured background plane; models are learned with ``build_object_model`` from the
object shown alone at several distances, as the learning phase does.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from pfmf.detector import candidates
from pfmf.detector import detect as dt
from pfmf.detector.config import PRESETS, DetectorConfig, preset, with_overrides
from pfmf.detector.model import build_object_model

H, W = 480, 640
K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
SIZES_M = {"stripes": (0.15, 0.20), "checks": (0.24, 0.12)}


def _object_image(name: str, w: int, h: int):
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    if name == "stripes":
        img[...] = (30, 60, 210)
        img[(xx // max(w // 6, 1)) % 2 == 1] = (40, 200, 230)
        cv2.circle(img, (w // 2, h // 2), max(min(w, h) // 4, 1), (200, 50, 40), -1)
    else:
        cell = max(min(w, h) // 4, 1)
        img[...] = (60, 170, 40)
        img[((xx // cell) + (yy // cell)) % 2 == 1] = (230, 230, 230)
    r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
    return img, (-0.06 * np.sqrt(np.clip(1 - r2, 0, 1))).astype(np.float32)


def make_frame(rng, placements, *, dark=False, background=True):
    """Frame-like (colour, depth, K) with objects at (name, cx, cy, z[, turned]); and their
    boxes (``turned``: the object lies on its side, width and height swapped). ``dark``:
    the colour scaled to 5 % plus noise, as the ``dark`` scenes."""
    if background:
        bg = cv2.resize(rng.integers(0, 255, (H // 8, W // 8, 3)).astype(np.uint8), (W, H))
        colour = (cv2.GaussianBlur(bg, (0, 0), 3) * 0.5 + (70, 90, 60)).astype(np.uint8)
    else:
        colour = np.full((H, W, 3), 90, np.uint8)
    depth = np.full((H, W), 2.6, np.float32) + np.linspace(0, 0.3, W, dtype=np.float32)
    mask = np.zeros((H, W), bool)
    boxes = []
    for name, cx, cy, z, *turned in placements:
        sw, sh = SIZES_M[name][::-1] if turned and turned[0] else SIZES_M[name]
        w, h = int(round(K[0, 0] * sw / z)), int(round(K[1, 1] * sh / z))
        img, prof = _object_image(name, w, h)
        x0, y0 = int(round(cx - w / 2)), int(round(cy - h / 2))
        colour[y0:y0 + h, x0:x0 + w] = img
        depth[y0:y0 + h, x0:x0 + w] = z + prof
        mask[y0:y0 + h, x0:x0 + w] = True
        boxes.append((name, (x0, y0, w, h)))
    # a white card in the top-right corner, as a room has white surfaces (walls, a lamp):
    # white patch reads a cast from it, and leaves a lit frame exactly as it is (without
    # it the frame's white points are the objects' own, 200-230, and it is stretched)
    colour[:24, -24:] = 255
    depth = depth + rng.normal(0, 0.004, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = np.nan  # sensor holes
    if dark:
        colour = np.clip(colour * 0.05 + rng.normal(0, 2, colour.shape), 0, 255).astype(np.uint8)
    return SimpleNamespace(colour=colour, depth=depth, K=K), boxes, mask


@pytest.fixture(scope="module")
def models():
    rng = np.random.default_rng(100)
    out = {}
    for name in SIZES_M:
        views = []
        for z in (0.8, 1.2, 1.8):
            for _ in range(2):
                fr, _, mask = make_frame(rng, [(name, 320, 240, z)], background=False)
                views.append((fr.colour, fr.depth, mask, K, z))
        out[name] = build_object_model(name, views)
    return out


def iou(a, b):
    return float(candidates.iou_matrix(np.array([a]), np.array([b]))[0, 0])


def best_iou(dets, box, name):
    return max((iou(d.box_xywh, box) for d in dets if d.object == name), default=0.0)


@pytest.mark.parametrize("name", list(SIZES_M))
def test_particles_concentrate_on_the_planted_object(models, name):
    fr, boxes, _ = make_frame(np.random.default_rng(1), [(name, 220, 200, 1.1)])
    _, trace = dt.detect(fr, models[name], config=preset("proposed"),
                         rng=np.random.default_rng(0))
    x, y, w, h = boxes[0][1]
    area_share = w * h / (W * H)

    def share(xy):
        return np.mean((xy[:, 0] >= x) & (xy[:, 0] < x + w) & (xy[:, 1] >= y) & (xy[:, 1] < y + h))

    first, last = trace.iterations[0].particles_xy, trace.iterations[-1].particles_xy
    assert share(first) < 3 * area_share + 0.05       # uniform start
    assert share(last) > 0.5 > 10 * area_share        # gathered on the object
    assert trace.iterations[-1].ess > trace.iterations[0].ess  # most particles now match


def test_dark_frame_colour_weight_falls_depth_weight_stays(models):
    placements = [("stripes", 250, 220, 1.0)]
    normal, boxes, _ = make_frame(np.random.default_rng(4), placements)
    dark, _, _ = make_frame(np.random.default_rng(4), placements, dark=True)
    cfg = preset("proposed")
    _, tn = dt.detect(normal, models["stripes"], config=cfg, rng=np.random.default_rng(0))
    dets, td = dt.detect(dark, models["stripes"], config=cfg, rng=np.random.default_rng(0))
    wn, wd = tn.iterations[-1].weights, td.iterations[-1].weights
    assert wn["colour"] >= 0.8 and wn["depth"] >= 0.8
    assert wd["colour"] < 0.5 * wn["colour"]
    assert wd["depth"] >= 0.8
    # the particles still find it: a candidate region on the object
    assert max(iou(c.box_xywh, boxes[0][1]) for c in td.candidates) >= 0.5
    # colour alone finds nothing it can trust in the dark
    dc, tc = dt.detect(dark, models["stripes"], config=preset("colour_only"),
                       rng=np.random.default_rng(0))
    assert best_iou(dc, boxes[0][1], "stripes") < 0.5
    assert tc.iterations[-1].weights["colour"] < 0.5


def test_colour_only_and_proposed_differ_only_in_configuration():
    """Section by section, field by field: the feature set is the one difference."""
    a, b = PRESETS["proposed"], PRESETS["colour_only"]
    diff = [(s.name, f.name) for s in dataclasses.fields(DetectorConfig)
            for f in dataclasses.fields(getattr(a, s.name))
            if getattr(getattr(a, s.name), f.name) != getattr(getattr(b, s.name), f.name)]
    assert diff == [("likelihood", "features")]
    assert [s.name for s in dataclasses.fields(DetectorConfig)
            if getattr(a, s.name) != getattr(b, s.name)] == ["likelihood"]
    assert b.likelihood.features == ("colour",)
    assert preset("colour") is b


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_runs_and_reports_its_features(models, name):
    fr, boxes, _ = make_frame(np.random.default_rng(5), [("checks", 300, 250, 1.0)])
    cfg = with_overrides(preset(name), {"particles.n_particles": 60, "particles.n_iterations": 3})
    dets, tr = dt.detect(fr, models["checks"], config=cfg, rng=np.random.default_rng(0))
    w = tr.iterations[-1].weights
    for f in ("colour", "texture", "depth"):
        assert (w[f] > 0) == (f in cfg.likelihood.features)
        if not cfg.likelihood.adaptive_weights and f in cfg.likelihood.features:
            assert w[f] == 1.0
    assert set(tr.iterations[-1].distances) == set(cfg.likelihood.features)


def test_same_seed_same_particles_and_detections(models):
    fr, _, _ = make_frame(np.random.default_rng(6), [("stripes", 300, 200, 1.0)])
    runs = [dt.detect(fr, models["stripes"], config=preset("proposed"),
                      rng=np.random.default_rng(s)) for s in (11, 11, 12)]
    (d1, t1), (d2, t2), (_, t3) = runs
    assert d1 == d2
    for a, b in zip(t1.iterations, t2.iterations, strict=True):
        np.testing.assert_array_equal(a.particles_xy, b.particles_xy)
        np.testing.assert_array_equal(a.likelihoods, b.likelihoods)
    np.testing.assert_array_equal(t1.probability_map, t2.probability_map)
    assert not np.array_equal(t1.iterations[1].particles_xy, t3.iterations[1].particles_xy)


def test_probability_map_matches_a_loop():
    rng = np.random.default_rng(7)
    boxes = np.column_stack([rng.integers(-5, 40, 30), rng.integers(-5, 30, 30),
                             rng.integers(1, 15, 30), rng.integers(1, 15, 30)])
    p = rng.random(30)
    want = np.zeros((30, 40))
    v = (p - p.min()) / (p.max() - p.min())
    for (x, y, w, h), vi in zip(boxes, v, strict=True):
        want[max(y, 0):max(y + h, 0), max(x, 0):max(x + w, 0)] += vi
    want /= want.max()
    got = candidates.probability_map(boxes, p, width=40, height=30)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert got.dtype == np.float32 and got.max() == pytest.approx(1.0)


def test_density_normalised_map_matches_a_loop():
    rng = np.random.default_rng(8)
    boxes = np.column_stack([rng.integers(0, 30, 40), rng.integers(0, 20, 40),
                             rng.integers(1, 12, 40), rng.integers(1, 12, 40)])
    p = rng.random(40)
    v = (p - p.min()) / (p.max() - p.min())
    total, count = np.zeros((30, 40)), np.zeros((30, 40))
    for (x, y, w, h), vi in zip(boxes, v, strict=True):
        total[y:y + h, x:x + w] += vi
        count[y:y + h, x:x + w] += 1
    want = total / (count + 4.0)
    want /= want.max()
    got = candidates.probability_map(boxes, p, width=40, height=30, density_prior=4.0)
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_coarse_map_equals_the_full_map_on_its_grid():
    rng = np.random.default_rng(9)
    boxes = 2 * np.column_stack([rng.integers(0, 20, 25), rng.integers(0, 15, 25),
                                 rng.integers(1, 8, 25), rng.integers(1, 8, 25)])
    p = rng.random(25)
    full = candidates.probability_map(boxes, p, width=40, height=30, density_prior=4.0)
    coarse = candidates.probability_map(boxes, p, width=40, height=30, density_prior=4.0, stride=2)
    np.testing.assert_allclose(coarse, full, atol=1e-6)


def test_iou_and_nms_hand_cases():
    a = np.array([[0, 0, 10, 10], [5, 0, 10, 10], [20, 20, 5, 5]])
    assert candidates.iou_matrix(a[:1], a[1:2])[0, 0] == pytest.approx(50 / 150)
    assert candidates.iou_matrix(a[:1], a[2:])[0, 0] == 0
    np.testing.assert_array_equal(candidates.nms(a, np.array([0.5, 0.9, 0.1]), iou=0.4), [1, 0, 2])
    np.testing.assert_array_equal(candidates.nms(a, np.array([0.5, 0.9, 0.1]), iou=0.3), [1, 2])


def test_detection_score_is_the_normalised_eq3_likelihood():
    d = {"colour": np.array([1.0]), "depth": np.array([0.25])}
    w = {"colour": 0.125, "texture": 0.0, "depth": 1.0}
    lam = {"colour": 8.0, "texture": 8.0, "depth": 8.0}
    want = np.exp(-(0.125 * 8.0 * 1.0 + 1.0 * 8.0 * 0.0625) / 1.125)
    assert candidates.detection_score(d, w, lam)[0] == pytest.approx(want)
    # one feature: its eq. 3 likelihood, whatever its weight
    one = candidates.detection_score({"colour": np.array([0.5])}, {"colour": 0.2}, lam)[0]
    assert one == pytest.approx(np.exp(-8.0 * 0.25))


class Recorder:
    def __init__(self):
        self.calls = []

    def on_iteration(self, **kw):
        self.calls.append(("iteration", kw))

    def on_map(self, **kw):
        self.calls.append(("map", kw))

    def on_detections(self, **kw):
        self.calls.append(("detections", kw))

    def on_track_step(self, **kw):
        self.calls.append(("track", kw))


def test_observer_sees_every_iteration_and_does_not_change_results(models):
    fr, _, _ = make_frame(np.random.default_rng(8), [("stripes", 300, 200, 1.0)])
    cfg = preset("proposed")
    obs = Recorder()
    d1, t1 = dt.detect(fr, models["stripes"], config=cfg, rng=np.random.default_rng(0),
                       observer=obs)
    d2, _ = dt.detect(fr, models["stripes"], config=cfg, rng=np.random.default_rng(0))
    assert d1 == d2
    kinds = [k for k, _ in obs.calls]
    assert kinds == ["iteration"] * cfg.particles.n_iterations + ["map", "detections"]
    it = obs.calls[0][1]
    assert it["particles_xy"].shape == (cfg.particles.n_particles, 2)
    assert it["window_wh"].shape == (cfg.particles.n_particles, 2)
    assert obs.calls[-1][1]["detections"] == d1


@pytest.mark.parametrize("cast", [(0.3, 0.6, 1.0), (1.0, 0.5, 0.35)])
def test_white_balance_gives_colour_back_under_a_cast(models, cast):
    """Under a colour cast (BGR gains) colour alone finds the object once the frame is
    white-balanced (its white card shows the cast) and not without."""
    fr, boxes, _ = make_frame(np.random.default_rng(5), [("stripes", 330, 250, 1.1)])
    fr.colour = np.rint(fr.colour * np.asarray(cast)).astype(np.uint8)
    cfg = preset("colour_only")
    on, t_on = dt.detect(fr, models["stripes"], config=cfg, rng=np.random.default_rng(0))
    off, t_off = dt.detect(fr, models["stripes"],
                           config=with_overrides(cfg, {"frame.white_balance": False}),
                           rng=np.random.default_rng(0))
    assert best_iou(on, boxes[0][1], "stripes") >= 0.5
    assert best_iou(off, boxes[0][1], "stripes") < 0.5
    best_d = {k: float(t.iterations[-1].distances["colour"].min())
              for k, t in (("on", t_on), ("off", t_off))}
    assert best_d["on"] < best_d["off"]
