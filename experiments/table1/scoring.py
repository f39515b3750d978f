"""Scoring of a Table 1 run: its detections.jsonl records against each scene's ``gt.json``.

Every (scene, method, object) record is matched to that object's true boxes
(``table1.scenes.load_ground_truth``) by both rules of ``experiments.metrics`` and counted
per (rule, condition, method), per object and as pooled precision-recall data (IoU rule);
``exclusive_records`` gives the same records with one object label per image region, and
``table1_json`` the table1.json document of the counts. Nothing here runs the detector or writes a file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from pfmf.detector.candidates import nms
from pfmf.detector.config import preset
from pfmf.experiments import metrics
from pfmf.experiments.metrics import SIZE_RANGES
from pfmf.experiments.report import PAPER_TABLE1
from pfmf.experiments.table1.scenes import SceneRef, load_ground_truth

from pfmf.errors import InputError

#: the methods of the table proper (any others of a run are reported as ablations)
MAIN_METHODS = ("proposed", "colour_only")
"""The paper's methods: calibrated by the learning phase, the default rows of Table 1."""
ROW_METHODS = (*MAIN_METHODS, "extended")
"""The methods Table 1 may show as rows (ours, ``extended``, beside the paper's); the rest
of the presets are ablations."""

Key = tuple[str, str, str, str]  # (condition, scene, method, object)


def record_key(rec: dict) -> Key:
    return (rec["condition"], rec["scene"], rec["method"], rec["object"])


#: IoU above which detections of different objects in one scene compete for one region
EXCLUSIVE_IOU = 0.5


def exclusive_records(records: Sequence[dict], *, iou: float = EXCLUSIVE_IOU) -> list[dict]:
    """The records with one object label per image region: of the detections of every
    object in one (condition, scene, method) whose boxes overlap more than ``iou``, only the
    best-scoring survives (the paper queries each object on its own; a robot that asks for
    every object at once would resolve such clashes this way). Pure: detections.jsonl is
    not changed, only how it is scored."""
    groups: dict[tuple[str, str, str], list[tuple[int, int]]] = {}
    for i, rec in enumerate(records):
        for j in range(len(rec["detections"])):
            groups.setdefault((rec["condition"], rec["scene"], rec["method"]), []).append((i, j))
    keep: set[tuple[int, int]] = set()
    for members in groups.values():
        boxes = np.asarray([records[i]["detections"][j]["box"] for i, j in members], float)
        scores = np.asarray([records[i]["detections"][j]["score"] for i, j in members], float)
        keep.update(members[k] for k in nms(boxes.reshape(-1, 4), scores, iou=iou))
    return [{**rec, "detections": [d for j, d in enumerate(rec["detections"]) if (i, j) in keep]}
            for i, rec in enumerate(records)]


def _calibration_of(method: str, calibration: Mapping) -> dict | None:
    """The calibration entry ``method`` runs with: its own, or for a verified method
    (``extended``) its filter's, marked ``calibration_of``."""
    cfg = preset(method)
    if not cfg.verifier.enabled:
        return calibration.get(method)
    own = calibration.get(cfg.verifier.calibration_of)
    return None if own is None else {**own, "calibration_of": cfg.verifier.calibration_of}


def score_records(
    records: Sequence[dict], scenes: Sequence[SceneRef], methods: Sequence[str],
    objects: Sequence[str],
) -> dict:
    """Counts per (rule, condition, method), per object, and pooled PR data.

    Every (scene, method, object) must have its record. Returns {"counts": {rule: {C: {M:
    Counts}}}, "per_object": {C: {M: {object: Counts}}} (IoU rule), "sizes": {C: {M: {size
    range: Counts}}} (IoU rule, ``metrics.SIZE_RANGES``), "pr": {C: {M: (scores, status,
    true_regions)}}}."""
    by_key = {record_key(r): r for r in records}
    counts: dict = {rule: {} for rule in metrics.MATCH_RULES}
    per_object: dict = {}
    sizes: dict = {}
    pr: dict = {}
    for s in scenes:
        gt = load_ground_truth(s)
        for m in methods:
            for o in objects:
                rec = by_key.get((s.condition, s.scene, m, o))
                if rec is None:
                    raise InputError(f"no result for scene {s.condition}/{s.scene}, method "
                                     f"{m}, object {o}: the run is incomplete")
                boxes = np.asarray([d["box"] for d in rec["detections"]], float).reshape(-1, 4)
                scores = np.asarray([d["score"] for d in rec["detections"]], float)
                gb, gd = gt.get(o, (np.zeros((0, 4)), np.zeros(0, bool)))
                for rule in metrics.MATCH_RULES:
                    c, st = metrics.score_query(boxes, scores, gb, gd, rule=rule)
                    cell = counts[rule].setdefault(s.condition, {})
                    cell[m] = cell.get(m, metrics.Counts()) + c
                    if rule == "iou":
                        po = per_object.setdefault(s.condition, {}).setdefault(m, {})
                        po[o] = po.get(o, metrics.Counts()) + c
                        sc, ss, tr = pr.setdefault(s.condition, {}).setdefault(m, ([], [], [0]))
                        sc.append(scores)
                        ss.append(st)
                        tr[0] += c.true_regions
                ps = sizes.setdefault(s.condition, {}).setdefault(m, {})
                for name, rng in metrics.SIZE_RANGES.items():
                    ps[name] = ps.get(name, metrics.Counts()) + metrics.score_query_in_range(
                        boxes, scores, gb, gd, area_range=rng)
    pr_out = {c: {m: (np.concatenate(v[0]) if v[0] else np.zeros(0),
                      np.concatenate(v[1]) if v[1] else np.zeros(0, np.int8), v[2][0])
                  for m, v in per.items()} for c, per in pr.items()}
    return {"counts": counts, "per_object": per_object, "sizes": sizes, "pr": pr_out}


