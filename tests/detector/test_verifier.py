"""The extended method's verifier: its descriptor against hand computations and brute
force, its invariances, the perceptron's training, and its storage beside the database."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from pfmf.detector import verifier as V
from pfmf.detector.database import save_database
from test_detect import make_frame
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import FileFormatError, InputError, UnknownNameError

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


def _hog_brute(grey: np.ndarray) -> np.ndarray:
    """The same histogram of oriented gradients by loops over pixels, cells and blocks."""
    g = grey.astype(np.float64)
    n = V.HOG_SIZE
    cells = n // V.HOG_CELL
    hist = np.zeros((cells, cells, V.HOG_BINS))
    for y in range(n):
        for x in range(n):
            gx = (g[y, min(x + 1, n - 1)] if x + 1 < n else g[y, n - 2]) - (
                g[y, x - 1] if x > 0 else g[y, 1])
            gy = (g[min(y + 1, n - 1), x] if y + 1 < n else g[n - 2, x]) - (
                g[y - 1, x] if y > 0 else g[1, x])
            mag = np.hypot(gx, gy)
            ang = np.degrees(np.arctan2(gy, gx)) % 180.0
            pos = ang / (180.0 / V.HOG_BINS) - 0.5
            lo = int(np.floor(pos))
            frac = pos - lo
            hist[y // V.HOG_CELL, x // V.HOG_CELL, lo % V.HOG_BINS] += mag * (1 - frac)
            hist[y // V.HOG_CELL, x // V.HOG_CELL, (lo + 1) % V.HOG_BINS] += mag * frac
    out = []
    for by in range(cells - 1):
        for bx in range(cells - 1):
            b = np.concatenate([hist[by, bx], hist[by, bx + 1], hist[by + 1, bx],
                                hist[by + 1, bx + 1]])
            b = b / (np.linalg.norm(b) + 1e-3)
            b = np.minimum(b, 0.2)
            out.append(b / (np.linalg.norm(b) + 1e-3))
    return np.concatenate(out)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hog_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    grey = rng.integers(0, 256, (V.HOG_SIZE, V.HOG_SIZE)).astype(np.uint8)
    np.testing.assert_allclose(V.hog(grey), _hog_brute(grey), atol=2e-4)
    assert V.hog(grey).shape == (V.CUES["grey"] - 4 * V.LBP_CODES,)


def _lbp_brute(grey: np.ndarray) -> np.ndarray:
    """LBP riu2 (P = 8, R = 1) pixel by pixel: the neighbours' bits in circular order; a
    pattern with at most two 0/1 changes around the circle is its count of ones, else 9."""
    g = np.asarray(grey, np.float64)
    ring = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]
    out = np.zeros((g.shape[0] - 2, g.shape[1] - 2), np.int64)
    for y in range(1, g.shape[0] - 1):
        for x in range(1, g.shape[1] - 1):
            bits = [int(g[y + dy, x + dx] >= g[y, x]) for dy, dx in ring]
            changes = sum(bits[k] != bits[(k + 1) % 8] for k in range(8))
            out[y - 1, x - 1] = sum(bits) if changes <= 2 else 9
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lbp_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    grey = rng.integers(0, 256, (V.LBP_SIZE, V.LBP_SIZE)).astype(np.uint8)
    grey[5:15, 5:15] = 77  # flat patches: every neighbour equal gives the full code 8
    codes = V.lbp_codes(grey)
    np.testing.assert_array_equal(codes, _lbp_brute(grey))
    assert codes[6, 6] == 8 and set(np.unique(codes)) <= set(range(V.LBP_CODES))
    hist = V.lbp_histogram(grey).reshape(4, V.LBP_CODES)
    half = (V.LBP_SIZE - 2) // 2
    for q, (r, c) in enumerate([(0, 0), (0, half), (half, 0), (half, half)]):
        want = np.bincount(codes[r:r + half, c:c + half].ravel(), minlength=V.LBP_CODES)
        np.testing.assert_allclose(hist[q], want / half ** 2)


@pytest.mark.parametrize("gain, offset", [(0.25, 3.0), (1.7, -40.0), (0.05, 0.0)])
def test_lbp_ignores_any_increasing_change_of_the_light(gain, offset):
    rng = np.random.default_rng(7)
    grey = (rng.random((V.LBP_SIZE, V.LBP_SIZE)) * 200 + 20).astype(np.float32)
    np.testing.assert_array_equal(V.lbp_codes(grey), V.lbp_codes(grey * gain + offset))
    np.testing.assert_array_equal(V.lbp_codes(grey), V.lbp_codes(np.sqrt(grey)))


def test_hog_ignores_the_light_level():
    rng = np.random.default_rng(5)
    grey = (rng.random((V.HOG_SIZE, V.HOG_SIZE)) * 200 + 20)
    np.testing.assert_allclose(V.hog(grey.astype(np.float32)),
                               V.hog((grey * 0.25).astype(np.float32)), atol=2e-3)


def _plane(z: float, colour=(90, 120, 150)):
    colour = np.full((480, 640, 3), colour, np.uint8)
    return colour, np.full((480, 640), z, np.float32)


@pytest.mark.parametrize("z", [0.8, 1.5, 2.6])
@pytest.mark.parametrize("box", [(100, 120, 100, 50), (300, 200, 40, 80)])
def test_shape_cue_is_the_metric_size_and_relief(z, box):
    colour, depth = _plane(z)
    d = V.describe(V.frame_cues(colour, depth, K), [box])[0]
    shape = d[V.cue_columns(["shape"])]
    assert shape[0] == pytest.approx(box[2] * z / 500.0, rel=1e-5)
    assert shape[1] == pytest.approx(box[3] * z / 500.0, rel=1e-5)
    assert shape[2] == 1.0  # every pixel has depth
    np.testing.assert_allclose(shape[3:], 0.0, atol=1e-5)  # a flat plane has no relief


def test_shape_cue_counts_invalid_depth_and_sees_a_step():
    colour, depth = _plane(2.0)
    depth[120:145, 100:200] = np.nan  # the top half of the box has no depth
    depth[145:170, 150:200] = 1.8  # its bottom-right quarter stands 0.2 m nearer
    d = V.describe(V.frame_cues(colour, depth, K), [(100, 120, 100, 50)])[0]
    shape = d[V.cue_columns(["shape"])]
    assert shape[2] == pytest.approx(0.5)
    zm = 1.9  # the median of the valid half: as many pixels at 2.0 m as at 1.8 m
    size = 100 * zm / 500.0  # the box's larger metric side
    relief = shape[3:].reshape(V.GRID, V.GRID)
    assert relief[-1, -1] == pytest.approx((1.8 - zm) / size, abs=1e-4)
    assert relief[-1, 0] == pytest.approx((2.0 - zm) / size, abs=1e-4)
    np.testing.assert_allclose(relief[:2], 0.0, atol=1e-5)  # no depth: read as the median


def test_colour_cue_is_invariant_to_a_global_cast():
    """Grey world: scaling each channel of the whole frame leaves the box's relative
    chromaticity and brightness as they were."""
    rng = np.random.default_rng(2)
    colour = rng.integers(40, 120, (480, 640, 3)).astype(np.uint8)
    colour[200:260, 300:380] = (30, 60, 110)
    depth = np.full((480, 640), 2.0, np.float32)
    gains = np.array([0.5, 1.0, 2.0])
    cast = np.clip(colour * gains, 0, 255).astype(np.float32)
    box = [(300, 200, 80, 60)]
    cols = V.cue_columns(["colour"])
    a = V.describe(V.frame_cues(colour, depth, K), box)[0][cols]
    b = V.describe(V.frame_cues(cast.round().astype(np.uint8), depth, K), box)[0][cols]
    np.testing.assert_allclose(a, b, atol=0.03)
    coarse, fine = V.GRID ** 2, V.FINE_CHROMA[2] ** 2
    assert a[:coarse].sum() == pytest.approx(1.0)  # every pixel in one coarse bin
    assert a[coarse + 1:coarse + 1 + fine].sum() == pytest.approx(1.0)  # and one fine one


def test_unknown_cue_lists_the_valid_ones():
    with pytest.raises(UnknownNameError, match="grey"):
        V.cue_columns(["gray"])


def _blobs(rng, n, classes):
    centres = rng.normal(0, 3, (len(classes), V.DESCRIPTOR_LEN))
    y = rng.integers(0, len(classes), n)
    x = centres[y] + rng.normal(0, 1, (n, V.DESCRIPTOR_LEN))
    return x.astype(np.float32), [classes[i] for i in y]


def test_training_separates_classes_and_is_deterministic():
    classes = ("a", "b", "c", V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(0), 600, classes)
    xt, yt = _blobs(np.random.default_rng(0), 600, classes)  # the same centres, new draws
    st = V.TrainingSettings(hidden=16, epochs=5)
    ver = V.train(x, y, classes, seed=3, settings=st)
    p = ver.probabilities(xt)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-5)
    assert np.mean(np.array(classes)[p.argmax(axis=1)] == np.array(yt)) > 0.95
    again = V.train(x, y, classes, seed=3, settings=st)
    for k, v in ver.to_arrays().items():
        np.testing.assert_array_equal(v, again.to_arrays()[k])
    other = V.train(x, y, classes, seed=4, settings=st)
    assert not np.array_equal(other.w1, ver.w1)


def test_an_ensemble_averages_its_members():
    """Member m of an ensemble is the perceptron trained alone from the stream (seed, m),
    and the ensemble's probabilities are their mean."""
    classes = ("a", "b", "c", V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(4), 300, classes)
    st = V.TrainingSettings(hidden=8, epochs=2, members=3)
    ens = V.train(x, y, classes, seed=9, settings=st)
    assert ens.members == 3 and ens.w1.shape[0] == 3
    z = (x.astype(np.float64) - ens.mean) / ens.scale  # each member's forward pass by hand
    probs = []
    for m in range(3):
        logits = np.maximum(z @ ens.w1[m] + ens.b1[m], 0.0) @ ens.w2[m] + ens.b2[m]
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        probs.append(e / e.sum(axis=1, keepdims=True))
    np.testing.assert_allclose(ens.probabilities(x), np.mean(probs, axis=0), atol=1e-5)
    assert not np.allclose(probs[0], probs[1])  # the members differ
    alone = V.train(x, y, classes, seed=9, settings=replace(st, members=1))
    np.testing.assert_array_equal(alone.w1[0], ens.w1[0])
    back = V.Verifier.from_arrays(ens.to_arrays())
    np.testing.assert_array_equal(back.probabilities(x), ens.probabilities(x))


