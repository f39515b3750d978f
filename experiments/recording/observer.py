"""Rerun recordings of the detector and tracker: the observer and the sinks.

``RerunObserver`` implements ``detector.observer.Observer`` on an explicit
``rr.RecordingStream`` (never the global one; ``recording.sinks.open_recording`` makes it
from the CLI's ``--rrd`` / ``--connect``) and also logs rig frames and the tracker.

Entity tree (mirrors the frame tree; the rig frame is the TOF's optical centre)::

    world                                  ViewCoordinates (z up), static
    world/room/...                         the fixed room (log_world), static
    world/rig                              Transform3D T_world_rig, per frame
    world/rig/<cam>                        Transform3D T_rig_cam + Pinhole (static), CCDs
    world/rig/ccd_left/colour              Image (BGR)
    world/rig/ccd_left/depth               DepthImage, registered TOF depth, metres
    world/rig/ccd_left/ground_truth        Boxes2D with object labels
    world/rig/ccd_left/<object>/particles  Points2D, radius and colour by likelihood
    world/rig/ccd_left/<object>/candidates Boxes2D, labelled and coloured by what became of
                                           each (kept, below threshold, overlap, rival,
                                           room, over the cap: ``Candidate.verdict``)
    world/rig/ccd_left/<object>/detections Boxes2D; .../track Boxes2D
    world/rig/tof                          Transform3D T_rig_tof (static)
    world/rig/tof/points                   Points3D coloured TOF point cloud (TOF frame)
    world/rig/tof/sensor                   Pinhole of the TOF (static)
    world/rig/tof/sensor/depth             DepthImage, raw TOF depth, metres
    maps/<object>/probability              Image, eq. 6 probability map, colour-mapped
    maps/<object>/candidates               Boxes2D over the map
    plots/weights/<object>/<feature>       Scalars per frame (final iteration / track step)
    plots/likelihood/<object>/<stat>       Scalars per frame: min, mean, max
    tracker/<object>/template              Image, the tracker's grey template (when it changes)
    plots/template_ncc/<object>            Scalars per frame: the tracker template's fit
    plots/iterations/...                   the same per detection iteration
    plots/light_level                      Scalars per frame

Timelines: ``frame`` (sequence) for everything; ``iteration`` (sequence) in addition for
per-iteration detection data; frame data is also stamped ``iteration = 0`` so the colour
image stays visible while scrubbing iterations; with ``frame_s``, ``sim_time`` (duration)
too. A follow episode's robot, target and heads: ``recording.episode``.

The stateless helpers below the observer's constants (styling, subsampling, boxes and
ground truth, transforms, depth images and entity-path parts as rerun types) are pure
functions of arrays and names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
import rerun as rr
from pfmf.detector.track import prepared_colour
from pfmf.experiments.recording.blueprint import build_blueprint
from pfmf.experiments.recording.world import log_world
from pfmf.scenes.description import WorldDesc
from pfmf.sim.frame import Frame

from pfmf.errors import InputError

FEATURES = ("colour", "texture", "depth")
#: Series colours (RGB) of the feature weights.
FEATURE_COLOURS = {"colour": (230, 60, 60), "texture": (60, 190, 60), "depth": (70, 110, 240)}
CCD = "world/rig/ccd_left"
TOF = "world/rig/tof"
RIG = "world/rig"
_GT_RGB = (40, 220, 90)
_DET_RGB = (255, 60, 40)
_TRACK_RGB = (0, 200, 255)
_UNSEEN_RGB = np.array([128, 128, 128], np.uint8)



# ----------------------------------------------------------------------------- helpers

#: Depth colour-map range, metres (the TOF's working range).
DEPTH_RANGE_M = (0.3, 5.0)


def _transform(T: np.ndarray) -> rr.Transform3D:
    T = np.asarray(T, np.float64)
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def _depth_image(depth_m: np.ndarray) -> rr.DepthImage:
    d = np.array(depth_m, dtype=np.float32, order="C", copy=True)
    cv2.patchNaNs(d, 0.0)  # 0 = no data in rerun; in place, one pass
    return rr.DepthImage(d, meter=1.0, depth_range=DEPTH_RANGE_M)


def _part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def subsample_indices(n: int, max_n: int | None) -> np.ndarray:
    """(k,) evenly strided indices of ``n`` items, k = min(n, max_n) (systematic sampling)."""
    if max_n is None or n <= max_n:
        return np.arange(n)
    return np.ceil(np.arange(max_n) * (n / max_n)).astype(np.int64)


def likelihood_style(
    likelihoods: np.ndarray, *, radius_px: tuple[float, float] = (1.5, 7.0)
) -> tuple[np.ndarray, np.ndarray]:
    """(N,) likelihoods -> (N,) radii in pixels and (N, 3) uint8 RGB (viridis), min-max scaled."""
    lk = np.asarray(likelihoods, np.float64).ravel()
    if lk.size == 0:
        return np.zeros(0, np.float32), np.zeros((0, 3), np.uint8)
    lo, hi = float(np.min(lk)), float(np.max(lk))
    t = (lk - lo) / (hi - lo) if hi > lo else np.full(lk.shape, 0.5)
    radii = (radius_px[0] + (radius_px[1] - radius_px[0]) * t).astype(np.float32)
    u8 = np.round(t * 255.0).astype(np.uint8).reshape(-1, 1)
    rgb = cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS).reshape(-1, 3)[:, ::-1]
    return radii, np.ascontiguousarray(rgb)


def colourise_map(probability_map: np.ndarray) -> np.ndarray:
    """(H, W) float map in [0, 1] -> (H, W, 3) uint8 BGR, OpenCV's viridis (NaN -> 0)."""
    m = np.nan_to_num(np.asarray(probability_map, np.float32), nan=0.0)
    u8 = np.round(np.clip(m, 0.0, 1.0) * 255.0).astype(np.uint8)
    return cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS)


