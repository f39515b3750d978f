"""``pfmf calibrate --db DB.npz [--scenes N] [--methods M,M] [--quantile Q]
[--room-lights C,C] [--workers N]``: the learning phase's calibration step on an existing
database (``experiments.calibration.thresholds``).

Renders N normal-light scenes (seed ``1000000 + --seed``; ``--seed`` is the database's
learning seed, so the scenes are those ``pfmf learn --seed S`` would calibrate on) into
``DB.calibration/``, runs each method on them and stores its per-object thresholds and room
banks in the database; a method already calibrated is replaced. ``--room-lights`` renders
the same scenes in those conditions too (by default ``different_colour,dark``; ``none``:
normal light only), their candidates added to the room banks only.
Resumes after an interruption.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pfmf.detector.database import load_database
from pfmf.experiments.calibration.thresholds import (
    DEFAULT_QUANTILE,
    DEFAULT_SCENES,
    add_room_lights_argument,
    check_room_lights,
    prepare_calibration,
)
from pfmf.experiments.commands.learn import check_calibration_args
from pfmf.experiments.executor.choice import default_workers

from pfmf.errors import FileFormatError, InputError

HELP = ("per-object score thresholds and room banks for a database: render calibration "
        "scenes (normal light; also the cast and the dark for the banks), detect, store each "
        "object's threshold and room windows per method")


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--db", required=True, metavar="DB.npz", help="database to calibrate")
    parser.add_argument("--scenes", type=int, default=DEFAULT_SCENES, metavar="N",
                        help=f"calibration scenes (default {DEFAULT_SCENES})")
    parser.add_argument("--methods", type=_names, default=("proposed", "colour_only"),
                        metavar="M,M", help="methods calibrated (default proposed,colour_only)")
    parser.add_argument("--quantile", type=float, default=DEFAULT_QUANTILE,
                        help="quantile of each object's null scores taken as its threshold "
                             f"(default {DEFAULT_QUANTILE})")
    add_room_lights_argument(parser)
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes (default: the cores this process may use)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    check_calibration_args(args.scenes, args.methods, args.workers)
    if args.scenes < 1:
        raise InputError(f"--scenes must be >= 1, got {args.scenes}")
    if not 0 < args.quantile <= 1:
        raise InputError(f"--quantile must be in (0, 1], got {args.quantile}")
    check_room_lights(args.room_lights)
    if not Path(args.db).is_file():
        raise FileFormatError(args.db, "database not found (make one with pfmf learn)")
    load_database(args.db)  # a bad database fails before anything is rendered
    cals = prepare_calibration(args.db, methods=args.methods, count=args.scenes,
                               learning_seed=args.seed, workers=args.workers,
                               progress=not args.no_progress, quantile=args.quantile,
                               room_lights=args.room_lights)
    print(f"wrote the thresholds of {', '.join(cals)} into {args.db}")
    return 0