def test_a_single_stored_perceptron_reads_as_an_ensemble_of_one():
    classes = ("a", "b", V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(5), 90, classes)
    ver = V.train(x, y, classes, seed=0, settings=V.TrainingSettings(hidden=4, epochs=1))
    arrays = {k: (v[0] if k in ("w1", "b1", "w2", "b2") else v)
              for k, v in ver.to_arrays().items()}
    back = V.Verifier.from_arrays(arrays)
    assert back.members == 1
    np.testing.assert_array_equal(back.probabilities(x), ver.probabilities(x))


def test_a_verifier_without_a_cue_does_not_read_it():
    classes = ("a", "b", V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(1), 300, classes)
    ver = V.train(x, y, classes, cues=("colour", "shape"), seed=0,
                  settings=V.TrainingSettings(hidden=8, epochs=2))
    changed = x.copy()
    changed[:, V.cue_columns(["grey", "light"])] = 99.0
    np.testing.assert_array_equal(ver.probabilities(x), ver.probabilities(changed))


def test_training_refuses_unknown_labels():
    with pytest.raises(InputError, match="not among the classes"):
        V.train(np.zeros((2, V.DESCRIPTOR_LEN)), ["a", "z"], ("a", V.BACKGROUND))


def test_verifiers_round_trip_beside_their_database(tmp_path, models):  # noqa: F811
    db = save_database(tmp_path / "db.npz", models)
    classes = (*models, V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(2), 100, classes)
    ver = V.train(x, y, classes, seed=0, settings=V.TrainingSettings(hidden=4, epochs=1))
    V.save_verifiers(db, {"extended": ver})
    assert V.verifiers_path(db).is_file() and db.read_bytes() == save_database(
        tmp_path / "again.npz", models).read_bytes()  # the database itself is untouched
    back = V.load_verifiers(db)["extended"]
    np.testing.assert_array_equal(back.probabilities(x), ver.probabilities(x))
    assert back.classes == classes and back.cues == tuple(V.CUES)
    V.save_verifiers(db, {"extended_no_grey": ver})
    assert sorted(V.load_verifiers(db)) == ["extended", "extended_no_grey"]
    save_database(db, dict(list(models.items())[:1]))  # the database changes
    with pytest.raises(FileFormatError, match="database_sha256"):
        V.load_verifiers(db)


