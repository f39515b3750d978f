"""``pfmf learn --out DB.npz [--objects A,B] [--views N] [--lying-views N] [--distances D,D]
[--calibration-scenes N] [--calibrate M,M] [--methods M,M] [--verifier-scenes N]
[--verifier-lights random|normal] [--room-lights C,C] [--workers N] [--confusion]``.

The objects are learned on ``--workers`` processes (the same database for any count). After
the models, the calibration step (``experiments.calibration``) renders normal-light
scenes (and the same scenes under the ``--room-lights``, by default the cast and the dark,
for the room banks) and stores each object's score threshold and room bank, per method, in
the database. With ``--methods ...,extended`` the extended method's verifiers are then
trained (``experiments.extended.training``) and stored beside it (``DB.verifiers.npz``)."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pfmf.detector.config import METHOD_ALIASES, PRESETS
from pfmf.experiments.calibration.thresholds import (
    DEFAULT_SCENES,
    add_room_lights_argument,
    check_room_lights,
    prepare_calibration,
)
from pfmf.experiments.executor.choice import default_workers
from pfmf.experiments.extended.training import (
    CANDIDATE_METHOD,
    VerifierTraining,
    train_verifiers,
    verifier_methods,
)
from pfmf.experiments.learning import (
    FEATURES,
    LearningConfig,
    confusion,
    format_confusion,
    learn_parallel,
    learn_to_file,
    nearest_counts,
)
from pfmf.experiments.table1.scoring import MAIN_METHODS
from pfmf.scenes.conditions import TRAINING_LIGHTS

from pfmf.errors import InputError, UnknownNameError

HELP = ("the learning phase in simulation: show each object to the rig at several distances "
        "and views, write the object database (.npz)")


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated metres, got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DB.npz", help="database file to write")
    parser.add_argument("--objects", type=_names, default=None, metavar="A,B",
                        help="objects to learn, comma-separated (default: all 18)")
    parser.add_argument("--views", type=int, default=10, help="views per distance (default 10)")
    parser.add_argument("--lying-views", type=int, default=None, metavar="N",
                        help="views per distance of the object lying on its side, on top of "
                             "--views (default: the learning default)")
    parser.add_argument("--distances", type=_floats, default=None, metavar="D,D",
                        help="capture distances in metres, one reference scale each "
                             "(default: the capture's 0.5,0.7,1.0,1.5,2.2)")
    parser.add_argument("--lighting", default="normal", help="capture lighting (default normal)")
    parser.add_argument("--parts", default="2x2", metavar="GXxGY",
                        help="grid of parts besides the whole window (default 2x2)")
    parser.add_argument("--foreground", choices=("none", "floor", "centre"), default="none",
                        help="foreground mode the models ask windows for: colour and "
                             "texture of the pixels in the depth range (floor) or near the "
                             "centre depth (centre); default none (whole windows)")
    parser.add_argument("--confusion", action="store_true",
                        help="also print the objects' confusion on the learning views "
                             "(combined distance, own references left one view out)")
    parser.add_argument("--calibration-scenes", type=int, default=None, metavar="N",
                        help="normal-light scenes rendered to calibrate each object's score "
                             "threshold (default 40; 0: no calibration, one min_score for "
                             "all); kept in DB.calibration/")
    parser.add_argument("--calibrate", type=_names, default=None, metavar="M,M",
                        help="methods calibrated (default proposed,colour_only)")
    parser.add_argument("--methods", type=_names, default=None, metavar="M,M",
                        help="methods the database is made ready for: the paper's are "
                             "calibrated (as --calibrate), extended and its ablations "
                             "(extended_no_grey, ..., extended_normal_light) get their "
                             "verifiers trained on a training set rendered for them "
                             "(default: --calibrate's)")
    parser.add_argument("--verifier-scenes", type=int, default=None, metavar="N",
                        help="training scenes the verifiers are trained on, each in 3 "
                             f"randomised lights (default {VerifierTraining().scenes})")
    parser.add_argument("--verifier-lights", choices=TRAINING_LIGHTS, default="random",
                        help="lights the verifier extended is trained in: random "
                             "(randomised, the default) or normal (normal light only, as the "
                             "paper's learning phase)")
    add_room_lights_argument(parser)
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes, for the objects and the calibration (default: "
                             "the cores this process may use)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _parts(text: str) -> tuple[int, int]:
    try:
        gx, gy = (int(t) for t in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--parts must look like 2x2 (columns x rows), got {text!r}") from None
    return gx, gy


def check_calibration_args(count: int, methods, workers: int) -> None:
    """Refuse a negative scene count, unknown methods or < 1 worker before any work."""
    if count < 0:
        raise InputError(f"--calibration-scenes must be >= 0, got {count}")
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    for m in methods or ():
        if METHOD_ALIASES.get(m, m) not in PRESETS:
            raise UnknownNameError("method", m, PRESETS)


def split_methods(methods) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(methods calibrated, methods whose verifiers are trained) of ``--methods``; an unknown
    name lists the valid ones. The verifiers' filter, ``proposed``, is calibrated too."""
    methods = tuple(METHOD_ALIASES.get(m, m) for m in methods)
    for m in methods:
        if m not in PRESETS:
            raise UnknownNameError("method", m, PRESETS)
    trained = tuple(m for m in methods if m in verifier_methods())
    calibrated = tuple(m for m in methods if m not in trained)
    if trained:
        calibrated = tuple(dict.fromkeys((*calibrated, CANDIDATE_METHOD)))
    return calibrated, trained


