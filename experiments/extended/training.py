"""Training the extended method's verifiers in the simulator (``pfmf learn --methods
...,extended``).

1. A training set (``scene_set.write_scene_set`` with ``training_lights``): living-room
   scenes placed as the test sets are, but from their own seeds (``training_seed``), each
   rendered in ``lights_per_scene`` randomised lights (``scenes.conditions
   .training_lightings``: normal at a random level, colour casts of any hue, the dark at
   any level), beside the database (``DB.verifier/frames``).
2. Samples per scene (``DB.verifier/samples_v<SAMPLES_VERSION>/<light>/<NNN>.npz``, so a
   killed run resumes): each true box of the scene's objects, jittered copies of it (IoU >=
   0.55, the same label) and shifted ones (IoU < 0.35, background); windows sized from
   depth for a random object at random places (background); the frame's depth proposals
   (``detector.proposals``); and on the first ``candidate_scenes`` scenes the candidates the
   paper's filter finds there (``proposed``, every candidate kept) for the objects present
   and a few absent. Proposals and candidates are labelled by the true box they hit (IoU >=
   0.5) or background (IoU < 0.3): they are what a verifier meets in use.
3. The verifiers (``detector.verifier.train``), stored beside the database (``DB.verifiers.npz``): ``extended`` on
   every cue and light, ``extended_no_<cue>`` without one cue each, and
   ``extended_normal_light`` on the normal-light views alone. Each carries its recipe
   (``training_recipe``); a stored verifier whose recipe is not the current one is trained
   again.
"""

from __future__ import annotations

import io
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from pfmf.detector.config import PRESETS, VERIFIER_CUES, preset
from pfmf.detector.database import load_database
from pfmf.detector.extended import colour_camera_pose
from pfmf.detector.proposals import depth_proposals
from pfmf.detector.verifier import (
    BACKGROUND,
    DESCRIPTOR_LEN,
    TrainingSettings,
    describe,
    frame_cues,
    load_verifiers,
    save_verifiers,
    train,
)
from pfmf.experiments import metrics
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.database_cache import worker_database
from pfmf.experiments.scene_set import write_scene_set
from pfmf.experiments.table1.protocol import SceneTask, item_seed, run_scene_task
from pfmf.experiments.table1.scenes import SceneRef, list_scenes
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.sim.io import read_frame
from tqdm import tqdm

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import atomic_write_bytes, load_npz, read_json

TRAINING_SEED_BASE = 2_000_000
"""Scene-set seeds from this one on are drawn by verifier training sets (``training_seed``);
test sets and calibrations use others."""
CANDIDATE_METHOD = "proposed"
"""The filter whose candidates are the hard samples."""
SAMPLES_VERSION = 4
"""The version of what a scene's samples hold, raised whenever that changes (what they are
made of, the proposals among them); samples of another version are not reused."""


def training_seed(learning_seed: int) -> int:
    """The training set's scene seed for a learning seed."""
    return TRAINING_SEED_BASE + int(learning_seed)


def verifier_methods() -> tuple[str, ...]:
    """The methods that need a trained verifier (``extended`` and its ablations)."""
    return tuple(m for m, c in PRESETS.items() if c.verifier.enabled)


@dataclass(frozen=True)
class VerifierTraining:
    """How the verifiers are trained."""

    scenes: int = 300
    """Training scenes (layouts), each rendered in ``lights_per_scene`` lights."""
    lights_per_scene: int = 3
    """Randomised lights per scene."""
    lights: str = "random"
    """``random`` (randomised light) or ``normal`` (normal light only, as the paper's
    learning phase): the lights the full verifier ``extended`` is trained in."""
    candidate_scenes: int = 60
    """Scenes (the first ones) whose filter candidates are collected as hard samples."""
    absent_queries: int = 4
    """Objects absent from a scene queried there for candidates, besides those present."""
    random_windows: int = 24
    """Random depth-sized background windows per frame."""
    hard_repeats: int = 3
    """Times each candidate sample is repeated in the training set (they are few and are
    what the verifier meets)."""
    settings: TrainingSettings = TrainingSettings(hidden=64, weight_decay=3e-3,
                                                  input_noise=0.5, epochs=15, members=5)
    """The perceptrons' training."""

    def __post_init__(self) -> None:
        if self.scenes < 1 or self.lights_per_scene < 1 or self.candidate_scenes < 0:
            raise InputError(f"verifier training needs >= 1 scene and light, got {self}")


def work_dir_for(db_path: str | Path) -> Path:
    """Where the verifiers of database ``DB.npz`` keep their training set (``DB.verifier/``)."""
    p = Path(db_path)
    return p.with_name(p.stem + ".verifier")


# --- samples -------------------------------------------------------------------------------

