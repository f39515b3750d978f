"""Does a window's texture survive a change of light? CCT smoothing measured on a scene set.

A scene set renders every scene in the three conditions with the same geometry, so each
true box can be read in normal light and again in the dark (or under a colour cast). For
every non-difficult true box of the first ``--count`` normal scenes this prints, per
condition and per CCT smoothing sigma:

- ``same``: median Bhattacharyya distance between the box's texture histogram in normal
  light and the same box in the condition (in normal light: the box shifted by 2, 1 px);
- ``other``: median distance between the box in the condition and random windows of its
  size elsewhere in the normal frame;
- ``AUC``: probability that ``same`` < ``other`` (1: the texture still finds the box).

Histograms use every pixel of the box (``cct.cct_histogram``), the detector's radius
and relative threshold.

    python studies/texture_light.py --scenes /tmp/pf/eval/tune --sigmas 0,1,1.5,2
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies.feature_auc import auc  # noqa: E402  (tie-aware, smaller distance = closer)

CONDITIONS = ("normal", "dark", "different_colour")


def _codes(bgr: np.ndarray, sigma: float, table: np.ndarray) -> np.ndarray:
    from pfmf.detector import cct

    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    return cct.cct_codes(gray, radius=cct.DEFAULT_CCT_RADIUS, threshold=cct.DEFAULT_CCT_THRESHOLD,
                         relative=cct.DEFAULT_CCT_RELATIVE, smooth=sigma, class_table=table)


def _hist(codes: np.ndarray, box) -> np.ndarray:
    from pfmf.detector.cct import N_CCT

    x, y, w, h = box
    v = np.bincount(codes[y:y + h, x:x + w].ravel(), minlength=N_CCT).astype(np.float64)
    return v / max(v.sum(), 1.0)


def measure(scenes_dir: Path, sigma: float, count: int, per_box: int = 5) -> dict:
    """Condition -> (same distances, other distances) for one smoothing sigma."""
    from pfmf.detector.cct import cct_class_table
    from pfmf.detector.features import bhattacharyya
    from pfmf.sim.io import read_frame

    table = cct_class_table()
    out = {c: ([], []) for c in CONDITIONS}
    for scene in sorted((scenes_dir / "normal").iterdir())[:count]:
        gt = json.loads((scene / "gt.json").read_text())
        boxes = [o["box"] for o in gt["objects"] if not o["difficult"] and o["box"][2] > 8]
        if not boxes:
            continue
        normal = _codes(read_frame(scene).colour, sigma, table)
        h_img, w_img = normal.shape
        ref = [_hist(normal, b) for b in boxes]
        for cond in CONDITIONS:
            codes = _codes(read_frame(scenes_dir / cond / scene.name).colour, sigma, table)
            for i, (x, y, w, h) in enumerate(boxes):
                box = (x + 2, y + 1, w, h) if cond == "normal" else (x, y, w, h)
                hc = _hist(codes, box)
                out[cond][0].append(bhattacharyya(hc, ref[i]))
                rng = np.random.default_rng(i)
                for _ in range(per_box):
                    ox, oy = rng.integers(0, w_img - w), rng.integers(0, h_img - h)
                    if abs(ox - x) < w and abs(oy - y) < h:
                        continue
                    out[cond][1].append(bhattacharyya(hc, _hist(normal, (ox, oy, w, h))))
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", required=True, type=Path, help="scene set (pfmf scenes)")
    p.add_argument("--sigmas", default="0,1,1.5,2", help="smoothing sigmas, pixels")
    p.add_argument("--count", type=int, default=12, help="normal scenes used")
    args = p.parse_args(argv)
    for sigma in (float(s) for s in args.sigmas.split(",")):
        res = measure(args.scenes, sigma, args.count)
        cells = []
        for cond in CONDITIONS:
            same, other = np.array(res[cond][0]), np.array(res[cond][1])
            cells.append(f"{cond}: same {np.median(same):.3f} other {np.median(other):.3f} "
                         f"AUC {auc(same, other):.3f}")
        print(f"sigma {sigma:4.2f} | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
