"""One label per region: the exclusive scoring of Table 1, against hand-worked cases."""

from pfmf.experiments.table1.scoring import exclusive_records


def _rec(obj, dets, *, scene="000", method="proposed", condition="normal"):
    return {"condition": condition, "scene": scene, "method": method, "object": obj,
            "seed": 1, "detections": [{"box": b, "score": s} for b, s in dets]}


def test_overlapping_labels_keep_the_best_score_only():
    recs = [
        _rec("ball", [([10, 10, 40, 40], 0.9), ([200, 200, 30, 30], 0.6)]),
        _rec("bowl", [([12, 12, 40, 40], 0.7)]),  # IoU with the ball's box ~0.82: loses
        _rec("book", [([100, 10, 40, 40], 0.5)]),  # overlaps nothing: kept
    ]
    out = {r["object"]: [d["score"] for d in r["detections"]] for r in exclusive_records(recs)}
    assert out == {"ball": [0.9, 0.6], "bowl": [], "book": [0.5]}


def test_scenes_methods_and_conditions_do_not_compete():
    box = [10, 10, 40, 40]
    recs = [_rec("ball", [(box, 0.9)]), _rec("bowl", [(box, 0.5)], method="colour_only"),
            _rec("book", [(box, 0.4)], scene="001"),
            _rec("cup", [(box, 0.3)], condition="dark")]
    assert [len(r["detections"]) for r in exclusive_records(recs)] == [1, 1, 1, 1]


def test_records_are_not_modified_in_place():
    recs = [_rec("ball", [([0, 0, 10, 10], 0.9)]), _rec("bowl", [([0, 0, 10, 10], 0.5)])]
    exclusive_records(recs)
    assert len(recs[1]["detections"]) == 1
