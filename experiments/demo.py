"""The demo: a small scene set, the database, Table 1 on it, one lighting sweep with peers,
one short closed-loop follow episode, ``DIR/report.md`` with the tables and plots, and
``DIR/demo.rrd``.

Each stage writes into its own folder of DIR and is skipped when its outputs are already
there (so a rerun after an interruption resumes): ``scenes/`` (``pfmf scenes``), ``db.npz``
(``pfmf learn``), ``table1/`` (``pfmf table1``), ``sweep/`` (``pfmf sweep``, recorded into
``demo.rrd``), ``follow/`` (``pfmf follow``: the sweep's target carried while the light
fades to dark, the head driven by the proposed tracker, by MIL and by the oracle bound;
recorded into ``follow/follow.rrd``).
Stages run through the same command-line entry points a user types.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pfmf.experiments import report
from pfmf.experiments.calibration.thresholds import ensure_calibrated, missing_calibrations
from pfmf.experiments.cli import main
from pfmf.experiments.executor.records import ensure_out_dir
from pfmf.experiments.learning import learn_parallel
from pfmf.experiments.table1.scoring import MAIN_METHODS
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.scenes.synthesis import pending_indices

from pfmf.errors import InputError, PfmfError, UnknownNameError
from pfmf.fileio import atomic_write_text


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs (small enough for a few minutes on two cores)."""

    out_dir: str
    """Output directory."""
    seed: int = 0
    """Seed of every stage."""
    scenes_per_condition: int = 3
    """Scenes synthesised (each rendered in the three conditions), count."""
    sweep_object: str = "cereal_box"
    """Target of the lighting sweep (catalogue name)."""
    sweep_frames: int = 60
    """Frames of the lighting sweep, count."""
    workers: int = 2
    """Worker processes for scenes and Table 1, count."""
    calibration_scenes: int = 12
    """Normal-light scenes of the learning phase's calibration step (per-object score
    thresholds; ``pfmf learn`` renders 40), count; 0: none."""
    objects: tuple[str, ...] | None = None
    """Objects learned and queried (None: all 18; the sweep target is added)."""
    follow_ticks: int = 80
    """Control ticks of the follow episode (10 Hz: 8 s, the whole carry), count."""
    follow_heads: tuple[str, ...] = ("proposed", "mil", "oracle")
    """Heads of the follow episode, each its own run (``pfmf follow --trackers``)."""
    log_every: int = 3
    """Every how many sweep frames go into demo.rrd, and follow ticks' images into
    follow/follow.rrd (frames)."""
    progress: bool = True
    """Show progress bars."""


def _call(argv: list[str]) -> None:
    """Run one ``pfmf`` command in this process; a failure stops the demo naming the stage."""
    print(f"\n$ pfmf {' '.join(argv)}", flush=True)
    code = main(argv)
    if code != 0:
        raise InputError(f"demo stage `pfmf {' '.join(argv)}` failed (exit {code})")