def run(args: argparse.Namespace) -> int:
    n_cal = DEFAULT_SCENES if args.calibration_scenes is None else args.calibration_scenes
    trained: tuple[str, ...] = ()
    if args.methods is not None:
        calibrate, trained = split_methods(args.methods)
        args.calibrate = tuple(dict.fromkeys((*(args.calibrate or ()), *calibrate)))
    check_calibration_args(n_cal, args.calibrate, args.workers)
    if trained and not n_cal:
        raise InputError("the verifiers of " + ", ".join(trained) + " need the calibrated "
                         "filter; give --calibration-scenes > 0")
    training = VerifierTraining(**({} if args.verifier_scenes is None
                                   else {"scenes": args.verifier_scenes}),
                                lights=args.verifier_lights)
    check_room_lights(args.room_lights)
    lying = {} if args.lying_views is None else {"lying_views": args.lying_views}
    config = LearningConfig(views=args.views, distances_m=args.distances, **lying,
                            lighting=args.lighting, parts=_parts(args.parts),
                            query_foreground=False if args.foreground == "none" else args.foreground)
    t0 = time.perf_counter()
    if args.workers > 1:  # the same database, the objects learned side by side
        path, models, queries = learn_parallel(args.out, seed=args.seed, workers=args.workers,
                                               objects=args.objects, config=config,
                                               progress=not args.no_progress,
                                               keep_queries=args.confusion)
    else:
        path, models, queries = learn_to_file(args.out, objects=args.objects, seed=args.seed,
                                              config=config, progress=not args.no_progress,
                                              keep_queries=args.confusion)
    m = next(iter(models.values()))
    print(f"wrote {path}: {len(models)} objects x {m.n_views} views x {m.n_scales} scales x "
          f"{m.n_parts} parts in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if n_cal:
        prepare_calibration(path, methods=args.calibrate or MAIN_METHODS, count=n_cal,
                            learning_seed=args.seed, workers=args.workers,
                            progress=not args.no_progress, room_lights=args.room_lights)
    if trained:
        train_verifiers(path, trained, learning_seed=args.seed, training=training,
                        workers=args.workers, progress=not args.no_progress)
    for name, mod in models.items():
        print(f"{name:<15} size {100 * mod.size_m[0]:5.1f} x {100 * mod.size_m[1]:5.1f} cm  "
              f"depth extent {100 * mod.depth_extent_m:5.1f} cm  scales px "
              + " ".join(f"{s:.0f}" for s in mod.scales_px))
    if args.confusion:
        names, counts, sq = confusion(models, queries)
        how = "whole" if args.foreground == "none" else f"{args.foreground}-foreground"
        print(f"confusion on the learning views, {how} windows (rows: object shown; columns: "
              "nearest model by sum of squared colour, texture and depth distances):")
        print(format_confusion(names, counts))
        rates = []
        for f in FEATURES:
            c = nearest_counts(names, queries, sq[f])
            rates.append(f"{f} {100.0 * np.trace(c) / max(int(c.sum()), 1):.1f} %")
        print("one feature alone, own references nearest: " + ", ".join(rates))
    return 0
