"""Metrics against hand-computed cases, OpenCV polygon intersection and brute force."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pfmf.experiments import metrics as M

from pfmf.errors import InputError, UnknownNameError


def _cv_iou(a, b):
    def poly(r):
        x, y, w, h = r
        return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], np.float32)

    inter, _ = cv2.intersectConvexConvex(poly(a), poly(b))
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def test_iou_matrix_matches_opencv_polygon_intersection():
    rng = np.random.default_rng(0)
    a = np.c_[rng.uniform(0, 50, (20, 2)), rng.uniform(1, 40, (20, 2))]
    b = np.c_[rng.uniform(0, 50, (15, 2)), rng.uniform(1, 40, (15, 2))]
    got = M.iou_matrix(a, b)
    want = np.array([[_cv_iou(x, y) for y in b] for x in a])
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_iou_hand_cases():
    assert M.iou([0, 0, 10, 10], [0, 0, 10, 10]) == 1.0
    assert M.iou([0, 0, 10, 10], [5, 0, 10, 10]) == pytest.approx(50 / 150)
    assert M.iou([0, 0, 10, 10], [10, 0, 10, 10]) == 0.0
    assert M.iou(None, [0, 0, 1, 1]) == 0.0
    assert M.iou([0, 0, 0, 0], [0, 0, 0, 0]) == 0.0


def test_centre_inside():
    inside = M.centre_inside_matrix([[0, 0, 4, 4], [20, 20, 2, 2]], [[1, 1, 2, 2]])
    assert inside.tolist() == [[True], [False]]


def test_match_greedy_by_score_takes_best_free_box():
    gt = [[0, 0, 10, 10], [100, 100, 10, 10]]
    det = [[1, 0, 10, 10], [0, 0, 10, 10], [50, 50, 5, 5]]
    st = M.match_detections(det, [0.5, 0.9, 0.7], gt)
    # the 0.9 detection takes box 0; the 0.5 one is a duplicate -> false
    assert st.tolist() == [0, 1, 0]


def test_difficult_counts_neither_way():
    gt = [[0, 0, 10, 10], [40, 40, 10, 10]]
    diff = [True, False]
    det = [[0, 0, 10, 10], [40, 40, 10, 10], [80, 80, 5, 5]]
    counts, st = M.score_query(det, [0.9, 0.8, 0.7], gt, diff)
    assert st.tolist() == [-1, 1, 0]
    assert counts == M.Counts(true_detected=1, detected=2, true_regions=1)
    assert counts.recall == 1.0 and counts.precision == 0.5
    assert counts.f_measure == pytest.approx(2 * 0.5 / 1.5)


def test_centre_rule_is_looser_than_iou():
    gt = [[0, 0, 100, 100]]
    det = [[40, 40, 10, 10]]  # IoU 0.01, centre inside
    c_iou, _ = M.score_query(det, [1.0], gt, rule="iou")
    c_ctr, _ = M.score_query(det, [1.0], gt, rule="centre")
    assert c_iou.true_detected == 0 and c_ctr.true_detected == 1


def test_absent_object_detections_are_false():
    counts, st = M.score_query([[0, 0, 5, 5]], [0.3], np.zeros((0, 4)))
    assert counts == M.Counts(0, 1, 0) and st.tolist() == [0]
    assert counts.recall == 0.0 and counts.f_measure == 0.0


def test_counts_zero_denominators_and_sum():
    assert M.Counts().precision == 0.0 and M.Counts().recall == 0.0
    total = M.sum_counts([M.Counts(1, 2, 3), M.Counts(2, 2, 1)])
    assert total == M.Counts(3, 4, 4)
    d = total.to_dict()
    assert set(d) == {"recall", "precision", "f_measure", "true_detected", "detected",
                      "true_regions"}


def test_pr_curve_equals_brute_force_rematching():
    rng = np.random.default_rng(1)
    gt = np.c_[rng.uniform(0, 200, (6, 2)), rng.uniform(10, 40, (6, 2))]
    diff = np.array([False, True, False, False, False, False])
    det = np.r_[gt + rng.normal(0, 3, gt.shape), np.c_[rng.uniform(0, 200, (8, 2)),
                                                        rng.uniform(10, 40, (8, 2))]]
    scores = rng.uniform(0, 1, det.shape[0])
    _, st = M.score_query(det, scores, gt, diff)
    thr, p, r = M.pr_curve(scores, st, int((~diff).sum()))
    for t, pp, rr in zip(thr, p, r, strict=True):
        keep = scores >= t
        c, _ = M.score_query(det[keep], scores[keep], gt, diff)
        assert pp == pytest.approx(c.precision) and rr == pytest.approx(c.recall)
    assert np.all(np.diff(thr) < 0)


@pytest.mark.parametrize("rule", M.MATCH_RULES)
def test_matching_is_invariant_to_input_order(rule):
    rng = np.random.default_rng(2)
    gt = np.c_[rng.uniform(0, 100, (5, 2)), rng.uniform(10, 30, (5, 2))]
    det = gt[[0, 0, 1, 3]] + rng.normal(0, 2, (4, 4))
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    st = M.match_detections(det, scores, gt, rule=rule)
    perm = rng.permutation(4)
    st2 = M.match_detections(det[perm], scores[perm], gt, rule=rule)
    assert st2.tolist() == st[perm].tolist()


def test_size_range_scoring_by_hand():
    # true boxes: a small one (20 x 20 = 400 px) and a large one (100 x 100); detections: on
    # each of them, a stray small box and a stray medium box (50 x 50)
    gt = np.array([[0, 0, 20, 20], [200, 200, 100, 100]], float)
    det = np.array([[1, 1, 20, 20], [202, 198, 100, 100], [400, 0, 10, 10], [400, 300, 50, 50]],
                   float)
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    R = M.SIZE_RANGES
    small = M.score_query_in_range(det, scores, gt, area_range=R["small"])
    medium = M.score_query_in_range(det, scores, gt, area_range=R["medium"])
    large = M.score_query_in_range(det, scores, gt, area_range=R["large"])
    # small: its own hit and the small stray; the large hit met an out-of-range box (ignored)
    assert (small.true_detected, small.detected, small.true_regions) == (1, 2, 1)
    assert (medium.true_detected, medium.detected, medium.true_regions) == (0, 1, 0)
    assert (large.true_detected, large.detected, large.true_regions) == (1, 1, 1)
    # a difficult box stays out of every range
    d = M.score_query_in_range(det, scores, gt, [True, False], area_range=R["small"])
    assert (d.true_detected, d.detected, d.true_regions) == (0, 1, 0)
    assert M.box_areas(gt).tolist() == [400.0, 10000.0]
    assert list(R) == ["small", "medium", "large"] and R["small"][1] == R["medium"][0] == 1024


@pytest.mark.parametrize("rule", M.MATCH_RULES)
@pytest.mark.parametrize("side", [(5, 30), (33, 95), (97, 200)])
def test_size_range_of_one_size_is_the_plain_count(rule, side):
    # every box of one range: that range counts as score_query, the others count nothing;
    # the ranges' true regions always add up to the plain count's
    rng = np.random.default_rng(side[0])
    gt = np.c_[rng.uniform(0, 400, (5, 2)), rng.uniform(*side, (5, 2))]
    gt[:, 2:] = np.sqrt(gt[:, 2:3] * gt[:, 3:4])  # squares: the area in the range
    diff = np.array([False, True, False, False, False])
    det = np.r_[gt[[0, 1, 2, 2]] + rng.normal(0, 1, (4, 4)) * [1, 1, 0, 0],
                np.c_[rng.uniform(0, 400, (3, 2)), gt[:3, 2:]]]
    scores = rng.uniform(0, 1, len(det))
    plain, _ = M.score_query(det, scores, gt, diff, rule=rule)
    inside = [k for k, (lo, hi) in M.SIZE_RANGES.items() if lo <= side[0] ** 2 < hi]
    assert len(inside) == 1
    for k, r in M.SIZE_RANGES.items():
        c = M.score_query_in_range(det, scores, gt, diff, area_range=r, rule=rule)
        assert c == (plain if k == inside[0] else M.Counts())


def test_success_rate_and_auc():
    ious = [1.0, 0.6, 0.5, 0.4, 0.0, np.nan]
    assert M.success_rate(ious) == pytest.approx(3 / 5)
    t, s = M.success_curve(ious)
    assert s[0] == pytest.approx(4 / 5)  # IoU > 0
    assert s[-1] == 0.0  # IoU > 1 never
    # brute force AUC: mean over thresholds of the fraction above
    x = np.array([1.0, 0.6, 0.5, 0.4, 0.0])
    want = np.mean([(x > tt).mean() for tt in np.linspace(0, 1, 101)])
    assert M.success_auc(ious) == pytest.approx(want)
    assert M.tracking_summary(ious)["frames"] == 5


def test_bad_inputs_are_refused():
    with pytest.raises(UnknownNameError, match="centre, iou"):
        M.match_detections([[0, 0, 1, 1]], [1], [[0, 0, 1, 1]], rule="overlap")
    with pytest.raises(InputError, match="scores"):
        M.match_detections([[0, 0, 1, 1]], [1, 2], [[0, 0, 1, 1]])
    with pytest.raises(InputError, match="w, h"):
        M.iou_matrix([[0, 0, -1, 1]], [[0, 0, 1, 1]])
    with pytest.raises(InputError, match="difficult"):
        M.match_detections([[0, 0, 1, 1]], [1], [[0, 0, 1, 1]], [True, False])


def test_size_table_names_the_range_edges():
    from pfmf.experiments.report import size_table

    cell = M.Counts(1, 2, 4).to_dict()
    doc = {"match_rule": "m", "ranges": {"big": [9216.0, None], "odd": [0.0, 1000.0],
                                          "mid": [1000.0, 9216.0]},
           "conditions": {"normal": {"proposed": {k: cell for k in ("big", "odd", "mid")}}}}
    header, _, row = size_table(doc, ["proposed"]).splitlines()[2:5]
    # ranges in order of their lower edge; square edges as side^2, others as the area
    assert header.index("odd [0, 1000)") < header.index("mid [1000, 96^2)") < \
        header.index("big [96^2, inf)")
    assert row.count("0.333 (0.25 / 0.50), 4") == 3


def test_calibration_note_names_the_room_lights_normal_first():
    """The note read from a table1.json (whose keys come back sorted) names the lights the
    room banks were rendered in with normal light first, and the windows per method."""
    import json

    from pfmf.experiments.report import _calibration_note

    cal = {"quantile": 0.9, "scenes": 40, "seed": 7, "room_min_score": 0.3,
           "room_windows": {"cup": 3, "mug": 2},
           "room_windows_by_light": {"normal": 2, "dark": 2, "different_colour": 1}}
    doc = json.loads(json.dumps({"calibration": {"proposed": cal}}, sort_keys=True))
    assert list(doc["calibration"]["proposed"]["room_windows_by_light"])[0] == "dark"
    note = _calibration_note(doc)
    assert "rendered in normal, dark and different_colour light" in note
    assert "windows per method: proposed 5." in note
    alone = dict(cal, room_windows_by_light={"normal": 5})
    assert "rendered in normal light" in _calibration_note({"calibration": {"p": alone}})
    older = {k: v for k, v in cal.items() if k != "room_windows_by_light"}  # earlier runs
    assert "calibration scenes, scores down to 0.3)" in _calibration_note(
        {"calibration": {"p": older}})


def test_tightness_is_the_mean_iou_where_the_box_overlaps():
    # 0 (missed) and NaN (no true box) frames do not count: (0.5 + 0.9) / 2
    assert M.tightness([0.5, 0.0, np.nan, 0.9]) == pytest.approx(0.7)
    assert M.tightness([0.0, np.nan]) is None and M.tightness([]) is None
