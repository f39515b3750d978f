"""A scene set: N random placements, each settled by physics and rendered in the lighting
conditions, with ground truth, a COCO export and resume (``pfmf scenes``; the calibration
step of the learning phase renders its scenes with it too).

Layout: ``OUT/<condition>/<NNN>/`` with the rig frame files, ``gt.json``, ``spec.json`` and
the ``.complete`` marker written last; ``OUT/index.json`` and ``OUT/annotations.json``.
A scene is redone unless its directories are complete in every condition, so an
interrupted run is finished by running the same command again.

It renders, hence lives here and not in ``pfmf.scenes`` (which describes scenes and never
renders); it is the experiments' input set, written with their progress bars and pools.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import cv2
import numpy as np
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.scenes.conditions import (
    CONDITIONS,
    training_light_names,
    training_lightings,
)
from pfmf.scenes.groundtruth import coco_export, rle_encode, scene_objects
from pfmf.scenes.placement import CameraView
from pfmf.scenes.room import living_room, supports_of
from pfmf.scenes.spec import SceneSpec
from pfmf.scenes.synthesis import (
    COMPLETE_MARKER,
    is_complete,
    scene_dir,
    scene_streams,
    synthesise_spec,
)
from pfmf.scenes.viewpoints import VIEWPOINT_NAMES, get_viewpoint
from pfmf.sim import io as sim_io
from pfmf.sim import lighting
from pfmf.sim.capture import alone_pixel_counts
from pfmf.sim.drops import DropSettler
from pfmf.sim.rig import RigConfig, SensorRig, T_rig_cam, camera_K, camera_size
from pfmf.sim.world import build_world, quality_preset
from tqdm import tqdm

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import (
    atomic_write_json,
    atomic_write_png,
    atomic_write_text,
    read_json,
    read_png,
    to_json,
)

INDEX_VERSION = 1
TRAINING_LIGHT_STREAM = 7
"""The stream of a scene's training lightings, beside ``scene_streams``' three."""


def _names(names: Sequence[str] | None, valid: tuple[str, ...], kind: str) -> tuple[str, ...]:
    """``names`` (None: all of ``valid``) checked against ``valid``, in ``valid``'s order."""
    if names is None:
        return valid
    names = tuple(names)
    if not names:
        raise InputError(f"--{kind}s is empty; valid {kind}s: {', '.join(valid)}")
    for n in names:
        if n not in valid:
            raise UnknownNameError(kind, n, valid)
    return tuple(n for n in valid if n in names)


class SceneSetWriter:
    """Everything one process needs to synthesise and write scenes of one set."""

    def __init__(self, out: str, seed: int, quality: str, objects: tuple[str, ...],
                 viewpoints: tuple[str, ...], conditions: tuple[str, ...],
                 training_lights: str | None = None):
        self.out, self.seed, self.quality = Path(out), int(seed), quality
        self.conditions = conditions
        self.training_lights = training_lights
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
        spec_text = to_json(spec.to_dict())
        with SensorRig(world, self.rig) as sensor:
            alone = alone_pixel_counts(world, sensor.render_depth)
            for condition, light in self._lightings(index, spec).items():
                lighting.apply(world.model, light)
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


    def _lightings(self, index: int, spec: SceneSpec) -> dict:
        """Name -> lighting scene ``index`` is rendered in: its conditions, or with
        ``training_lights`` that many lightings drawn by ``training_lightings`` under the
        names of ``conditions``."""
        if self.training_lights is None:
            return {c: spec.lighting_of(c) for c in self.conditions}
        rng = np.random.default_rng([self.seed, index, TRAINING_LIGHT_STREAM])
        lights = training_lightings(self.room.lamps, rng, len(self.conditions),
                                    mode=self.training_lights)
        return dict(zip(self.conditions, lights, strict=True))


def _work_chunk(settings: dict, indices: list[int]) -> list[dict]:
    writer = SceneSetWriter(**settings)
    return [writer.write_scene(i) for i in indices]


