"""``pfmf sweep``: track an object while the light ramps (Figure 6), peers side by side; or,
with ``--levels``, detection F-measure at fixed light levels."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pfmf.experiments import report
from pfmf.experiments.commands.table1 import learn_into
from pfmf.experiments.executor.choice import default_workers
from pfmf.experiments.executor.records import ensure_out_dir
from pfmf.experiments.peers import PEER_NAMES
from pfmf.experiments.plugins import make_plugin_tracker, parse_specs
from pfmf.experiments.recording.observer import RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.experiments.sweep.levels import run_levels
from pfmf.experiments.sweep.sequence import (
    DEFAULT_TRACKERS,
    MOTIONS,
    PF_TRACKERS,
    TARGETS,
    SweepConfig,
)
from pfmf.experiments.sweep.tracking import run_sweep

from pfmf.errors import InputError
from pfmf.fileio import atomic_write_text

HELP = ("lighting sweep: track an object while the light ramps normal -> dark (or "
        "different_colour) beside peer trackers; --levels: detection F per fixed light level")


def _levels(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--levels takes comma-separated numbers such as 1,0.5,0.2,0.05; got {text!r}"
        ) from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(t for t in (s.strip() for s in text.split(",")) if t)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", required=True, help="target object (see pfmf objects)")
    parser.add_argument("--frames", type=int, default=120,
                        help="frames of the sequence (default 120); with --levels: frames per "
                             "level (default 4)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--to", default="dark", choices=TARGETS,
                        help="lighting at the end of the ramp (default dark)")
    parser.add_argument("--motion", default="carry", choices=MOTIONS,
                        help="carry: the object moves along the table; pan: the rig pans")
    parser.add_argument("--hold", type=int, default=None, metavar="N",
                        help="frames held at the end lighting after the ramp (default a sixth "
                             "of --frames; 0: the ramp ends on the last frame)")
    parser.add_argument("--levels", type=_levels, default=None, metavar="L,L",
                        help="fixed light levels (1 = normal) for a detection sweep instead")
    parser.add_argument("--db", metavar="DB.npz", default=None,
                        help="object database (default: learn the target into OUT/db.npz)")
    parser.add_argument("--trackers", type=_names, default=DEFAULT_TRACKERS, metavar="T,T",
                        help=f"trackers, ours first (default {','.join(DEFAULT_TRACKERS)})")
    parser.add_argument("--tracker", action="append", default=None,
                        metavar="[NAME=]PACKAGE.MODULE:FACTORY",
                        help="your own tracker run beside the built-in ones and scored like "
                             "them, made by FACTORY(object_name, seed) (repeatable or a comma "
                             "list; named NAME or the path; the current directory is on the "
                             "import path; docs/plugins.md), e.g. "
                             "examples.template_tracker:make")
    parser.add_argument("--quality", default="fast", help="render quality preset (default fast)")
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes for --levels (default: the cores this process "
                             "may use)")
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="where --levels work runs (default local)")
    parser.add_argument("--log-every", type=int, default=1, metavar="N",
                        help="with --rrd/--connect: record every N-th frame (default 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def ensure_database(db: str | None, out: Path, objects: tuple[str, ...], seed: int,
                    progress: bool = True) -> str:
    """The database to use: ``db``, or OUT/db.npz learned for ``objects`` when missing."""
    if db is not None:
        return db
    path = out / "db.npz"
    if not path.is_file():
        learn_into(path, seed=seed, objects=objects, progress=progress)
    return str(path)


def user_trackers(args: argparse.Namespace) -> tuple[tuple[str, str], ...]:
    """The --tracker plugins as (name, path), each loaded and made once here so that a bad
    one fails before any learning or rendering."""
    plugins = parse_specs(args.tracker, kind="tracker", reserved=PF_TRACKERS + PEER_NAMES)
    if plugins and args.levels is not None:
        raise InputError("--tracker runs in the tracking sweep, not with --levels (a "
                         "detection sweep of the built-in methods)")
    for name, path in plugins:
        make_plugin_tracker(name, path, object_name=args.object, seed=args.seed)
    return plugins


def run(args: argparse.Namespace) -> int:
    plugins = user_trackers(args)
    out = ensure_out_dir(args.out)
    frames = args.frames if args.levels is None or args.frames != 120 else 4
    cfg = SweepConfig(object=args.object, frames=frames, to=args.to,
                            motion=args.motion, trackers=args.trackers, seed=args.seed,
                            quality=args.quality,
                            hold=args.hold if args.levels is None else None,
                            plugins=plugins)
    db = ensure_database(args.db, out, (args.object,), args.seed, not args.no_progress)
    if args.levels is not None:
        doc = run_levels(cfg, args.levels, str(out), db, frames_per_level=frames,
                         workers=args.workers, executor=args.executor,
                         progress=not args.no_progress)
        for r in doc["levels"]:
            cells = "  ".join(f"{m}: F {c['f_measure']:.3f}" for m, c in r["counts"].items())
            print(f"light level {r['level']:.3g}: {cells}")
        print(f"wrote {out / 'levels.json'} and {out / 'levels.png'}")
        return 0
    rec = open_recording(args, application_id="pfmf_sweep")
    observer = RerunObserver(rec, log_every=args.log_every) if rec is not None else None
    try:
        doc = run_sweep(cfg, str(out), db, observer=observer, progress=not args.no_progress)
        if observer is not None:
            observer.send_blueprint(objects=[cfg.object])
    finally:
        close_recording(rec)
    atomic_write_text(out / "sweep.md", "# Lighting sweep\n\n" + report.sweep_markdown(doc))
    for name, v in doc["summary"]["trackers"].items():
        print(f"{name:12s} success {v['all']['success_rate']:.3f} AUC {v['all']['auc']:.3f}   "
              f"dark half: success {v['dark_half']['success_rate']:.3f} "
              f"AUC {v['dark_half']['auc']:.3f}")
    print(f"wrote {out / 'sweep.json'}, {out / 'sweep.png'}, {out / 'success.png'}, "
          f"{out / 'sweep.md'}", file=sys.stdout)
    return 0
