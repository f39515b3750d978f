"""Ground truth from segmentations: boxes, visible fractions, difficult flags, RLE, COCO."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pfmf.scenes.groundtruth import (
    MIN_BOX_PX,
    coco_export,
    instance_boxes,
    rle_decode,
    rle_encode,
    scene_objects,
)


def _seg(rng, h=120, w=160, n=4):
    seg = np.zeros((h, w), np.int32)
    for i in range(1, n + 1):
        x, y = rng.integers(0, w - 30), rng.integers(0, h - 30)
        cv2.ellipse(seg, (int(x + 15), int(y + 15)), (int(rng.integers(3, 15)), int(rng.integers(3, 15))),
                    float(rng.uniform(0, 180)), 0, 360, i, -1)
    return seg


@pytest.mark.parametrize("seed", range(5))
def test_boxes_match_opencv_bounding_rect(seed):
    seg = _seg(np.random.default_rng(seed))
    boxes = instance_boxes(seg, [1, 2, 3, 4, 9])
    for i in (1, 2, 3, 4):
        m = (seg == i).astype(np.uint8)
        if m.any():
            assert boxes[i][0] == list(cv2.boundingRect(m))
            assert boxes[i][1] == int(m.sum())
    assert boxes[9] == ([0, 0, 0, 0], 0)


def test_visible_fraction_and_difficult_flags():
    seg = np.zeros((100, 100), np.int32)
    seg[10:50, 10:50] = 1     # 1600 px of 2000 alone -> 0.8, box 40 px
    seg[60:70, 60:90] = 2     # 300 px, box 10 px high -> difficult (small)
    seg[5:45, 60:100] = 3     # 1600 px of 8000 alone -> 0.2 -> difficult (occluded), at the border
    objs = scene_objects(seg, {1: "ball", 2: "book", 3: "bowl", 4: "teapot"},
                         {1: 2000, 2: 300, 3: 8000, 4: 500})
    by = {o["instance"]: o for o in objs}
    assert by[1]["visible_fraction"] == pytest.approx(0.8) and not by[1]["difficult"]
    assert by[1]["box"] == [10, 10, 40, 40]
    assert by[2]["visible_fraction"] == 1.0 and by[2]["difficult"]
    assert by[2]["box"][3] < MIN_BOX_PX
    assert by[3]["visible_fraction"] == pytest.approx(0.2) and by[3]["difficult"]
    assert by[4]["visible_pixels"] == 0 and by[4]["difficult"]
    assert [by[i]["truncated"] for i in (1, 2, 3, 4)] == [False, False, True, False]
    assert [o["instance"] for o in objs] == [1, 2, 3, 4]


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**31 - 1))
def test_rle_round_trip_and_counts(h, w, seed):
    m = np.random.default_rng(seed).random((h, w)) < 0.4
    rle = rle_encode(m)
    assert sum(rle["counts"]) == h * w
    assert np.array_equal(rle_decode(rle), m)
    # brute force: the counts are column-major runs starting with zeros
    flat, runs, cur, n = m.T.ravel(), [], False, 0
    for v in flat:
        if v == cur:
            n += 1
        else:
            runs.append(n)
            cur, n = v, 1
    runs.append(n)
    assert rle["counts"] == runs


def test_coco_export_structure():
    seg = np.zeros((50, 60), np.int32)
    seg[5:25, 5:30] = 1
    objs = scene_objects(seg, {1: "ball", 2: "book"}, {1: 500, 2: 100})
    coco = coco_export([{"file_name": "normal/000/colour.png", "width": 60, "height": 50,
                         "condition": "normal", "index": 0, "objects": objs,
                         "masks": {1: rle_encode(seg == 1)}}], ["ball", "book", "bowl"])
    assert [c["id"] for c in coco["categories"]] == [1, 2, 3]
    assert len(coco["images"]) == 1 and coco["images"][0]["id"] == 1
    (ann,) = coco["annotations"]  # the invisible book is left out
    assert ann["category_id"] == 1 and ann["bbox"] == [5.0, 5.0, 25.0, 20.0]
    assert ann["area"] == 500.0 and ann["iscrowd"] == 0
    assert np.array_equal(rle_decode(ann["segmentation"]), seg == 1)
