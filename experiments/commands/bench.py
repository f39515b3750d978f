"""``pfmf bench --out FILE.json``: costs side by side (medians), growth, memory, the loop."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pfmf.experiments import bench, plots
from pfmf.experiments.executor.records import ensure_out_dir

from pfmf.errors import InputError
from pfmf.fileio import atomic_write_json, atomic_write_text

HELP = ("benchmarks: rig frame vs bare renders, features batched vs a loop, detection, "
        "tracking vs MIL/CamShift, Table-1 throughput, growth, memory soak, the closed-loop "
        "tick vs capture + tracker step and its ticks per second")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="FILE.json", help="bench results")
    parser.add_argument("--object", default="coffee_mug", help="target object of the frames")
    parser.add_argument("--repeats", type=int, default=7, help="repeats per figure (default 7)")
    parser.add_argument("--soak-frames", type=int, default=200,
                        help="frames of the memory soak (default 200; 0 = none)")
    parser.add_argument("--ticks", type=int, default=80,
                        help="closed-loop ticks: rounds of the tick figure and the episode "
                             "timed for ticks per second (default 80: the whole carry)")
    parser.add_argument("--db", default=None, metavar="DB.npz",
                        help="take the model from this database (default: built from renders)")


def run(args: argparse.Namespace) -> int:
    if args.repeats < 1 or args.soak_frames < 0 or args.ticks < 2:
        raise InputError("--repeats must be >= 1, --soak-frames >= 0 and --ticks >= 2")
    out = Path(args.out)
    ensure_out_dir(out.parent if str(out.parent) else ".")
    cfg = bench.BenchConfig(object=args.object, repeats=args.repeats,
                            soak_frames=args.soak_frames, db_path=args.db, seed=args.seed,
                            ticks=args.ticks)
    doc = bench.run_bench(cfg, progress=lambda s: print(f"bench: {s}", file=sys.stderr,
                                                        flush=True))
    atomic_write_json(out, doc)
    md = bench.table(doc)
    atomic_write_text(out.with_suffix(".md"), md)
    plots.bench_growth(out.with_suffix(".png"), doc["growth"])
    m = doc["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
          f"OpenCV {m['opencv']}, MuJoCo {m['mujoco']}\n")
    print(md)
    print(f"wrote {out}, {out.with_suffix('.md')}, {out.with_suffix('.png')}")
    return 0
