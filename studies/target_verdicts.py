"""Where each target is lost: the verdict of the best candidate on every true box.

    python studies/target_verdicts.py --scenes S --db DB.npz [--limit 20] [--workers 2]
        [--methods proposed,colour_only] [--seed 2026]

runs the first ``--limit`` scenes of each condition as Table 1 runs them (the database's
calibrated thresholds and room banks, the rival check, the same per-query seeds for the same
``--seed``) and keeps every candidate with its verdict (``Candidate.verdict``). Each true box
of the queried object (difficult ones aside) is then put under one kind (``KINDS``):

- ``kept``: a kept candidate overlaps it by IoU >= 0.5 (Table 1's rule);
- otherwise the verdict of the best-scoring candidate at IoU >= 0.5: ``below threshold``,
  ``overlap``, ``rival``, ``room`` or ``over the cap`` (the step that dropped it);
- ``box off``: no candidate at IoU >= 0.5, but one at ``OFF_IOU`` (0.25) or more;
- ``not found``: no candidate on it.

It also counts the kept candidates on no true box of their object, and of those the ones
whose object the scene does not hold. Prints one Markdown table per method.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

OFF_IOU = 0.25
"""Least IoU of a candidate whose box is counted as off its target rather than elsewhere."""
DROPS = ("below threshold", "overlap", "rival", "room", "over the cap")
KINDS = ("kept", *DROPS, "box off", "not found")


def classify_targets(true_boxes, candidates) -> list[str]:
    """The kind (``KINDS``) of each true box (K, 4) of one query, from its candidates
    (dicts with ``box`` [x, y, w, h], ``score`` and ``verdict``)."""
    from pfmf.experiments.metrics import iou_matrix

    own = np.asarray(true_boxes, float).reshape(-1, 4)
    if not len(own):
        return []
    if not candidates:
        return ["not found"] * len(own)
    ov = iou_matrix(np.array([c["box"] for c in candidates], float), own)  # (C, K)
    kinds = []
    for k in range(len(own)):
        on = [i for i in range(len(candidates)) if ov[i, k] >= 0.5]
        if any(candidates[i]["verdict"] == "kept" for i in on):
            kinds.append("kept")
        elif on:
            kinds.append(candidates[max(on, key=lambda i: candidates[i]["score"])]["verdict"])
        else:
            kinds.append("box off" if ov[:, k].max() >= OFF_IOU else "not found")
    return kinds


def false_kept(true_boxes, candidates) -> int:
    """Kept candidates of one query that overlap no true box (K, 4) by IoU >= 0.5."""
    from pfmf.experiments.metrics import iou_matrix

    kept = [c["box"] for c in candidates if c["verdict"] == "kept"]
    if not kept:
        return 0
    own = np.asarray(true_boxes, float).reshape(-1, 4)
    if not len(own):
        return len(kept)
    return int((iou_matrix(np.array(kept, float), own).max(axis=1) < 0.5).sum())


def tally(records, ground_truth) -> dict:
    """(condition, method) -> Counter of target kinds, plus ``false kept`` and ``false kept,
    object absent``. ``ground_truth``: (condition, scene) -> ``load_ground_truth``."""
    out: dict = {}
    for r in records:
        gt = ground_truth[(r["condition"], r["scene"])]
        boxes, difficult = gt.get(r["object"], (np.zeros((0, 4)), np.zeros(0, bool)))
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        easy = boxes[~np.asarray(difficult, bool)]
        c = out.setdefault((r["condition"], r["method"]), Counter())
        c.update(classify_targets(easy, r["candidates"]))
        # a kept box on a difficult instance counts neither way, as in Table 1
        nf = false_kept(boxes, r["candidates"])
        c["false kept"] += nf
        if not len(boxes):
            c["false kept, object absent"] += nf
    return out


def markdown(counts: dict, method: str) -> str:
    head = ["condition", "true boxes", *KINDS, "false kept (object absent)"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for (cond, m), c in sorted(counts.items()):
        if m != method:
            continue
        n = sum(c[k] for k in KINDS)
        cells = [cond, str(n), *(str(c[k]) for k in KINDS),
                 f"{c['false kept']} ({c['false kept, object absent']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from pfmf.experiments.executor.choice import make_executor
    from pfmf.experiments.executor.database_cache import worker_database
    from pfmf.experiments.table1.protocol import SceneTask, item_seed, run_scene_task
    from pfmf.experiments.table1.scenes import list_scenes, load_ground_truth

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", required=True, help="scene set (pfmf scenes)")
    p.add_argument("--db", required=True, help="object database (.npz), calibrated")
    p.add_argument("--limit", type=int, default=20, help="scenes per condition (default 20)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--methods", default="proposed", help="comma-separated (default proposed)")
    p.add_argument("--seed", type=int, default=2026, help="run seed, as pfmf table1's")
    args = p.parse_args(argv)
    methods = tuple(m for m in args.methods.split(",") if m)
    from pfmf.detector.config import preset

    for m in methods:
        preset(m)  # an unknown method lists the valid ones
    db, _ = worker_database(args.db)
    per: Counter = Counter()
    scenes = []
    for s in list_scenes(args.scenes):
        if per[s.condition] < args.limit:
            per[s.condition] += 1
            scenes.append(s)
    tasks = [SceneTask(s, str(args.db), tuple(
        (m, o, item_seed(args.seed, s.condition, s.scene, m, o)) for m in methods for o in db))
        for s in scenes]
    records = []
    run = partial(run_scene_task, keep_candidates=True)
    for _, recs in make_executor("local", workers=args.workers).map_unordered(run, tasks):
        records.extend(recs)
    counts = tally(records, {(s.condition, s.scene): load_ground_truth(s) for s in scenes})
    for m in methods:
        print(f"\n{m}, the first {args.limit} scenes per condition of {args.scenes}:\n")
        print(markdown(counts, m))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
