"""Benchmark: per-frame precompute and 500 particle windows, against a plain per-window loop.

Prints, in one run, medians over repeats (milliseconds) and the speed-up ratios:

- precompute at 640 x 480 (HSV bins, CCT classes, depth) -- target <= 10 ms;
- 500 windows of about 60 x 60: colour, texture and depth histograms and the Bhattacharyya
  distances to one object's references (10 views x 5 parts at the window's nearest scale,
  as the likelihood uses them; and to every scale; and with the depth foreground that
  database models ask for) -- target <= 10 ms;
- the plain loop: per window ``cv2.calcHist`` on the HSV crop, ``np.bincount`` of the CCT
  crop, ``features.hod_window`` of the depth crop, then the distances of that window.

Run: ``python benchmarks/bench_features.py [--repeats N]``.
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine OpenBLAS worker threads spin against the other
# processes and make small matrix products 10x slower (measured); the detector's workers
# run single-threaded too. A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from pfmf.detector import cct  # noqa: E402
from pfmf.detector import features as F  # noqa: E402
from pfmf.detector.learning_image import LearningImage  # noqa: E402
from pfmf.detector.model import build_object_model  # noqa: E402
from pfmf.detector.windows import histograms as W
from pfmf.detector.windows import sampling as window_sampling


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A 640 x 480 textured colour image and a depth map with holes."""
    img = rng.integers(0, 256, (60, 80, 3), np.uint8)
    img = cv2.resize(img, (640, 480), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img + rng.normal(0, 6, img.shape), 0, 255).astype(np.uint8)
    depth = cv2.resize(rng.uniform(0.6, 3.0, (24, 32)).astype(np.float32), (640, 480))
    depth[rng.random(depth.shape) < 0.03] = np.nan
    return img, depth


def _model(rng: np.random.Generator, img: np.ndarray, depth: np.ndarray):
    """A model of 10 views x 5 scales x 5 parts built from crops of the scene."""
    K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    views = []
    for v in range(10):
        mask = np.zeros(depth.shape, bool)
        x, y = rng.integers(100, 500), rng.integers(100, 380)
        mask[y - 40 : y + 40, x - 30 : x + 30] = True
        views.append(LearningImage(img, depth, mask, K, 0.7, (36.0 * v, 0.0)))
    return build_object_model("bench", views, rescale_factors=(1.0, 0.8, 0.64, 0.5, 0.4))


def _median_ms(fn, repeats: int) -> tuple[float, float]:
    """Median wall and CPU (process) time of ``fn`` in milliseconds."""
    fn()  # warm up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu))


