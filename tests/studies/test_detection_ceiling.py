"""The ceiling benchmark's scoring pieces against brute force and hand computations."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pfmf.experiments import metrics

_PATH = Path(__file__).resolve().parents[2] / "studies" / "detection_ceiling.py"
_spec = importlib.util.spec_from_file_location("detection_ceiling", _PATH)
dc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(dc)


def _brute_top_k(boxes, s, k, thr):
    """Greedy NMS by enumeration: walk the scores in descending order, keep a box unless it
    overlaps a kept one by more than ``thr``; stop at ``k``."""
    keep = []
    for i in sorted(range(len(s)), key=lambda j: -s[j]):
        if not np.isfinite(s[i]):
            continue
        if all(metrics.iou(boxes[i], boxes[j]) <= thr for j in keep):
            keep.append(i)
        if len(keep) == k:
            break
    return keep


@pytest.mark.parametrize("seed", range(5))
def test_top_k_is_greedy_nms(seed):
    rng = np.random.default_rng(seed)
    n = 60
    boxes = np.c_[rng.integers(0, 200, (n, 2)), rng.integers(10, 60, (n, 2))].astype(float)
    s = rng.normal(size=n)
    s[rng.random(n) < 0.2] = -np.inf  # outside the oracle's windows
    assert dc.top_k(boxes, s).tolist() == _brute_top_k(boxes, s, dc.TOP_K, dc.NMS_IOU)


def test_query_score_hand_values():
    """Eq. 5 weights over the grid, then the weight-normalised eq. 3 exponent."""
    lam = np.array([8.0, 8.0, 8.0])
    d = np.array([[0.2, 0.5],    # colour: best 8 * 0.04 = 0.32 <= 1 -> weight 1
                  [0.5, 0.6],    # texture: best 8 * 0.25 = 2 -> weight 0.5
                  [0.1, 0.1]])   # depth: weight 1
    s = dc.query_score(d, (0, 1, 2), lam)
    want = [-(8 * 0.04 + 0.5 * 8 * 0.25 + 8 * 0.01) / 2.5,
            -(8 * 0.25 + 0.5 * 8 * 0.36 + 8 * 0.01) / 2.5]
    np.testing.assert_allclose(s, want)
    np.testing.assert_allclose(dc.query_score(d, (0,), lam), -8 * d[0] ** 2)


def test_centre_in_targets():
    boxes = np.array([[0, 0, 10, 10], [20, 20, 10, 10], [95, 95, 10, 10]], float)
    targets = np.array([[0, 0, 30, 30]], float)
    assert dc.centre_in(boxes, targets).tolist() == [True, True, False]
    assert not dc.centre_in(boxes, np.zeros((0, 4))).any()