def _check_existing(out: Path, header: dict) -> None:
    path = out / "index.json"
    if not path.exists():
        return
    old = read_json(path, required=("seed", "quality", "objects", "viewpoints"))
    for key in ("seed", "quality", "objects", "viewpoints"):
        if old[key] != header[key]:
            raise InputError(f"{out} holds a scene set made with {key}={old[key]!r}, not "
                             f"{header[key]!r}; use another --out or the same options")


@dataclass(frozen=True)
class SceneSetResult:
    """What ``write_scene_set`` did."""

    out: Path
    """The scene set's directory."""
    count: int
    """Scenes in the set (count)."""
    conditions: tuple[str, ...]
    """Conditions each scene is rendered in."""
    written: tuple[dict, ...]
    """Per scene written now: seconds spent in ``physics``, ``render`` and ``write``."""
    index: dict
    """The set's ``index.json``."""

    def summary(self) -> str:
        """One line: scenes written now, seconds per scene by stage, scenes kept."""
        n = len(self.written)
        if not n:
            return f"all {self.count} scene(s) in {self.out} already complete"
        tot = {k: sum(s[k] for s in self.written) for k in ("physics", "render", "write")}
        per = sum(tot.values()) / n
        return (f"wrote {n} scene(s) x {len(self.conditions)} condition(s) to {self.out} "
                f"({per:.2f} s per scene: physics {tot['physics'] / n:.2f}, render "
                f"{tot['render'] / n:.2f}, write {tot['write'] / n:.2f}); "
                f"{len(self.index['scenes']) - n} already complete")


def write_scene_set(out: str | os.PathLike, *, count: int, seed: int = 0,
                    quality: str = "fast", objects: Sequence[str] | None = None,
                    viewpoints: Sequence[str] | None = None,
                    conditions: Sequence[str] | None = None, workers: int = 1,
                    progress: bool = True, training_lights: str | None = None,
                    lights_per_scene: int = 3) -> SceneSetResult:
    """Write (or finish) the scene set of ``count`` scenes in ``out``: scenes ``0..count-1``
    drawn from ``seed``, the catalogue ``objects`` and base ``viewpoints`` (None: all),
    each rendered in ``conditions`` (None: all three) at render ``quality``, on ``workers``
    processes. A set made with another seed, quality, objects or viewpoints is refused.

    ``training_lights`` (``scenes.conditions.TRAINING_LIGHTS``) renders each scene instead in
    ``lights_per_scene`` lightings drawn for training (``training_lightings``), written as
    the conditions ``light_0``, ``light_1``, ...: a verifier's training set."""
    if count < 1:
        raise InputError(f"--count must be >= 1 (scenes per condition), got {count}")
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    quality_preset(quality)
    objects = _names(objects, OBJECT_NAMES, "object")
    viewpoints = _names(viewpoints, VIEWPOINT_NAMES, "viewpoint")
    if training_lights is None:
        conditions = _names(conditions, CONDITIONS, "condition")
    else:
        if lights_per_scene < 1:
            raise InputError(f"lights_per_scene must be >= 1, got {lights_per_scene}")
        training_lightings((), np.random.default_rng(0), 0, mode=training_lights)  # the name
        conditions = training_light_names(lights_per_scene)
    out = Path(out)
    header = {"version": INDEX_VERSION, "seed": seed, "quality": quality,
              "objects": list(objects), "viewpoints": list(viewpoints)}
    if training_lights is not None:
        header["training_lights"] = training_lights
    _check_existing(out, header)
    # the header goes first, so an interrupted set cannot be resumed with other options
    if not (out / "index.json").exists():
        atomic_write_json(out / "index.json", {**header, "complete": False})
    pending = [i for i in range(count)
               if not all(is_complete(scene_dir(out, c, i)) for c in conditions)]
    settings = dict(out=str(out), seed=seed, quality=quality, objects=objects,
                    viewpoints=viewpoints, conditions=conditions,
                    training_lights=training_lights)
    stats = _run_pending(pending, settings, workers, progress)
    index = write_set_files(out, header, count, conditions)
    return SceneSetResult(out, count, conditions, tuple(stats), index)


def _run_pending(pending: list[int], settings: dict, workers: int, progress: bool) -> list[dict]:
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
