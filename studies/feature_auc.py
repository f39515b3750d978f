"""Per-feature discrimination on rendered scenes: AUC of each feature's best distance.

For every scene of a set (``pfmf scenes`` output) and every model of a database, windows
are evaluated exactly as the detector evaluates particles (``likelihood.evaluate`` with the
"proposed" preset: depth-sized window at the particle, whole window and parts, nearest
scale). Correct windows: particles at the centres of the queried object's ground-truth
boxes. Wrong windows: particles at the box centres of the other objects in the scene and at
``--random`` random pixels with a valid depth (the clutter the particles meet). The AUC of
a feature is the probability that a correct window has a smaller distance than a wrong one
(ties count half): 1 separates perfectly, 0.5 is chance, below 0.5 is inverted.

    python studies/feature_auc.py --scenes /tmp/pf/eval/tune --db DB.npz [--limit 10]
        [--objects a,b] [--conditions normal,dark] [--random 20] [--seed 0]

Prints one row per condition: n correct / n wrong, the AUC of colour, texture, depth and
of the combined cost sum_f lambda_f D_f^2, and the median distance of correct / wrong
windows per feature; a second row gives the AUC against the other objects' boxes alone
(the hard negatives).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FEATURES = ("colour", "texture", "depth")


def auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """P(pos < neg) + P(pos == neg) / 2 (smaller distance = more like the object)."""
    pos, neg = np.asarray(pos, np.float64), np.asarray(neg, np.float64)
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    allv = np.concatenate([pos, neg])
    order = np.argsort(allv, kind="mergesort")
    ranks = np.empty(allv.size)
    sv = allv[order]
    # average ranks over ties
    _, first, counts = np.unique(sv, return_index=True, return_counts=True)
    avg = first + (counts - 1) / 2.0 + 1.0
    ranks[order] = np.repeat(avg, counts)
    r_pos = ranks[: pos.size].sum()
    u = r_pos - pos.size * (pos.size + 1) / 2.0  # pairs with pos > neg
    return float(1.0 - u / (pos.size * neg.size))


def scene_dirs(root: Path, conditions: list[str], limit: int | None) -> dict[str, list[Path]]:
    out = {}
    for c in conditions:
        dirs = sorted(p for p in (root / c).iterdir() if (p / "gt.json").is_file()) \
            if (root / c).is_dir() else []
        out[c] = dirs[:limit] if limit else dirs
    return out


def collect(scene: Path, models: dict, refs: dict, rng: np.random.Generator, n_random: int,
            config) -> dict[str, dict[str, list[float]]]:
    """feature (and "cost") -> {"pos": [...], "neg": [...]} over the models for one scene."""
    from pfmf.detector.frame_input import query_features
    from pfmf.detector.likelihood import evaluate
    from pfmf.sim.io import read_frame

    frame = read_frame(scene)
    gt = json.loads((scene / "gt.json").read_text())["objects"]
    ff = query_features(frame.colour, frame.depth, [next(iter(models.values()))], config)[0]
    h, w = frame.depth.shape
    centres = {}
    for o in gt:
        x, y, bw, bh = o["box"]
        centres.setdefault(o["name"], []).append((x + bw / 2.0, y + bh / 2.0))
    valid = np.flatnonzero(np.isfinite(frame.depth.ravel()))
    pick = rng.choice(valid, size=min(n_random, valid.size), replace=False) if valid.size \
        else np.zeros(0, np.int64)
    rand_xy = np.stack([pick % w, pick // w], axis=1).astype(np.float64)
    out = {f: {"pos": [], "neg": [], "obj": []} for f in (*FEATURES, "cost")}
    lam = config.likelihood.lambdas
    for name, model in models.items():
        pos = np.array(centres.get(name, []), np.float64).reshape(-1, 2)
        other = np.array([c for n, cs in centres.items() if n != name for c in cs],
                         np.float64).reshape(-1, 2)
        xy = np.concatenate([pos, other, rand_xy])
        if len(xy) == 0:
            continue
        ev = evaluate(ff, frame.depth, frame.K, model, refs[name], xy, config)
        d = dict(ev.distances)
        d["cost"] = sum(lam[f] * ev.distances[f] ** 2 for f in FEATURES)
        for f, v in d.items():
            out[f]["pos"].extend(v[: len(pos)].tolist())
            out[f]["neg"].extend(v[len(pos):].tolist())
            out[f]["obj"].extend(v[len(pos):len(pos) + len(other)].tolist())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", required=True, type=Path)
    ap.add_argument("--db", required=True, type=Path)
    ap.add_argument("--objects", default=None, help="comma-separated model names")
    ap.add_argument("--conditions", default="normal,different_colour,dark")
    ap.add_argument("--limit", type=int, default=None, help="scenes per condition")
    ap.add_argument("--random", type=int, default=20, help="random wrong windows per scene")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from pfmf.detector.config import preset
    from pfmf.detector.database import load_database
    from pfmf.detector.likelihood import references

    models = load_database(args.db)
    if args.objects:
        keep = args.objects.split(",")
        models = {n: m for n, m in models.items() if n in keep}
    config = preset("proposed")
    refs = {n: references(m, FEATURES) for n, m in models.items()}
    rng = np.random.default_rng(args.seed)
    conds = args.conditions.split(",")
    print(f"{'condition':<17} {'n+/n-':>11}  " + " ".join(f"{f:>8}" for f in (*FEATURES, "cost"))
          + "   median D correct/wrong: " + " ".join(f"{f:>11}" for f in FEATURES))
    for cond, dirs in scene_dirs(args.scenes, conds, args.limit).items():
        acc = {f: {"pos": [], "neg": [], "obj": []} for f in (*FEATURES, "cost")}
        for scene in dirs:
            for f, pn in collect(scene, models, refs, rng, args.random, config).items():
                acc[f]["pos"].extend(pn["pos"])
                acc[f]["neg"].extend(pn["neg"])
                acc[f]["obj"].extend(pn["obj"])
        n_pos, n_neg = len(acc["colour"]["pos"]), len(acc["colour"]["neg"])
        aucs = " ".join(f"{auc(acc[f]['pos'], acc[f]['neg']):8.3f}" for f in (*FEATURES, "cost"))
        meds = " ".join(f"{np.median(acc[f]['pos']) if n_pos else np.nan:5.3f}/"
                        f"{np.median(acc[f]['neg']) if n_neg else np.nan:5.3f}"
                        for f in FEATURES)
        obj = " ".join(f"{auc(acc[f]['pos'], acc[f]['obj']):8.3f}" for f in (*FEATURES, "cost"))
        print(f"{cond:<17} {n_pos:>5}/{n_neg:<5}  {aucs}   {' ' * 24}{meds}", flush=True)
        print(f"{'  vs objects only':<17} {n_pos:>5}/{len(acc['colour']['obj']):<5}  {obj}",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
