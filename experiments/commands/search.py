"""``pfmf search``: a robot looks for a named object in synthesised rooms (or says it is not
there), episode by episode; success, SPL, false stops, "not here", a map per episode."""

from __future__ import annotations

import argparse

from pfmf.experiments.commands.sweep import ensure_database
from pfmf.experiments.executor.choice import EXECUTORS, default_workers
from pfmf.experiments.executor.records import ensure_out_dir
from pfmf.experiments.search.detectors import check_detector, is_plugin
from pfmf.experiments.search.policy import POLICIES, check_policy
from pfmf.experiments.search.stage import MAX_TICKS, TICK_S, check_condition, check_object
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.scenes.conditions import CONDITIONS

from pfmf.errors import InputError

HELP = ("active object search: a robot finds a named object in a synthesised room, or says "
        "it is not there")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", default="all",
                        help="object to find, or all (default all 18; see pfmf objects)")
    parser.add_argument("--condition", default="all",
                        help=f"light: {', '.join(CONDITIONS)} or all (default all)")
    parser.add_argument("--episodes", type=int, default=1,
                        help="episodes with the object in the room per object and condition "
                             "(default 1)")
    parser.add_argument("--absent", type=int, default=None,
                        help="episodes without it per object and condition (default: as "
                             "many as --episodes)")
    parser.add_argument("--detector", default="proposed",
                        help="detector preset (proposed, colour_only, ...) or your own "
                             "package.module:factory (default proposed)")
    parser.add_argument("--policy", default="scan",
                        help=f"policy: {', '.join(POLICIES)} or package.module:factory "
                             "(default scan)")
    parser.add_argument("--ticks", type=int, default=MAX_TICKS,
                        help=f"time limit, control ticks (default {MAX_TICKS})")
    parser.add_argument("--tick", type=float, default=TICK_S, metavar="S",
                        help=f"simulated seconds per tick (default {TICK_S})")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--db", metavar="DB.npz", default=None,
                        help="object database (default: learn every object into OUT/db.npz)")
    parser.add_argument("--quality", default="fast", help="render quality preset (default fast)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: the cores this process may use)")
    parser.add_argument("--executor", default="local", help=f"{', '.join(EXECUTORS)}")
    parser.add_argument("--address", default=None, help="Ray cluster address (--executor ray)")


def _check(args) -> tuple[tuple[str, ...], tuple[str, ...]]:
    objects = OBJECT_NAMES if args.object == "all" else (check_object(args.object),)
    conditions = CONDITIONS if args.condition == "all" else (check_condition(args.condition),)
    check_detector(args.detector)
    check_policy(args.policy)
    if args.episodes < 0 or (args.absent is not None and args.absent < 0):
        raise InputError("--episodes and --absent must be >= 0")
    if args.ticks < 1:
        raise InputError(f"--ticks must be >= 1, got {args.ticks}")
    if not args.tick > 0:
        raise InputError(f"--tick must be > 0 s, got {args.tick}")
    return tuple(objects), tuple(conditions)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pfmf.experiments.search.run import run_search

    objects, conditions = _check(args)
    out = ensure_out_dir(args.out)
    db = ensure_database(args.db, out, OBJECT_NAMES, args.seed, True)
    if is_plugin(args.detector):
        from pfmf.experiments.search.detectors import SearchDetector

        SearchDetector(args.detector, db, seed=args.seed)  # a bad plugin fails before work
    workers = default_workers() if args.workers is None else args.workers
    absent = args.episodes if args.absent is None else args.absent
    if args.rrd or args.connect:
        from pfmf.experiments.search.recording import record_first_episode

        record_first_episode(args, objects[0], conditions[0], db_path=db, out=Path(out),
                             absent=not args.episodes)
    doc = run_search(objects, conditions, episodes=args.episodes, absent=absent, out=out,
                     seed=args.seed, detector=args.detector, policy=args.policy, db_path=db,
                     ticks=args.ticks, tick_s=args.tick, quality=args.quality,
                     workers=workers, executor=args.executor, address=args.address)
    for c, f in doc["by_condition"].items():
        print(f"{c:16s} success {f['success'] if f['success'] is None else round(f['success'], 3)}"
              f"  SPL {f['spl'] if f['spl'] is None else round(f['spl'], 3)}"
              f"  false stops {f['false_stops']}  correct not here "
              f"{f['correct_not_here'] if f['correct_not_here'] is None else round(f['correct_not_here'], 3)}")
    print(f"wrote {out / 'search.json'}, {out / 'search.md'} and {out / 'maps'}/")
    return 0