def _jitter(rng: np.random.Generator, box, n: int, lo: float, hi: float) -> list[list[float]]:
    """Up to ``n`` boxes moved and rescaled from ``box`` with IoU in [lo, hi)."""
    x, y, w, h = (float(v) for v in box)
    out: list[list[float]] = []
    for _ in range(n * 6):
        s = rng.uniform(0.75, 1.3, 2)
        d = rng.uniform(-0.35, 0.35, 2)
        b = [x + d[0] * w + (w - w * s[0]) / 2, y + d[1] * h + (h - h * s[1]) / 2,
             w * s[0], h * s[1]]
        if lo <= metrics.iou(b, box) < hi:
            out.append(b)
            if len(out) == n:
                break
    return out


def _label(box, truths: Sequence[dict], *, hit: float, miss: float) -> str | None:
    """The object of the true box ``box`` hits (IoU >= hit), background when it hits none
    by ``miss`` or more, else None (ambiguous: left out)."""
    best, name = 0.0, BACKGROUND
    for t in truths:
        u = metrics.iou(box, t["box"])
        if u > best:
            best, name = u, t["name"]
    return name if best >= hit else BACKGROUND if best < miss else None


@dataclass(frozen=True)
class SampleTask:
    """One training scene view whose samples a worker makes."""

    scene: SceneRef
    """The view (its light is the scene's condition)."""
    db_path: str
    """The calibrated database (the filter's candidates)."""
    seed: int
    """The view's random stream."""
    candidates: bool
    """Collect the filter's candidates too."""
    settings: VerifierTraining
    """The training's settings."""


