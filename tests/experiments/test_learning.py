"""The learning phase: conversions and confusion on numpy-made views; rendered captures (slow)."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from pfmf.detector.database import load_database
from pfmf.detector.learning_image import LearningImage
from pfmf.detector.model import build_object_model
from pfmf.experiments import learning as L

from pfmf.errors import UnknownNameError


def _view(obj: int, view: int, rng: np.random.Generator, distance_m: float = 0.7):
    """A box of object-specific colour and checker texture, a tilted face in depth, on a wall."""
    H, W, f = 160, 200, 250.0
    K = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]])
    half = np.array([0.05 + 0.015 * obj, 0.08 - 0.01 * obj]) * f / distance_m
    yy, xx = np.mgrid[0:H, 0:W]
    mask = (np.abs(xx - K[0, 2]) < half[0]) & (np.abs(yy - K[1, 2]) < half[1])
    hsv = np.zeros((H, W, 3), np.uint8)
    cell = 3 + 2 * obj
    checker = ((xx // cell + yy // cell + view) % 2).astype(bool)
    hsv[..., 0] = (40 * obj + 10 * checker) % 180
    hsv[..., 1] = 200
    hsv[..., 2] = np.where(checker, 200, 140)
    colour = np.where(mask[..., None], cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR), 100).astype(np.uint8)
    colour = np.clip(colour + rng.normal(0, 2, colour.shape), 0, 255).astype(np.uint8)
    tilt = (0.2 + 0.3 * obj) * (xx - K[0, 2]) / f
    depth = np.where(mask, distance_m + tilt * (1 + 0.1 * view), distance_m + 0.8)
    return LearningImage(colour, depth.astype(np.float32), mask, K, distance_m, (36.0 * view, 0))


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(0)
    images = {o: [_view(o, v, rng) for v in range(5)] for o in range(3)}
    models = {f"o{o}": build_object_model(f"o{o}", imgs) for o, imgs in images.items()}
    queries = [q for o, imgs in images.items()
               for q in L.query_views(f"o{o}", imgs, range(5), cct_radius=2.0,
                                      cct_threshold=6.0)]
    return models, queries


def test_learning_images_from_capture_views():
    rng = np.random.default_rng(1)
    img = _view(0, 0, rng)
    frame = SimpleNamespace(colour=img.colour, depth=img.depth_m, K=img.K)
    cap = SimpleNamespace(frame=frame, mask=img.mask, distance_m=0.7, yaw_deg=36.0,
                          pitch_deg=10.0, view_index=1, lying=False)  # as a LearningView
    (out,) = L.learning_images([cap])
    assert out.distance_m == 0.7 and out.view_deg == (36.0, 10.0)
    assert out.colour is img.colour and out.mask is img.mask and not out.lying
    (out,) = L.learning_images([SimpleNamespace(**{**vars(cap), "lying": True})])
    assert out.lying


def test_query_window_of_own_view_matches_the_reference(synthetic):
    models, queries = synthetic
    q = queries[0]
    own = L.query_distances(q, models["o0"])  # the same view is in the model: near zero
    assert q.name == "o0" and q.view_index == 0
    assert own["colour"] < 0.2 and own["depth"] < 0.3
    left_out = L.query_distances(q, models["o0"], leave_out=0)
    assert all(left_out[f] >= own[f] - 1e-9 for f in L.FEATURES)


def test_confusion_is_diagonal_on_distinct_objects(synthetic):
    models, queries = synthetic
    names, counts, sq = L.confusion(models, queries)
    assert names == ["o0", "o1", "o2"]
    for f in L.FEATURES:
        assert sq[f].shape == (15, 3) and np.isfinite(sq[f]).all()
        assert np.all((sq[f] >= 0) & (sq[f] <= 1))
    np.testing.assert_array_equal(L.nearest_counts(names, queries, sum(sq.values())), counts)
    np.testing.assert_array_equal(counts, np.diag([5, 5, 5]))
    text = L.format_confusion(names, counts)
    assert "15/15" in text and "100.0 %" in text


def test_unknown_object_lists_the_valid_names():
    with pytest.raises(UnknownNameError, match="yellow_plush"):
        L.learn_database(["no_such_thing"], rig_config=None, rng=np.random.default_rng(0))


# ----------------------------------------------------------------------------- rendered
def _catalogue():
    from pfmf.scenes.catalogue import OBJECT_NAMES

    return OBJECT_NAMES


@pytest.mark.slow
@pytest.mark.parametrize("name", _catalogue())
def test_learned_model_fits_the_catalogue_object(name):
    from pfmf.scenes.catalogue import get_object
    from pfmf.sim.rig import RigConfig

    cfg = L.LearningConfig(views=2, distances_m=(0.7, 1.0))
    model, queries = L.learn_object(name, rig_config=RigConfig(), rng=np.random.default_rng(0),
                                    config=cfg)
    extents = np.sort(np.asarray(get_object(name).size_m))
    assert model.n_views == 2 and model.n_scales == 2 and len(queries) == 2
    # the window is the object's image-plane box: between its smallest and largest extents
    # (a diagonal at most), the depth extent no more than its largest one
    assert np.all(model.size_m >= 0.5 * extents[0])
    assert np.all(model.size_m <= 1.25 * np.hypot(extents[1], extents[2]))
    assert 0.003 < model.depth_extent_m <= 1.25 * np.linalg.norm(extents)
    assert model.scales_px[0] > model.scales_px[1]  # 0.7 m is larger than 1.0 m
    for arr in (model.colour, model.texture, model.depth):
        np.testing.assert_allclose(arr[:, :, 0].sum(-1), 1, atol=1e-5)


@pytest.mark.slow
def test_pfmf_learn_writes_a_loadable_database(tmp_path, capsys):
    from pfmf.experiments.cli import main

    out = tmp_path / "db.npz"
    rc = main(["learn", "--out", str(out), "--objects", "soda_can,tea_box", "--views", "3",
               "--distances", "0.7,1.2", "--confusion", "--calibration-scenes", "0",
               "--no-progress"])
    assert rc == 0
    db = load_database(out)
    assert list(db) == ["soda_can", "tea_box"]
    assert db["tea_box"].colour.shape[:3] == (3, 2, 5)
    text = capsys.readouterr().out
    assert "own references nearest for" in text


@pytest.mark.slow
def test_pfmf_learn_writes_the_same_database_on_any_number_of_workers(tmp_path, capsys):
    from pfmf.experiments.cli import main

    outs = {}
    for workers in (1, 2):
        out = tmp_path / f"db{workers}.npz"
        assert main(["learn", "--out", str(out), "--objects", "soda_can,tea_box,coffee_mug",
                     "--views", "2", "--distances", "0.8", "--confusion",
                     "--calibration-scenes", "0", "--workers", str(workers),
                     "--no-progress"]) == 0
        outs[workers] = (out.read_bytes(), capsys.readouterr().out)
    assert outs[1][0] == outs[2][0]
    assert outs[1][1] == outs[2][1]  # the model lines and the confusion alike