def stretched_grey(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 of a float grey image stretched from its minimum to its maximum (a
    flat one: mid grey), for looking at."""
    g = np.asarray(image, np.float64)
    lo, span = float(g.min()), float(np.ptp(g))
    if span <= 1e-9:
        return np.full(g.shape, 128, np.uint8)
    return np.clip(np.rint((g - lo) * (255.0 / span)), 0, 255).astype(np.uint8)


def _box_of(item: Any) -> tuple[np.ndarray, str | None, float | None]:
    for attr in ("box_xywh", "box"):
        if hasattr(item, attr):
            label = next((getattr(item, a) for a in ("object", "object_name", "name")
                          if isinstance(getattr(item, a, None), str)), None)
            score = getattr(item, "score", None)
            return np.asarray(getattr(item, attr), np.float64).ravel()[:4], label, score
    if isinstance(item, Mapping):
        return (np.asarray(item.get("box_xywh", item.get("box")), np.float64).ravel()[:4],
                item.get("object_name"), item.get("score"))
    return np.asarray(item, np.float64).ravel()[:4], None, None


def boxes_and_labels(items: Sequence[Any], default_label: str) -> tuple[np.ndarray, list[str]]:
    """Detection-likes (``box_xywh``/``box`` attribute, mapping, or 4 numbers) -> (M, 4), labels."""
    boxes = np.zeros((len(items), 4), np.float64)
    labels: list[str] = []
    for i, item in enumerate(items):
        box, label, score = _box_of(item)
        boxes[i] = box
        text = label or default_label
        labels.append(text if score is None else f"{text} {float(score):.2f}")
    return boxes, labels


#: colour of a candidate's box per ``Candidate.verdict`` (RGB); anything else: the first
VERDICT_RGB = {"below threshold": (255, 210, 0), "overlap": (150, 150, 150),
               "rival": (190, 60, 255), "room": (255, 130, 0), "over the cap": (150, 150, 150),
               "kept": (255, 60, 40), "not verified": (0, 170, 255)}


def candidate_boxes(items: Sequence[Any]) -> tuple[np.ndarray, list[str], np.ndarray]:
    """Candidates -> (M, 4) boxes, labels ("candidate 0.52 room": the score and what became
    of it, ``Candidate.verdict``, when it has one, and the extended method's verifier
    probability, "verifier 0.93", when it has one) and (M, 3) uint8 colours per verdict."""
    boxes, labels = boxes_and_labels(items, "candidate")
    verdicts = [getattr(item, "verdict", None) for item in items]
    labels = [t if v is None else f"{t} {v}" for t, v in zip(labels, verdicts, strict=True)]
    checked = [getattr(item, "verifier_score", None) for item in items]
    labels = [t if p is None else f"{t} verifier {p:.2f}"  # the extended method's evidence
              for t, p in zip(labels, checked, strict=True)]
    first = next(iter(VERDICT_RGB.values()))
    colours = np.array([VERDICT_RGB.get(v, first) for v in verdicts], np.uint8).reshape(-1, 3)
    return boxes, labels, colours


def boxes_from_segmentation(
    segmentation: np.ndarray, instances: Mapping[int, str]
) -> tuple[np.ndarray, list[str]]:
    """Tight (x, y, w, h) pixel boxes of each listed instance visible in ``segmentation``."""
    seg = np.asarray(segmentation)
    ids = [i for i in sorted(instances) if i > 0]
    if not ids:
        return np.zeros((0, 4)), []
    h, w = seg.shape
    flat = seg.ravel()
    fg = np.flatnonzero(flat > 0)  # only foreground pixels are looked at from here on
    lut = np.full(max(ids) + 2, -1, np.int64)  # ids beyond the largest listed one -> -1
    lut[ids] = np.arange(len(ids))
    k = lut[np.minimum(flat[fg], len(lut) - 1)]
    listed = k >= 0
    fg, k = fg[listed], k[listed]
    ys, xs = np.divmod(fg, w)
    n = len(ids)
    cols = np.bincount(k * w + xs, minlength=n * w).reshape(n, w) > 0  # id x column present
    rows = np.bincount(k * h + ys, minlength=n * h).reshape(n, h) > 0
    x0, x1 = np.argmax(cols, axis=1), w - 1 - np.argmax(cols[:, ::-1], axis=1)
    y0, y1 = np.argmax(rows, axis=1), h - 1 - np.argmax(rows[:, ::-1], axis=1)
    seen = cols.any(axis=1)
    boxes = np.stack([x0, y0, x1 - x0 + 1, y1 - y0 + 1], axis=1).astype(np.float64)[seen]
    labels = [instances[i] for i, s in zip(ids, seen, strict=True) if s]
    return boxes, labels


def ground_truth_boxes(frame: Frame, gt_boxes: Any) -> tuple[np.ndarray, list[str]]:
    """(M, 4) ground-truth boxes and their labels for ``RerunObserver.log_frame``: from
    ``gt_boxes`` (mapping object name -> box(es), or Detection-likes), or when it is None
    from ``frame.segmentation``."""
    if gt_boxes is None:
        return boxes_from_segmentation(frame.segmentation, getattr(frame, "instances", {}))
    if isinstance(gt_boxes, Mapping):
        boxes, labels = [], []
        for name, b in gt_boxes.items():
            arr = np.asarray(b, np.float64).reshape(-1, 4)
            boxes.extend(arr)
            labels.extend([str(name)] * len(arr))
        return np.asarray(boxes, np.float64).reshape(-1, 4), labels
    return boxes_and_labels(list(gt_boxes), "ground truth")


def rig_pose(frame) -> np.ndarray:
    """(4, 4) T_world_rig of a frame: its TOF camera's pose (the rig's origin), or the
    reference CCD's when the frame has no TOF."""
    cams = frame.cameras
    return np.asarray((cams["tof"] if "tof" in cams else cams["ccd_left"]).T_world_cam)


