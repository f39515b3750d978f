"""The learning phase in simulation: show each object to the rig, build its ObjectModel.

``learn_database`` captures every object with ``sim.capture.capture_object`` (10 views at
each of several distances, against a plain backdrop) and builds one ``ObjectModel`` per
object: one reference scale per capture distance, no rescaled copies by default (the
captures already span the distances the detector meets). ``learn_to_file`` does that and
writes the ``.npz`` database.

``confusion`` checks discrimination on the learning frames themselves: each view of each
object is cut into the window a particle at the object's centre would get for every model
(``f * size_m / z``), its histograms are taken by the detector's own path (``precompute``
and ``window_histograms``), and its combined distance ``sum_f min_v D_f^2`` to each model's
whole-window references at the nearest scale is computed, leaving out the object's own
reference of the same view (leave-one-view-out).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.detector.cct import (
    DEFAULT_CCT_RADIUS,
    DEFAULT_CCT_RELATIVE,
    DEFAULT_CCT_SMOOTH,
    DEFAULT_CCT_THRESHOLD,
    cct_class_table,
)
from pfmf.detector.database import save_database
from pfmf.detector.features import DEFAULT_N_DEPTH_BINS, bhattacharyya_matrix
from pfmf.detector.learning_image import LearningImage
from pfmf.detector.likelihood import window_rules
from pfmf.detector.model import ObjectModel, build_object_model
from pfmf.detector.windows.histograms import window_histograms
from pfmf.detector.windows.sampling import FrameFeatures, precompute
from pfmf.experiments.executor.choice import make_executor
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.sim.capture import DEFAULT_DISTANCES_M, capture_object
from pfmf.sim.rig import RigConfig
from tqdm import tqdm

from pfmf.errors import InputError, UnknownNameError

FEATURES = ("colour", "texture", "depth")
"""The three features, in eq. 3 order."""


@dataclass(frozen=True)
class LearningConfig:
    """How objects are shown to the rig and how their models are built."""

    views: int = 10
    """Upright views per distance (the paper's 10 frames per object), count."""
    lying_views: int = 0
    """Views per distance of the object lying on its side, on top of ``views`` (count)."""
    distances_m: tuple[float, ...] | None = None
    """Capture distances (one reference scale each), metres; None: ``sim.capture``'s."""
    lighting: str = "normal"
    """Lighting condition of the capture."""
    quality: str = "fast"
    """Render quality passed to the capture."""
    parts: tuple[int, int] = (2, 2)
    """Grid of parts after the whole window (gx, gy), count."""
    n_depth_bins: int = DEFAULT_N_DEPTH_BINS
    """HOD bins inside the depth range, count."""
    cct_radius: float = DEFAULT_CCT_RADIUS
    """CCT radius, pixels."""
    cct_threshold: float = DEFAULT_CCT_THRESHOLD
    """CCT ternary threshold (absolute part), 8-bit intensity units."""
    cct_relative: float = DEFAULT_CCT_RELATIVE
    """CCT ternary threshold part relative to the local mean grey, fraction."""
    cct_smooth: float = DEFAULT_CCT_SMOOTH
    """Std of the Gaussian smoothing of the grey image before the CCT, pixels."""
    rescale_factors: tuple[float, ...] = (1.0,)
    """Extra scales by shrinking every capture (1.0: the captures only), fractions."""
    query_distance_m: float = 0.7
    """Views at the capture distance nearest this are kept as confusion queries, metres."""
    query_foreground: bool | str = False
    """Models ask for foreground windows: False, True ("floor") or a mode."""


@dataclass(frozen=True, eq=False)
class QueryView:
    """A learning view kept for the confusion check: per-pixel features of a crop."""

    name: str
    """Object shown."""
    view_index: int
    """Index of the view (matches the model's view axis)."""
    features: FrameFeatures
    """Per-pixel features of the crop around the object."""
    centre_xy: np.ndarray
    """(2,) float64 centre of the object's mask box in the crop, pixels."""
    depth_m: float
    """Median depth of the object, metres (the depth a particle at its centre reads)."""
    K: np.ndarray
    """(3, 3) intrinsics of the frame, pixels."""


def learning_images(captures: Sequence) -> list[LearningImage]:
    """``sim.capture.LearningView``s -> ``LearningImage``s (left CCD colour, registered depth)."""
    return [LearningImage(c.frame.colour, c.frame.depth, c.mask, c.frame.K, float(c.distance_m),
                          (float(c.yaw_deg), float(c.pitch_deg)), bool(c.lying))
            for c in captures]


def query_views(name: str, images: Sequence[LearningImage], view_indices: Sequence[int], *,
                cct_radius: float, cct_threshold: float, margin: float = 1.0,
                class_table: np.ndarray | None = None,
                cct_relative: float | None = None,
                cct_smooth: float = DEFAULT_CCT_SMOOTH) -> list[QueryView]:
    """Crops (mask box grown by ``margin`` of its size on each side) and their features."""
    out = []
    for img, v in zip(images, view_indices, strict=True):
        ys, xs = np.nonzero(img.mask)
        if xs.size == 0:
            continue
        H, W = img.mask.shape
        bw, bh = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
        x0, y0 = max(int(xs.min() - margin * bw), 0), max(int(ys.min() - margin * bh), 0)
        x1, y1 = min(int(xs.max() + 1 + margin * bw), W), min(int(ys.max() + 1 + margin * bh), H)
        z = img.depth_m[img.mask]
        z = z[np.isfinite(z)]
        if z.size == 0:
            continue
        ff = precompute(np.ascontiguousarray(img.colour[y0:y1, x0:x1]),
                        np.ascontiguousarray(img.depth_m[y0:y1, x0:x1]),
                        cct_radius=cct_radius, cct_threshold=cct_threshold,
                        class_table=class_table, cct_relative=cct_relative,
                        cct_smooth=cct_smooth)
        centre = np.array([(xs.min() + xs.max() + 1) / 2 - x0, (ys.min() + ys.max() + 1) / 2 - y0])
        out.append(QueryView(name, int(v), ff, centre, float(np.median(z)), img.K))
    return out


def learn_object(name: str, *, rig_config, rng: np.random.Generator,
                 config: LearningConfig = LearningConfig(),
                 class_table: np.ndarray | None = None) -> tuple[ObjectModel, list[QueryView]]:
    """Capture object ``name`` and build its model; also its confusion queries."""
    distances = config.distances_m or DEFAULT_DISTANCES_M
    caps = capture_object(name, rig_config=rig_config, rng=rng, views=config.views,
                          distances=distances, lighting=config.lighting, quality=config.quality,
                          lying_views=config.lying_views)
    images = learning_images(caps)
    model = build_object_model(name, images, parts=config.parts,
                               n_depth_bins=config.n_depth_bins, cct_radius=config.cct_radius,
                               cct_threshold=config.cct_threshold,
                               rescale_factors=config.rescale_factors,
                               query_foreground=config.query_foreground,
                               cct_relative=config.cct_relative,
                               cct_smooth=config.cct_smooth)
    main = min({c.distance_m for c in caps}, key=lambda d: abs(d - config.query_distance_m))
    keep = [i for i, c in enumerate(caps) if c.distance_m == main]
    queries = query_views(name, [images[i] for i in keep], [caps[i].view_index for i in keep],
                          cct_radius=config.cct_radius, cct_threshold=config.cct_threshold,
                          class_table=class_table, cct_relative=config.cct_relative,
                          cct_smooth=config.cct_smooth)
    return model, queries


def _check_names(names: Iterable[str]) -> list[str]:
    names = list(names)
    for n in names:
        if n not in OBJECT_NAMES:
            raise UnknownNameError("object", n, OBJECT_NAMES)
    if not names:
        raise InputError(f"no objects to learn; valid objects: {', '.join(OBJECT_NAMES)}")
    return names


def learn_database(names: Iterable[str], *, rig_config, rng: np.random.Generator,
                   config: LearningConfig = LearningConfig(), progress: bool = False,
                   on_object: Callable[[ObjectModel, list[QueryView]], None] | None = None,
                   ) -> dict[str, ObjectModel]:
    """Learn every object of ``names`` (catalogue names), in order -> name -> ObjectModel.

    Each object gets its own child generator (``rng.spawn``), so adding objects does not
    change the others. ``on_object(model, queries)`` is called after each object (the
    confusion queries are otherwise dropped); ``progress`` shows a bar.
    """
    names = _check_names(names)
    children = rng.spawn(len(names))
    table = cct_class_table()
    models: dict[str, ObjectModel] = {}
    bar = None
    if progress:
        bar = tqdm(total=len(names), desc="learning", unit="object")
    try:
        for name, child in zip(names, children, strict=True):
            if bar is not None:
                bar.set_postfix_str(name)
            model, queries = learn_object(name, rig_config=rig_config, rng=child, config=config,
                                          class_table=table)
            models[name] = model
            if on_object is not None:
                on_object(model, queries)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return models


def learn_to_file(path: str | Path, *, objects: Iterable[str] | None = None, seed: int = 0,
                  config: LearningConfig = LearningConfig(), progress: bool = True,
                  rig_config=None, keep_queries: bool = False
                  ) -> tuple[Path, dict[str, ObjectModel], list[QueryView]]:
    """Learn ``objects`` (default all 18) with ``np.random.default_rng(seed)`` and write the
    database to ``path``. Returns (path, models, queries; queries only with keep_queries)."""
    queries: list[QueryView] = []
    models = learn_database(
        OBJECT_NAMES if objects is None else objects, rig_config=rig_config or RigConfig(),
        rng=np.random.default_rng(seed), config=config, progress=progress,
        on_object=(lambda m, q: queries.extend(q)) if keep_queries else None)
    return Path(save_database(path, models)), models, queries


@dataclass(frozen=True)
class LearnTask:
    """One object of the learning phase (a work item of ``learn_parallel``)."""

    index: int
    """Position of the object in the list learned."""
    name: str
    """Object name."""
    count: int
    """Objects learned in all (the random streams are spawned per position)."""
    seed: int
    """Seed of the learning phase."""
    config: LearningConfig = LearningConfig()
    """How the object is shown and its model built."""
    keep_queries: bool = False
    """Return the object's confusion queries too."""


def run_learn_task(task: LearnTask) -> tuple[ObjectModel, list[QueryView]]:
    """Learn one object with the stream ``learn_database`` gives it (child ``index`` of
    ``default_rng(seed).spawn(count)``) -> its model and (with ``keep_queries``) queries."""
    child = np.random.default_rng(task.seed).spawn(task.count)[task.index]
    model, queries = learn_object(task.name, rig_config=RigConfig(), rng=child,
                                  config=task.config)
    return model, (queries if task.keep_queries else [])


def learn_parallel(path: str | Path, *, seed: int, workers: int,
                   objects: Iterable[str] | None = None,
                   config: LearningConfig = LearningConfig(), progress: bool = True,
                   keep_queries: bool = False
                   ) -> tuple[Path, dict[str, ObjectModel], list[QueryView]]:
    """``learn_to_file`` with the objects learned side by side on ``workers`` processes: the
    same streams, the same database (object order kept) for any worker count."""
    names = _check_names(OBJECT_NAMES if objects is None else objects)
    tasks = [LearnTask(i, n, len(names), seed, config, keep_queries)
             for i, n in enumerate(names)]
    done: dict[int, tuple[ObjectModel, list[QueryView]]] = {}
    with tqdm(total=len(tasks), unit="object", desc="learning", disable=not progress) as bar:
        for i, result in make_executor("local", workers=workers).map_unordered(
                run_learn_task, tasks):
            done[i] = result
            bar.update(1)
    models = {names[i]: done[i][0] for i in range(len(tasks))}
    queries = [q for i in range(len(tasks)) for q in done[i][1]]
    return Path(save_database(path, models)), models, queries


# ----------------------------------------------------------------------------- confusion
def query_distances(query: QueryView, model: ObjectModel, *, leave_out: int | None = None,
                    foreground: bool | str | None = None) -> dict[str, float]:
    """Feature -> min over the model's views (part 0, nearest scale) of the Bhattacharyya
    distance of the query's window sized for ``model``; ``leave_out`` skips one view;
    ``foreground`` None: as the model says (``model.query_foreground``)."""
    f = np.array([query.K[0, 0], query.K[1, 1]])
    wh = np.maximum(np.rint(f * model.size_m / query.depth_m), 1)
    box = np.r_[np.rint(query.centre_xy - wh / 2), wh][None].astype(np.int64)
    rules = window_rules(model)
    if foreground is not None:
        rules["foreground"] = foreground
    hist = window_histograms(query.features, box, **rules)
    s = int(np.argmin(np.abs(np.log(np.sqrt(wh[0] * wh[1])) - np.log(model.scales_px))))
    views = [v for v in range(model.n_views) if v != leave_out]
    out = {}
    for feat in FEATURES:
        refs = getattr(model, feat)[views, s, 0].astype(np.float64)
        out[feat] = float(bhattacharyya_matrix(getattr(hist, feat).astype(np.float64),
                                               refs).min())
    return out


def confusion(models: dict[str, ObjectModel], queries: Sequence[QueryView], *,
              features: Sequence[str] = FEATURES, foreground: bool | str | None = None
              ) -> tuple[list[str], np.ndarray, dict[str, np.ndarray]]:
    """Confusion of the learning views -> (names, counts (M, M) int, sq (feature -> (Q, M))).

    counts[i, j]: views of object i whose smallest combined distance sum_f D_f^2 over
    ``features`` is model j's (leave-one-view-out for the own model); ``sq[f][q, j]`` is
    query q's squared distance D_f^2 to model j, for every feature.
    """
    names = list(models)
    sq = {f: np.zeros((len(queries), len(names))) for f in FEATURES}
    for qi, q in enumerate(queries):
        for j, name in enumerate(names):
            d = query_distances(q, models[name], foreground=foreground,
                                leave_out=q.view_index if name == q.name else None)
            for f in FEATURES:
                sq[f][qi, j] = d[f] ** 2
    return names, nearest_counts(names, queries, sum(sq[f] for f in features)), sq


def nearest_counts(names: Sequence[str], queries: Sequence[QueryView], cost: np.ndarray
                   ) -> np.ndarray:
    """(M, M) counts of (object shown, model of smallest ``cost`` (Q, M)) over the queries."""
    counts = np.zeros((len(names), len(names)), np.int64)
    for qi, q in enumerate(queries):
        if q.name in names:
            counts[list(names).index(q.name), int(np.argmin(cost[qi]))] += 1
    return counts


def format_confusion(names: Sequence[str], counts: np.ndarray) -> str:
    """The confusion matrix as text: rows = object shown, columns = nearest model."""
    short = [n[:6] for n in names]
    head = " " * 16 + " ".join(f"{s:>6}" for s in short) + "   own"
    lines = [head]
    for i, n in enumerate(names):
        row = " ".join(f"{c:6d}" if c else f"{'.':>6}" for c in counts[i])
        total = counts[i].sum()
        lines.append(f"{n:<15} {row}   {counts[i, i]}/{total}")
    diag = int(np.trace(counts))
    lines.append(f"own references nearest for {diag}/{int(counts.sum())} views "
                 f"({100.0 * diag / max(int(counts.sum()), 1):.1f} %)")
    return "\n".join(lines)
