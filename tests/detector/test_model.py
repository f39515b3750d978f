"""Object models from synthetic learning images (numpy-made), and the database file."""

from __future__ import annotations

import dataclasses
import zipfile

import cv2
import numpy as np
import pytest
from pfmf.detector import cct
from pfmf.detector import database as D
from pfmf.detector import features as F
from pfmf.detector import model as M
from pfmf.detector.learning_image import LearningImage
from pfmf.detector.reference_windows import part_boxes_unit

from pfmf.errors import FileFormatError, InputError

N_OBJECTS = 6
DISTANCES = (0.6, 0.9)


def synthetic_view(obj: int, view: int, distance_m: float, *, rng: np.random.Generator,
                   shape=(200, 260), f=280.0) -> LearningImage:
    """An elliptic dome of object-specific colours, stripes and depth profile, turned by
    ``view`` (the stripes rotate), in front of a grey wall 0.6 m behind it."""
    H, W = shape
    K = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]])
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    half_w, half_h = 0.05 + 0.01 * (obj % 3), 0.07 + 0.012 * (obj % 4)
    u = (xx - K[0, 2]) / f * distance_m / half_w
    v = (yy - K[1, 2]) / f * distance_m / half_h
    r2 = u**2 + v**2
    mask = r2 < 1
    bulge = 0.02 + 0.015 * (obj % 4)
    depth = np.where(mask, distance_m - bulge * np.sqrt(np.clip(1 - r2, 0, 1)),
                     distance_m + 0.6)
    phase = 0.5 * view
    stripes = np.sin((u * np.cos(phase) + v * np.sin(phase)) * (2 + obj) * np.pi) > 0
    hue = (obj * 29) % 180
    hsv = np.zeros((H, W, 3), np.uint8)
    hsv[..., 0] = np.where(stripes, hue, (hue + 50) % 180)
    hsv[..., 1] = 230 - 25 * (obj % 5)
    hsv[..., 2] = np.where(stripes, 220, 110)
    colour = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    wall = np.repeat(rng.integers(95, 115, (H, W, 1)), 3, axis=2).astype(np.uint8)
    colour = np.where(mask[..., None], colour, wall)
    colour = np.clip(colour + rng.normal(0, 2.0, colour.shape), 0, 255).astype(np.uint8)
    depth = (depth + rng.normal(0, 0.002, depth.shape)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = np.nan
    return LearningImage(colour, depth, mask, K, distance_m, (36.0 * view, 10.0))


def _views(obj: int, seed: int = 0, n_views: int = 4, distances=DISTANCES):
    rng = np.random.default_rng(1000 * obj + seed)
    return [synthetic_view(obj, v, d, rng=rng) for d in distances for v in range(n_views)]


@pytest.fixture(scope="module")
def models() -> dict[str, M.ObjectModel]:
    return {f"obj{i}": M.build_object_model(f"obj{i}", _views(i), rescale_factors=(1.0, 0.75))
            for i in range(N_OBJECTS)}


def test_model_shapes_and_normalisation(models):
    m = models["obj2"]
    assert (m.n_views, m.n_scales, m.n_parts) == (4, 4, 5)
    assert m.colour.shape == (4, 4, 5, 320) and m.texture.shape == (4, 4, 5, 834)
    assert m.depth.shape == (4, 4, 5, m.n_depth_bins + 1)
    for arr in (m.colour, m.texture, m.depth):
        assert arr.dtype == np.float32 and np.isfinite(arr).all()
        np.testing.assert_allclose(arr[:, :, 0].sum(-1), 1, atol=1e-5)
    np.testing.assert_array_equal(m.parts_unit, part_boxes_unit((2, 2)))
    np.testing.assert_allclose(m.view_deg[:, 0], [0, 36, 72, 108])


@pytest.mark.parametrize("obj", range(N_OBJECTS))
def test_learned_size_and_depth_extent_match_the_object(models, obj):
    m = models[f"obj{obj}"]
    half_w, half_h = 0.05 + 0.01 * (obj % 3), 0.07 + 0.012 * (obj % 4)
    bulge = 0.02 + 0.015 * (obj % 4)
    # the mask box measured at the object's median depth (in front of the rim plane)
    np.testing.assert_allclose(m.size_m, [2 * half_w, 2 * half_h], rtol=0.12)
    assert bulge * 0.8 < m.depth_extent_m < bulge * 1.3 + 0.01
    # scales: sorted by distance; shrinking by 0.75 stands for distance / 0.75
    np.testing.assert_allclose(m.scale_distance_m, sorted([0.6, 0.9, 0.8, 1.2]))
    assert np.all(np.diff(m.scales_px) < 0)
    px06, px08 = m.scales_px[0], m.scales_px[1]  # 0.6 m captured, 0.6 / 0.75 m rescaled
    assert px08 / px06 == pytest.approx(0.75, rel=0.06)


@pytest.mark.parametrize("depth_rule", [("window", "centre"), ("object", "floor")])
def test_part_zero_equals_one_image_features_on_the_window(models, depth_rule):
    views = _views(3)
    m = M.build_object_model("obj3", views, rescale_factors=(1.0,),
                             depth_reference=depth_rule[0], depth_anchor=depth_rule[1])
    assert (m.depth_reference, m.depth_anchor) == depth_rule
    img = views[0]
    size = np.rint(np.array([img.K[0, 0], img.K[1, 1]]) * m.size_m
                   / np.median(img.depth_m[img.mask & np.isfinite(img.depth_m)]))
    assert np.allclose(size, m.scale_wh_px[0], atol=2)
    ys, xs = np.nonzero(img.mask)
    cx, cy = (xs.min() + xs.max() + 1) / 2, (ys.min() + ys.max() + 1) / 2
    x0, y0 = int(np.rint(cx - size[0] / 2)), int(np.rint(cy - size[1] / 2))
    win = np.zeros_like(img.mask)
    win[max(y0, 0) : y0 + int(size[1]), max(x0, 0) : x0 + int(size[0])] = True
    sel = win & img.mask
    np.testing.assert_allclose(m.colour[0, 0, 0], F.hs_histogram(img.colour, sel), atol=1e-6)
    gray = cv2.cvtColor(img.colour, cv2.COLOR_BGR2GRAY)
    ref_t = cct.cct_histogram(gray, sel, radius=m.cct_radius, threshold=m.cct_threshold,
                              relative=m.cct_relative, smooth=m.cct_smooth)
    np.testing.assert_allclose(m.texture[0, 0, 0], ref_t, atol=1e-6)
    if depth_rule[0] == "window":  # every valid depth of the window, range from its centre
        ys0, ys1 = max(y0, 0), min(y0 + int(size[1]), img.mask.shape[0])
        xs0, xs1 = max(x0, 0), min(x0 + int(size[0]), img.mask.shape[1])
        zw = img.depth_m[ys0:ys1, xs0:xs1]
        h, w = zw.shape
        zc = np.array([zw[r, c] for r in range(h) for c in range(w)
                       if h <= 3 * r < 2 * h and w <= 3 * c < 2 * w])
        zc = np.sort(zc[np.isfinite(zc)])
        lo = float(zc[(zc.size - 1) // 2]) - m.depth_extent_m / 2
        counts = np.zeros(m.n_depth_bins + 1)
        for v in zw[np.isfinite(zw)].astype(np.float64):
            rel = (v - lo) * (m.n_depth_bins / m.depth_extent_m)
            counts[min(int(rel), m.n_depth_bins - 1) if 0 <= rel <= m.n_depth_bins else -1] += 1
        np.testing.assert_allclose(m.depth[0, 0, 0], counts / counts.sum(), atol=1e-6)
        return
    z = img.depth_m[sel]
    z = z[np.isfinite(z)].astype(np.float64)
    counts = np.zeros(m.n_depth_bins + 1)
    lo = np.sort(z)[int(m.depth_floor_quantile * z.size)]
    for v in z:  # brute force: object depths from their floor, the rest beyond
        rel = (v - lo) * (m.n_depth_bins / m.depth_extent_m)
        counts[min(int(rel), m.n_depth_bins - 1) if 0 <= rel <= m.n_depth_bins else -1] += 1
    counts[-1] += (win & ~img.mask).sum()
    np.testing.assert_allclose(m.depth[0, 0, 0], counts / counts.sum(), atol=1e-6)


def test_query_foreground_only_for_segmentation_masks(models):
    assert not models["obj0"].query_foreground  # whole windows by default
    img = _views(0, n_views=1)[0]
    m = M.build_object_model("s", [img], query_foreground=True)
    assert m.query_foreground and m.foreground_mode == "floor"
    m = M.build_object_model("s", [img], query_foreground="centre")
    assert m.query_foreground and m.foreground_mode == "centre"
    box = np.zeros_like(img.mask)
    box[40:120, 60:200] = True
    boxed = M.build_object_model("b", [LearningImage(img.colour, img.depth_m, box, img.K, 0.6)],
                                 query_foreground=True)
    assert not boxed.query_foreground
    assert not M.build_object_model("w", [img], reference_pixels="window",
                                    query_foreground=True).query_foreground


def test_parts_cover_the_window_quarters(models):
    m = models["obj1"]
    frac = m.object_fraction[:, 0]
    # a centred ellipse fills the four quarters about equally, the window more than half
    assert np.all(frac[:, 0] > 0.5)
    np.testing.assert_allclose(frac[:, 1:], frac[:, 1:2].repeat(4, axis=1), atol=0.08)


def combined_distance(hist: dict[str, np.ndarray], model: M.ObjectModel) -> float:
    """Mean over features of the best (view, scale, part-0) Bhattacharyya distance squared."""
    total = 0.0
    for f in ("colour", "texture", "depth"):
        refs = getattr(model, f)[:, :, 0].reshape(-1, getattr(model, f).shape[-1])
        total += F.bhattacharyya_matrix(hist[f][None].astype(np.float64),
                                        refs.astype(np.float64)).min() ** 2
    return total / 3


@pytest.mark.parametrize("obj", range(N_OBJECTS))
def test_own_references_are_nearest_on_new_views(models, obj):
    # new captures (other seed, views in between the learned ones) of every object
    queries = M.build_object_model("q", _views(obj, seed=7, n_views=3, distances=(0.75,)))
    wins = 0
    for v in range(queries.n_views):
        hist = {f: getattr(queries, f)[v, 0, 0] for f in ("colour", "texture", "depth")}
        d = {name: combined_distance(hist, m) for name, m in models.items()}
        wins += min(d, key=d.get) == f"obj{obj}"
    assert wins == queries.n_views


def _lying(img: LearningImage) -> LearningImage:
    """The view turned by 90 degrees in the image (the object on its side)."""
    K = img.K.copy()
    K[0, 2], K[1, 2] = img.K[1, 2], img.K[0, 2]
    return LearningImage(np.ascontiguousarray(np.rot90(img.colour)),
                         np.ascontiguousarray(np.rot90(img.depth_m)),
                         np.ascontiguousarray(np.rot90(img.mask)), K, img.distance_m,
                         img.view_deg, True)


def test_lying_views_take_the_turned_window_and_not_the_size():
    """Views flagged ``lying`` (here: upright views turned by 90 degrees) leave the size,
    the depth extent and the model window of the upright views unchanged, and their
    references are those of the turned window: the same histograms as the upright view
    they were turned from, up to the texture of turned stripes and the turned parts."""
    up = _views(1, n_views=2, distances=(0.6,))
    plain = M.build_object_model("o", up)
    both = M.build_object_model("o", up + [_lying(v) for v in up])
    assert both.n_views == 4
    np.testing.assert_allclose(both.size_m, plain.size_m)
    assert both.depth_extent_m == pytest.approx(plain.depth_extent_m)
    np.testing.assert_allclose(both.scale_wh_px, plain.scale_wh_px)
    # whole-window colour of a turned view equals its upright original's (same pixels);
    # with the upright window on the turned image it would not
    for v in range(2):
        np.testing.assert_allclose(both.colour[2 + v, :, 0], plain.colour[v, :, 0], atol=2e-3)
        d = F.bhattacharyya(both.depth[2 + v, 0, 0], plain.depth[v, 0, 0])
        assert d < 0.1
    unflagged = M.build_object_model(
        "o", up + [dataclasses.replace(_lying(v), lying=False) for v in up])
    assert not np.allclose(unflagged.size_m, plain.size_m, rtol=0.1)


def test_a_view_without_depth_is_sized_from_the_others():
    views = _views(2, n_views=3, distances=(0.6,))
    ref = M.build_object_model("obj2", views)
    v = views[1]
    views[1] = LearningImage(v.colour, np.full_like(v.depth_m, np.nan), v.mask, v.K,
                             v.distance_m, v.view_deg)
    m = M.build_object_model("obj2", views)
    np.testing.assert_allclose(m.scale_wh_px, ref.scale_wh_px, rtol=0.05)
    assert not m.depth[1].any()  # no depth evidence: zero histograms (distance 1)
    np.testing.assert_allclose(m.colour[1], ref.colour[1], atol=1e-6)


# ----------------------------------------------------------------------------- errors
def test_build_rejects_bad_views():
    good = _views(0, n_views=2)
    with pytest.raises(InputError, match="same number of views"):
        M.build_object_model("x", good[:3])
    empty = good[0].__class__(good[0].colour, good[0].depth_m, np.zeros_like(good[0].mask),
                              good[0].K, 0.6)
    with pytest.raises(InputError, match="mask has 0 pixels"):
        M.build_object_model("x", [empty])
    nodepth = LearningImage(good[0].colour, np.full_like(good[0].depth_m, np.nan),
                            good[0].mask, good[0].K, 0.6)
    with pytest.raises(InputError, match="valid depths"):
        M.build_object_model("x", [nodepth])
    with pytest.raises(InputError):
        M.build_object_model("x", [(good[0].colour, good[0].depth_m)])
    with pytest.raises(InputError):
        M.build_object_model("x", [good[0]], parts=(0, 2))
    with pytest.raises(InputError):
        M.build_object_model("x", [good[0]], rescale_factors=(1.5,))
    with pytest.raises(InputError):
        M.build_object_model("x", [])


# ----------------------------------------------------------------------------- database
def test_database_round_trip(models, tmp_path):
    path = D.save_database(tmp_path / "db.npz", models)
    back = D.load_database(path)
    assert list(back) == list(models)
    for name, m in models.items():
        b = back[name]
        for field in D._ARRAYS:
            np.testing.assert_array_equal(np.asarray(getattr(b, field)),
                                          np.asarray(getattr(m, field)), err_msg=field)
        assert b.parts_grid == m.parts_grid and b.name == m.name
    with np.load(path, allow_pickle=False) as data:  # plain arrays only: loads without pickle
        assert int(data["format_version"]) == D.FORMAT_VERSION


def _rewrite(src, dst, *, drop=(), replace=None):
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k not in drop}
    arrays.update(replace or {})
    np.savez_compressed(dst, **arrays)


def test_version_2_database_loads_with_the_depth_rules_it_was_made_with(models, tmp_path):
    path = D.save_database(tmp_path / "db.npz", {"obj0": models["obj0"]})
    old = tmp_path / "v2.npz"
    _rewrite(path, old, drop=tuple(f"obj0/{f}" for f in D._ADDED),
             replace={"format_version": np.array(2)})
    m = D.load_database(old)["obj0"]
    assert (m.depth_region, m.depth_reference, m.depth_anchor, m.cct_relative,
            m.cct_smooth) == (1.0, "object", "floor", 0.0, 0.0)
    np.testing.assert_array_equal(m.depth, models["obj0"].depth)
    bad = tmp_path / "bad.npz"  # a version 3 or 4 file must have them
    _rewrite(path, bad, drop=("obj0/depth_anchor",))
    with pytest.raises(FileFormatError, match="obj0/depth_anchor"):
        D.load_database(bad)


def test_version_3_database_loads_without_cct_smoothing(models, tmp_path):
    path = D.save_database(tmp_path / "db.npz", {"obj0": models["obj0"]})
    assert models["obj0"].cct_smooth == cct.DEFAULT_CCT_SMOOTH > 0
    old = tmp_path / "v3.npz"
    _rewrite(path, old, drop=("obj0/cct_smooth",), replace={"format_version": np.array(3)})
    m = D.load_database(old)["obj0"]
    assert m.cct_smooth == 0.0 and m.depth_anchor == models["obj0"].depth_anchor
    bad = tmp_path / "bad.npz"  # a version 4 file must have it
    _rewrite(path, bad, drop=("obj0/cct_smooth",))
    with pytest.raises(FileFormatError, match="obj0/cct_smooth"):
        D.load_database(bad)


def test_database_refuses_other_version_missing_array_and_truncation(models, tmp_path):
    path = D.save_database(tmp_path / "db.npz", {"obj0": models["obj0"]})
    bad = tmp_path / "bad.npz"
    _rewrite(path, bad, replace={"format_version": np.array(D.FORMAT_VERSION + 1)})
    with pytest.raises(FileFormatError, match="format_version") as exc:
        D.load_database(bad)
    assert str(bad) in str(exc.value)
    _rewrite(path, bad, drop=("obj0/texture",))
    with pytest.raises(FileFormatError, match="obj0/texture"):
        D.load_database(bad)
    _rewrite(path, bad, drop=("format_version",))
    with pytest.raises(FileFormatError, match="format_version"):
        D.load_database(bad)
    _rewrite(path, bad, replace={"obj0/colour": np.zeros((2, 2, 5, 320), np.float32)})
    with pytest.raises(FileFormatError, match="obj0"):
        D.load_database(bad)
    data = path.read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match="bad.npz"):
        D.load_database(bad)
    with pytest.raises(FileFormatError, match="not found"):
        D.load_database(tmp_path / "nothing.npz")
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(FileFormatError):
        D.load_database(bad)


def test_database_with_a_corrupt_member_names_it(models, tmp_path):
    path = D.save_database(tmp_path / "db.npz", {"obj0": models["obj0"]})
    bad = tmp_path / "corrupt.npz"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            raw = zin.read(info.filename)
            if info.filename == "obj0/depth.npy":
                raw = raw[:-40]  # an array cut short inside a well-formed archive
            zout.writestr(info.filename, raw)
    with pytest.raises(FileFormatError, match="obj0/depth"):
        D.load_database(bad)


def test_save_rejects_duplicate_names(models, tmp_path):
    with pytest.raises(InputError):
        D.save_database(tmp_path / "x.npz", [models["obj0"], models["obj0"]])