def scene_samples(task: SampleTask) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(descriptors (N, DESCRIPTOR_LEN), labels, from the filter (N,) bool) of one view."""
    st = task.settings
    rng = np.random.default_rng(task.seed)
    path = Path(task.scene.path)
    frame = read_frame(path)
    truths = read_json(path / "gt.json", required=("objects",))["objects"]
    cues = frame_cues(frame.colour, frame.depth, frame.K)
    boxes, labels, hard = [], [], []

    def add(b, label, from_filter=False):
        if label is not None:
            boxes.append([float(v) for v in b])
            labels.append(label)
            hard.append(from_filter)

    for t in truths:
        if t["difficult"] or t["visible_fraction"] < 0.3:
            continue
        for b in [t["box"], *_jitter(rng, t["box"], 4, 0.55, 1.01)]:
            add(b, t["name"])
        for b in _jitter(rng, t["box"], 2, 0.0, 0.35):
            add(b, _label(b, truths, hit=0.5, miss=0.3))
    h, w = frame.depth.shape
    fx = float(frame.K[0, 0])
    for b in depth_proposals(frame.depth, frame.K, colour_camera_pose(frame)):
        add(b, _label(b, truths, hit=0.5, miss=0.3))
    for _ in range(st.random_windows):
        size = np.sort(get_object(OBJECT_NAMES[int(rng.integers(len(OBJECT_NAMES)))]).size_m)
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        z = float(frame.depth[int(cy), int(cx)])
        if not np.isfinite(z) or z <= 0.2:
            continue
        bw, bh = (size[[1, 2]] if rng.random() < 0.5 else size[[2, 1]]) * fx / z
        add([cx - bw / 2, cy - bh / 2, bw, bh],
            _label([cx - bw / 2, cy - bh / 2, bw, bh], truths, hit=1.1, miss=0.3))
    if task.candidates:
        known = worker_database(task.db_path)[0]
        present = sorted({t["name"] for t in truths} & set(known))
        absent = [o for o in known if o not in present]
        picked = rng.choice(len(absent), size=min(st.absent_queries, len(absent)),
                            replace=False)
        objs = present + [absent[i] for i in sorted(picked)]
        queries = tuple((CANDIDATE_METHOD, o, item_seed(task.seed, task.scene.condition,
                                                        task.scene.scene, CANDIDATE_METHOD, o))
                        for o in objs)
        for rec in run_scene_task(SceneTask(task.scene, task.db_path, queries), min_score=0.0,
                                  keep_candidates=True):
            for c in rec["candidates"]:
                add(c["box"], _label(c["box"], truths, hit=0.5, miss=0.3), True)
    x = describe(cues, boxes) if boxes else np.zeros((0, DESCRIPTOR_LEN), np.float32)
    return x, labels, np.array(hard, bool)


def _sample_file(work: Path, scene: SceneRef) -> Path:
    return work / f"samples_v{SAMPLES_VERSION}" / scene.condition / f"{scene.scene}.npz"


def _save_samples(path: Path, x, labels, hard) -> None:
    buf = io.BytesIO()
    np.savez(buf, x=x, y=np.array(labels, dtype=np.str_), hard=hard)
    atomic_write_bytes(path, buf.getvalue())


def _load_samples(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with load_npz(path) as z:
        return z["x"], z["y"], z["hard"]


def collect_samples(db_path: str | Path, *, learning_seed: int, training: VerifierTraining,
                    workers: int = 1, progress: bool = True) -> dict[str, tuple]:
    """Render the training set (resumes) and make its samples (resumes) -> light name ->
    (descriptors, labels, hard) over every scene rendered in that light."""
    work = work_dir_for(db_path)
    frames = work / "frames"
    result = write_scene_set(frames, count=training.scenes, seed=training_seed(learning_seed),
                             workers=workers, progress=progress,
                             training_lights=training.lights,
                             lights_per_scene=training.lights_per_scene)
    print(f"verifier training set: {result.summary()}", file=sys.stderr)
    scenes = list_scenes(frames)
    tasks = [SampleTask(s, str(Path(db_path).resolve()), seed=k,
                        candidates=int(s.scene) < training.candidate_scenes, settings=training)
             for k, s in enumerate(scenes)]
    todo = [t for t in tasks if not _sample_file(work, t.scene).is_file()]
    bar = tqdm(total=len(todo), unit="view", desc="verifier samples", disable=not progress)
    try:
        for i, (x, y, hard) in make_executor("local", workers=workers).map_unordered(
                scene_samples, todo):
            _save_samples(_sample_file(work, todo[i].scene), x, y, hard)
            bar.update(1)
    finally:
        bar.close()
    out: dict[str, list] = {}
    for t in tasks:
        out.setdefault(t.scene.condition, []).append(_load_samples(_sample_file(work, t.scene)))
    return {c: tuple(np.concatenate(parts) for parts in zip(*v, strict=True))
            for c, v in out.items()}


# --- the verifiers -------------------------------------------------------------------------

def _training_arrays(samples: dict[str, tuple], lights: Sequence[str], repeats: int):
    x, y, hard = (np.concatenate([samples[c][k] for c in lights]) for k in range(3))
    reps = np.where(hard, repeats, 1)
    return np.repeat(x, reps, axis=0), np.repeat(y, reps)


def verifier_recipe(name: str, training: VerifierTraining) -> tuple[tuple[str, ...], str]:
    """(cues, lights: ``random`` or ``normal``) verifier ``name`` is trained with."""
    if name not in verifier_methods():
        raise UnknownNameError("verifier", name, verifier_methods())
    if name == "extended_normal_light":
        return VERIFIER_CUES, "normal"
    if name.startswith("extended_no_"):
        cue = name[len("extended_no_"):]
        return tuple(c for c in VERIFIER_CUES if c != cue), training.lights
    return VERIFIER_CUES, training.lights


def training_recipe(name: str, training: VerifierTraining, learning_seed: int) -> str:
    """What verifier ``name`` is trained from and how, as one line of JSON (stored with it:
    ``ensure_verifiers`` trains a verifier again when its recipe is not this one)."""
    cues, light = verifier_recipe(name, training)
    return json.dumps({"samples": SAMPLES_VERSION, "cues": list(cues), "light": light,
                       "learning_seed": int(learning_seed), **asdict(training)},
                      sort_keys=True)


def train_verifiers(db_path: str | Path, names: Sequence[str], *, learning_seed: int,
                    training: VerifierTraining = VerifierTraining(), workers: int = 1,
                    progress: bool = True) -> dict:
    """Train the verifiers ``names`` (``verifier_methods``) of the database at ``db_path``
    (learnt and calibrated for ``CANDIDATE_METHOD``) and store them beside it -> name ->
    Verifier. ``normal`` light trains on the first light of each scene (normal, at a random
    level) alone. The scenes' objects the database lacks count as background."""
    names = list(dict.fromkeys(preset(n).verifier.name for n in names))
    for n in names:
        verifier_recipe(n, training)
    t0 = time.perf_counter()
    samples = collect_samples(db_path, learning_seed=learning_seed, training=training,
                              workers=workers, progress=progress)
    lights = sorted(samples)
    classes = (*load_database(db_path), BACKGROUND)
    executor = make_executor("local", workers=workers)

    def map_members(fn, tasks):
        done = dict(executor.map_unordered(fn, tasks))
        return [done[i] for i in range(len(tasks))]

    out = {}
    for n in names:
        cues, light = verifier_recipe(n, training)
        x, y = _training_arrays(samples, lights if light == "random" else lights[:1],
                                training.hard_repeats)
        y = np.where(np.isin(y, classes), y, BACKGROUND)  # objects the database lacks
        out[n] = replace(train(x, y, classes, cues=cues, seed=learning_seed,
                               settings=training.settings, map_members=map_members),
                         recipe=training_recipe(n, training, learning_seed))
        print(f"verifier {n}: {len(x)} samples ({', '.join(cues)}; {light} light), "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    save_verifiers(db_path, out)
    return out


def ensure_verifiers(db_path: str | Path, methods: Sequence[str], *, learning_seed: int,
                     workers: int = 1, progress: bool = True,
                     training: VerifierTraining = VerifierTraining()) -> tuple[str, ...]:
    """Train the verifiers of ``methods`` the database lacks, or holds from another recipe
    (``training_recipe``) -> those trained now."""
    want = [preset(m).verifier.name for m in methods if preset(m).verifier.enabled]
    have = load_verifiers(db_path)
    missing = tuple(dict.fromkeys(
        n for n in want
        if n not in have or have[n].recipe != training_recipe(n, training, learning_seed)))
    if missing:
        train_verifiers(db_path, missing, learning_seed=learning_seed, training=training,
                        workers=workers, progress=progress)
    return missing