# ----------------------------------------------------------------------------- observer


class RerunObserver:
    """Logs a detection / tracking run to an explicit RecordingStream (observer protocol).

    ``log_every``: only frames whose index is a multiple of it are logged (queries, rig frames
    and track steps alike); ``max_particles``: at most this many particles per Points2D
    (systematic subsample; statistics still use all particles); ``frame_s``: seconds of
    simulated time per frame, with which everything is also stamped on the ``sim_time``
    timeline (a duration: frame index times ``frame_s``).
    """

    def __init__(self, rec: rr.RecordingStream, *, log_every: int = 1,
                 max_particles: int | None = None, frame_s: float | None = None):
        if log_every < 1:
            raise InputError(f"log_every must be >= 1, got {log_every}")
        if max_particles is not None and max_particles < 1:
            raise InputError(f"max_particles must be >= 1 or None, got {max_particles}")
        if frame_s is not None and not frame_s > 0:
            raise InputError(f"frame_s must be > 0 seconds or None, got {frame_s}")
        self.rec = rec
        self.log_every = int(log_every)
        self.frame_s = frame_s
        self.max_particles = max_particles
        self.objects: list[str] = []
        self._object: str | None = None
        self._frame = 0
        self._iteration = 0
        self._active = False
        self._pending: str | None = None
        self._dirty: set[str] = set()
        self._static_done: set[str] = set()
        self._last: dict[str, tuple[dict[str, float], np.ndarray]] = {}
        self._templates: dict[str, np.ndarray] = {}  # object -> template last logged

    # -- time
    def keeps(self, frame_index: int) -> bool:
        """Whether frame ``frame_index`` is logged (``log_every``): callers skip building
        what would be dropped."""
        return frame_index % self.log_every == 0

    def _at(self, frame_index: int, iteration: int | None) -> None:
        self.rec.reset_time()
        self.rec.set_time("frame", sequence=int(frame_index))
        if self.frame_s is not None:
            self.rec.set_time("sim_time", duration=int(frame_index) * self.frame_s)
        if iteration is not None:
            self.rec.set_time("iteration", sequence=int(iteration))

    def set_frame(self, frame_index: int) -> None:
        """File what is logged next on this stream at frame ``frame_index`` (and its
        ``sim_time``), outside any iteration."""
        self._at(frame_index, None)

    def _see(self, object_name: str) -> str:
        if object_name not in self.objects:
            self.objects.append(object_name)
            self._log_series_styles(object_name)
        return _part(object_name)

    def begin_query(self, object_name: str, frame_index: int) -> None:
        """Start one object query (detection or track step) on frame ``frame_index``.

        Sets the timelines; call it before ``detect`` / ``Tracker.step`` so everything they
        report is filed under the sequence's frame index.
        """
        self._object = object_name
        self._frame = int(frame_index)
        self._iteration = 0
        self._active = self.keeps(self._frame)
        self._pending = object_name
        if self._active:
            self._see(object_name)
            self._at(self._frame, 0)

    # -- static styles
    def _log_series_styles(self, object_name: str) -> None:
        o = _part(object_name)
        for root in ("plots/weights", "plots/iterations/weights"):
            for f in FEATURES:
                self.rec.log(f"{root}/{o}/{f}", rr.SeriesLines(
                    colors=[FEATURE_COLOURS[f]], names=[f"{object_name} {f}"], widths=[2.0]),
                    static=True)
        for root in ("plots/likelihood", "plots/iterations/likelihood"):
            for stat, rgb in (("max", (255, 140, 0)), ("mean", (200, 200, 200)),
                              ("min", (120, 120, 255))):
                self.rec.log(f"{root}/{o}/{stat}", rr.SeriesLines(
                    colors=[rgb], names=[f"{object_name} {stat}"]), static=True)

    def _log_static_frame(self, frame: Frame) -> None:
        if "world" not in self._static_done:
            self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            self.rec.log("plots/light_level", rr.SeriesLines(
                colors=[[250, 230, 120]], names=["light level"], widths=[2.0]), static=True)
            self._static_done.add("world")
        cams = getattr(frame, "cameras", None) or {}
        if not cams and "ccd_left" not in self._static_done:  # a plain RGB-D frame
            h, w = np.shape(frame.colour)[:2]
            self.rec.log(CCD, rr.Pinhole(image_from_camera=np.asarray(frame.K, np.float64),
                                         resolution=[w, h], camera_xyz=rr.ViewCoordinates.RDF,
                                         image_plane_distance=0.25), static=True)
            self._static_done.add("ccd_left")
        if not cams:
            return
        T_rig_world = np.linalg.inv(rig_pose(frame))
        for name, cam in cams.items():
            if name in self._static_done:
                continue
            base = f"{RIG}/{_part(name)}"
            self.rec.log(base, _transform(T_rig_world @ cam.T_world_cam), static=True)
            pinhole = base + ("/sensor" if name == "tof" else "")
            self.rec.log(pinhole, rr.Pinhole(
                image_from_camera=np.asarray(cam.K, np.float64), resolution=[cam.width, cam.height],
                camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.25), static=True)
            self._static_done.add(name)

    # -- frames
    def log_frame(self, frame: Frame, *, frame_index: int, gt_boxes: Any = None,
                  light_level: float | None = None, prepared: np.ndarray | None = None
                  ) -> None:
        """Log one rig capture: rig pose, images, depth, point cloud, ground truth, light.

        ``prepared``: the colour frame as the detector's features saw it (BGR, the frame's
        size: ``detect.prepare_colour``, or the tracker's ``prepared_colour``), logged as
        ``<ccd>/prepared`` beside the raw one.
        ``gt_boxes``: mapping object name -> (x, y, w, h) (or list of boxes), a sequence of
        Detection-likes, or None to take them from ``frame.segmentation``. A plain RGB-D
        frame (``colour``, ``depth``, ``K`` only) logs just its images and intrinsics.
        """
        if not self.keeps(frame_index):
            return
        rec = self.rec
        self._log_static_frame(frame)
        self._at(frame_index, 0)
        for path in sorted(self._dirty):  # last frame's query results must not linger
            rec.log(path, rr.Clear(recursive=True))
        self._dirty.clear()
        if getattr(frame, "cameras", None):
            rec.log(RIG, _transform(rig_pose(frame)))
        rec.log(f"{CCD}/colour", rr.Image(np.asarray(frame.colour), color_model="BGR"))
        rec.log(f"{CCD}/depth", _depth_image(frame.depth))
        if prepared is not None:
            self.log_prepared(prepared, frame_index=frame_index)
        if getattr(frame, "tof_depth", None) is not None:
            rec.log(f"{TOF}/sensor/depth", _depth_image(frame.tof_depth))
        if getattr(frame, "points_tof", None) is not None:
            rgb = np.ascontiguousarray(np.asarray(frame.points_colour, np.uint8)[:, ::-1])
            unseen = np.asarray(frame.points_source) < 0
            if unseen.any():
                rgb[unseen] = _UNSEEN_RGB
            rec.log(f"{TOF}/points", rr.Points3D(np.asarray(frame.points_tof, np.float32),
                                                 colors=rgb, radii=0.004))
        if gt_boxes is not None or getattr(frame, "segmentation", None) is not None:
            boxes, labels = ground_truth_boxes(frame, gt_boxes)
            rec.log(f"{CCD}/ground_truth", rr.Boxes2D(
                array=boxes, array_format=rr.Box2DFormat.XYWH, labels=labels,
                colors=[_GT_RGB], radii=1.0, show_labels=True))
        level = getattr(frame, "light_level", None) if light_level is None else light_level
        if level is not None:
            self._at(frame_index, None)
            rec.log("plots/light_level", rr.Scalars(float(level)))

    def log_prepared(self, prepared: np.ndarray, *, frame_index: int) -> None:
        """Log the colour frame as the features saw it (``<ccd>/prepared``, BGR)."""
        if not self.keeps(frame_index):
            return
        self._at(frame_index, 0)
        img = np.asarray(prepared)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise InputError(f"prepared colour must be (H, W, 3) uint8 BGR, got {img.shape} "
                             f"{img.dtype}")
        # JPEG: it is for looking at, and raw it would double a recording's image data
        self.rec.log(f"{CCD}/prepared",
                     rr.Image(np.ascontiguousarray(img), color_model="BGR").compress(
                         jpeg_quality=90))

    def log_tracker(self, tracker, colour: np.ndarray, *, frame_index: int) -> None:
        """A ``detector.track.Tracker``'s last step on ``colour`` (the raw frame): on a kept
        frame the frame as its features saw it and the template's fit; its grey template."""
        if self.keeps(frame_index):
            self.log_prepared(prepared_colour(colour, tracker.state, tracker.config),
                              frame_index=frame_index)
            if (ncc := tracker.history[-1].template_ncc if tracker.history else None) is not None:
                self.rec.log(f"plots/template_ncc/{self._see(tracker.model.name)}",
                             rr.Scalars(ncc))
        self.log_template(tracker.state.template, object_name=tracker.model.name,
                          frame_index=frame_index)

    def log_template(self, template: np.ndarray | None, *, object_name: str,
                     frame_index: int) -> None:
        """Log a tracker's grey template (``tracker/<object>/template``, stretched to 0-255)
        when it is not the one last logged (a fixed template: once, and again after a
        re-detection); a changed one waits for a kept frame. None: nothing."""
        last = self._templates.get(object_name)
        if template is None or template is last or (last is not None
                                                     and not self.keeps(frame_index)):
            return
        o = self._see(object_name)
        self._templates[object_name] = template
        self._at(frame_index, None)
        self.rec.log(f"tracker/{o}/template", rr.Image(stretched_grey(template),
                                                        color_model="L"))

    # -- observer protocol
    def _particles(self, path: str, particles_xy: np.ndarray, likelihoods: np.ndarray) -> None:
        xy = np.asarray(particles_xy, np.float32).reshape(-1, 2)
        lk = np.asarray(likelihoods, np.float64).ravel()
        radii, rgb = likelihood_style(lk)
        idx = subsample_indices(len(xy), self.max_particles)
        if len(idx) < len(xy):
            xy, radii, rgb = xy[idx], radii[idx], rgb[idx]
        self.rec.log(path, rr.Points2D(xy, radii=radii, colors=rgb, draw_order=20.0))

    def _stats(self, root: str, o: str, weights: Mapping[str, float], lk: np.ndarray) -> None:
        for f in FEATURES:
            if f in weights:
                self.rec.log(f"{root}/weights/{o}/{f}", rr.Scalars(float(weights[f])))
        if lk.size:
            for stat, v in (("max", lk.max()), ("mean", lk.mean()), ("min", lk.min())):
                self.rec.log(f"{root}/likelihood/{o}/{stat}", rr.Scalars(float(v)))

    def on_iteration(self, *, object_name: str, iteration: int, particles_xy: np.ndarray,
                     likelihoods: np.ndarray, window_wh: np.ndarray,
                     weights: dict[str, float], distances: dict[str, np.ndarray]) -> None:
        if object_name != self._object:  # detector did not call begin_query: keep the frame
            self.begin_query(object_name, self._frame)
        if not self._active:
            return
        o = self._see(object_name)
        self._iteration = int(iteration)
        self._at(self._frame, self._iteration)
        lk = np.asarray(likelihoods, np.float64).ravel()
        self._particles(f"{CCD}/{o}/particles", particles_xy, lk)
        self._stats("plots/iterations", o, weights, lk)
        for f, d in distances.items():
            d = np.asarray(d, np.float64)
            if d.size:
                self.rec.log(f"plots/iterations/distance/{o}/{_part(f)}", rr.Scalars(float(d.min())))
        self._last[object_name] = (dict(weights), lk)

    def on_map(self, *, object_name: str, probability_map: np.ndarray, threshold: float) -> None:
        if object_name != self._object:
            self.begin_query(object_name, self._frame)
        if not self._active:
            return
        o = self._see(object_name)
        self._at(self._frame, self._iteration)
        self._dirty.add(f"maps/{o}")
        self.rec.log(f"maps/{o}/probability", rr.Image(colourise_map(probability_map),
                                                       color_model="BGR"))
        self.rec.log(f"plots/iterations/threshold/{o}", rr.Scalars(float(threshold)))

    def on_detections(self, *, object_name: str, candidates: list[Any],
                      detections: list[Any]) -> None:
        if object_name != self._object:
            self.begin_query(object_name, self._frame)
        if not self._active:
            return
        o = self._see(object_name)
        self._at(self._frame, self._iteration)
        self._dirty.update((f"{CCD}/{o}/candidates", f"{CCD}/{o}/detections", f"maps/{o}"))
        own = [c for c in candidates if getattr(c, "source", "filter") != "depth"]
        cb, cl, cc = candidate_boxes(own)
        db, dl = boxes_and_labels(list(detections), object_name)
        for path, show in ((f"{CCD}/{o}/candidates", False), (f"maps/{o}/candidates", True)):
            self.rec.log(path, rr.Boxes2D(array=cb, array_format=rr.Box2DFormat.XYWH,
                                          labels=cl, colors=cc, radii=0.75,
                                          show_labels=show))
        depth = [c for c in candidates if getattr(c, "source", "filter") == "depth"]
        if depth:  # the extended method's depth proposals, each with its verifier probability
            self._dirty.add(f"{CCD}/{o}/proposals")
            pb, pl, pc = candidate_boxes(depth)
            self.rec.log(f"{CCD}/{o}/proposals", rr.Boxes2D(
                array=pb, array_format=rr.Box2DFormat.XYWH,
                labels=[t.replace("candidate", "depth proposal", 1) for t in pl], colors=pc,
                radii=0.5, show_labels=False))
        self.rec.log(f"{CCD}/{o}/detections", rr.Boxes2D(
            array=db, array_format=rr.Box2DFormat.XYWH, labels=dl, colors=[_DET_RGB],
            radii=1.5, show_labels=True, draw_order=30.0))
        if object_name in self._last:  # the query's final weights, one point per frame
            weights, lk = self._last.pop(object_name)
            self._at(self._frame, None)
            self._stats("plots", o, weights, lk)
            checked = [c.verifier_score for c in candidates
                       if getattr(c, "verifier_score", None) is not None]
            if checked:  # the extended method's evidence beside the three weights
                self.rec.log(f"plots/verifier/{o}/best", rr.Scalars(float(max(checked))))

    def on_track_step(self, *, object_name: str, frame_index: int, particles_xy: np.ndarray,
                      likelihoods: np.ndarray, box_xywh: tuple[float, float, float, float] | None,
                      weights: dict[str, float], lost: bool) -> None:
        """One track step; filed at the frame of a preceding ``begin_query`` for this object
        (the sequence's frame index) when there was one, else at the tracker's own index."""
        if self._pending == object_name:
            frame_index = self._frame
        self._pending = None
        if not self.keeps(frame_index):
            return
        o = self._see(object_name)
        self._at(frame_index, None)
        lk = np.asarray(likelihoods, np.float64).ravel()
        self._particles(f"{CCD}/{o}/particles", particles_xy, lk)
        self._dirty.add(f"{CCD}/{o}/track")
        boxes = np.zeros((0, 4)) if box_xywh is None else np.asarray(box_xywh, float).reshape(1, 4)
        self.rec.log(f"{CCD}/{o}/track", rr.Boxes2D(
            array=boxes, array_format=rr.Box2DFormat.XYWH, labels=[object_name] * len(boxes),
            colors=[_TRACK_RGB], radii=1.5, show_labels=True, draw_order=30.0))
        self._stats("plots", o, weights, lk)
        self.rec.log(f"plots/lost/{o}", rr.Scalars(1.0 if lost else 0.0))
        # a re-detection inside the next step reports before that step: file it there
        self._object, self._frame = object_name, int(frame_index) + 1
        self._active = self.keeps(self._frame)

    def log_world(self, desc: WorldDesc) -> int:
        """Log the fixed room of a ``scenes.description.WorldDesc`` (static, once)."""
        return log_world(self.rec, desc)

    def send_blueprint(self, *, objects: Sequence[str] | None = None,
                       play_state: str | None = None, follow_heads: Sequence[str] = (),
                       follow_eye=None) -> None:
        """Send the default layout (objects: one probability-map tab each; default: those
        seen so far; play_state: ``paused`` / ``playing`` / ``following``; follow_heads:
        the heads of a follow episode, ``recording.episode``, which add the Follow tab;
        follow_eye: its 3D view's (position, look target), metres)."""
        names = list(objects) if objects is not None else list(self.objects)
        self.rec.send_blueprint(build_blueprint([_part(n) for n in names],
                                                templates=[_part(n) for n in self._templates],
                                                play_state=play_state,
                                                follow_heads=follow_heads,
                                                follow_eye=follow_eye))