def _ranks(x: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(x)).astype(np.float64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--windows", type=int, default=500)
    ap.add_argument("--min-samples", type=int, default=W.DEFAULT_MIN_SAMPLES,
                    help="pixels sampled per window by the batched path")
    ap.add_argument("--texture-samples", type=int, default=W.DEFAULT_TEXTURE_SAMPLES,
                    help="pixels sampled per window for texture by the batched path")
    args = ap.parse_args()
    cv2.setNumThreads(1)  # single-threaded figures, as in the experiments' worker processes
    rng = np.random.default_rng(0)
    img, depth = _scene(rng)
    model = _model(rng, img, depth)
    table = cct.cct_class_table()
    kw = dict(cct_radius=model.cct_radius, cct_threshold=model.cct_threshold)

    t_pre = _median_ms(lambda: window_sampling.precompute(img, depth, class_table=table, **kw),
                       args.repeats)
    ff = window_sampling.precompute(img, depth, class_table=table, **kw)
    n = args.windows
    xy = rng.integers(0, [580, 420], (n, 2))
    boxes = np.c_[xy, rng.integers(54, 67, (n, 2))]
    scale = rng.integers(0, model.n_scales, n)  # nearest scale of each window
    feats = ("colour", "texture", "depth")
    refs = {f: np.sqrt(getattr(model, f).transpose(1, 0, 2, 3)) for f in feats}  # (S, V, P, M)
    refs_s = {f: r.reshape(r.shape[0], -1, r.shape[-1]) for f, r in refs.items()}
    refs_all = {f: r.reshape(-1, r.shape[-1]) for f, r in refs.items()}
    extent, nd = model.depth_extent_m, model.n_depth_bins
    ms, ts = args.min_samples, args.texture_samples

    def fast_nearest_scale(foreground=False):
        wh = W.window_histograms(ff, boxes, depth_extent_m=extent, n_depth_bins=nd, min_samples=ms,
                                 foreground=foreground, texture_samples=ts)
        out = {}
        for f in feats:
            a = np.sqrt(getattr(wh, f))
            d = np.ones(n, np.float32)
            for s in range(model.n_scales):
                sel = scale == s
                d[sel] = F.bhattacharyya_from_sqrt(a[sel], refs_s[f][s]).min(axis=1)
            out[f] = d
        return out

    def fast_all_scales():
        wh = W.window_histograms(ff, boxes, depth_extent_m=extent, n_depth_bins=nd, min_samples=ms,
                                 texture_samples=ts)
        return {f: F.bhattacharyya_from_sqrt(np.sqrt(getattr(wh, f)), refs_all[f]).min(axis=1)
                for f in feats}

    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)

    def plain_loop():
        out = {f: np.ones(n) for f in feats}
        for i, (x, y, w, h) in enumerate(window_sampling.clip_boxes(boxes, ff.shape)):
            hc = cv2.calcHist([hsv[y : y + h, x : x + w]], [0, 1], None, [32, 10],
                              [0, 180, 0, 256]).ravel()
            ht = np.bincount(ff.cct[y : y + h, x : x + w].ravel(), minlength=cct.N_CCT)
            hd = F.hod_window(ff.depth_m[y : y + h, x : x + w], extent_m=extent, n_bins=nd)
            for f, hist in zip(feats, (hc, ht, hd), strict=True):
                hist = np.asarray(hist, np.float64) / max(float(hist.sum()), 1e-300)
                out[f][i] = F.bhattacharyya_from_sqrt(np.sqrt(hist)[None], refs_s[f][scale[i]]).min()
        return out

    t_fast = _median_ms(fast_nearest_scale, args.repeats)
    t_fast_all = _median_ms(fast_all_scales, args.repeats)
    t_fast_fg = _median_ms(lambda: fast_nearest_scale(True), args.repeats)
    t_hist = _median_ms(
        lambda: W.window_histograms(ff, boxes, depth_extent_m=extent, n_depth_bins=nd,
                                   min_samples=ms, texture_samples=ts),
        args.repeats)
    t_plain = _median_ms(plain_loop, max(3, args.repeats // 3))
    # accuracy of the sub-sampled fast path against the all-pixel plain loop
    exact = plain_loop()
    approx = fast_nearest_scale()
    err = {f: float(np.median(np.abs(exact[f] - approx[f]))) for f in feats}
    rank = {f: float(np.corrcoef(_ranks(exact[f]), _ranks(approx[f]))[0, 1]) for f in feats}
    print(f"model: {model.n_views} views x {model.n_scales} scales x {model.n_parts} parts; "
          f"{n} windows of {boxes[:, 2].min()}-{boxes[:, 2].max()} px, {ms} samples each "
          f"({ts} for texture); "
          f"medians of {args.repeats} repeats, one thread; wall / CPU ms")

    def row(label, t, note=""):
        print(f"  {label:<52} {t[0]:7.2f} / {t[1]:7.2f}  {note}")

    row("precompute 640 x 480", t_pre, "(target <= 10 ms)")
    row(f"{n} windows: histograms only", t_hist)
    row(f"{n} windows + distances, nearest scale (V x P refs)", t_fast, "(target <= 10 ms)")
    row(f"{n} windows + distances, all scales (V x S x P)", t_fast_all)
    row(f"{n} windows + distances, nearest scale, foreground", t_fast_fg)
    row("plain loop: calcHist + bincount per window, all px", t_plain, "(baseline)")
    print(f"  speed-up over the plain loop: x{t_plain[0] / t_fast[0]:.1f} wall, "
          f"x{t_plain[1] / t_fast[1]:.1f} CPU")
    print("  sub-sampled vs all-pixel distances: median |difference| "
          + ", ".join(f"{f} {e:.3f}" for f, e in err.items())
          + "; rank correlation " + ", ".join(f"{f} {r:.3f}" for f, r in rank.items()))


if __name__ == "__main__":
    main()
