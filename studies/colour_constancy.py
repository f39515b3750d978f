"""How much colour a correction of the colour cast could give back: identification by the
colour feature at the true boxes of the different-colour scenes, before and after
rescaling the frame's channels.

Every different-colour scene of a set (``pfmf scenes`` output) is the same scene as the
normal one of the same name under a colour cast. At the centre of each true
(non-difficult) box every model of the database is evaluated as the detector evaluates a
particle (``likelihood.evaluate``, "proposed" preset); a box is *identified* when its own
model has the smallest colour distance. Rows:

- ``raw``: the frames as rendered;
- ``oracle gains``: the cast frame's channels scaled to the channel means of the same scene
  in normal light (the best a global, per-channel correction can do);
- ``grey world``: each channel scaled to the frame's mean grey (no knowledge of the scene);
- ``white patch``: the detector's own correction (``detector.white_balance``, on by default:
  each channel stretched so that its 99.9th percentile reaches 255);
- ``white patch, smoothed``: the same, then a Gaussian of ``--smooth`` pixels before the HS
  histogram.

Every correction is applied to the normal and dark frames too (a method cannot know which
frames are cast). The database's references are the normal-light learning views,
uncorrected.

    python studies/colour_constancy.py --scenes S --db DB.npz [--limit 20] [--smooth 1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def scaled(colour: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """uint8 image with each channel multiplied by its gain (clipped to [0, 255])."""
    return np.clip(np.rint(colour.astype(np.float64) * gains), 0, 255).astype(np.uint8)


def channel_means(colour: np.ndarray) -> np.ndarray:
    """(3,) mean of each channel, at least 1e-3."""
    return np.maximum(colour.reshape(-1, 3).astype(np.float64).mean(axis=0), 1e-3)


def grey_world_gains(colour: np.ndarray) -> np.ndarray:
    """(3,) gains taking every channel mean to the mean over the channels."""
    m = channel_means(colour)
    return m.mean() / m


def identified(colour, depth, K, gt, db, refs, cfg) -> list[int]:
    """1 / 0 per true box: whether its own model has the smallest colour distance there."""
    from pfmf.detector import likelihood as lk
    from pfmf.detector.frame_input import shared_frame_features

    names = list(db)
    truths = [(n, b) for n, (boxes, diff) in gt.items()
              for b, d in zip(boxes, diff, strict=True) if not d]
    if not truths:
        return []
    ffs = dict(zip(names, shared_frame_features(colour, depth, list(db.values())), strict=True))
    xy = np.array([[b[0] + b[2] / 2, b[1] + b[3] / 2] for _, b in truths], dtype=np.float64)
    d = np.stack([lk.evaluate(ffs[n], depth, K, db[n], refs[n], xy, cfg).distances["colour"]
                  for n in names])
    return [int(np.argmin(d[:, j]) == names.index(n)) for j, (n, _) in enumerate(truths)]


def main(argv=None) -> int:
    import pfmf.experiments  # noqa: F401  (one BLAS thread)
    from pfmf.detector import likelihood as lk
    from pfmf.detector import white_balance as wb
    from pfmf.detector.config import preset
    from pfmf.detector.database import load_database
    from pfmf.detector.frame_input import check_frame
    from pfmf.experiments.table1.scenes import list_scenes, load_ground_truth
    from pfmf.scenes.conditions import CONDITIONS
    from pfmf.sim.io import read_frame

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", required=True, help="scene set (pfmf scenes output)")
    p.add_argument("--db", required=True, help="object database (.npz)")
    p.add_argument("--limit", type=int, default=20, help="scenes per condition (default 20)")
    p.add_argument("--smooth", type=float, default=1.0,
                   help="Gaussian std of the smoothed white-patch row (pixels, default 1)")
    a = p.parse_args(argv)
    db = load_database(a.db)
    cfg = preset("proposed")
    refs = {n: lk.references(m, cfg.likelihood.features) for n, m in db.items()}
    scenes = {(r.condition, r.scene): r for r in list_scenes(a.scenes)}
    pairs = sorted(s for c, s in scenes if c == "normal")
    corrections = {
        "raw": lambda c: c,
        "grey world": lambda c: scaled(c, grey_world_gains(c)),
        "white patch": wb.white_patch,
        f"white patch, smoothed {a.smooth:g} px": lambda c: cv2.GaussianBlur(
            wb.white_patch(c), (0, 0), a.smooth),
    }
    rows: dict[tuple[str, str], list[int]] = {}
    for s in pairs[:a.limit]:
        rn = scenes[("normal", s)]
        cn = check_frame(read_frame(rn.path))[0]
        for cond in CONDITIONS:
            if (cond, s) not in scenes:
                continue
            ref = scenes[(cond, s)]
            c, d, K = check_frame(read_frame(ref.path))
            gt = load_ground_truth(ref)
            for how, fix in corrections.items():
                rows.setdefault((cond, how), []).extend(
                    identified(fix(c), d, K, gt, db, refs, cfg))
            if cond == "different_colour":
                oracle = channel_means(cn) / channel_means(c)
                rows.setdefault((cond, "oracle gains"), []).extend(
                    identified(scaled(c, oracle), d, K, gt, db, refs, cfg))
    print(f"Scenes: {a.scenes} ({min(len(pairs), a.limit)} per condition); "
          f"database {a.db} ({len(db)} models, chance {1 / len(db):.2f})\n")
    print("| frames | correction | boxes | identified by colour |")
    print("|---|---|---|---|")
    for (frames, how), v in rows.items():
        print(f"| {frames} | {how} | {len(v)} | {np.mean(v) if v else float('nan'):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
