"""Benchmark: a detection query per method, a tracking step, and cv2.TrackerMIL, one core.

Prints, in one run, medians over repeats (milliseconds) beside their targets:

- a detection query (one object, default configuration, 640 x 480), ``proposed`` and
  ``colour_only``, with the per-frame precompute included and with it shared (as
  ``detect_many`` and Table 1 run it) -- target <= 100 ms;
- a tracking step (``proposed``) on the same frames -- target <= 15 ms;
- ``cv2.TrackerMIL.update`` on the same frames -- our step should be >= 4x faster;
- with ``--scene`` and a calibrated database: a query as Table 1 runs it (the database's
  thresholds, the other objects' features shared), with the rival check alone and with the
  rival and room checks, side by side.

Frames: the real RGB-D clip (``shared/data/rgbd-clip-face``, 640 x 480 Kinect), the target
model learned from its first frame and box; or, with ``--scene DIR --db DB.npz --object
NAME``, a rendered scene and a learned database object for the detection queries.

Run: ``python benchmarks/bench_detector.py [--repeats N] [--clip DIR]``.
"""

from __future__ import annotations

import os

# one core: a single BLAS / OpenCV thread (a user's own setting wins)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from pfmf.detector.config import preset  # noqa: E402
from pfmf.detector.detect import detect  # noqa: E402
from pfmf.detector.frame_input import query_features  # noqa: E402
from pfmf.detector.track import Tracker  # noqa: E402
from pfmf.experiments.commands.track import target_model  # noqa: E402
from pfmf.experiments.rgbd_folder import RgbdFolder  # noqa: E402

DEFAULT_CLIP = Path(__file__).resolve().parents[2] / "shared" / "data" / "rgbd-clip-face"


def _ms(fn, repeats: int) -> tuple[float, float]:
    """Median wall and CPU (this process) time of ``fn()`` over ``repeats`` runs, after one
    warm-up, ms. On a shared machine the CPU time is the fairer one-core figure."""
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - t) * 1000)
        cpu.append((time.process_time() - c) * 1000)
    return statistics.median(wall), statistics.median(cpu)


def _med(pairs) -> tuple[float, float]:
    return (statistics.median(p[0] for p in pairs), statistics.median(p[1] for p in pairs))


def bench_detection(frames, model, repeats: int) -> dict:
    """method -> ((wall, cpu) ms per query with precompute, (wall, cpu) with it shared)."""
    out = {}
    for method in ("proposed", "colour_only"):
        cfg = preset(method)
        full, shared = [], []
        for i, fr in enumerate(frames):
            ff = query_features(fr.colour, fr.depth, [model], cfg)[0]
            full.append(_ms(lambda f=fr, c=cfg, s=i: detect(
                f, model, config=c, rng=np.random.default_rng(s)), repeats))
            shared.append(_ms(lambda f=fr, c=cfg, s=i, g=ff: detect(
                f, model, config=c, rng=np.random.default_rng(s), features=g), repeats))
        out[method] = (_med(full), _med(shared))
    return out


def bench_checks(frame, db_path: str, model, repeats: int) -> dict | None:
    """check -> (wall, cpu) ms per query as Table 1 runs it (``proposed``): the rival check
    alone, then with the object's room bank; None without a room bank for it."""
    from pfmf.detector.calibration import calibrated, load_calibrations, room_banks
    from pfmf.detector.database import load_database
    from pfmf.detector.frame_input import SharedQueryFeatures

    cals = load_calibrations(db_path)
    room = room_banks("proposed", cals).get(model.name)
    if room is None:
        return None
    cfg = calibrated(preset("proposed"), "proposed", cals)
    everyone = list(load_database(db_path).values())
    shared = SharedQueryFeatures(frame.colour, frame.depth, everyone)
    ff, rf = shared.of(cfg, model.name), shared.features(cfg)
    out = {}
    for name, bank in (("rival check", None), (f"rival + room check ({len(room)} windows)",
                                                room)):
        out[name] = _ms(lambda b=bank: detect(frame, model, config=cfg,
                                              rng=np.random.default_rng(0), features=ff,
                                              rivals=everyone, rival_features=rf, room=b),
                        repeats)
    return out


