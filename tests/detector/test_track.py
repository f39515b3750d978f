"""The tracker on synthetic sequences: following, adapting weights, lost and re-found."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector.config import preset, with_overrides
from pfmf.detector.detect import Detection
from pfmf.detector.track import Tracker, init_state, track_step
from test_detect import SIZES_M, K, iou, make_frame  # noqa: F401  (the synthetic frames)
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import InputError


def sequence(seed, n, *, start=(200, 220), step=(6, 2), z=1.1, absent=(), dark=()):
    rng = np.random.default_rng(seed)
    frames, boxes = [], []
    for i in range(n):
        cx, cy = start[0] + step[0] * i, start[1] + step[1] * i
        pl = [] if i in absent else [("stripes", cx, cy, z)]
        fr, b, _ = make_frame(rng, pl, dark=i in dark)
        frames.append(fr)
        boxes.append(b[0][1] if b else None)
    return frames, boxes


def tracked(model, cfg, frames, box):
    """(state, result) after each of ``frames``, tracking from ``box`` (initial particles
    from default_rng(0), frame i's step from default_rng(i))."""
    state = init_state(box, config=cfg, rng=np.random.default_rng(0), width=640, height=480)
    for i, fr in enumerate(frames):
        state, r = track_step(state, fr, model, config=cfg, rng=np.random.default_rng(i))
        yield state, r


def first_box(seed=0):
    return make_frame(np.random.default_rng(seed), [("stripes", 200, 220, 1.1)])[1][0][1]


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_follows_a_moving_object(models, method):
    frames, boxes = sequence(1, 12)
    tr = Tracker(models["stripes"], boxes[0], config=preset(method),
                 rng=np.random.default_rng(0), width=640, height=480)
    for fr, box in zip(frames, boxes, strict=True):
        r = tr.step(fr)
        assert not r.lost and iou(r.box_xywh, box) >= 0.5, (r.frame_index, r.box_xywh, box)
    assert len(tr.history) == 12


def test_weights_follow_the_light(models):
    frames, boxes = sequence(2, 10, step=(2, 0), dark=range(5, 10))
    tr = Tracker(models["stripes"], boxes[0], config=preset("proposed"),
                 rng=np.random.default_rng(0), width=640, height=480)
    res = [tr.step(f) for f in frames]
    light = np.mean([r.weights["colour"] for r in res[1:5]])
    dark = np.mean([r.weights["colour"] for r in res[6:]])
    assert light >= 0.8 and dark < 0.5 * light
    assert all(r.weights["depth"] >= 0.8 for r in res)
    assert all(iou(r.box_xywh, b) >= 0.5 for r, b in zip(res, boxes, strict=True))


def test_lost_then_refound(models):
    cfg = preset("proposed")
    frames, boxes = sequence(3, 12, step=(0, 0), absent=range(3, 8))
    tr = Tracker(models["stripes"], boxes[0], config=cfg, rng=np.random.default_rng(0),
                 width=640, height=480)
    res = [tr.step(f) for f in frames]
    assert not any(r.lost for r in res[:3])
    assert res[3 + cfg.tracker.lost_after - 1].lost and res[7].lost
    assert res[7].box_xywh is None
    refound = [r.frame_index for r in res if r.refound]
    assert refound == [8]
    assert not res[8].lost and iou(res[8].box_xywh, boxes[8]) >= 0.5
    assert iou(res[11].box_xywh, boxes[11]) >= 0.5


def test_same_seed_same_track(models):
    frames, boxes = sequence(4, 6)

    def run(seed):
        tr = Tracker(models["stripes"], boxes[0], config=preset("proposed"),
                     rng=np.random.default_rng(seed), width=640, height=480)
        return [tr.step(f) for f in frames]

    a, b = run(5), run(5)
    assert [r.box_xywh for r in a] == [r.box_xywh for r in b]
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.particles_xy, rb.particles_xy)


def test_pure_step_matches_the_class(models):
    frames, boxes = sequence(5, 3)
    cfg = preset("proposed")
    tr = Tracker(models["stripes"], boxes[0], config=cfg, rng=np.random.default_rng(9),
                 width=640, height=480)
    rng = np.random.default_rng(9)
    state = init_state(boxes[0], config=cfg, rng=rng, width=640, height=480)
    for f in frames:
        state, r = track_step(state, f, models["stripes"], config=cfg, rng=rng)
        assert tr.step(f).box_xywh == r.box_xywh


def test_initialised_from_a_detection(models):
    box = first_box()
    det = Detection(object="stripes", box_xywh=box, score=0.9)
    cfg = preset("proposed")
    s = init_state(det, config=cfg, rng=np.random.default_rng(0), width=640, height=480)
    assert s.box_xywh == box and s.particles_xy.shape == (cfg.tracker.n_particles, 2)
    centre = np.array(box[:2]) + np.array(box[2:]) / 2
    assert np.linalg.norm(s.particles_xy.mean(axis=0) - centre) < 5


class StepRecorder:
    def __init__(self):
        self.steps = []

    def on_track_step(self, **kw):
        self.steps.append(kw)