def table1_json(
    scored: dict, *, scenes: Sequence[SceneRef], methods: Sequence[str],
    ablations: Sequence[str], objects: Sequence[str], seed: int, database_sha256: str,
    exclusive: dict | None = None, calibration: dict | None = None,
    user_detectors: dict[str, str] | None = None,
) -> dict:
    """The table1.json document (DESIGN.md keys, plus the centre rule, ablations, per-object
    cells, the exclusive-label scoring and what the run was made of). ``user_detectors``
    (method name -> ``package.module:factory``) are rows beside the main methods in every
    table, listed under ``user_detectors``; they have no calibration entry."""
    users = dict(user_detectors or {})
    def cells(rule: str, keep: Sequence[str]) -> dict:
        return {c: {m: per[m].to_dict() for m in keep if m in per}
                for c, per in scored["counts"][rule].items()}

    main = [m for m in methods if m in ROW_METHODS or m in users]
    n_by_cond: dict[str, int] = {}
    for s in scenes:
        n_by_cond[s.condition] = n_by_cond.get(s.condition, 0) + 1
    doc = {
        "conditions": cells("iou", main),
        "match_rule": "iou >= 0.5 with an unmatched true box of the same object, greedy by "
                      "score; difficult boxes count neither way",
        "scenes": len(scenes),
        "scenes_per_condition": n_by_cond,
        "seed": int(seed),
        "objects": list(objects),
        "methods": list(main),
        "database_sha256": database_sha256,
        "centre_rule": {"match_rule": "centre of the detection inside an unmatched true box",
                        "conditions": cells("centre", main)},
        "per_object": {c: {m: {o: v.to_dict() for o, v in per_m.items()}
                           for m, per_m in per.items() if m in main}
                       for c, per in scored["per_object"].items()},
        "paper": PAPER_TABLE1,
        "sizes": {
            "match_rule": "as match_rule, over the boxes of one apparent-size range (box area "
                          "in pixels, [lo, hi)): true boxes outside it count neither way, "
                          "unmatched detections outside it are not counted",
            "ranges": {k: [lo, None if hi == float("inf") else hi]
                       for k, (lo, hi) in SIZE_RANGES.items()},
            "conditions": {c: {m: {k: v.to_dict() for k, v in per[m].items()}
                               for m in main if m in per}
                           for c, per in scored["sizes"].items()},
        },
    }
    if calibration is not None:
        # method -> its thresholds and how they were learnt, or None: min_score for all; a
        # verified method runs with its filter's calibration
        doc["calibration"] = {m: _calibration_of(m, calibration) for m in methods
                              if m not in users}
    if exclusive is not None:
        doc["exclusive"] = {
            "match_rule": f"as match_rule, after keeping one object label per region (of "
                          f"detections of different objects overlapping by IoU > "
                          f"{EXCLUSIVE_IOU}, the best-scoring)",
            "conditions": {c: {m: per[m].to_dict() for m in main if m in per}
                           for c, per in exclusive["counts"]["iou"].items()},
        }
    if users:
        doc["user_detectors"] = users
    if ablations:
        doc["ablations"] = {"methods": list(ablations), "conditions": cells("iou", ablations),
                            "centre_rule": cells("centre", ablations)}
    return doc
