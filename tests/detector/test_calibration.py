"""Per-object score thresholds: null scores, quantiles, the database keys, the detector's use."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector import calibration as C
from pfmf.detector import database as D
from pfmf.detector import model as M
from pfmf.detector.config import DetectorConfig, preset, with_overrides
from test_model import _views

from pfmf.errors import FileFormatError, InputError


def _rec(scene, obj, *scores, method="proposed"):
    return {"condition": "normal", "scene": scene, "method": method, "object": obj,
            "detections": [{"box": [0, 0, 5, 5], "score": s} for s in scores]}


def test_null_scores_take_the_best_score_of_scenes_without_the_object():
    present = {("normal", "000"): {"ball"}, ("normal", "001"): set(),
               ("normal", "002"): {"ball", "book"}}
    recs = [_rec("000", "ball", 0.9), _rec("000", "book", 0.55, 0.61),
            _rec("001", "ball", 0.52), _rec("001", "book"),
            _rec("002", "ball", 0.7), _rec("002", "book", 0.8)]
    # a scene holding the object (even as a true detection) is no null sample
    assert C.null_scores(recs, present) == {"book": [0.61, 0.0], "ball": [0.52]}
    with pytest.raises(InputError, match="no ground truth"):
        C.null_scores([_rec("009", "ball", 0.5)], present)


def test_thresholds_are_the_quantile_never_below_the_floor():
    nulls = {"a": [0.40, 0.60, 0.80], "b": [0.1, 0.2], "c": []}
    thr = C.thresholds_from(nulls, quantile=0.5, floor=0.5)
    assert thr["a"] == pytest.approx(0.60)          # the middle of three
    assert thr["b"] == 0.5 and thr["c"] == 0.5      # below the floor / no sample
    # linear interpolation between order statistics (numpy's default), by hand
    assert C.thresholds_from({"a": [0.40, 0.60, 0.80]}, quantile=0.9, floor=0)["a"] == \
        pytest.approx(0.60 + 0.8 * 0.20)
    with pytest.raises(InputError, match="quantile"):
        C.thresholds_from(nulls, quantile=1.5, floor=0.5)
    with pytest.raises(InputError, match=r"in \(0, 1\], got 0"):
        C.thresholds_from(nulls, quantile=0.0, floor=0.5)


def test_calibrate_keeps_to_its_method_and_counts_its_samples():
    present = {("normal", f"{i:03d}"): set() for i in range(4)}
    recs = [_rec(f"{i:03d}", "ball", 0.5 + 0.1 * i) for i in range(4)]
    recs += [_rec(f"{i:03d}", "ball", 0.99, method="colour_only") for i in range(4)]
    cal = C.calibrate("proposed", recs, present, config=preset("proposed"),
                      objects=["ball", "book"], quantile=1.0, seed=7)
    assert cal.thresholds == {"ball": pytest.approx(0.8), "book": 0.5}
    assert cal.null_counts == {"ball": 4, "book": 0} and cal.scenes == 4 and cal.seed == 7
    cfg = cal.apply(preset("proposed"))
    assert cfg.min_score_for("ball") == pytest.approx(0.8)
    assert cfg.min_score_for("book") == 0.5 and cfg.min_score_for("other") == 0.5


def test_config_thresholds_never_lower_min_score_and_are_checked():
    cfg = with_overrides(DetectorConfig(), {"candidates.min_score": 0.6,
                                            "calibration.object_min_scores": (("a", 0.55),
                                                                              ("b", 0.7))})
    assert cfg.min_score_for("a") == 0.6 and cfg.min_score_for("b") == 0.7
    for bad in ((("a", 0.5), ("a", 0.6)), (("a", 1.5),), ((3, 0.5),)):
        with pytest.raises(InputError, match="object_min_scores"):
            with_overrides(DetectorConfig(), {"calibration.object_min_scores": bad})


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    path = tmp_path_factory.mktemp("cal") / "db.npz"
    models = {f"obj{i}": M.build_object_model(f"obj{i}", _views(i, n_views=2)) for i in range(2)}
    return D.save_database(path, models)


def _cal(method, t0, t1):
    return C.Calibration(method=method, thresholds={"obj0": t0, "obj1": t1}, quantile=0.9,
                         scenes=12, null_counts={"obj0": 11, "obj1": 10}, seed=1_000_000)


def test_calibrations_round_trip_in_the_database_and_models_stay(db, tmp_path):
    path = tmp_path / "db.npz"
    path.write_bytes(db.read_bytes())
    assert C.load_calibrations(path) == {}          # a database from before calibration
    C.save_calibrations(path, [_cal("proposed", 0.5, 0.61)])
    C.save_calibrations(path, [_cal("colour_only", 0.7, 0.5), _cal("proposed", 0.52, 0.6)])
    back = C.load_calibrations(path)
    assert set(back) == {"proposed", "colour_only"}
    assert back["proposed"] == _cal("proposed", 0.52, 0.6)   # replaced, not appended
    assert back["colour_only"].thresholds == {"obj0": 0.7, "obj1": 0.5}
    before, after = D.load_database(db), D.load_database(path)
    assert list(before) == list(after)
    for name in before:
        for field in ("colour", "texture", "depth", "size_m", "scales_px"):
            np.testing.assert_array_equal(getattr(before[name], field),
                                          getattr(after[name], field))
    cfg = C.calibrated(preset("colour_only"), "colour_only", back)
    assert cfg.calibration.object_min_scores == (("obj0", 0.7), ("obj1", 0.5))
    assert C.calibrated(preset("no_parts"), "no_parts", back) == preset("no_parts")


def test_a_malformed_calibration_names_the_file_and_the_key(db, tmp_path):
    path = tmp_path / "db.npz"
    path.write_bytes(db.read_bytes())
    C.save_calibrations(path, [_cal("proposed", 0.5, 0.6)])
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["calibration/proposed/min_scores"] = np.array([0.5, 1.5])
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(FileFormatError, match="calibration/proposed/min_scores") as e:
        C.load_calibrations(bad)
    assert "bad.npz" in str(e.value)
    arrays["calibration/proposed/min_scores"] = np.array([0.5, 0.6])
    arrays["calibration/proposed/info"] = np.array("{not json")
    np.savez(bad, **arrays)
    with pytest.raises(FileFormatError, match="calibration/proposed/info"):
        C.load_calibrations(bad)
    del arrays["calibration/proposed/objects"]
    np.savez(bad, **arrays)
    with pytest.raises(FileFormatError, match="calibration/proposed/objects"):
        C.load_calibrations(bad)
    bad.write_bytes(path.read_bytes()[:200])  # a truncated file
    with pytest.raises(FileFormatError, match="bad.npz"):
        C.load_calibrations(bad)


def _banked(method="proposed"):
    from pfmf.detector.room import RoomBank

    rng = np.random.default_rng(3)
    h = rng.random((3, 320)).astype(np.float32)
    t = rng.random((3, 834)).astype(np.float32)
    bank = RoomBank("obj1", {"colour": h / h.sum(1, keepdims=True),
                             "texture": t / t.sum(1, keepdims=True)},
                    np.array(["normal/000", "normal/000", "normal/004"]))
    return C.Calibration(method=method, thresholds={"obj0": 0.5, "obj1": 0.55}, quantile=0.9,
                         scenes=12, seed=1_000_000, room={"obj1": bank}, room_min_score=0.3)


def test_room_banks_round_trip_beside_their_thresholds(db, tmp_path):
    path = tmp_path / "db.npz"
    path.write_bytes(db.read_bytes())
    C.save_calibrations(path, [_banked(), _cal("colour_only", 0.6, 0.5)])
    back = C.load_calibrations(path)
    cal, want = back["proposed"], _banked()
    assert cal.room_min_score == 0.3 and set(cal.room) == {"obj1"}
    got = cal.room["obj1"]
    assert got.sources.tolist() == ["normal/000", "normal/000", "normal/004"]
    assert set(got.histograms) == {"colour", "texture"}
    for f, h in want.room["obj1"].histograms.items():
        np.testing.assert_array_equal(got.histograms[f], h)
    assert cal.info()["room_windows"] == {"obj1": 3}
    assert C.room_banks("proposed", back)["obj1"] is got
    assert C.room_banks("colour_only", back) == {} == C.room_banks("no_parts", back)
    assert back["colour_only"].room_min_score is None


@pytest.mark.parametrize("key,value,message", [
    ("calibration/proposed/room/obj1/colour", np.full((3, 320), np.nan, np.float32),
     "finite histogram bins"),
    ("calibration/proposed/room/obj1/texture", np.ones((2, 834), np.float32), "3 rows"),
    ("calibration/proposed/room/obj1/sources", np.zeros(3), "text array"),
])
def test_a_malformed_room_bank_names_the_file_and_the_key(db, tmp_path, key, value, message):
    path = tmp_path / "db.npz"
    path.write_bytes(db.read_bytes())
    C.save_calibrations(path, [_banked()])
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays[key] = value
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(FileFormatError, match=message) as e:
        C.load_calibrations(bad)
    assert key in str(e.value) and "bad.npz" in str(e.value)