def test_observer_sees_every_step(models):
    frames, boxes = sequence(6, 4)
    obs = StepRecorder()
    tr = Tracker(models["stripes"], boxes[0], config=preset("proposed"),
                 rng=np.random.default_rng(0), width=640, height=480, observer=obs)
    res = [tr.step(f) for f in frames]
    assert [s["frame_index"] for s in obs.steps] == [0, 1, 2, 3]
    assert [s["box_xywh"] for s in obs.steps] == [r.box_xywh for r in res]
    assert obs.steps[0]["particles_xy"].shape == (preset("proposed").tracker.n_particles, 2)


@pytest.mark.parametrize("box", [(10, 10, 0, 20), (10, 10, 20, -1), (900, 10, 20, 20),
                                 (np.nan, 1, 2, 3), (1, 2, 3)])
def test_bad_initial_box(box):
    with pytest.raises(InputError, match="box"):
        init_state(box, config=preset("proposed"), rng=np.random.default_rng(0), width=640,
                   height=480)


@pytest.mark.parametrize("from_init", [True, False])
def test_box_shape_from_the_initial_box(models, from_init):
    """The tracked box keeps the initial box's shape and physical size, scaled by depth
    (hand computation: init_px * z0 / z), or with ``tracker.box_from_init`` off the model's
    physical size (f * size_m / z). The object recedes from 1.1 m to 1.4 m."""
    rng = np.random.default_rng(11)
    zs = np.linspace(1.1, 1.4, 8)
    frames = [make_frame(rng, [("stripes", 260, 230, float(z))])[0] for z in zs]
    x, y, w, h = first_box()
    x, y = x + 60, y + 10  # the first box of the sequence (centre 260, 230)
    init = (x - 12, y, w + 24, h)  # 24 px wider than the object: a loose hand-drawn box
    cfg = with_overrides(preset("proposed"), {"tracker.box_from_init": from_init})
    tr = Tracker(models["stripes"], init, config=cfg, rng=np.random.default_rng(0),
                 width=640, height=480)
    res = [tr.step(f) for f in frames]
    # the depth the tracker reads at a centre is the object's surface: z plus the dome's
    # offset there (the same every frame), plus noise
    z_centre = float(np.nanmedian(frames[0].depth[228:233, 258:263]))
    dome = z_centre - zs[0]
    for r, z in zip(res, zs, strict=True):
        if from_init:
            want = np.array(init[2:]) * z_centre / (z + dome)
        else:
            want = K[[0, 1], [0, 1]] * np.array(SIZES_M["stripes"]) / (z + dome)
        np.testing.assert_allclose(r.box_xywh[2:], want, rtol=0.05, atol=1.5)
    assert res[-1].box_xywh[2] < res[0].box_xywh[2]  # smaller as it recedes


def test_online_appearance_off(models):
    """With ``tracker.online_rate`` 0 (the paper's tracker) no appearance is kept."""
    frames, boxes = sequence(4, 3)
    cfg = with_overrides(preset("proposed"), {"tracker.online_rate": 0.0})
    for state, _ in tracked(models["stripes"], cfg, frames, boxes[0]):
        assert state.appearance is None


@pytest.mark.parametrize("smooth", [0.0, 1.0])
@pytest.mark.parametrize("cast", [None, (1.0, 0.7, 0.4)])
@pytest.mark.parametrize("rate", [0.3, 1.0])
def test_online_appearance_is_the_running_histogram(models, rate, cast, smooth):
    """The appearance after each frame is (1 - a) h_old + a h_box (square roots kept), h_box
    the histograms of the frame's reported box, recomputed here from the (white-balanced)
    frame alone; a
    frame scored as a miss (the target absent) leaves it as it was."""
    from pfmf.detector import likelihood as lk
    from pfmf.detector.frame_input import frame_features, prepare_colour
    from pfmf.detector.windows.histograms import window_histograms

    model = models["stripes"]
    # frames balanced each on its own, as prepare_colour does ("initial" has its own test)
    cfg = with_overrides(preset("proposed"), {"tracker.online_rate": rate,
                                              "tracker.colour_smooth_px": smooth,
                                              "tracker.white_balance": "frame"})
    frames, boxes = sequence(5, 7, step=(4, 1), absent=(4,))
    if cast is not None:  # a colour cast (BGR gains): the balance's gains are the whole frame's
        for fr in frames:
            fr.colour = np.rint(fr.colour * np.asarray(cast)).astype(np.uint8)
    want = None
    for i, (fr, (state, r)) in enumerate(zip(frames, tracked(model, cfg, frames, boxes[0]),
                                             strict=True)):
        assert (r.score < cfg.tracker.lost_score) == (i == 4), (i, r.score)  # the miss is frame 4
        if i != 4:
            ff = frame_features(prepare_colour(fr.colour, cfg), fr.depth, model,
                                colour_smooth=cfg.tracker.colour_smooth_px)
            wh = window_histograms(ff,
                                   np.array([r.box_xywh]), **lk.window_rules(model),
                                   features=cfg.likelihood.features)
            now = {f: getattr(wh, f)[0].astype(np.float64) for f in cfg.likelihood.features}
            want = now if want is None else {f: (1 - rate) * want[f] + rate * now[f]
                                             for f in now}
        # crop-local features equal the whole frame's inside the box
        for f in cfg.likelihood.features:
            np.testing.assert_allclose(state.appearance[f] ** 2, want[f], atol=2e-6)
        if i != 4:
            assert iou(r.box_xywh, boxes[i]) >= 0.5


