"""``pfmf scenes``: synthesise a scene set — N random placements, each settled by physics and
rendered in the three conditions — with ground truth, a COCO export and resume.

Layout: ``OUT/<condition>/<NNN>/`` with the rig frame files, ``gt.json``, ``spec.json`` and
the ``.complete`` marker written last; ``OUT/index.json`` and ``OUT/annotations.json``.
A scene is redone unless its directories are complete in every condition, so an
interrupted run is finished by running the same command again.
"""

from __future__ import annotations

import argparse
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from pfmf.errors import InputError, UnknownNameError

HELP = "synthesise N scenes x 3 conditions (normal, different_colour, dark) with ground truth"

INDEX_VERSION = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--count", type=int, required=True, help="number of scenes (placements)")
    p.add_argument("--out", required=True, help="output directory of the scene set")
    p.add_argument("--quality", default="fast", help="render preset: fast (default) or quality")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--objects", default=None,
                   help="comma-separated catalogue objects to draw from (default: all 18)")
    p.add_argument("--viewpoints", default=None,
                   help="comma-separated base viewpoints to draw from (default: all 20)")
    p.add_argument("--conditions", default=None,
                   help="comma-separated conditions to render (default: all three)")
    p.add_argument("--sheets", metavar="DIR", default=None,
                   help="also write contact sheets DIR/scenes_<condition>.png of the first "
                        "12 scenes with their ground-truth boxes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _names(text: str | None, valid: tuple[str, ...], kind: str) -> tuple[str, ...]:
    if text is None:
        return valid
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise InputError(f"--{kind}s is empty; valid {kind}s: {', '.join(valid)}")
    for n in names:
        if n not in valid:
            raise UnknownNameError(kind, n, valid)
    return tuple(n for n in valid if n in names)


class SceneSetWriter:
    """Everything one process needs to synthesise and write scenes of one set."""

    def __init__(self, out: str, seed: int, quality: str, objects: tuple[str, ...],
                 viewpoints: tuple[str, ...], conditions: tuple[str, ...]):
        import pfmf.sim.gl  # noqa: F401  (offscreen backend before MuJoCo renders)
        from pfmf.scenes.catalogue import get_object
        from pfmf.scenes.placement import CameraView
        from pfmf.scenes.room import living_room, supports_of
        from pfmf.scenes.viewpoints import get_viewpoint
        from pfmf.sim.physics import DropSettler
        from pfmf.sim.rig import RigConfig, T_rig_cam, camera_K, camera_size

        self.out, self.seed, self.quality = Path(out), int(seed), quality
        self.conditions = conditions
        self.rig = RigConfig()
        self.room = living_room()
        self.supports = supports_of(self.room)
        self.objects = {n: get_object(n) for n in objects}
        self.sizes = {n: o.size_m for n, o in self.objects.items()}
        K = camera_K(self.rig, "ccd_left")
        w, h = camera_size(self.rig, "ccd_left")
        T_rc = T_rig_cam(self.rig, "ccd_left")
        vps = [get_viewpoint(n) for n in viewpoints]
        self.views = [(v.name, CameraView(K, w, h, v.T_world_rig @ T_rc)) for v in vps]
        self.settler = DropSettler(self.room, self.rig, objects=self.objects,
                                   viewpoints={v.name: v.T_world_rig for v in vps})

    def write_scene(self, index: int) -> dict:
        """Synthesise, render and write scene ``index``; returns seconds spent in
        ``physics``, ``render`` and ``write``."""
        from pfmf.scenes.groundtruth import scene_objects
        from pfmf.scenes.spec import SceneSpec
        from pfmf.scenes.synthesis import COMPLETE_MARKER, scene_dir, scene_streams, synthesise_spec
        from pfmf.sim import io as sim_io
        from pfmf.sim import lighting
        from pfmf.sim.capture import alone_pixel_counts
        from pfmf.sim.rig import SensorRig
        from pfmf.sim.world import build_world

        from pfmf.fileio import atomic_write_json, atomic_write_text

        t0 = time.perf_counter()
        spec, attempts = synthesise_spec(
            self.seed, index, settle=self.settler, viewpoints=self.views,
            supports=self.supports, sizes=self.sizes, lamps=self.room.lamps)
        spec = SceneSpec.from_dict(spec.to_dict())  # render exactly what the file holds
        t1 = time.perf_counter()
        world = build_world(spec.world_desc(self.objects, self.room), rig=self.rig, T_world_rig=spec.view.T_world_rig,
                            quality=self.quality)
        _, _, rng_noise = scene_streams(self.seed, index)
        t_write = 0.0
        spec_text = _json(spec.to_dict())
        with SensorRig(world, self.rig) as sensor:
            alone = alone_pixel_counts(world, sensor.render_depth)
            for condition in self.conditions:
                lighting.apply(world.model, spec.lighting_of(condition))
                frame = sensor.capture(rng_noise)
                objects = scene_objects(frame.segmentation, world.instances, alone)
                tb = time.perf_counter()
                d = scene_dir(self.out, condition, index)
                if d.exists():
                    shutil.rmtree(d)  # incomplete: redo from scratch
                sim_io.write_frame(d, frame, world)
                atomic_write_text(d / "spec.json", spec_text)
                atomic_write_json(d / "gt.json", {
                    "scene": index, "seed": self.seed, "condition": condition,
                    "viewpoint": spec.viewpoint, "objects": objects})
                atomic_write_text(d / COMPLETE_MARKER, f"{index}\n")
                t_write += time.perf_counter() - tb
        total = time.perf_counter() - t0
        # rendering: compiling the world, the renderers, the alone counts and the captures
        return {"index": index, "attempts": attempts, "physics": t1 - t0,
                "render": total - (t1 - t0) - t_write, "write": t_write}


def _json(obj) -> str:
    from pfmf.fileio import to_json

    return to_json(obj)


def _work_chunk(settings: dict, indices: list[int]) -> list[dict]:
    writer = SceneSetWriter(**settings)
    return [writer.write_scene(i) for i in indices]


def _check_existing(out: Path, header: dict) -> None:
    from pfmf.fileio import read_json

    path = out / "index.json"
    if not path.exists():
        return
    old = read_json(path, required=("seed", "quality", "objects", "viewpoints"))
    for key in ("seed", "quality", "objects", "viewpoints"):
        if old[key] != header[key]:
            raise InputError(f"{out} holds a scene set made with {key}={old[key]!r}, not "
                             f"{header[key]!r}; use another --out or the same options")


def run(args: argparse.Namespace) -> int:
    from pfmf.scenes.catalogue import OBJECT_NAMES
    from pfmf.scenes.conditions import CONDITIONS
    from pfmf.scenes.synthesis import is_complete, scene_dir
    from pfmf.scenes.viewpoints import VIEWPOINT_NAMES
    from pfmf.sim.world import quality_preset

    if args.count < 1:
        raise InputError(f"--count must be >= 1 (scenes per condition), got {args.count}")
    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    quality_preset(args.quality)
    objects = _names(args.objects, OBJECT_NAMES, "object")
    viewpoints = _names(args.viewpoints, VIEWPOINT_NAMES, "viewpoint")
    conditions = _names(args.conditions, CONDITIONS, "condition")
    out = Path(args.out)
    header = {"version": INDEX_VERSION, "seed": args.seed, "quality": args.quality,
              "objects": list(objects), "viewpoints": list(viewpoints)}
    _check_existing(out, header)
    from pfmf.fileio import atomic_write_json

    # the header goes first, so an interrupted set cannot be resumed with other options
    if not (out / "index.json").exists():
        atomic_write_json(out / "index.json", {**header, "complete": False})
    pending = [i for i in range(args.count)
               if not all(is_complete(scene_dir(out, c, i)) for c in conditions)]
    settings = dict(out=str(out), seed=args.seed, quality=args.quality, objects=objects,
                    viewpoints=viewpoints, conditions=conditions)
    stats = _run_pending(pending, settings, args.workers, not args.no_progress)
    index = write_set_files(out, header, args.count, conditions)
    if args.sheets:
        for c in conditions:
            write_contact_sheet(out, c, Path(args.sheets) / f"scenes_{c}.png",
                                indices=range(min(12, args.count)))
    n = len(stats)
    if n:
        tot = {k: sum(s[k] for s in stats) for k in ("physics", "render", "write")}
        per = sum(tot.values()) / n
        print(f"pfmf scenes: wrote {n} scene(s) x {len(conditions)} condition(s) to {out} "
              f"({per:.2f} s per scene: physics {tot['physics'] / n:.2f}, render "
              f"{tot['render'] / n:.2f}, write {tot['write'] / n:.2f}); "
              f"{len(index['scenes']) - n} already complete")
    else:
        print(f"pfmf scenes: all {args.count} scene(s) in {out} already complete")
    return 0


def _run_pending(pending: list[int], settings: dict, workers: int, progress: bool) -> list[dict]:
    from tqdm import tqdm

    stats: list[dict] = []
    bar = tqdm(total=len(pending), unit="scene", desc="scenes", disable=not progress)
    try:
        if workers == 1 or len(pending) <= 1:
            writer = SceneSetWriter(**settings) if pending else None
            for i in pending:
                stats.append(writer.write_scene(i))
                bar.update(1)
        else:
            # small chunks: each worker builds its catalogue once per chunk
            size = max(1, min(8, len(pending) // (workers * 3)))
            chunks = [pending[k:k + size] for k in range(0, len(pending), size)]
            with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
                futures = [ex.submit(_work_chunk, settings, c) for c in chunks]
                for f in as_completed(futures):
                    res = f.result()
                    stats.extend(res)
                    bar.update(len(res))
    finally:
        bar.close()
    return stats


def write_set_files(out: Path, header: dict, count: int, conditions: tuple[str, ...]) -> dict:
    """Write ``index.json`` and ``annotations.json`` from the complete scene directories."""
    from pfmf.scenes.catalogue import OBJECT_NAMES
    from pfmf.scenes.groundtruth import coco_export, rle_encode
    from pfmf.scenes.synthesis import scene_dir

    from pfmf.fileio import atomic_write_json, read_json, read_png

    scenes, coco_in = [], []
    for i in range(count):
        dirs = {c: scene_dir(out, c, i) for c in conditions}
        spec = read_json(dirs[conditions[0]] / "spec.json", required=("viewpoint", "targets"))
        scenes.append({"index": i, "viewpoint": spec["viewpoint"],
                       "objects": [t["name"] for t in spec["targets"]],
                       "dirs": {c: os.path.relpath(d, out) for c, d in dirs.items()}})
        for c, d in dirs.items():
            gt = read_json(d / "gt.json", required=("objects",))
            seg = read_png(d / "segmentation.png")
            coco_in.append({"file_name": os.path.relpath(d / "colour.png", out),
                            "width": seg.shape[1], "height": seg.shape[0], "condition": c,
                            "index": i, "objects": gt["objects"],
                            "masks": {o["instance"]: rle_encode(seg == o["instance"])
                                      for o in gt["objects"] if o["visible_pixels"] > 0}})
    index = {**header, "complete": True, "count": count, "conditions": list(conditions),
             "scenes": scenes}
    atomic_write_json(out / "annotations.json", coco_export(coco_in, OBJECT_NAMES), indent=None)
    atomic_write_json(out / "index.json", index)
    return index


def write_contact_sheet(out: Path, condition: str, path: Path, *, indices, columns: int = 4,
                        tile: tuple[int, int] = (192, 144)) -> Path:
    """A PNG grid of the colour images of ``indices`` in ``condition`` with each target's
    ground-truth box (green; red when ``difficult``) and name."""
    import cv2
    import numpy as np
    from pfmf.scenes.synthesis import scene_dir

    from pfmf.fileio import atomic_write_png, read_json, read_png

    tiles = []
    for i in indices:
        d = scene_dir(out, condition, i)
        img = read_png(d / "colour.png", channels=3).copy()
        gt = read_json(d / "gt.json", required=("objects",))
        for o in gt["objects"]:
            x, y, w, h = o["box"]
            if w <= 0:
                continue
            col = (40, 40, 255) if o["difficult"] else (60, 255, 60)
            cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), col, 2)
            cv2.putText(img, o["name"], (x, max(12, y - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                        col, 1, cv2.LINE_AA)
        cv2.putText(img, f"{i:03d} {gt.get('viewpoint', '')}", (6, 18),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(cv2.resize(img, tile, interpolation=cv2.INTER_AREA))
    if not tiles:
        raise InputError(f"no scenes to put on a contact sheet in {out}/{condition}")
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[k:k + columns]) for k in range(0, len(tiles), columns)]
    return atomic_write_png(path, np.vstack(rows))
