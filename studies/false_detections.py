"""Where a Table 1 run's detections go: true, or which kind of false detection.

    python studies/false_detections.py --run T --scenes S [--methods proposed,colour_only]

reads ``T/detections.jsonl`` and each scene's ``gt.json`` and sorts every detection, per
condition and method, the way Table 1 matches them (IoU >= 0.5 with an unmatched true box of
the same object, greedy by score; difficult boxes count neither way):

- ``true``: matched;
- ``difficult``: matched a difficult box (not counted by Table 1);
- ``own, poor box``: the object is in the scene and the box overlaps it (IoU > 0.1) but
  too little, or a second box on an instance already matched;
- ``on another object``: IoU >= 0.3 with the true box of another object;
- ``background, object present`` / ``background, object absent``: neither, in a scene that
  holds / does not hold the object.

Prints a Markdown table of counts (median score in brackets) and the objects with the most
false detections of an absent object: what ``detector.calibration`` takes aim at.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

KINDS = ("true", "difficult", "own, poor box", "on another object",
         "background, object present", "background, object absent")


def classify(detections, own_boxes, own_difficult, other_boxes) -> list[str]:
    """The kind (``KINDS``) of each detection of one query, in the order given.

    ``own_boxes`` (M, 4) / ``own_difficult`` (M,): the queried object's true boxes in the
    scene; ``other_boxes`` (K, 4): every other object's. Detections are matched greedily by
    score, as Table 1 does."""
    from pfmf.experiments.metrics import iou_matrix

    own = np.asarray(own_boxes, float).reshape(-1, 4)
    other = np.asarray(other_boxes, float).reshape(-1, 4)
    order = sorted(range(len(detections)), key=lambda i: -detections[i]["score"])
    used: set[int] = set()
    kinds: list[str] = [""] * len(detections)
    for i in order:
        box = np.asarray(detections[i]["box"], float)[None, :]
        ov = iou_matrix(box, own)[0] if len(own) else np.zeros(0)
        free = [j for j in range(len(own)) if j not in used]
        best = max(free, key=lambda j: ov[j]) if free else None
        if best is not None and ov[best] >= 0.5:
            if own_difficult[best]:
                kinds[i] = "difficult"
            else:
                kinds[i] = "true"
                used.add(best)
        elif len(own) and ov.max() > 0.1:
            kinds[i] = "own, poor box"
        elif len(other) and iou_matrix(box, other)[0].max() >= 0.3:
            kinds[i] = "on another object"
        else:
            kinds[i] = "background, object present" if len(own) else \
                "background, object absent"
    return kinds


def tally(records, scenes) -> tuple[dict, dict]:
    """(condition, method) -> kind -> scores, and method -> object -> absent-object count."""
    from pfmf.experiments.table1.scenes import load_ground_truth

    gts = {(s.condition, s.scene): load_ground_truth(s) for s in scenes}
    scores: dict = defaultdict(lambda: defaultdict(list))
    absent: dict = defaultdict(Counter)
    for r in records:
        gt = gts.get((r["condition"], r["scene"]))
        if gt is None:
            continue
        own, diff = gt.get(r["object"], (np.zeros((0, 4)), np.zeros(0, bool)))
        others = [b for n, (b, _) in gt.items() if n != r["object"]]
        other = np.concatenate(others) if others else np.zeros((0, 4))
        for d, k in zip(r["detections"], classify(r["detections"], own, diff, other),
                        strict=True):
            scores[(r["condition"], r["method"])][k].append(d["score"])
            if k == "background, object absent":
                absent[r["method"]][r["object"]] += 1
    return scores, absent


def main(argv=None) -> int:
    from pfmf.experiments.executor.records import read_records
    from pfmf.experiments.table1.protocol import RECORD_FIELDS
    from pfmf.experiments.table1.scenes import list_scenes

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="Table 1 output directory (detections.jsonl)")
    p.add_argument("--scenes", required=True, help="its scene set")
    p.add_argument("--methods", default=None, help="methods to show (default: all in the run)")
    args = p.parse_args(argv)
    records, _ = read_records(Path(args.run) / "detections.jsonl", RECORD_FIELDS)
    methods = (args.methods.split(",") if args.methods else
               sorted({r["method"] for r in records}))
    records = [r for r in records if r["method"] in methods]
    scores, absent = tally(records, list_scenes(args.scenes))
    print("| condition | method | " + " | ".join(KINDS) + " |")
    print("|---" * (len(KINDS) + 2) + "|")
    for (cond, m), per in scores.items():
        cells = [f"{len(per[k])} ({np.median(per[k]):.3f})" if per[k] else "0" for k in KINDS]
        print(f"| {cond} | {m} | " + " | ".join(cells) + " |")
    for m in methods:
        top = ", ".join(f"{o} {n}" for o, n in absent[m].most_common(6))
        print(f"\n{m}: most false detections of an absent object: {top or 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
