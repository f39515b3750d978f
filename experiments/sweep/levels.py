"""Detection at fixed light levels: the sweep's stage rendered at each level, the target
detected by each method and counted (one work item per level, resumable through
``levels.jsonl``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.detector.calibration import calibrated, room_banks
from pfmf.detector.config import preset
from pfmf.detector.detect import detect, select_models
from pfmf.experiments import metrics
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.database_cache import worker_database
from pfmf.experiments.executor.records import RecordWriter, read_records
from pfmf.experiments.sweep.sequence import (
    SweepConfig,
    build_stage,
    lighting_schedule,
    render_sequence,
    stream_seed,
)
from tqdm import tqdm

from pfmf.errors import InputError
from pfmf.fileio import atomic_write_json, file_digest


@dataclass(frozen=True)
class LevelTask:
    """Detection at one fixed light level (one work item)."""

    config: SweepConfig
    """The sweep (object, motion, seed)."""
    level: float
    """Light level (normal lighting scaled by it)."""
    db_path: str
    """Object database (.npz)."""
    frames: int
    """Frames rendered at this level (positions along the path)."""
    database_sha256: str
    """Digest of the database file (``pfmf.fileio.file_digest``), recorded with the counts."""
    methods: tuple[str, ...] = ("proposed", "colour_only")
    """Detection methods scored (the paper's two)."""


def run_level_task(task: LevelTask) -> dict:
    """Render the level's frames, detect the target with each method, count (a worker).
    Each method runs as Table 1 runs it: with the database's calibrated threshold and room
    bank for it when the database holds them."""
    cfg = task.config
    db, cals = worker_database(task.db_path)
    (model,) = select_models(db, [cfg.object])  # an unknown name lists the database's
    rivals = list(db.values())  # the other objects of the database check each detection
    configs = {m: calibrated(preset(m), m, cals) for m in task.methods}
    rooms = {m: room_banks(m, cals).get(cfg.object) for m in task.methods}
    _, lamps, _ = build_stage(cfg.object, quality=cfg.quality)
    lightings, _ = lighting_schedule(lamps, cfg.to, 1, levels=[task.level])
    counts = {m: metrics.Counts() for m in task.methods}
    seq = render_sequence(cfg, stream_seed(cfg.seed, "level", f"{task.level:.6g}"),
                          lightings=lightings, n=task.frames)
    for sf in seq:
        gt = np.zeros((0, 4)) if sf.gt_box is None else np.asarray([sf.gt_box])
        for m in task.methods:
            rng = stream_seed(cfg.seed, "level", f"{task.level:.6g}", m, str(sf.t))
            dets, _ = detect(sf.frame, model, config=configs[m], rng=rng, rivals=rivals,
                             room=rooms[m])
            c, _ = metrics.score_query([d.box_xywh for d in dets], [d.score for d in dets], gt)
            counts[m] = counts[m] + c
    return {"level": float(task.level), "seed": cfg.seed, "object": cfg.object,
            "frames": task.frames, "database_sha256": task.database_sha256,
            "calibrated": sorted(m for m in task.methods if m in cals),
            "counts": {m: c.to_dict() for m, c in counts.items()}}


def run_levels(cfg: SweepConfig, levels: Sequence[float], out_dir: str, db_path: str, *,
               frames_per_level: int = 4, workers: int = 1, executor: str = "local",
               progress: bool = True) -> dict:
    """Detection F per fixed light level; resumable through levels.jsonl; -> levels.json."""
    from pfmf.experiments import plots  # here: matplotlib in this process, not in every worker

    if not levels or any(not (0 <= float(v) <= 4) for v in levels):
        raise InputError(f"--levels must be light levels in [0, 4], got {list(levels)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "levels.jsonl"
    recs, valid = read_records(path, ("level", "seed", "object", "frames", "counts"))
    digest = file_digest(db_path)  # records made with another database are made again

    def key(r):
        return r["level"], r["seed"], r["object"], r["frames"], r.get("database_sha256")

    done = {key(r) for r in recs}
    todo = [LevelTask(cfg, float(v), str(Path(db_path).resolve()), frames_per_level, digest)
            for v in levels
            if (float(v), cfg.seed, cfg.object, frames_per_level, digest) not in done]
    ex = make_executor(executor, workers=workers)
    bar = tqdm(total=len(levels), initial=len(levels) - len(todo), unit="level",
               desc="levels", disable=not progress)
    try:
        with RecordWriter(path, valid) as w:
            for _, rec in ex.map_unordered(run_level_task, todo):
                w.write([rec])
                bar.update(1)
    finally:
        bar.close()
    recs, _ = read_records(path)
    by = {r["level"]: r for r in recs if key(r)[1:] == (cfg.seed, cfg.object,
                                                         frames_per_level, digest)}
    rows = [by[float(v)] for v in sorted(set(float(v) for v in levels), reverse=True)]
    doc = {"object": cfg.object, "seed": cfg.seed, "motion": cfg.motion,
           "frames_per_level": frames_per_level, "database_sha256": digest,
           "calibrated": rows[0]["calibrated"], "levels": rows}
    atomic_write_json(out / "levels.json", doc)
    methods = list(rows[0]["counts"])
    plots.level_figure(out / "levels.png", levels=[r["level"] for r in rows],
                       f_measure={m: [r["counts"][m]["f_measure"] for r in rows]
                                  for m in methods},
                       title=f"detection F against light level ({cfg.object})")
    return doc