def run_demo(cfg: DemoConfig, *, rrd: str | None = None) -> dict:
    """Run every stage (skipping finished ones) and write report.md; -> stage timings."""
    if (cfg.scenes_per_condition < 1 or cfg.sweep_frames < 2 or cfg.workers < 1
            or cfg.calibration_scenes < 0 or cfg.follow_ticks < 2):
        raise InputError("scenes_per_condition and workers must be >= 1, sweep_frames and "
                         "follow_ticks >= 2, and calibration_scenes >= 0")
    objects = None
    if cfg.objects is not None:
        wanted = set(cfg.objects) | {cfg.sweep_object}
        unknown = sorted(wanted - set(OBJECT_NAMES))
        if unknown:
            raise UnknownNameError("object", unknown[0], OBJECT_NAMES)
        objects = tuple(o for o in OBJECT_NAMES if o in wanted)
    only = [] if objects is None else ["--objects", ",".join(objects)]
    out = ensure_out_dir(cfg.out_dir)
    seed = ["--seed", str(cfg.seed)]
    quiet = [] if cfg.progress else ["--no-progress"]
    timings: dict[str, float] = {}

    def stage(name: str, done: bool, argv: list[str]) -> None:
        t0 = time.perf_counter()
        if done:
            print(f"demo: {name}: already done, kept", flush=True)
        else:
            _call(argv)
        timings[name] = time.perf_counter() - t0

    scenes, db = out / "scenes", out / "db.npz"
    stage("scenes", _scenes_done(scenes, cfg.scenes_per_condition),
          ["scenes", "--count", str(cfg.scenes_per_condition), "--out", str(scenes),
           "--workers", str(cfg.workers), *seed, *quiet])
    t0 = time.perf_counter()
    if db.is_file() and not (cfg.calibration_scenes and missing_calibrations(db, MAIN_METHODS)):
        print("demo: learn: already done, kept", flush=True)
    else:
        print(f"\n$ (pfmf learn --out {db} --seed {cfg.seed} --calibration-scenes "
              f"{cfg.calibration_scenes}, on {cfg.workers} workers)", flush=True)
        if not db.is_file():
            learn_parallel(db, seed=cfg.seed, workers=cfg.workers, objects=objects,
                           progress=cfg.progress)
        ensure_calibrated(db, methods=MAIN_METHODS, count=cfg.calibration_scenes,
                          learning_seed=cfg.seed, workers=cfg.workers, progress=cfg.progress)
    timings["learn"] = time.perf_counter() - t0
    stage("table1", (out / "table1" / "table1.json").is_file(),
          ["table1", "--scenes", str(scenes), "--db", str(db), "--out", str(out / "table1"),
           "--workers", str(cfg.workers), *only, *seed, *quiet])
    rrd_path = rrd or str(out / "demo.rrd")
    stage("sweep", (out / "sweep" / "sweep.json").is_file() and Path(rrd_path).is_file(),
          ["sweep", "--object", cfg.sweep_object, "--frames", str(cfg.sweep_frames),
           "--db", str(db), "--out", str(out / "sweep"), "--rrd", rrd_path,
           "--log-every", str(cfg.log_every), *seed, *quiet])
    follow = out / "follow"
    follow_rrd = follow / "follow.rrd"
    stage("follow", (follow / "follow.json").is_file() and follow_rrd.is_file(),
          ["follow", "--object", cfg.sweep_object, "--motion", "carry", "--light",
           "fade_dark", "--ticks", str(cfg.follow_ticks), "--trackers",
           ",".join(cfg.follow_heads), "--db", str(db), "--out", str(follow),
           "--rrd", str(follow_rrd), "--log-every", str(cfg.log_every), *seed, *quiet])
    t0 = time.perf_counter()
    text = report.demo_report(out, timings=timings, rrd=rrd_path,
                              follow_heads=cfg.follow_heads)
    atomic_write_text(out / "report.md", text)
    timings["report"] = time.perf_counter() - t0
    return timings


def _scenes_done(scenes: Path, count: int) -> bool:
    try:
        return scenes.is_dir() and not pending_indices(scenes, count)
    except PfmfError:
        return False


def main_message(out: Path, timings: dict[str, float]) -> str:
    total = sum(timings.values())
    parts = ", ".join(f"{k} {v:.0f} s" for k, v in timings.items())
    return (f"\ndemo finished in {total:.0f} s ({parts}).\n"
            f"  report:     {out / 'report.md'}\n"
            f"  recording:  {out / 'demo.rrd'}   (open with: pfmf view {out / 'demo.rrd'})\n"
            f"  Table 1:    {out / 'table1'}/table1.md, table1.json, pr_<condition>.png\n"
            f"  sweep:      {out / 'sweep'}/sweep.json, sweep.png, success.png\n"
            f"  follow:     {out / 'follow'}/follow.json, follow.md, follow.png, contact.png, "
            f"follow.rrd\n"
            f"  scene set:  {out / 'scenes'}   database: {out / 'db.npz'}")


def print_where(out: Path, timings: dict[str, float]) -> None:
    print(main_message(out, timings), file=sys.stdout, flush=True)
