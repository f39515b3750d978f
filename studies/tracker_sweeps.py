"""Our tracker against the peers over many lighting sweeps: one sweep per object.

For every object named, the sweep of ``pfmf sweep`` (``experiments.sweep``: the object
carried along the table or the rig panning while the light ramps from normal to dark or to a
colour cast) is rendered once and every tracker runs on the same frames. Prints one
Markdown row per object with the dark-half success-plot AUC and success rate of each
tracker, then the means, and a second table of box tightness: the dark half's mean IoU over
the frames where the tracker's box overlaps the true box, and what it would be with the
true box's centre (the size's share of the loss) or with its size (the centre's); ``--set NAME=VALUE`` changes a field of our tracker's
configuration by its dotted name (e.g. ``--set tracker.motion_gain=0.3``,
``detector.config.override_names``) to compare variants on equal frames.

    python studies/tracker_sweeps.py --db DB.npz [--objects a,b] [--motion pan]
        [--to different_colour] [--seed 1] [--frames 60] [--workers 2]
        [--trackers proposed,colour_only,mil] [--hold N] [--set NAME=VALUE ...]

The database must hold every object (``pfmf learn``); sweeps run in ``--workers``
processes, one object each.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pfmf.experiments.executor.local import interrupt_on_sigterm, stop_workers  # noqa: E402

from studies.detection_diagnostics import parse_overrides  # noqa: E402


def run_object(args) -> dict:
    """Render one object's sweep and run the trackers -> {tracker: dark-half summary}."""
    import pfmf.experiments  # noqa: F401  (one BLAS thread per process)
    from pfmf.detector import config as C
    from pfmf.experiments import metrics
    from pfmf.experiments.sweep.sequence import SweepConfig, render_sequence, stream_seed
    from pfmf.experiments.sweep.tracking import load_model, make_trackers, track_frames

    obj, db_path, motion, to, seed, frames, hold, trackers, overrides = args
    if overrides:  # our tracker is made from the preset by name: change the preset here
        C.PRESETS["proposed"] = C.with_overrides(C.PRESETS["proposed"], overrides)
    cfg = SweepConfig(object=obj, frames=frames, motion=motion, to=to, seed=seed,
                        trackers=tuple(trackers), hold=hold)
    model = load_model(db_path, obj)
    made, notices = make_trackers(cfg.trackers, model, seed=seed)
    doc = track_frames(render_sequence(cfg, stream_seed(seed, "render")), made)
    series = {doc["tracker"]: [r["iou"] for r in doc["frames"]]}
    series.update({k: v["iou"] for k, v in doc["peers"].items()})
    half = max(frames // 2, 1)
    gts = [r["gt_box"] for r in doc["frames"]][half:]
    boxes = {doc["tracker"]: [r["box"] for r in doc["frames"]]}
    boxes.update({k: v["box"] for k, v in doc["peers"].items()})
    return {"object": obj, "notices": notices,
            "dark_half": {k: metrics.tracking_summary(v[half:]) for k, v in series.items()},
            "tightness": {k: tightness(v[half:], gts) for k, v in boxes.items()}}


def tightness(boxes, gts) -> dict:
    """Mean IoU over the frames where ``boxes`` overlap the true boxes ``gts`` (x, y, w, h
    each, None where absent), and the same with each box moved onto the true box's centre
    ("size", the loss its size leaves) or given the true box's size at its own centre
    ("centre", the loss its centre leaves); NaN without such frames."""
    from pfmf.experiments import metrics

    def at(centre_of, size_of):
        cx, cy = centre_of[0] + centre_of[2] / 2, centre_of[1] + centre_of[3] / 2
        return (cx - size_of[2] / 2, cy - size_of[3] / 2, size_of[2], size_of[3])

    hit = [(b, g) for b, g in zip(boxes, gts, strict=True)
           if b is not None and g is not None and metrics.iou(b, g) > 0]
    if not hit:
        return {"iou": float("nan"), "size": float("nan"), "centre": float("nan"), "frames": 0}
    return {"iou": float(np.mean([metrics.iou(b, g) for b, g in hit])),
            "size": float(np.mean([metrics.iou(at(g, b), g) for b, g in hit])),
            "centre": float(np.mean([metrics.iou(at(b, g), g) for b, g in hit])),
            "frames": len(hit)}


def main(argv=None) -> int:
    from pfmf.scenes.catalogue import OBJECT_NAMES

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--db", required=True, help="object database (.npz)")
    p.add_argument("--objects", default=",".join(OBJECT_NAMES),
                   help="comma-separated objects (default all 18)")
    p.add_argument("--motion", default="carry", choices=("carry", "pan"))
    p.add_argument("--to", default="dark", choices=("dark", "different_colour"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--hold", type=int, default=None,
                   help="frames at the end lighting (default: pfmf sweep's, a sixth)")
    p.add_argument("--trackers", default="proposed,colour_only,mil",
                   help="trackers, ours first (default proposed,colour_only,mil)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="change a field of our tracker's configuration (repeatable)")
    a = p.parse_args(argv)
    objects = [o for o in a.objects.split(",") if o]
    trackers = [t for t in a.trackers.split(",") if t]
    overrides = parse_overrides(a.set)
    jobs = [(o, a.db, a.motion, a.to, a.seed, a.frames, a.hold, trackers, overrides) for o in objects]
    # one process per sweep: cv2.TrackerMIL repeats only as the first MIL of its process
    # (experiments.peers.OpenCVTrackerPeer)
    interrupt_on_sigterm()
    ex = ProcessPoolExecutor(max(1, a.workers), max_tasks_per_child=1)
    try:
        results = list(ex.map(run_object, jobs))
    except KeyboardInterrupt:  # Ctrl-C or kill: no sweep runs on, orphaned
        stop_workers(ex)
        print("tracker_sweeps: interrupted", file=sys.stderr)
        return 130
    except BaseException:
        stop_workers(ex)
        raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
    for msg in dict.fromkeys(m for r in results for m in r["notices"]):
        print(f"note: {msg}", file=sys.stderr)
    names = list(results[0]["dark_half"])
    hold = "a sixth" if a.hold is None else a.hold
    print(f"Sweeps: {a.motion} to {a.to}, {a.frames} frames (held at the end: {hold}), seed {a.seed}"
          + (f", ours with {overrides}" if overrides else "") + "; dark half: AUC (success)\n")
    print("| object | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for r in results:
        cells = [f"{r['dark_half'][n]['auc']:.3f} ({r['dark_half'][n]['success_rate']:.2f})"
                 for n in names]
        print(f"| {r['object']} | " + " | ".join(cells) + " |")
    means = [f"{np.mean([r['dark_half'][n]['auc'] for r in results]):.3f} "
             f"({np.mean([r['dark_half'][n]['success_rate'] for r in results]):.2f})"
             for n in names]
    print("| **mean** | " + " | ".join(means) + " |")
    ahead = sum(all(r["dark_half"][names[0]]["auc"] > r["dark_half"][n]["auc"]
                    for n in names[1:]) for r in results)
    print(f"\n{names[0]} has the highest dark-half AUC on {ahead} of {len(results)} sweeps.")
    print("\nBox tightness, dark half: mean IoU where the box overlaps the true box "
          "(with the true centre / with the true size)\n")
    print("| object | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for r in results:
        cells = [f"{r['tightness'][n]['iou']:.3f} ({r['tightness'][n]['size']:.2f} / "
                 f"{r['tightness'][n]['centre']:.2f})" for n in names]
        print(f"| {r['object']} | " + " | ".join(cells) + " |")
    tmeans = [" / ".join(f"{np.nanmean([r['tightness'][n][k] for r in results]):.3f}"
                         for k in ("iou", "size", "centre")) for n in names]
    print("| **mean** (IoU / true centre / true size) | " + " | ".join(tmeans) + " |")
    tighter = sum(all(r["tightness"][names[0]]["iou"] >= r["tightness"][n]["iou"]
                      for n in names[1:]) for r in results)
    print(f"\n{names[0]}'s boxes are the tightest on {tighter} of {len(results)} sweeps.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