def bench_tracking(frames, box, model, repeats: int):
    """((wall, cpu) ms per tracking step of ours, (wall, cpu) ms per MIL update), medians."""
    ours, mil = [], []
    h, w = frames[0].depth.shape
    for r in range(repeats):
        tr = Tracker(model, box, config=preset("proposed"), rng=np.random.default_rng(r),
                     width=w, height=h)
        for fr in frames:
            t, c = time.perf_counter(), time.process_time()
            tr.step(fr)
            ours.append(((time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000))
        m = cv2.TrackerMIL.create()
        m.init(frames[0].colour, tuple(int(v) for v in box))
        for fr in frames[1:]:
            t, c = time.perf_counter(), time.process_time()
            m.update(fr.colour)
            mil.append(((time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000))
    return _med(ours), _med(mil)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per measurement")
    ap.add_argument("--clip", default=str(DEFAULT_CLIP), help="RGB-D clip folder")
    ap.add_argument("--scene", default=None, help="rendered scene directory (optional)")
    ap.add_argument("--db", default=None, help="object database for --scene")
    ap.add_argument("--object", default=None, help="database object for --scene")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)

    folder = RgbdFolder(args.clip)
    frames = [folder.frame(i) for i in range(len(folder))]
    box = tuple(int(v) for v in folder.init_box_xywh)
    face = target_model(frames[0], box, name="face")

    if args.scene is not None:
        from pfmf.detector.database import load_database
        from pfmf.sim.io import read_frame

        db = load_database(args.db)
        model = db[args.object] if args.object else next(iter(db.values()))
        det_frames, what = [read_frame(args.scene)], f"scene {args.scene}, {model.name}"
    else:
        model, det_frames, what = face, frames[1:], "clip frames 1-10, face model"
    cfg = preset("proposed")
    print(f"one core; {cfg.particles.n_particles} particles x {cfg.particles.n_iterations} "
          "iterations; "
          f"tracker {cfg.tracker.n_particles} particles; {args.repeats} repeats")
    print(f"detection query, 640 x 480 ({what}; {model.n_views} views x {model.n_scales} "
          f"scales x {model.n_parts} parts):")
    print(f"  load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          "(wall times suffer when it exceeds 1; CPU times less)")
    det = bench_detection(det_frames, model, args.repeats)
    print(f"  {'method':<12s} {'with precompute':>24s} {'precompute shared':>24s}")
    for method, (full, shared) in det.items():
        print(f"  {method:<12s} {full[0]:8.1f} wall {full[1]:6.1f} cpu ms "
              f"{shared[0]:8.1f} wall {shared[1]:6.1f} cpu ms  (target <= 100 ms)  "
              f"{'OK' if full[1] <= 100 else 'OVER'} (cpu)")
    checks = None if args.scene is None else bench_checks(det_frames[0], args.db, model,
                                                           args.repeats)
    if checks:
        print("  as Table 1 runs it (calibrated, precompute shared, 17 rivals):")
        base = next(iter(checks.values()))
        for name, (wall, cpu) in checks.items():
            print(f"  {name:<36s} {wall:8.1f} wall {cpu:6.1f} cpu ms  ({cpu / base[1]:.2f} x)")
    ours, mil = bench_tracking(frames, box, face, args.repeats)
    print("tracking, clip 640 x 480, 11 frames:")
    print(f"  proposed step      {ours[0]:7.2f} wall {ours[1]:7.2f} cpu ms  (target <= 15 ms)  "
          f"{'OK' if ours[1] <= 15 else 'OVER'} (cpu)")
    print(f"  cv2.TrackerMIL     {mil[0]:7.2f} wall {mil[1]:7.2f} cpu ms per update")
    print(f"  ratio MIL / ours   {mil[0] / ours[0]:7.1f} x wall {mil[1] / ours[1]:5.1f} x cpu  "
          f"(target >= 4 x)  {'OK' if mil[1] / ours[1] >= 4 else 'UNDER'} (cpu)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
