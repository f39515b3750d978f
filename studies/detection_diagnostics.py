"""Decision-side diagnostics of detection: every candidate of every query, offline re-scoring.

``collect`` runs ``detect`` for each (scene, object, method) of a scene set and writes one
JSON line per query: the candidates (box, score, per-feature distances, map peak, IoU with
each true box of the object), the final round's eq. 5 weights and the per-feature
distance quantiles of the first round's uniformly drawn particles (the frame's background
distribution for that object). ``analyse`` re-scores the candidates offline with several
score forms and reports, per condition and method, the best F-measure over one global
threshold (the Table 1 IoU >= 0.5 rule) and the threshold reaching it, so a decision
change can be judged without re-running the filter.

    python studies/detection_diagnostics.py collect --scenes /tmp/pf/eval/tune \
        --db /tmp/pf/eval/db3.npz --per-condition 8 --out /tmp/pf/diag.jsonl
    python studies/detection_diagnostics.py analyse /tmp/pf/diag.jsonl

``collect --set NAME=VALUE`` (repeatable; VALUE read as JSON, else as text) changes a field
of every method's configuration by its dotted name (``detector.config.override_names``),
e.g. ``--set likelihood.lambda_depth=16 --set candidates.min_score=0.52``; the changes are
stored in each line and ``analyse`` re-scores with them.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

QUANTILES = (0.05, 0.25, 0.5)


def config_of(method: str, overrides: dict | None = None):
    """The configuration of ``method`` with the ``--set`` changes."""
    from pfmf.detector.config import preset, with_overrides

    return with_overrides(preset(method), overrides or {})


def parse_overrides(items) -> dict:
    """``NAME=VALUE`` strings -> {name: value} (VALUE as JSON, else as text)."""
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"--set wants NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(value)
        except json.JSONDecodeError:
            out[name] = value
        if isinstance(out[name], list):
            out[name] = tuple(out[name])
    from pfmf.errors import InputError

    try:  # an unknown name (the valid ones listed) or a bad value fails here, before any work
        config_of("proposed", out)
    except InputError as exc:
        raise SystemExit(f"--set: {exc}") from None
    return out


def _query(frame, model, features, method: str, seed: int, gt, overrides=None,
           rivals=None, rival_features=None) -> dict:
    from pfmf.detector.detect import detect
    from pfmf.experiments.metrics import iou_matrix

    cfg = config_of(method, overrides)
    dets, trace = detect(frame, model, config=cfg, rng=np.random.default_rng(seed),
                         features=features, rivals=rivals, rival_features=rival_features)
    gb, gd = gt.get(model.name, (np.zeros((0, 4)), np.zeros(0, bool)))
    first = trace.iterations[0].distances
    cands = []
    for c in trace.candidates:
        ious = iou_matrix(np.asarray(c.box_xywh, float)[None], gb)[0] if len(gb) else []
        cands.append({"box": list(c.box_xywh), "score": c.score, "peak": c.peak,
                      "distances": c.distances, "iou": [float(v) for v in ious]})
    return {"object": model.name, "method": method, "n_true": int((~gd).sum()),
            "difficult": [bool(v) for v in gd], "weights": trace.iterations[-1].weights,
            "background": {f: [float(np.quantile(d, q)) for q in QUANTILES]
                           for f, d in first.items()},
            "candidates": cands, "detections": [list(d.box_xywh) for d in dets],
            "overrides": dict(overrides or {})}


def _scene(args) -> list[dict]:
    path, condition, scene, db_path, methods, objects, overrides = args
    from pfmf.detector.database import load_database
    from pfmf.detector.frame_input import SharedQueryFeatures, check_frame
    from pfmf.experiments.table1.protocol import item_seed
    from pfmf.experiments.table1.scenes import SceneRef, load_ground_truth
    from pfmf.sim.io import read_frame

    frame = read_frame(path)
    db = load_database(db_path)
    colour, depth, _ = check_frame(frame, need_depth=False)
    gt = load_ground_truth(SceneRef(condition, scene, path))
    names = list(objects or db)
    everyone = list(db.values())  # the rivals each detection is checked against, as Table 1
    shared = SharedQueryFeatures(colour, depth, everyone)  # per colour preparation, as Table 1
    out = []
    for name in names:
        for method in methods:
            cfg = config_of(method, overrides)
            rec = _query(frame, db[name], shared.of(cfg, name), method,
                         item_seed(101, condition, scene, method, name), gt, overrides,
                         rivals=everyone, rival_features=shared.features(cfg))
            rec.update(condition=condition, scene=scene)
            out.append(rec)
    return out


def collect(args) -> None:
    from pfmf.experiments.table1.scenes import list_scenes

    refs = list_scenes(args.scenes)
    per: dict[str, int] = {}
    chosen = []
    for r in refs:
        if args.conditions and r.condition not in args.conditions.split(","):
            continue
        i = per.get(r.condition, 0)
        per[r.condition] = i + 1
        if args.skip <= i < args.skip + args.per_condition:
            chosen.append(r)
    objects = args.objects.split(",") if args.objects else None
    methods = args.methods.split(",")
    overrides = parse_overrides(args.set)
    jobs = [(r.path, r.condition, r.scene, args.db, methods, objects, overrides)
            for r in chosen]
    with open(args.out, "w") as fh, ProcessPoolExecutor(args.workers) as ex:
        for recs in ex.map(_scene, jobs):
            for rec in recs:
                fh.write(json.dumps(rec) + "\n")
            fh.flush()


# --- offline scoring -------------------------------------------------------------------------
def score_forms(rec: dict) -> dict[str, np.ndarray]:
    """Form name -> (K,) score of each candidate of the query ``rec``: as collected
    (``current``), the weight-normalised eq. 3 likelihood (``absolute``), the scene-relative
    score (``relative``) and their blend with the present configuration (``detector``)."""
    from pfmf.detector.candidates import detection_score
    from pfmf.detector.likelihood import relative_score

    cfg = config_of(rec["method"], rec.get("overrides"))
    w = rec["weights"]
    feats = list(rec["background"])
    if not rec["candidates"]:
        return {n: np.zeros(0) for n in ("current", "absolute", "relative", "detector")}
    d = {f: np.array([c["distances"][f] for c in rec["candidates"]]) for f in feats}
    q = QUANTILES.index(cfg.candidates.score_background_quantile or QUANTILES[0])
    absolute = detection_score(d, w, cfg.likelihood.lambdas)
    relative = relative_score(d, {f: rec["background"][f][q] for f in feats}, w)
    a = (cfg.candidates.score_relative_weight
         if cfg.candidates.score_background_quantile is not None else 0.0)
    return {"current": np.array([c["score"] for c in rec["candidates"]]),
            "absolute": absolute, "relative": relative,
            "detector": absolute ** (1 - a) * relative ** a}


def best_f(items) -> tuple[float, float, float, float]:
    """(F, threshold, recall, precision) at the best global threshold; items are
    (score, status, n_true) with status 1 true, 0 false, -1 ignored per detection."""
    scores = np.concatenate([s for s, _, _ in items]) if items else np.zeros(0)
    status = np.concatenate([t for _, t, _ in items]) if items else np.zeros(0)
    n_true = sum(n for _, _, n in items)
    if scores.size == 0 or n_true == 0:
        return 0.0, 0.0, 0.0, 0.0
    order = np.argsort(-scores)
    s, st = scores[order], status[order]
    tp = np.cumsum(st == 1)
    fp = np.cumsum(st == 0)
    r = tp / n_true
    p = tp / np.maximum(tp + fp, 1)
    f = np.where(r + p > 0, 2 * r * p / np.maximum(r + p, 1e-12), 0)
    i = int(np.argmax(f))
    return float(f[i]), float(s[i]), float(r[i]), float(p[i])


def _status(rec: dict, scores: np.ndarray, nms_iou: float = 0.3) -> tuple:
    """Greedy Table 1 matching of all candidates (after per-object NMS), by score."""
    from pfmf.detector.candidates import nms
    from pfmf.experiments.metrics import score_query

    cands = rec["candidates"]
    if not cands:
        return np.zeros(0), np.zeros(0, np.int8), rec["n_true"]
    boxes = np.array([c["box"] for c in cands], float)
    keep = nms(boxes, scores, iou=nms_iou)[:4]
    gt_boxes = rec.get("gt_boxes")
    if gt_boxes is None:  # reconstruct matches from stored IoUs
        ious = np.array([cands[i]["iou"] for i in keep]).reshape(len(keep), -1)
        diff = np.asarray(rec["difficult"], bool)
        st = np.full(len(keep), 0, np.int8)
        used = np.zeros(ious.shape[1], bool)
        for j in np.argsort(-scores[keep], kind="stable"):
            ok = np.flatnonzero((ious[j] >= 0.5) & ~used) if ious.shape[1] else []
            if len(ok):
                g = ok[np.argmax(ious[j, ok])]
                used[g] = True
                st[j] = -1 if diff[g] else 1
        return scores[keep], st, rec["n_true"]
    c, st = score_query(boxes[keep], scores[keep], gt_boxes, rec["difficult"], rule="iou")
    return scores[keep], st, rec["n_true"]


def analyse(args) -> None:
    recs = [json.loads(line) for line in open(args.file)]
    groups: dict = {}
    for r in recs:
        groups.setdefault((r["condition"], r["method"]), []).append(r)
    forms = list(score_forms(recs[0]))
    print(f"{'condition':18s} {'method':12s} " + " ".join(f"{f:>26s}" for f in forms))
    for (cond, method), rs in sorted(groups.items()):
        row = []
        for form in forms:
            items = [_status(r, score_forms(r)[form]) for r in rs]
            f, t, rc, p = best_f(items)
            row.append(f"F{f:.3f} t{t:+.3f} R{rc:.2f} P{p:.2f}")
        print(f"{cond:18s} {method:12s} " + " ".join(f"{x:>26s}" for x in row))
        t = config_of(method, rs[0].get("overrides")).candidates.min_score
        items = [_status(r, score_forms(r)["detector"]) for r in rs]
        tp = sum(int((s_ >= t)[st == 1].sum()) for s_, st, _ in items)
        fp = sum(int((s_ >= t)[st == 0].sum()) for s_, st, _ in items)
        nt = sum(n for _, _, n in items)
        rc, p = tp / max(nt, 1), tp / max(tp + fp, 1)
        print(f"{'':31s} detector at min_score {t}: F {2 * rc * p / max(rc + p, 1e-12):.3f} "
              f"R {rc:.2f} P {p:.2f}")
    if args.weights:
        for (cond, method), rs in sorted(groups.items()):
            w = {f: np.mean([r["weights"][f] for r in rs]) for f in rs[0]["weights"]}
            print(cond, method, {f: round(v, 3) for f, v in w.items()})
    if args.upper:  # recall ceiling: any candidate with IoU >= 0.5
        for (cond, method), rs in sorted(groups.items()):
            hit = sum(min(r["n_true"], sum(1 for c in r["candidates"]
                                           if c["iou"] and max(c["iou"]) >= 0.5))
                      for r in rs)
            print(cond, method, "candidate recall ceiling",
                  round(hit / max(sum(r["n_true"] for r in rs), 1), 3))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--scenes", required=True)
    c.add_argument("--db", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--per-condition", type=int, default=8)
    c.add_argument("--skip", type=int, default=0, help="scenes skipped per condition")
    c.add_argument("--conditions", default="")
    c.add_argument("--objects", default="")
    c.add_argument("--methods", default="proposed,colour_only")
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="change a configuration field of every method (repeatable)")
    a = sub.add_parser("analyse")
    a.add_argument("file")
    a.add_argument("--weights", action="store_true")
    a.add_argument("--upper", action="store_true")
    args = ap.parse_args(argv)
    (collect if args.cmd == "collect" else analyse)(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
