"""``pfmf search`` runs: every episode (object x condition x index, present or absent) as one
task on an executor, one record per episode appended to ``OUT/search_records.jsonl`` as it
finishes (a killed run resumes: episodes already there are not redone), then
``search.json``, ``search.md`` and a top-down map per episode in ``OUT/maps/``.

Each episode's random streams (room, start pose, sensor noise, detector, policy) derive
from (seed, object, index, present) alone, so results do not depend on the order of the
work or the number of workers.

Per episode: the answer and its tick, success (``search.stage``), SPL (success x shortest
path / max(shortest, taken); the shortest path on the free-floor grid from the start to the
nearest cell that sees the object within 2 m), ticks and simulated seconds to the stop,
false stop (a stop on a box that is not a success), correct "not here" (absent episodes),
and the detector's single-frame result on the room's scene-set viewpoint (true and false
positives, misses at IoU >= 0.5), so the value of looking again is one line of the table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from pfmf.experiments import metrics
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.records import RecordWriter, check_run_file, read_records
from pfmf.experiments.search.detectors import SearchDetector
from pfmf.experiments.search.maps import map_png
from pfmf.experiments.search.policy import make_policy
from pfmf.experiments.search.stage import (
    SUCCESS_IOU,
    RoomSynthesiser,
    SearchEpisode,
    SearchStage,
    draw_start,
    episode_stream,
)
from pfmf.experiments.sweep.sequence import gt_box
from pfmf.sim import lighting as sim_lighting
from pfmf.sim.rig import SensorRig
from pfmf.sim.world import build_world

from pfmf.errors import InputError
from pfmf.fileio import atomic_write_bytes, atomic_write_json, atomic_write_text

RECORDS = "search_records.jsonl"
REQUIRED = ("object", "condition", "index", "present", "success")


@dataclass(frozen=True)
class EpisodeTask:
    """One episode (what a worker receives)."""

    seed: int
    object: str
    condition: str
    index: int
    present: bool
    detector: str
    policy: str
    db_path: str
    ticks: int
    tick_s: float
    quality: str
    out_dir: str

    @property
    def key(self) -> tuple:
        return (self.object, self.condition, self.index, self.present)

    @property
    def tag(self) -> str:
        return (f"{self.object}_{self.condition}_{'p' if self.present else 'a'}"
                f"{self.index:02d}")


_SYNTH: list = []


def _synthesiser() -> RoomSynthesiser:
    if not _SYNTH:
        _SYNTH.append(RoomSynthesiser())
    return _SYNTH[0]


def single_frame(stage: SearchStage, condition: str, detector, obj: str, rng) -> dict:
    """The detector on one frame of the room from its scene-set viewpoint, as Table 1
    sees it: tp, fp, fn of ``obj`` at IoU >= 0.5."""
    spec = stage.spec
    world = build_world(stage.desc, rig=stage.sensor.config, T_world_rig=spec.view.T_world_rig,
                        quality="fast")
    sim_lighting.apply(world.model, spec.lighting_of(condition))
    with SensorRig(world) as rig:
        frame = rig.capture(rng)
    gt = gt_box(frame.segmentation, stage.instance) if stage.instance else None
    dets = detector.detect(frame, obj, rng)
    tp = fp = 0
    matched = False
    for box, _ in dets:
        if gt is not None and not matched and metrics.iou(box, gt) >= SUCCESS_IOU:
            tp, matched = tp + 1, True
        else:
            fp += 1
    return {"tp": tp, "fp": fp, "fn": int(gt is not None and not matched)}


def run_episode(task: EpisodeTask, *, on_tick: Callable | None = None) -> dict:
    """Run one episode -> its record (``on_tick(k, frame, row, policy, episode)`` sees
    every tick, for recordings)."""
    spec = _synthesiser().spec(task.seed, task.object, task.index, task.present)
    stage = SearchStage(spec, task.object, quality=task.quality, tick_s=task.tick_s)
    names = (task.object, task.index, "present" if task.present else "absent")
    detector = SearchDetector(task.detector, task.db_path, seed=task.seed)
    try:
        start = draw_start(stage, episode_stream(task.seed, "start", *names))
        noise = int(episode_stream(task.seed, "noise", task.condition, *names).integers(2 ** 62))
        ep = SearchEpisode(stage, task.condition, ticks=task.ticks, noise_seed=noise)
        ep.reset(start)
        goals = stage.goal_cells()
        _, shortest = stage.floor.path(stage.floor.cell_of(start[:2]), goals)
        rng = episode_stream(task.seed, "policy", task.condition, *names)
        policy = make_policy(task.policy, stage, detector, task.object, rng=rng,
                             seed=task.seed, ticks=task.ticks)
        frame, obs = ep.observe()
        info = _info(ep, task.object)
        policy.reset(info)
        answer, box, judged, rows = None, None, None, []
        for k in range(task.ticks):
            if k:
                frame, obs = ep.observe()
                info = _info(ep, task.object)
            a = policy.act(obs, info)
            b = stage.world.base_state()
            row = {"tick": k, "mode": getattr(policy, "mode", ""), "x": b.x_m, "y": b.y_m,
                   "detections": len(getattr(policy, "detections", []) or [])}
            rows.append(row)
            if on_tick is not None:
                on_tick(k, frame, row, policy, ep)
            if a["stop"] == 1:
                answer, box = "here", [float(v) for v in a["box"]]
                judged = ep.judge(box)
                break
            if a["stop"] == 2:
                answer = "not_here"
                break
            ep.step(a["velocity"])
        sf = single_frame(stage, task.condition, detector, task.object,
                          episode_stream(task.seed, "single", task.condition, *names))
    finally:
        stage.close()
    success = bool(judged and judged["success"])
    ticks_used = ep.tick
    spl = None if (shortest == math.inf or not task.present) else spl_of(
        success, shortest, ep.path_m)
    centre = stage.object_centre()
    rec = {**{k: v for k, v in asdict(task).items() if k not in ("db_path", "out_dir")},
           "targets": [t.name for t in spec.targets],
           "answer": answer, "box": box, "success": success,
           "false_stop": bool(answer == "here" and not success),
           "correct_not_here": bool(not task.present and answer == "not_here"),
           "ticks_to_stop": ticks_used, "sim_s": round(ticks_used * task.tick_s, 6),
           "path_m": float(ep.path_m), "shortest_m": None if shortest == math.inf
           else float(shortest), "spl": spl, "blocked_ticks": ep.blocked,
           "judged": judged, "single_frame": sf, "start": list(start),
           "object_xy": None if centre is None else [float(centre[0]), float(centre[1])],
           "path": [[round(x, 4), round(y, 4)] for x, y in ep.path],
           "modes": [r["mode"] for r in rows]}
    if task.out_dir:
        atomic_write_bytes(Path(task.out_dir) / "maps" / f"{task.tag}.png",
                           map_png(stage.floor, rec, goals=goals))
    return rec


def spl_of(success: bool, shortest_m: float, taken_m: float) -> float:
    """Success weighted by path length: ``success x shortest / max(shortest, taken)``
    (1 for a success from a start that already sees the object)."""
    if not success:
        return 0.0
    return 1.0 if shortest_m <= 0 else float(shortest_m / max(shortest_m, taken_m))


def _info(ep: SearchEpisode, obj: str) -> dict:
    f = ep.frame
    return {"object": obj, "tick": ep.tick, "time_s": ep.time, "K": f.K.copy(),
            "T_world_ccd": f.T_world_ccd.copy(), "floor": ep.stage.floor, "frame": f}


# --- the whole run -------------------------------------------------------------------------

def plan(objects: Sequence[str], conditions: Sequence[str], episodes: int, absent: int,
         **common) -> list[EpisodeTask]:
    """Every episode: per object and condition ``episodes`` with the object present, then
    ``absent`` without it; episode by episode across objects and conditions, so a run
    stopped early has covered them alike."""
    tasks = []
    for k in range(max(episodes, absent)):
        for present in (True, False):
            if k >= (episodes if present else absent):
                continue
            for obj in objects:
                for cond in conditions:
                    tasks.append(EpisodeTask(object=obj, condition=cond, index=k,
                                             present=present, **common))
    return tasks


def _key(rec: dict) -> tuple:
    return (rec["object"], rec["condition"], int(rec["index"]), bool(rec["present"]))


def run_search(objects: Sequence[str], conditions: Sequence[str], *, episodes: int,
               absent: int, out: Path, seed: int, detector: str, policy: str, db_path: str,
               ticks: int, tick_s: float, quality: str = "fast", workers: int = 1,
               executor: str = "local", address: str | None = None, log=print,
               runner: Callable = run_episode) -> dict:
    """Run (or resume) the episodes and write search.json and search.md."""
    if episodes < 0 or absent < 0 or episodes + absent < 1:
        raise InputError(f"--episodes {episodes} and --absent {absent}: give at least one "
                         "episode (both >= 0)")
    common = dict(seed=int(seed), detector=detector, policy=policy, db_path=str(db_path),
                  ticks=int(ticks), tick_s=float(tick_s), quality=quality, out_dir=str(out))
    run = {k: v for k, v in common.items() if k not in ("db_path", "out_dir")}
    check_run_file(out, run)
    tasks = plan(objects, conditions, episodes, absent, **common)
    path = out / RECORDS
    done, valid = read_records(path, required=REQUIRED)
    have = {_key(r) for r in done}
    todo = [t for t in tasks if t.key not in have]
    ex = make_executor(executor, workers=workers, address=address)
    with RecordWriter(path, valid) as writer:
        for _, rec in ex.map_unordered(runner, todo):
            writer.write([rec])
            done.append(rec)
            log(f"{rec['object']:14s} {rec['condition']:16s} "
                f"{'present' if rec['present'] else 'absent '} {rec['index']:2d}: "
                f"{rec['answer'] or 'time limit'}, success {rec['success']}, "
                f"{rec['ticks_to_stop']} ticks")
    want = {t.key for t in tasks}
    records = sorted((r for r in done if _key(r) in want), key=_key)
    doc = {**run, "objects": list(objects), "conditions": list(conditions),
           "episodes": episodes, "absent": absent, **summarise(records, conditions, objects),
           "records": [{k: v for k, v in r.items() if k not in ("path", "modes")}
                       for r in records]}
    atomic_write_json(out / "search.json", doc)
    atomic_write_text(out / "search.md", search_markdown(doc))
    return doc


def _mean(values) -> float | None:
    v = [float(x) for x in values if x is not None]
    return float(np.mean(v)) if v else None


def figures(records: Sequence[dict]) -> dict:
    """The figures of a group of episodes (see the module docstring)."""
    pres = [r for r in records if r["present"]]
    absn = [r for r in records if not r["present"]]
    stops = [r for r in pres if r["answer"] == "here"]
    tp = sum(r["single_frame"]["tp"] for r in records)
    fp = sum(r["single_frame"]["fp"] for r in records)
    fn = sum(r["single_frame"]["fn"] for r in records)
    return {
        "episodes": len(pres), "absent_episodes": len(absn),
        "success": _mean(r["success"] for r in pres),
        "spl": _mean(r["spl"] if r["spl"] is not None else 0.0 for r in pres),
        "ticks_to_stop": _mean(r["ticks_to_stop"] for r in stops),
        "sim_s_to_stop": _mean(r["sim_s"] for r in stops),
        "false_stops": sum(r["false_stop"] for r in records),
        "false_stop_rate": _mean(r["false_stop"] for r in records),
        "time_limit": sum(r["answer"] is None for r in records),
        "correct_not_here": _mean(r["correct_not_here"] for r in absn),
        "single_frame_f": (2 * tp / (2 * tp + fp + fn)) if (tp + fp + fn) else None,
        "single_frame": {"tp": tp, "fp": fp, "fn": fn},
    }


def summarise(records: Sequence[dict], conditions, objects) -> dict:
    """Figures per condition, per condition and object, and over everything."""
    by_cond = {c: figures([r for r in records if r["condition"] == c]) for c in conditions}
    by_obj = {c: {o: figures([r for r in records if r["condition"] == c and r["object"] == o])
                  for o in objects} for c in conditions}
    return {"overall": figures(records), "by_condition": by_cond, "by_object": by_obj}


def _f(v, fmt="{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def search_markdown(doc: dict) -> str:
    """Per condition (and per condition and object): the figures as tables."""
    head = ("| {} | episodes | success | SPL | ticks to stop | sim s to stop | false stops "
            "| time limit | absent | correct not here | single-frame F |")
    sep = "|---|---|---|---|---|---|---|---|---|---|---|"

    def line(name, f):
        return (f"| {name} | {f['episodes']} | {_f(f['success'])} | {_f(f['spl'])} | "
                f"{_f(f['ticks_to_stop'], '{:.1f}')} | {_f(f['sim_s_to_stop'], '{:.1f}')} | "
                f"{f['false_stops']} | {f['time_limit']} | {f['absent_episodes']} | "
                f"{_f(f['correct_not_here'])} | {_f(f['single_frame_f'])} |")

    lines = [f"# Object search: detector {doc['detector']}, policy {doc['policy']}", "",
             f"Seed {doc['seed']}; {doc['episodes']} episode(s) with the object and "
             f"{doc['absent']} without it per object and condition; at most {doc['ticks']} "
             f"ticks of {doc['tick_s']} s. Success: stop box IoU >= 0.5 with the true box, "
             "object within 2 m and visible. SPL: success x shortest / max(shortest, taken) "
             "on the free-floor grid. False stops count over all episodes; single-frame F: "
             "the detector on the room's scene-set viewpoint, one frame.", "",
             head.format("condition"), sep]
    for c, f in doc["by_condition"].items():
        lines.append(line(c, f))
    lines.append(line("**all**", doc["overall"]))
    for c, objs in doc["by_object"].items():
        lines += ["", f"## {c}", "", head.format("object"), sep]
        lines += [line(o, f) for o, f in objs.items() if f["episodes"] or f["absent_episodes"]]
    return "\n".join(lines) + "\n"