def test_a_malformed_verifier_names_the_field():
    ver = V.train(np.zeros((4, V.DESCRIPTOR_LEN)), ["a", "a", "b", "b"], ("a", "b"),
                  settings=V.TrainingSettings(hidden=3, epochs=1))
    arrays = ver.to_arrays()
    arrays["w2"] = arrays["w2"][:, :, :1]
    with pytest.raises(FileFormatError, match="w2"):
        V.Verifier.from_arrays(arrays)
    del arrays["b1"]
    with pytest.raises(FileFormatError, match="b1"):
        V.Verifier.from_arrays(arrays)


def test_descriptors_of_a_real_looking_frame_are_finite():
    fr, boxes, _ = make_frame(np.random.default_rng(3), [("stripes", 260, 230, 1.1)],
                              dark=True)
    d = V.describe(V.frame_cues(fr.colour, fr.depth, fr.K),
                   [b for _, b in boxes] + [(630, 470, 30, 30)])
    assert d.shape == (2, V.DESCRIPTOR_LEN) and np.isfinite(d).all()


def test_a_verifier_of_another_recipe_is_trained_again(tmp_path, models, monkeypatch):  # noqa: F811
    from pfmf.experiments.extended import training as T
    db = save_database(tmp_path / "db.npz", models)
    classes = (*models, V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(2), 60, classes)
    ver = V.train(x, y, classes, seed=0, settings=V.TrainingSettings(hidden=4, epochs=1))
    calls = []
    monkeypatch.setattr(T, "train_verifiers", lambda db_path, names, **kw: calls.append(names))
    training = T.VerifierTraining(scenes=3)
    current = T.training_recipe("extended", training, 5)
    for recipe, retrained in [("", True), (current.replace('"scenes": 3', '"scenes": 4'), True),
                              (current, False)]:
        V.save_verifiers(db, {"extended": replace(ver, recipe=recipe)})
        assert V.load_verifiers(db)["extended"].recipe == recipe
        calls.clear()
        assert T.ensure_verifiers(db, ["extended"], learning_seed=5, training=training) == (
            ("extended",) if retrained else ())
        assert calls == ([("extended",)] if retrained else [])
    assert T.training_recipe("extended", training, 6) != current  # the seed is in it


