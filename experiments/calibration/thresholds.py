"""The calibration step of the learning phase: per-object score thresholds from scenes
rendered for it (``detector.calibration`` says what is measured and why).

``calibrate_database`` runs Table 1's own protocol (``table1.protocol``, resumable, same
per-query seeds and rival checks) on a normal-light scene set, then stores one
``Calibration`` per method in the database:

1. ``candidates/``: the database's models as learnt (a copy without any calibration, so
   the scores are the raw ones and a rerun resumes), every candidate kept down to
   ``room_banks.ROOM_MIN_SCORE``, with what the room check needs recorded beside them; its
   detections of absent objects on the room make each object's room bank
   (``detector.room``, ``calibration.room_banks``);
2. ``room_check/``: the same queries as they come out with the room check in place (a copy
   holding the banks and no thresholds), each scene's own windows left out of the banks,
   so a calibration scene meets the check as a test scene does; the thresholds are the
   quantile of these null scores. Only the check is run again on the first run's records
   (``room_banks.replay_room_check``): the records are those of a second full run, bit for
   bit, in a fraction of its time.

``prepare_calibration`` renders that scene set first (``scene_set.write_scene_set``, as
``pfmf scenes --conditions normal`` does)
with the seed ``calibration_seed(learning seed)``: scene seeds from ``CALIBRATION_SEED_BASE``
on are the calibration's, so a test set made with an ordinary seed never shares a scene
with it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path

from pfmf.detector.calibration import (
    Calibration,
    calibrate,
    check_quantile,
    load_calibrations,
    save_calibrations,
)
from pfmf.detector.config import METHOD_ALIASES, PRESETS, preset
from pfmf.detector.database import load_database, save_database
from pfmf.experiments.calibration.room_banks import (
    ROOM_MIN_SCORE,
    collect_room_banks,
    replay_room_check,
)
from pfmf.experiments.executor.records import (
    RecordWriter,
    ensure_out_dir,
    read_records,
)
from pfmf.experiments.scene_set import write_scene_set
from pfmf.experiments.table1.protocol import (
    RECORD_FIELDS,
    Table1Run,
    run_scene_task,
    run_table1,
)
from pfmf.experiments.table1.scenes import list_scenes, load_ground_truth
from pfmf.experiments.table1.scoring import MAIN_METHODS
from pfmf.scenes.conditions import CONDITIONS
from pfmf.scenes.synthesis import COMPLETE_MARKER

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import file_digest, read_json

#: scene-set seeds from this one on are drawn by calibrations (calibration_seed)
CALIBRATION_SEED_BASE = 1_000_000
#: calibration scenes ``pfmf learn`` renders by default (count)
DEFAULT_SCENES = 40
#: quantile of the null scores taken as an object's threshold (fraction)
DEFAULT_QUANTILE = 0.9
#: other lights the calibration scenes are rendered in for the room banks (conditions)
DEFAULT_ROOM_LIGHTS = ("different_colour", "dark")


def calibration_seed(learning_seed: int) -> int:
    """The scene-set seed of the calibration made with a learning seed."""
    return CALIBRATION_SEED_BASE + int(learning_seed)


def work_dir_for(db_path: str | Path) -> Path:
    """Where the calibration of database ``DB.npz`` keeps its scenes and run
    (``DB.calibration/``)."""
    p = Path(db_path)
    return p.with_name(p.stem + ".calibration")


def render_scenes(out: Path, *, count: int, seed: int, workers: int, progress: bool,
                  conditions: Sequence[str] = ("normal",)) -> Path:
    """A scene set of ``count`` scenes in ``conditions`` (``scene_set.write_scene_set``, as
    ``pfmf scenes`` writes it; resumes)."""
    result = write_scene_set(out, count=count, seed=seed, quality="fast", workers=workers,
                             conditions=conditions, progress=progress)
    print(f"pfmf scenes: {result.summary()}")
    return out


def calibrate_database(db_path: str | Path, scenes_dir: str | Path, *, methods: Sequence[str],
                       work_dir: str | Path, quantile: float = DEFAULT_QUANTILE,
                       seed: int = 0, workers: int = 1, progress: bool = True,
                       room_scenes: str | Path | None = None) -> dict[str, Calibration]:
    """Calibrate ``methods`` on the normal-light scenes of ``scenes_dir`` and store the
    thresholds and room banks in ``db_path`` -> method -> Calibration. The runs' records
    stay in ``work_dir`` (a rerun resumes them). ``room_scenes``: a scene set of the same
    layouts under other lights (the same seed), whose candidates add to the room banks
    (run in ``work_dir/room_candidates``); the thresholds stay those of normal light."""
    methods = list(dict.fromkeys(METHOD_ALIASES.get(m, m) for m in methods))
    if not methods:
        raise InputError("no methods to calibrate; valid methods: " + ", ".join(PRESETS))
    check_quantile(quantile)
    work = ensure_out_dir(work_dir, flag="calibration directory")
    refs = [s for s in list_scenes(scenes_dir) if s.condition == "normal"]
    if not refs:
        raise InputError(f"{scenes_dir}: no normal-light scenes to calibrate on (make them "
                         "with pfmf scenes --conditions normal)")
    models = load_database(db_path)
    plain = save_database(work / "models.npz", models)  # the same bytes every time: resumable
    main = tuple(m for m in methods if m in MAIN_METHODS)
    others = tuple(m for m in methods if m not in MAIN_METHODS)
    keep = {(s.condition, s.scene) for s in refs}
    present = {(s.condition, s.scene): set(load_ground_truth(s)) for s in refs}

    def run(name: str, db: Path, scenes=scenes_dir, keep=keep, **options) -> list[dict]:
        _drop_stale_run(work / name, db, need=("weights",) if options.get("check_inputs")
                        else ())
        run_table1(Table1Run(scenes_dir=str(scenes), out_dir=str(work / name),
                             db_path=str(db), methods=main or MAIN_METHODS[:1],
                             ablations=others, seed=seed, workers=workers, progress=progress),
                   runner=partial(run_scene_task, **options))
        records, _ = read_records(work / name / "detections.jsonl", RECORD_FIELDS)
        return [r for r in records if (r["condition"], r["scene"]) in keep]

    candidates = run("candidates", plain, min_score=ROOM_MIN_SCORE, check_inputs=True)
    bank_refs = list(refs)
    if room_scenes is not None:
        other = [s for s in list_scenes(room_scenes) if s.condition != "normal"]
        candidates += run("room_candidates", plain, scenes=room_scenes,
                          keep={(s.condition, s.scene) for s in other},
                          min_score=ROOM_MIN_SCORE)
        bank_refs += other
    banks = collect_room_banks(candidates, bank_refs, str(plain), methods=methods,
                               objects=list(models), workers=workers, progress=progress)
    staged = [Calibration(method=m, thresholds={}, quantile=quantile, scenes=len(refs),
                          seed=seed, room=banks[m], room_min_score=ROOM_MIN_SCORE)
              for m in methods]
    checked = save_database(work / "models_room.npz", models)
    save_calibrations(checked, staged)  # the same bytes every time: resumable
    records = replay_room_check(candidates, refs, str(checked), workers=workers,
                                progress=progress)
    with RecordWriter(work / "room_check" / "detections.jsonl", 0) as out:  # replaced whole
        out.write(records)
    cals = {m: replace(calibrate(m, records, present, config=preset(m), objects=list(models),
                                 quantile=quantile, seed=seed),
                       room=banks[m], room_min_score=ROOM_MIN_SCORE) for m in methods}
    save_calibrations(db_path, cals.values())
    return cals


def room_lights_arg(text: str) -> tuple[str, ...]:
    """A ``--room-lights`` value: comma-separated conditions, or ``none``."""
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    return () if names == ("none",) else names


def add_room_lights_argument(parser: argparse.ArgumentParser) -> None:
    """``--room-lights C,C`` (``pfmf learn`` and ``pfmf calibrate``)."""
    parser.add_argument("--room-lights", type=room_lights_arg, default=DEFAULT_ROOM_LIGHTS,
                        metavar="C,C",
                        help="other conditions the calibration scenes are also rendered in, "
                             "for the room banks only (default "
                             f"{','.join(DEFAULT_ROOM_LIGHTS)}; none: normal light only)")


def check_room_lights(names: Sequence[str]) -> Sequence[str]:
    """``names`` if each is a scene condition, else UnknownNameError listing them."""
    for c in names:
        if c not in CONDITIONS:
            raise UnknownNameError("condition", c, CONDITIONS)
    return names


def _drop_stale_run(run_dir: Path, db: Path, need: Sequence[str] = ()) -> None:
    """Start a calibration run over when its records were made against another database
    copy (the models were learnt again, or the room banks changed), or lack the record
    fields ``need`` (a run made by code that did not record them): they are the
    calibration's intermediate results, not the user's."""
    meta = run_dir / "run.json"
    why = None
    if meta.is_file() and read_json(meta).get("database_sha256") != file_digest(db):
        why = "was made with another database"
    elif need:
        records, _ = read_records(run_dir / "detections.jsonl")
        if any(f not in r for r in records for f in need):
            why = f"lacks {', '.join(need)} in its records"
    if why:
        print(f"calibration: {run_dir} {why}; starting it over", file=sys.stderr)
        for f in ("run.json", "detections.jsonl"):
            (run_dir / f).unlink(missing_ok=True)


def prepare_calibration(db_path: str | Path, *, methods: Sequence[str], count: int,
                        learning_seed: int, workers: int = 1, progress: bool = True,
                        quantile: float = DEFAULT_QUANTILE,
                        room_lights: Sequence[str] = DEFAULT_ROOM_LIGHTS
                        ) -> dict[str, Calibration]:
    """Render ``count`` calibration scenes beside the database (``DB.calibration/scenes``)
    and calibrate ``methods`` on them (``calibrate_database``). ``room_lights``: other
    conditions (``different_colour``, ``dark``) the same scenes are rendered in as well
    (``DB.calibration/room_scenes``), their candidates added to the room banks only."""
    if count < 1:
        raise InputError(f"calibration scenes must be >= 1, got {count}")
    check_quantile(quantile)  # before anything is rendered
    check_room_lights(room_lights)
    work = work_dir_for(db_path)
    seed = calibration_seed(learning_seed)
    _check_kept_scenes(work / "scenes", count)
    _check_kept_scenes(work / "room_scenes", count)
    print(f"calibration: {count} normal-light scenes (seed {seed}) in {work}", file=sys.stderr)
    scenes = render_scenes(work / "scenes", count=count, seed=seed, workers=workers,
                           progress=progress)
    lights = [c for c in dict.fromkeys(room_lights) if c != "normal"]
    room_scenes = None
    if lights:
        print(f"calibration: the same scenes in {', '.join(lights)} for the room banks",
              file=sys.stderr)
        room_scenes = render_scenes(work / "room_scenes", count=count, seed=seed,
                                    workers=workers, progress=progress,
                                    conditions=lights)
    cals = calibrate_database(db_path, scenes, methods=methods, work_dir=work,
                              quantile=quantile, seed=seed, workers=workers,
                              progress=progress, room_scenes=room_scenes)
    for c in cals.values():
        print(f"calibration: {summary(c, preset(c.method).candidates.min_score)}", file=sys.stderr)
    return cals


def missing_calibrations(db_path: str | Path, methods: Sequence[str]) -> tuple[str, ...]:
    """The ``methods`` the database holds no calibration for (in order)."""
    have = load_calibrations(db_path)
    return tuple(m for m in methods if m not in have)


def ensure_calibrated(db_path: str | Path, *, methods: Sequence[str], count: int,
                      learning_seed: int, workers: int = 1, progress: bool = True
                      ) -> tuple[str, ...]:
    """Calibrate those of ``methods`` the database lacks (``prepare_calibration`` on
    ``count`` scenes; nothing when ``count`` is 0) -> the methods calibrated now. A run
    killed during a calibration finishes it so."""
    missing = missing_calibrations(db_path, methods) if count else ()
    if missing:
        prepare_calibration(db_path, methods=missing, count=count,
                            learning_seed=learning_seed, workers=workers, progress=progress)
    return missing


def _check_kept_scenes(scenes: Path, count: int) -> None:
    """A kept calibration set of more scenes than asked would be used whole: refuse it."""
    for light in sorted(scenes.iterdir()) if scenes.is_dir() else ():
        kept = [d for d in light.iterdir() if (d / COMPLETE_MARKER).is_file()] if (
            light.is_dir()) else []
        if len(kept) > count:
            raise InputError(f"{scenes} holds {len(kept)} calibration scenes, more than the "
                             f"{count} asked for; ask for {len(kept)} or remove the folder")


def summary(cal: Calibration, floor: float) -> str:
    """One line: the method, its objects raised above ``floor`` (its ``min_score``) and
    its room windows."""
    raised = {n: t for n, t in sorted(cal.thresholds.items(), key=lambda kv: -kv[1])
              if t > floor}
    what = ", ".join(f"{n} {t:.3f}" for n, t in raised.items()) or "none raised"
    return (f"{cal.method}: quantile {cal.quantile:g} of the null scores over {cal.scenes} "
            f"scenes; floor {floor:.3f}; raised: {what}; room windows: "
            f"{sum(len(b) for b in cal.room.values())} of {len(cal.room)} objects")