def test_online_rate_is_checked():
    for bad in (-0.1, 1.5):
        with pytest.raises(InputError, match="tracker.online_rate"):
            with_overrides(preset("proposed"), {"tracker.online_rate": bad})


def test_depth_centring_moves_towards_the_near_pixels_by_hand():
    """A window (20, 20, 40, 40) centred on (40, 40) whose object pixels (depth 1.0 m, the
    rest 2.0 m or invalid) fill columns 40-59, rows 20-59: their centroid is (49.5, 39.5);
    gain 0.5 moves the centre half way, gain 1 onto it; too few near pixels: no move."""
    from types import SimpleNamespace

    from pfmf.detector.track import _depth_centred

    depth = np.full((100, 100), 2.0, np.float32)
    depth[20:60, 40:60] = 1.0
    depth[20:25, 20:30] = np.nan
    box = np.array([20, 20, 40, 40])
    model = SimpleNamespace(depth_extent_m=0.3)
    centre = np.array([40.0, 40.0])
    np.testing.assert_allclose(_depth_centred(centre, box, 1.0, depth, model, 1.0),
                               [49.5, 39.5])
    np.testing.assert_allclose(_depth_centred(centre, box, 1.0, depth, model, 0.5),
                               [44.75, 39.75])
    depth[20:60, 40:60] = 2.0
    depth[30:33, 40:45] = 1.0  # 15 of 1600 pixels
    assert _depth_centred(centre, box, 1.0, depth, model, 0.5) is None
    assert _depth_centred(centre, box, np.nan, depth, model, 0.5) is None


def test_depth_centring_is_checked():
    for bad in (-0.1, 1.5):
        with pytest.raises(InputError, match="tracker.depth_centring"):
            with_overrides(preset("proposed"), {"tracker.depth_centring": bad})


@pytest.mark.parametrize("share", [0.0, 0.3, 0.5, 1.0])
def test_still_share_keeps_the_drawn_particles_in_place(models, share):
    """With the diffusion off, a particle is predicted at its place plus the state's
    velocity, or (a still one) at its place: the still ones are exactly those whose uniform
    draw, the step's first from its generator, falls below ``still_share`` (none at 0)."""
    from dataclasses import replace

    cfg = with_overrides(preset("proposed"), {"tracker.diffusion_px": 0.0,
                                              "tracker.still_share": share})
    frames, boxes = sequence(5, 1)
    state = init_state(boxes[0], config=cfg, rng=np.random.default_rng(0), width=640,
                       height=480)
    state = replace(state, velocity_px=(12.0, -5.0))
    _, res = track_step(state, frames[0], models["stripes"], config=cfg,
                        rng=np.random.default_rng(9))
    moved = res.particles_xy - state.particles_xy
    still = (np.random.default_rng(9).random(len(moved)) < share) if share > 0 else \
        np.zeros(len(moved), bool)
    np.testing.assert_allclose(moved[still], 0.0, atol=1e-9)
    np.testing.assert_allclose(moved[~still], np.tile([12.0, -5.0], ((~still).sum(), 1)),
                               atol=1e-9)
    if 0 < share < 1:
        assert 0 < still.sum() < len(moved)


def test_still_share_is_checked():
    for bad in (-0.1, 1.5):
        with pytest.raises(InputError, match="tracker.still_share"):
            with_overrides(preset("proposed"), {"tracker.still_share": bad})


@pytest.mark.parametrize("name", list(SIZES_M))
def test_shape_search_turns_the_box_with_a_target_that_falls_over(models, name):
    """The object stands for three frames, then lies on its side (width and height
    swapped): with ``tracker.shape_search`` the box turns with it and fits the lying
    object; without, it keeps the standing shape over it."""
    rng = np.random.default_rng(4)
    frames, boxes = [], []
    for i in range(10):
        fr, b, _ = make_frame(rng, [(name, 300, 240, 1.1, i >= 3)])
        frames.append(fr)
        boxes.append(b[0][1])
    ious = {}
    for on in (False, True):
        cfg = with_overrides(preset("proposed"), {"tracker.shape_search": on})
        tr = Tracker(models[name], boxes[0], config=cfg, rng=np.random.default_rng(0),
                     width=640, height=480)
        res = [tr.step(f) for f in frames]
        ious[on] = [iou(r.box_xywh, b) for r, b in zip(res, boxes, strict=True)]
    assert min(ious[True][:3]) >= 0.6 and min(ious[False][:3]) >= 0.6
    assert np.mean(ious[True][5:]) >= 0.7
    assert np.mean(ious[True][5:]) >= np.mean(ious[False][5:]) + 0.2


def test_shape_margin_is_checked():
    with pytest.raises(InputError, match="tracker.shape_margin"):
        with_overrides(preset("proposed"), {"tracker.shape_margin": -0.1})