@pytest.mark.parametrize("edges", [np.linspace(0.0, 1.0, V.GRID + 1),
                                   np.linspace(*V.FINE_CHROMA[:2], V.FINE_CHROMA[2] + 1),
                                   np.linspace(0.1, 0.7, 7)], ids=["coarse", "fine", "sevenths"])
@pytest.mark.parametrize("seed", range(4))
def test_the_chromaticity_histogram_is_numpys(seed, edges):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.1, 1.1, 500).astype(np.float32)
    y = rng.uniform(-0.1, 1.1, 500).astype(np.float32)
    x[:40] = rng.choice(edges, 40)  # on the bin edges, the last one included
    y[20:60] = rng.choice(edges, 40)
    x[60:65] = np.nan
    want = np.histogram2d(x, y, bins=(edges, edges))[0].ravel()
    np.testing.assert_array_equal(V._histogram2d(x, y, edges), want)


def test_members_fitted_in_other_processes_are_the_same():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    classes = ("a", "b", V.BACKGROUND)
    x, y = _blobs(np.random.default_rng(6), 200, classes)
    st = V.TrainingSettings(hidden=8, epochs=2, members=3, input_noise=0.3)
    here = V.train(x, y, classes, seed=2, settings=st)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = V.train(x, y, classes, seed=2, settings=st, map_members=pool.map)
    for k, v in here.to_arrays().items():
        np.testing.assert_array_equal(v, there.to_arrays()[k])
