"""What the three features allow, apart from the particle filter: identification and a
dense-scan ceiling on rendered scenes.

For every scene of a set (``pfmf scenes`` output, ``--limit`` per condition) and every model
of a database, each model's window is evaluated as the detector evaluates a particle
(``likelihood.evaluate``, "proposed" preset: depth-sized window, whole and parts, nearest
scale) at every point of a ``--stride`` grid and at the centre of every true box.

1. **Identification** ("which object is this?"): at the centre of each true (non-difficult)
   box, every model of the database with its own window; the share of boxes whose own model
   has the smallest distance, per feature and for the combined cost (mean of
   ``lambda_f D_f^2`` over the features, every weight 1). Chance is 1 / (models).
2. **Dense ceiling**: per query (scene x model) the grid windows scored by the
   weight-normalised eq. 3 exponent (eq. 5 weights over the grid), the 4 best kept after
   non-maximum suppression (IoU 0.3), matched with the Table 1 rule (IoU >= 0.5, difficult
   boxes ignored); the best F-measure over one threshold per condition. Once over the whole
   grid, once over the windows whose centre lies in some target's true box (an oracle that
   knows where the objects are and leaves only "which one, and its box"). Rows: all three
   features and each subset the conditions matter for.

A row far below the targets here cannot be lifted by the search (particles, map,
candidates): only by features that tell the objects apart.

    python studies/detection_ceiling.py --scenes S --db DB.npz [--limit 20]
        [--stride 10] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FEATURES = ("colour", "texture", "depth")
SUBSETS = {"all three": (0, 1, 2), "colour": (0,), "texture": (1,), "depth": (2,),
           "texture + depth": (1, 2)}
TOP_K, NMS_IOU = 4, 0.3


def scene_job(args) -> dict:
    """One scene: identification ranks and the dense grid's distances of every model."""
    import pfmf.experiments  # noqa: F401  (one BLAS thread per process)
    from pfmf.detector import likelihood as lk
    from pfmf.detector.config import preset
    from pfmf.detector.database import load_database
    from pfmf.detector.frame_input import check_frame, query_features
    from pfmf.experiments.table1.scenes import SceneRef, load_ground_truth
    from pfmf.sim.io import read_frame

    path, condition, scene, db_path, stride = args
    frame = read_frame(path)
    db = load_database(db_path)
    colour, depth, K = check_frame(frame)
    gt = load_ground_truth(SceneRef(condition, scene, path))
    cfg = preset("proposed")
    names = list(db)
    ffs = dict(zip(names, query_features(colour, depth, list(db.values()), cfg), strict=True))
    h, w = depth.shape
    gx, gy = np.meshgrid(np.arange(stride // 2, w, stride), np.arange(stride // 2, h, stride))
    grid = np.stack([gx.ravel(), gy.ravel()], 1).astype(np.float64)
    truths = [(n, b) for n, (boxes, diff) in gt.items()
              for b, d in zip(boxes, diff, strict=True) if not d]
    centres = np.array([[b[0] + b[2] / 2, b[1] + b[3] / 2] for _, b in truths]).reshape(-1, 2)
    lam = np.array([cfg.likelihood.lambdas[f] for f in FEATURES])
    at_truth = np.zeros((len(names), len(truths), 3))  # model x true box x feature
    queries = {}
    for i, n in enumerate(names):
        m = db[n]
        refs = lk.references(m, cfg.likelihood.features)
        if len(truths):
            ev = lk.evaluate(ffs[n], depth, K, m, refs, centres, cfg)
            at_truth[i] = np.stack([ev.distances[f] for f in FEATURES], 1)
        ev = lk.evaluate(ffs[n], depth, K, m, refs, grid, cfg)
        gb, gd = gt.get(n, (np.zeros((0, 4)), np.zeros(0, bool)))
        queries[n] = {"d": np.stack([ev.distances[f] for f in FEATURES]).astype(np.float32),
                      "box": ev.boxes_xywh, "gt": np.asarray(gb, float).reshape(-1, 4),
                      "diff": np.asarray(gd, bool)}
    ident = {}
    for j, (n, _) in enumerate(truths):
        own = names.index(n)
        ranks = {f: int(np.argmin(at_truth[:, j, k]) == own) for k, f in enumerate(FEATURES)}
        cost = (at_truth[:, j, :] ** 2 * lam).mean(axis=1)
        ranks["combined"] = int(np.argmin(cost) == own)
        ident[f"{n}#{j}"] = ranks
    targets = np.array([b for _, b in truths], float).reshape(-1, 4)
    return {"condition": condition, "scene": scene, "ident": ident, "queries": queries,
            "targets": targets, "n_models": len(names)}


def _eq5(d: np.ndarray, lam: np.ndarray) -> np.ndarray:
    best = lam * d.min(axis=1) ** 2
    return np.where(best <= 1.0, 1.0, 1.0 / np.maximum(best, 1e-12))


def query_score(d: np.ndarray, use: tuple[int, ...], lam: np.ndarray) -> np.ndarray:
    """(N,) weight-normalised eq. 3 exponent of the grid windows over features ``use``."""
    w = _eq5(d, lam) * np.isin(np.arange(3), use)
    return -(w[:, None] * lam[:, None] * d.astype(np.float64) ** 2).sum(0) / w.sum()


def centre_in(boxes: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(N,) whether each box's centre lies inside some target box."""
    cx, cy = boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2
    inside = np.zeros(len(boxes), bool)
    for t in targets:
        inside |= (cx >= t[0]) & (cx <= t[0] + t[2]) & (cy >= t[1]) & (cy <= t[1] + t[3])
    return inside


def top_k(boxes: np.ndarray, s: np.ndarray, k: int = TOP_K, iou: float = NMS_IOU
          ) -> np.ndarray:
    """Indices of the ``k`` best finite scores, each suppressing the boxes overlapping it by
    more than ``iou`` (greedy non-maximum suppression stopped after ``k``)."""
    from pfmf.experiments import metrics

    s = np.array(s, dtype=np.float64)
    keep = []
    while len(keep) < k and np.isfinite(s).any():
        i = int(np.argmax(s))
        keep.append(i)
        s[metrics.iou_matrix(boxes[i:i + 1], boxes)[0] > iou] = -np.inf
        s[i] = -np.inf
    return np.array(keep, dtype=np.intp)


def best_f(results, use, lam, *, oracle: bool) -> dict[str, tuple[float, float, float]]:
    """Condition -> (F, recall, precision) at the condition's best threshold."""
    from pfmf.experiments import metrics

    pooled = defaultdict(lambda: ([], [], 0))
    for r in results:
        for q in r["queries"].values():
            s = query_score(q["d"], use, lam)
            boxes = q["box"].astype(np.float64)
            if oracle:
                s = np.where(centre_in(boxes, r["targets"]), s, -np.inf)
            keep = top_k(boxes, s)
            status = metrics.match_detections(boxes[keep], s[keep], q["gt"], q["diff"])
            sc, st, n = pooled[r["condition"]]
            sc.append(s[keep])
            st.append(status)
            pooled[r["condition"]] = (sc, st, n + int((~q["diff"]).sum()))
    out = {}
    for cond, (sc, st, n) in pooled.items():
        _, p, rc = metrics.pr_curve(np.concatenate(sc), np.concatenate(st), n)
        f = np.where(p + rc > 0, 2 * p * rc / np.maximum(p + rc, 1e-12), 0.0)
        i = int(np.argmax(f)) if f.size else 0
        out[cond] = (float(f[i]), float(rc[i]), float(p[i])) if f.size else (0.0, 0.0, 0.0)
    return out


def main(argv=None) -> int:
    from pfmf.detector.config import preset
    from pfmf.experiments.table1.scenes import list_scenes
    from pfmf.scenes.conditions import CONDITIONS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", required=True, help="scene set (pfmf scenes output)")
    p.add_argument("--db", required=True, help="object database (.npz)")
    p.add_argument("--limit", type=int, default=20, help="scenes per condition (default 20)")
    p.add_argument("--stride", type=int, default=10, help="grid step, pixels (default 10)")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    if a.limit < 1 or a.stride < 1:
        p.error("--limit and --stride must be >= 1")
    count: dict[str, int] = defaultdict(int)
    jobs = []
    for ref in list_scenes(a.scenes):
        if count[ref.condition] < a.limit:
            count[ref.condition] += 1
            jobs.append((ref.path, ref.condition, ref.scene, a.db, a.stride))
    with ProcessPoolExecutor(max(1, a.workers)) as ex:
        results = list(ex.map(scene_job, jobs))
    conds = [c for c in CONDITIONS if count[c]]
    n_models = results[0]["n_models"]
    print(f"Scenes: {a.scenes} ({', '.join(f'{count[c]} {c}' for c in conds)}); "
          f"database {a.db} ({n_models} models); grid stride {a.stride} px\n")
    print(f"Identification at the true boxes: share whose own model fits best "
          f"(chance {1 / n_models:.2f})\n")
    print("| condition | boxes | colour | texture | depth | combined |")
    print("|---|---|---|---|---|---|")
    for c in conds:
        rows = [v for r in results if r["condition"] == c for v in r["ident"].values()]
        cells = [f"{np.mean([x[k] for x in rows]):.2f}" if rows else "-"
                 for k in (*FEATURES, "combined")]
        print(f"| {c} | {len(rows)} | " + " | ".join(cells) + " |")
    lam = np.array([preset("proposed").likelihood.lambdas[f] for f in FEATURES])
    print("\nDense-scan ceiling: best F (recall / precision) per condition\n")
    print("| windows | features | " + " | ".join(conds) + " |")
    print("|---|---|" + "---|" * len(conds))
    for oracle in (False, True):
        for label, use in SUBSETS.items():
            fs = best_f(results, use, lam, oracle=oracle)
            cells = [f"{fs[c][0]:.3f} ({fs[c][1]:.2f} / {fs[c][2]:.2f})" for c in conds]
            where = "in true boxes (oracle)" if oracle else "whole grid"
            print(f"| {where} | {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
