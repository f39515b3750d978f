"""Peer trackers run on the same frames as ours, behind one interface.

Every peer has ``init(frame, box_xywh)`` and ``update(frame) -> box_xywh | None`` (None when
it reports the target lost). ``frame`` is a ``sim.frame.Frame`` (its ``colour`` is used) or a
(H, W, 3) uint8 BGR array. Boxes are (x, y, w, h) floats in pixels.

- ``camshift``: OpenCV CamShift on the back-projection of the hue histogram of the first box
  (pixels of too low saturation or value masked out, as in OpenCV's own sample).
- ``mil``: ``cv2.TrackerMIL`` (main wheel).
- ``csrt``, ``kcf``: only in the contrib build of OpenCV; skipped with a notice otherwise.

The follow loop's optional hook: a tracker with ``note_camera_motion(H)`` is told, before
each ``update``, the (3, 3) homography of the head's own rotation from the previous frame's
pixels to the next one's (``detector.ego_motion``; pixel centres at integers). The particle
filters hand it to their step; CamShift moves its search window's centre by it; MIL has no
state that can be moved from outside (``cv2.TrackerMIL``) and does without.

``ParticleFilterTracker`` puts the project's own tracker (``proposed``, and the colour-only
particle filter that is also a peer in the sweeps) behind the same interface.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
from pfmf.detector.config import preset, with_overrides
from pfmf.detector.ego_motion import apply_homography, check_homography
from pfmf.detector.track import Tracker

from pfmf.errors import InputError, UnknownNameError

Box = tuple[float, float, float, float]


class PeerTracker(Protocol):
    name: str

    def init(self, frame: object, box_xywh: Box) -> None: ...

    def update(self, frame: object) -> Box | None: ...


def colour_of(frame: object) -> np.ndarray:
    """(H, W, 3) uint8 BGR image of a Frame (its ``colour``) or of an array."""
    img = getattr(frame, "colour", frame)
    img = np.asarray(img)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InputError(
            f"peer trackers need a (H, W, 3) uint8 BGR image; got {img.dtype} {img.shape}"
        )
    return img


def _int_box(box_xywh: Box, width: int, height: int) -> tuple[int, int, int, int]:
    """Round a box to whole pixels, clipped to the image, at least 1 x 1."""
    x, y, w, h = (float(v) for v in box_xywh)
    if not all(np.isfinite([x, y, w, h])) or w <= 0 or h <= 0:
        raise InputError(f"box must be finite with w, h > 0; got {box_xywh}")
    x0 = int(np.clip(round(x), 0, width - 1))
    y0 = int(np.clip(round(y), 0, height - 1))
    x1 = int(np.clip(round(x + w), x0 + 1, width))
    y1 = int(np.clip(round(y + h), y0 + 1, height))
    return x0, y0, x1 - x0, y1 - y0


@dataclass(frozen=True)
class CamShiftConfig:
    """Parameters of the CamShift peer."""

    hue_bins: int = 16
    """Hue histogram bins over [0, 180)."""
    min_saturation: int = 60
    """Pixels below this saturation (0-255) are left out of the histogram."""
    min_value: int = 32
    """Pixels below this value (0-255) are left out of the histogram."""
    max_iterations: int = 10
    """Mean-shift iterations per frame."""
    epsilon_px: float = 1.0
    """Mean-shift convergence, pixels."""


class CamShiftPeer:
    """CamShift on the hue back-projection of the first box."""

    name = "camshift"

    def __init__(self, config: CamShiftConfig | None = None):
        self.config = config or CamShiftConfig()
        self._hist: np.ndarray | None = None
        self._window: tuple[int, int, int, int] | None = None

    def _mask(self, hsv: np.ndarray) -> np.ndarray:
        c = self.config
        return cv2.inRange(
            hsv, np.array((0, c.min_saturation, c.min_value), np.uint8),
            np.array((180, 255, 255), np.uint8),
        )

    def init(self, frame: object, box_xywh: Box) -> None:
        img = colour_of(frame)
        x, y, w, h = _int_box(box_xywh, img.shape[1], img.shape[0])
        hsv = cv2.cvtColor(img[y:y + h, x:x + w], cv2.COLOR_BGR2HSV)
        hist = cv2.calcHist([hsv], [0], self._mask(hsv), [self.config.hue_bins], [0, 180])
        self._hist = cv2.normalize(hist, None, 0, 255, cv2.NORM_MINMAX)
        self._window = (x, y, w, h)
        self._size = (img.shape[1], img.shape[0])

    def note_camera_motion(self, H) -> None:
        """Move the search window's centre by the camera's own motion ``H`` (a (3, 3)
        homography, previous frame's pixels to the next one's), size kept, kept inside the
        image."""
        if self._window is None:
            return
        x, y, w, h = self._window
        c = apply_homography(H, [[x + w / 2, y + h / 2]], offset=0.5)[0]
        W, Hh = self._size
        w, h = min(w, W), min(h, Hh)
        x = int(np.clip(round(c[0] - w / 2), 0, W - w))
        y = int(np.clip(round(c[1] - h / 2), 0, Hh - h))
        self._window = (x, y, w, h)

    def update(self, frame: object) -> Box | None:
        if self._hist is None or self._window is None:
            raise InputError("CamShiftPeer.update called before init")
        img = colour_of(frame)
        hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        back = cv2.calcBackProject([hsv], [0], self._hist, [0, 180], 1)
        back &= self._mask(hsv)
        if not back.any():
            return None  # nothing of the target's hue left (e.g. in the dark)
        c = self.config
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, c.max_iterations, c.epsilon_px)
        _, window = cv2.CamShift(back, self._window, crit)
        x, y, w, h = (int(v) for v in window)
        if w < 1 or h < 1:
            return None  # window collapsed: keep searching from the last good one
        self._window = (x, y, w, h)
        return float(x), float(y), float(w), float(h)


class OpenCVTrackerPeer:
    """A ``cv2.Tracker`` (MIL, CSRT, KCF) behind the peer interface.

    MIL draws its samples from a process-wide generator inside OpenCV that ``cv2.setRNGSeed``
    does not reach (measured): one sweep per process repeats exactly, but a second MIL run
    in the same process differs from the first."""

    def __init__(self, name: str, create: Callable[[], object]):
        self.name = name
        self._create = create
        self._tracker: object | None = None

    def init(self, frame: object, box_xywh: Box) -> None:
        img = colour_of(frame)
        self._tracker = self._create()
        self._tracker.init(img, _int_box(box_xywh, img.shape[1], img.shape[0]))

    def update(self, frame: object) -> Box | None:
        if self._tracker is None:
            raise InputError(f"{self.name} peer: update called before init")
        ok, box = self._tracker.update(colour_of(frame))
        if not ok or box[2] <= 0 or box[3] <= 0:
            return None
        return tuple(float(v) for v in box)


def _contrib_factory(kind: str) -> Callable[[], object] | None:
    """The contrib tracker constructor where this OpenCV build has it, else None."""
    for owner in (cv2, getattr(cv2, "legacy", None)):
        if owner is None:
            continue
        cls = getattr(owner, f"Tracker{kind}", None)
        if cls is not None and hasattr(cls, "create"):
            return cls.create
        fn = getattr(owner, f"Tracker{kind}_create", None)
        if fn is not None:
            return fn
    return None


PEER_NAMES = ("camshift", "mil", "csrt", "kcf")


def available_peers(
    names: tuple[str, ...] = PEER_NAMES,
) -> tuple[dict[str, Callable[[], PeerTracker]], list[str]]:
    """Factories of the peers this OpenCV build has, and a notice per peer skipped."""
    factories: dict[str, Callable[[], PeerTracker]] = {}
    notices: list[str] = []
    for name in names:
        if name == "camshift":
            factories[name] = CamShiftPeer
        elif name == "mil":
            factories[name] = lambda: OpenCVTrackerPeer("mil", cv2.TrackerMIL.create)
        elif name in ("csrt", "kcf"):
            create = _contrib_factory(name.upper())
            if create is None:
                notices.append(
                    f"peer {name!r} skipped: cv2.Tracker{name.upper()} is only in the contrib "
                    "build of OpenCV (pip install opencv-contrib-python-headless in place of "
                    "opencv-python-headless)"
                )
                continue
            factories[name] = lambda n=name, c=create: OpenCVTrackerPeer(n, c)
        else:
            raise UnknownNameError("peer tracker", name, PEER_NAMES)
    return factories, notices


class ParticleFilterTracker:
    """The project's tracker with a preset (``proposed`` or ``colour_only``), peer-shaped.

    ``last`` holds the latest ``detector.track.StepResult`` (weights, score, lost); it is
    also stepped on the frame it starts on (``steps_on_first_frame``), so its weights exist
    there. ``overrides``: dotted configuration fields changed from the preset
    (``detector.config.with_overrides``), e.g. the follow loop's ``--diffusion``; None: the
    preset as it is."""

    steps_on_first_frame = True

    def __init__(self, name: str, model, *, rng: np.random.Generator, observer=None,
                 overrides: dict | None = None):
        self.name = name
        self.overrides = dict(overrides) if overrides else None
        self.model = model
        self.rng = rng
        self.observer = observer
        self._tracker = None
        self.last = None
        self._camera_motion = None

    def init(self, frame, box_xywh) -> None:
        w, h = frame.size
        config = preset(self.name)
        if self.overrides:
            config = with_overrides(config, self.overrides)
        self._tracker = Tracker(self.model, box_xywh, config=config, rng=self.rng,
                                width=w, height=h, observer=self.observer)

    @property
    def tracker(self):
        """The ``detector.track.Tracker`` (None before ``init``), for a recording."""
        return self._tracker

    def note_camera_motion(self, H) -> None:
        """The camera's own motion (a (3, 3) homography, previous frame's pixels to the next
        one's) for the next ``update`` only (``detector.track.track_step``
        ``camera_motion``)."""
        self._camera_motion = check_homography(H)

    def update(self, frame):
        H, self._camera_motion = self._camera_motion, None
        self.last = self._tracker.step(frame, camera_motion=H)
        return None if self.last.box_xywh is None else tuple(float(v) for v in
                                                             self.last.box_xywh)
