"""``pfmf demo --out DIR``: the main job, end to end, with a report."""

from __future__ import annotations

import argparse
from pathlib import Path

from pfmf.experiments.demo import DemoConfig, print_where, run_demo
from pfmf.experiments.executor.choice import default_workers

HELP = ("the main job: a small scene set, the database, Table 1 on it, a lighting sweep with "
        "peers, a short follow episode, DIR/report.md and DIR/demo.rrd")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--scenes-per-condition", type=int, default=3,
                        help="scenes synthesised, each in the three conditions (default 3)")
    parser.add_argument("--object", default="cereal_box",
                        help="target of the sweep (default cereal_box)")
    parser.add_argument("--frames", type=int, default=60, help="sweep frames (default 60)")
    parser.add_argument("--follow-ticks", type=int, default=80, metavar="N",
                        help="control ticks of the follow episode (default 80: 8 s at 10 Hz)")
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes (default: the cores this process may use)")
    parser.add_argument("--objects", default=None, metavar="O,O",
                        help="learn and query only these objects (default: all 18)")
    parser.add_argument("--calibration-scenes", type=int, default=12, metavar="N",
                        help="normal-light scenes of the learning phase's calibration of the "
                             "per-object score thresholds (default 12; 0: none)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    cfg = DemoConfig(out_dir=args.out, seed=args.seed,
                     scenes_per_condition=args.scenes_per_condition,
                     sweep_object=args.object, sweep_frames=args.frames,
                     follow_ticks=args.follow_ticks, workers=args.workers,
                     calibration_scenes=args.calibration_scenes,
                     objects=None if args.objects is None else tuple(
                         o.strip() for o in args.objects.split(",") if o.strip()),
                     progress=not args.no_progress)
    timings = run_demo(cfg, rrd=args.rrd)
    print_where(Path(args.out), timings)
    return 0
