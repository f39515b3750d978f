"""The extended method's verifier on a held-out scene set: its confusion on the true boxes,
and what the false detections of a Table 1 run are (kinds and a contact sheet).

Usage::

    python studies/extended_verifier.py --scenes S --db T/db.npz --run T --out OUT
        [--method extended] [--limit N] [--sheet-size 48]

``--run``: a ``pfmf table1`` output directory holding the method's ``detections.jsonl``.
Writes ``OUT/verifier_study.json`` (per condition: the verifier's accuracy on the true boxes
and its confusion over the classes; the false detections by kind) and
``OUT/false_<condition>.png`` (the false detections, each with what it was taken for and what
it is). Kinds: ``box off`` (the queried object, IoU 0.25-0.5), ``other object`` (another
object's true box, IoU >= 0.25), ``room`` (nothing of the database there).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pfmf.sim  # noqa: F401  (chooses MuJoCo's offscreen backend)
from pfmf.detector.verifier import BACKGROUND, describe, frame_cues, load_verifiers
from pfmf.experiments import metrics
from pfmf.experiments.table1.scenes import list_scenes
from pfmf.sim.io import read_frame

from pfmf.fileio import atomic_write_json, read_json


def kind_of(box, name: str, truths: list[dict]) -> tuple[str, str]:
    """(kind, what is there) of a detection of ``name`` that matched no true box."""
    best, what = 0.0, BACKGROUND
    own = 0.0
    for t in truths:
        u = metrics.iou(box, t["box"])
        if t["name"] == name:
            own = max(own, u)
        elif u > best:
            best, what = u, t["name"]
    if own >= 0.25:
        return "box off", name
    if best >= 0.25:
        return "other object", what
    return "room", BACKGROUND


def _tile(colour: np.ndarray, box, size: int, text: str) -> np.ndarray:
    x, y, w, h = (int(round(v)) for v in box)
    hh, ww = colour.shape[:2]
    crop = colour[max(y, 0):min(y + h, hh), max(x, 0):min(x + w, ww)]
    if crop.size == 0:
        crop = np.zeros((size, size, 3), np.uint8)
    tile = cv2.resize(crop, (size * 2, size * 2), interpolation=cv2.INTER_AREA)
    tile = np.vstack([tile, np.zeros((22, size * 2, 3), np.uint8)])
    for k, line in enumerate(text.split("|")):
        cv2.putText(tile, line[:22], (2, size * 2 + 9 + 10 * k), cv2.FONT_HERSHEY_PLAIN, 0.7,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return tile


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", required=True)
    ap.add_argument("--db", required=True)
    ap.add_argument("--run", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--method", default="extended")
    ap.add_argument("--limit", type=int, default=None, help="scenes per condition")
    ap.add_argument("--sheet-size", type=int, default=48)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    verifier = load_verifiers(args.db)[args.method if args.method != "extended" else "extended"]
    classes = list(verifier.classes)
    records = {}
    for line in (Path(args.run) / "detections.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["method"] == args.method:
            records[(r["condition"], r["scene"], r["object"])] = r["detections"]
    doc: dict = {"method": args.method, "conditions": {}}
    by_cond: dict[str, list] = {}
    for s in list_scenes(args.scenes):
        if args.limit is not None and int(s.scene) >= args.limit:
            continue
        by_cond.setdefault(s.condition, []).append(s)
    for cond, scenes in by_cond.items():
        confusion = np.zeros((len(classes), len(classes)), np.int64)
        kinds: Counter = Counter()
        taken: Counter = Counter()
        tiles = []
        for s in scenes:
            frame = read_frame(s.path)
            truths = read_json(Path(s.path) / "gt.json", required=("objects",))["objects"]
            cues = frame_cues(frame.colour, frame.depth, frame.K)
            boxes = [t["box"] for t in truths if not t["difficult"] and t["name"] in classes]
            names = [t["name"] for t in truths if not t["difficult"] and t["name"] in classes]
            if boxes:
                p = verifier.probabilities(describe(cues, boxes))
                for n, row in zip(names, p, strict=True):
                    confusion[classes.index(n), int(row.argmax())] += 1
            for obj in classes[:-1]:
                dets = records.get((s.condition, s.scene, obj), [])
                gb = np.array([t["box"] for t in truths if t["name"] == obj], float).reshape(-1, 4)
                gd = np.array([t["difficult"] for t in truths if t["name"] == obj], bool)
                if not dets:
                    continue
                db_ = np.array([d["box"] for d in dets], float)
                sc = np.array([d["score"] for d in dets], float)
                _, status = metrics.score_query(db_, sc, gb, gd, rule="iou")
                for d, st in zip(dets, status, strict=True):
                    if st != 0:  # 1 true, -1 difficult: not a false detection
                        continue
                    kind, what = kind_of(d["box"], obj, truths)
                    kinds[kind] += 1
                    taken[f"{obj} <- {what}"] += 1
                    if len(tiles) < 48:
                        tiles.append(_tile(frame.colour, d["box"], args.sheet_size,
                                           f"{obj} {d['score']:.2f}|is: {what}"))
        acc = float(np.trace(confusion) / max(confusion.sum(), 1))
        doc["conditions"][cond] = {
            "true_boxes": int(confusion.sum()), "verifier_accuracy": round(acc, 4),
            "confusion": confusion.tolist(), "false_by_kind": dict(kinds),
            "most_taken": dict(taken.most_common(12))}
        if tiles:
            cols = 8
            while len(tiles) % cols:
                tiles.append(np.zeros_like(tiles[0]))
            rows = [np.hstack(tiles[k:k + cols]) for k in range(0, len(tiles), cols)]
            cv2.imwrite(str(out / f"false_{cond}.png"), np.vstack(rows))
        print(f"{cond}: verifier names {acc:.2f} of {confusion.sum()} true boxes; false "
              f"detections {dict(kinds)}; most taken {taken.most_common(4)}")
    doc["classes"] = classes
    atomic_write_json(out / "verifier_study.json", doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
