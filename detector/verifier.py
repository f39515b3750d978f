"""The ``extended`` method's verifier: which object a candidate box shows, from cues the
paper's three histograms leave out.

A box becomes one descriptor (``describe``), made of cue blocks (``CUES``):

- ``grey``: the box's grey structure, its print, edges and outline, in two blocks that the
  light level cancels from:
  - a histogram of oriented gradients (``hog``) of its grey image resized to 32 x 32: 8-px
    cells, 9 unsigned orientations, 2 x 2-cell blocks each normalised (L2-Hys);
  - local binary patterns (``lbp_codes``: the 8 neighbours at radius 1, rotation-invariant
    and uniform, 10 codes) of its grey image resized to 34 x 34, histogrammed in each
    quarter of the box: its fine texture, unchanged by any increasing map of the grey levels;
- ``colour``: the box's chromaticity relative to the frame's mean colour (grey world), as
  a coarse 6 x 6 histogram over [0, 1] and a fine 10 x 10 one over the range where object
  colours lie (``FINE_CHROMA``), its mean brightness against the frame's, and its colour
  layout (mean relative chromaticity and log brightness on a 3 x 3 grid): the colour as far
  as a cast lets it be told;
- ``shape``: metric shape from the registered depth, which no light changes: the box's
  width and height in metres at its median depth, the depth relief inside it on a 6 x 6 grid
  (metres from the median, over the box's metric size) and the share of valid depth;
- ``light``: what the whole frame's light is (log mean brightness, mean chromaticity), so
  the classifier can weigh the other cues by the light they were seen in.

An ensemble of small multilayer perceptrons (``Verifier``: each one ReLU hidden layer and a
softmax over the 18 objects and ``BACKGROUND``, trained from its own seed; their
probabilities averaged) maps a descriptor to class probabilities; a candidate of object o
scores p(o | box). It is trained by ``train`` (Adam on the cross-entropy, seeded), on
views the testbed renders (``pfmf.experiments.extended``). Its parameters are plain arrays
(``to_arrays`` / ``from_arrays``), stored beside the database (``DB.verifiers.npz``,
tied to the database's bytes).
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pfmf.errors import FileFormatError, InputError, UnknownNameError
from pfmf.fileio import atomic_write_bytes, file_digest, load_npz

BACKGROUND = "background"
"""The class of a box that shows no object of the database."""

HOG_SIZE = 32
"""Side in pixels the box's grey image is resized to for its gradients."""
GRID = 6
"""Cells per side of the depth relief and of the chromaticity histogram."""

HOG_CELL = 8
"""Side of a gradient cell, pixels of the resized box."""
HOG_BINS = 9
"""Unsigned orientation bins over 0-180 degrees."""
_CELLS = HOG_SIZE // HOG_CELL
_HOG_LEN = HOG_BINS * 4 * (_CELLS - 1) ** 2
LBP_SIZE = 34
"""Side in pixels the box's grey image is resized to for its local binary patterns (the
codes of its inner LBP_SIZE - 2 pixels per side, histogrammed per quadrant)."""
LBP_CODES = 10
"""Rotation-invariant uniform patterns of 8 neighbours: 0-8 neighbours at or above the
centre in one run, and every other pattern."""
FINE_CHROMA = (0.05, 0.65, 10)
"""The fine chromaticity histogram: (low, high, bins per side) of the relative r and g
chromaticity, values outside clipped into the edge bins."""
LAYOUT = 3
"""Cells per side of the colour layout."""
CUES: dict[str, int] = {
    "grey": _HOG_LEN + 4 * LBP_CODES,
    "colour": GRID * GRID + 1 + FINE_CHROMA[2] ** 2 + 3 * LAYOUT * LAYOUT,
    "shape": 3 + GRID * GRID,
    "light": 3}
"""Cue -> its descriptor length, in descriptor order."""
DESCRIPTOR_LEN = sum(CUES.values())


def cue_columns(cues: Sequence[str]) -> np.ndarray:
    """Indices of the descriptor columns of ``cues`` (unknown cue: error listing them)."""
    cols, start = [], 0
    for name, n in CUES.items():
        if name in cues:
            cols.extend(range(start, start + n))
        start += n
    for c in cues:
        if c not in CUES:
            raise UnknownNameError("verifier cue", c, CUES)
    return np.asarray(cols, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class FrameCues:
    """What ``describe`` needs of one frame, computed once for all its boxes."""

    grey: np.ndarray
    """(H, W) uint8 grey image."""
    chroma: np.ndarray
    """(H, W, 2) float32 r and g chromaticity of the colour divided by the frame's mean."""
    brightness: np.ndarray
    """(H, W) float32 channel sum over the frame's mean channel sum."""
    depth: np.ndarray
    """(H, W) float32 registered depth, metres (NaN invalid)."""
    fx: float
    """Horizontal focal length, pixels."""
    fy: float
    """Vertical focal length, pixels."""
    light: np.ndarray
    """(3,) log mean brightness and mean r, g chromaticity of the raw frame."""


def frame_cues(colour_bgr: np.ndarray, depth: np.ndarray, K: np.ndarray) -> FrameCues:
    """The per-frame part of the descriptors of ``colour_bgr`` (H, W, 3 uint8) with its
    registered ``depth`` (metres) and intrinsics ``K``."""
    c = colour_bgr.astype(np.float32)
    mean = c.reshape(-1, 3).mean(axis=0) + 1.0
    rel = c / mean
    total = rel.sum(axis=2) + 1e-3
    chroma = np.stack([rel[..., 2] / total, rel[..., 1] / total], axis=2)
    s = mean.sum()
    light = np.array([np.log(s / 3.0 / 255.0 + 1e-3), mean[2] / s, mean[1] / s], np.float32)
    return FrameCues(grey=cv2.cvtColor(colour_bgr, cv2.COLOR_BGR2GRAY), chroma=chroma,
                     brightness=(total / 3.0).astype(np.float32),
                     depth=np.asarray(depth, np.float32), fx=float(K[0, 0]), fy=float(K[1, 1]),
                     light=light)


def hog(grey: np.ndarray) -> np.ndarray:
    """(HOG_BINS * 4 * (cells - 1)^2,) float32 histogram of oriented gradients of a square
    ``grey`` image of side ``HOG_SIZE``: per ``HOG_CELL`` cell, the gradient magnitudes
    binned by unsigned orientation (split linearly between the two nearest bins); each 2 x 2
    block of cells (stride one cell) normalised to unit length, clipped at 0.2 and
    normalised again (Dalal and Triggs' L2-Hys)."""
    g = np.asarray(grey, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=1)
    mag, ang = cv2.cartToPolar(gx, gy, angleInDegrees=True)
    pos = (ang % 180.0) / (180.0 / HOG_BINS) - 0.5
    lo = np.floor(pos)
    frac = pos - lo
    lo = lo.astype(np.int64) % HOG_BINS
    hi = (lo + 1) % HOG_BINS
    rows, cols = np.indices(g.shape)
    cell = (rows // HOG_CELL) * _CELLS + cols // HOG_CELL
    n = _CELLS * _CELLS * HOG_BINS
    hist = (np.bincount((cell * HOG_BINS + lo).ravel(), (mag * (1 - frac)).ravel(), n)
            + np.bincount((cell * HOG_BINS + hi).ravel(), (mag * frac).ravel(), n))
    hist = hist.reshape(_CELLS, _CELLS, HOG_BINS)
    blocks = np.concatenate([hist[:-1, :-1], hist[:-1, 1:], hist[1:, :-1], hist[1:, 1:]],
                            axis=2).reshape(-1, 4 * HOG_BINS)
    blocks /= np.sqrt((blocks ** 2).sum(axis=1, keepdims=True)) + 1e-3
    blocks = np.minimum(blocks, 0.2)
    blocks /= np.sqrt((blocks ** 2).sum(axis=1, keepdims=True)) + 1e-3
    return blocks.ravel().astype(np.float32)


def lbp_codes(grey: np.ndarray) -> np.ndarray:
    """(H - 2, W - 2) int64 local binary pattern of each inner pixel of ``grey``: its 8
    neighbours at radius 1 that are at or above it, counted when they form one run around
    it (0-8, rotation-invariant uniform patterns), else 9 (Ojala et al.'s LBP riu2 at
    P = 8, R = 1)."""
    g = np.asarray(grey, np.float32)
    c = g[1:-1, 1:-1]
    h, w = c.shape
    ring = [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (1, 0)]
    bits = np.stack([g[dy:dy + h, dx:dx + w] >= c for dy, dx in ring]).astype(np.int8)
    changes = np.abs(bits - np.roll(bits, 1, axis=0)).sum(axis=0)
    return np.where(changes <= 2, bits.sum(axis=0), LBP_CODES - 1).astype(np.int64)


def lbp_histogram(grey: np.ndarray) -> np.ndarray:
    """(4 * LBP_CODES,) float32 share of each pattern (``lbp_codes``) in each quadrant of a
    square ``grey`` image of side ``LBP_SIZE``, quadrants row-major."""
    codes = lbp_codes(grey)
    half = codes.shape[0] // 2
    quad = (np.arange(codes.shape[0]) >= half)[:, None] * 2 + (
        np.arange(codes.shape[1]) >= half)[None, :]
    counts = np.bincount((quad * LBP_CODES + codes).ravel(), minlength=4 * LBP_CODES)
    return (counts / (half * half)).astype(np.float32)


def _clip_box(box, w: int, h: int) -> tuple[int, int, int, int]:
    x, y, bw, bh = (int(round(v)) for v in box)
    x0, y0 = min(max(x, 0), w - 1), min(max(y, 0), h - 1)
    x1, y1 = min(max(x + bw, x0 + 1), w), min(max(y + bh, y0 + 1), h)
    return x0, y0, x1, y1


def _histogram2d(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(len(edges) - 1)^2 float64 counts, row-major, of the points (x, y) in the square bins of
    ``edges``: ``np.histogram2d(x, y, bins=(edges, edges))[0].ravel()`` (its bin rule: each
    bin closed on the left, the last one closed on both sides; points outside dropped) without
    its general-purpose overhead."""
    n = len(edges) - 1
    i = np.searchsorted(edges, x, side="right")
    j = np.searchsorted(edges, y, side="right")
    i[x == edges[-1]] -= 1
    j[y == edges[-1]] -= 1
    inside = (i >= 1) & (i <= n) & (j >= 1) & (j <= n)
    return np.bincount((i[inside] - 1) * n + (j[inside] - 1), minlength=n * n).astype(np.float64)


def describe(cues: FrameCues, boxes_xywh) -> np.ndarray:
    """(N, DESCRIPTOR_LEN) float32 descriptors of ``boxes_xywh`` (N, 4) on one frame."""
    boxes = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
    h, w = cues.grey.shape
    out = np.empty((len(boxes), DESCRIPTOR_LEN), np.float32)
    edges = np.linspace(0.0, 1.0, GRID + 1)
    lo, hi, n = FINE_CHROMA
    fine = np.linspace(lo, hi, n + 1)
    for i, b in enumerate(boxes):
        x0, y0, x1, y1 = _clip_box(b, w, h)
        box_grey = cues.grey[y0:y1, x0:x1]
        grad = hog(cv2.resize(box_grey, (HOG_SIZE, HOG_SIZE), interpolation=cv2.INTER_AREA))
        texture = lbp_histogram(cv2.resize(box_grey, (LBP_SIZE, LBP_SIZE),
                                           interpolation=cv2.INTER_AREA))
        box_chroma = cues.chroma[y0:y1, x0:x1]
        ch = box_chroma.reshape(-1, 2)
        hist = _histogram2d(ch[:, 0], ch[:, 1], edges) / max(len(ch), 1)
        fine_ch = np.clip(ch, lo, hi)
        hist_fine = _histogram2d(fine_ch[:, 0], fine_ch[:, 1], fine) / max(len(ch), 1)
        box_bright = cues.brightness[y0:y1, x0:x1]
        bright = float(box_bright.mean())
        layout = cv2.resize(np.dstack([box_chroma, np.log1p(box_bright)]), (LAYOUT, LAYOUT),
                            interpolation=cv2.INTER_AREA).ravel()
        z = cues.depth[y0:y1, x0:x1]
        valid = np.isfinite(z) & (z > 0)
        share = float(valid.mean())
        zm = float(np.median(z[valid])) if valid.any() else 0.0
        wm, hm = (x1 - x0) * zm / cues.fx, (y1 - y0) * zm / cues.fy
        filled = np.where(valid, z, zm).astype(np.float32)
        relief = cv2.resize(filled, (GRID, GRID), interpolation=cv2.INTER_AREA) - zm
        relief = np.clip(relief / max(wm, hm, 0.02), -1.0, 1.0).ravel()
        out[i] = np.concatenate([grad, texture, hist, [np.log1p(bright)], hist_fine, layout,
                                 [wm, hm, share], relief, cues.light])
    return out


@dataclass(frozen=True, eq=False)
class Verifier:
    """A trained verifier: descriptor standardisation, an ensemble of perceptrons, its
    classes. A box's class probabilities are the mean of its members'."""

    classes: tuple[str, ...]
    """Class names: the objects, then ``BACKGROUND``."""
    cues: tuple[str, ...]
    """The cues (``CUES``) it reads."""
    mean: np.ndarray
    """(D,) descriptor mean over the training set (of its cues' columns)."""
    scale: np.ndarray
    """(D,) descriptor standard deviation (floored)."""
    w1: np.ndarray
    """(M, D, H) hidden weights of the M members."""
    b1: np.ndarray
    """(M, H) hidden biases."""
    w2: np.ndarray
    """(M, H, C) output weights."""
    b2: np.ndarray
    """(M, C) output biases."""
    recipe: str = ""
    """What it was trained from and how, as its trainer describes it (empty: not
    recorded)."""

    @property
    def members(self) -> int:
        """Perceptrons in the ensemble."""
        return int(self.w1.shape[0])

    def probabilities(self, descriptors: np.ndarray) -> np.ndarray:
        """(N, C) class probabilities of full descriptors (N, DESCRIPTOR_LEN)."""
        x = np.asarray(descriptors, np.float32)[:, cue_columns(self.cues)]
        x = (x - self.mean) / self.scale
        p = _forward(self._params(0), x)[1]
        for m in range(1, self.members):
            p += _forward(self._params(m), x)[1]
        return p / self.members

    def score(self, descriptors: np.ndarray, object_name: str) -> np.ndarray:
        """(N,) probability that each box shows ``object_name``."""
        if object_name not in self.classes:
            raise UnknownNameError("verifier class", object_name, self.classes)
        return self.probabilities(descriptors)[:, self.classes.index(object_name)]

    def _params(self, m: int):
        return self.w1[m], self.b1[m], self.w2[m], self.b2[m]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for ``np.savez`` (``from_arrays`` reads them back)."""
        return {"classes": np.array(self.classes, dtype=np.str_),
                "cues": np.array(self.cues, dtype=np.str_), "mean": self.mean,
                "scale": self.scale, "w1": self.w1, "b1": self.b1, "w2": self.w2, "b2": self.b2,
                "recipe": np.array(self.recipe, dtype=np.str_)}

    @staticmethod
    def from_arrays(arrays: Mapping[str, np.ndarray], *, source: str = "verifier") -> Verifier:
        """The verifier stored by ``to_arrays``; a missing or inconsistent array raises
        FileFormatError naming ``source`` and the field."""
        need = ("classes", "cues", "mean", "scale", "w1", "b1", "w2", "b2")
        for k in need:
            if k not in arrays:
                raise FileFormatError(source, "missing array", field=k)
        v = {k: np.asarray(arrays[k]) for k in need}
        cues = tuple(str(c) for c in v["cues"].tolist())
        d = len(cue_columns(cues))
        if v["b1"].ndim == 1:  # one perceptron stored alone: an ensemble of one
            v.update({k: v[k][None] for k in ("w1", "b1", "w2", "b2")})
        if v["b1"].ndim != 2:
            raise FileFormatError(source, f"shape {v['b1'].shape}, expected (members, hidden)",
                                  field="b1")
        m, hidden = v["b1"].shape
        c = len(v["classes"])
        shapes = {"mean": (d,), "scale": (d,), "w1": (m, d, hidden), "w2": (m, hidden, c),
                  "b2": (m, c)}
        for k, shape in shapes.items():
            if v[k].shape != shape:
                raise FileFormatError(source, f"shape {v[k].shape}, expected {shape}", field=k)
        recipe = np.asarray(arrays["recipe"]) if "recipe" in arrays else np.array("")
        if recipe.dtype.kind != "U" or recipe.ndim != 0:
            raise FileFormatError(source, "expected one text value", field="recipe")
        return Verifier(classes=tuple(str(c) for c in v["classes"].tolist()), cues=cues,
                        **{k: v[k].astype(np.float32) for k in need[2:]}, recipe=str(recipe))


def _forward(params, x):
    w1, b1, w2, b2 = params
    hid = np.maximum(x @ w1 + b1, 0.0)
    logits = hid @ w2 + b2
    logits -= logits.max(axis=1, keepdims=True)
    p = np.exp(logits)
    p /= p.sum(axis=1, keepdims=True)
    return hid, p


@dataclass(frozen=True)
class TrainingSettings:
    """How ``train`` fits the perceptrons."""

    hidden: int = 128
    """Hidden units."""
    epochs: int = 40
    """Passes over the training set."""
    batch: int = 256
    """Samples per step."""
    learning_rate: float = 2e-3
    """Adam step size."""
    weight_decay: float = 1e-4
    """L2 penalty on the weights."""
    background_weight: float = 0.5
    """Loss weight of a background sample against an object's (there are many more)."""
    input_noise: float = 0.0
    """Std of the Gaussian noise added to each standardised descriptor per step (0: none)."""
    dropout: float = 0.0
    """Share of hidden units dropped per step (in [0, 1))."""
    members: int = 1
    """Perceptrons in the ensemble, each trained from its own seed on the same samples."""

    def __post_init__(self):
        if (self.hidden < 1 or self.epochs < 1 or self.batch < 1 or self.members < 1
                or not self.learning_rate > 0):
            raise InputError(f"verifier training settings must be positive, got {self}")


@dataclass(frozen=True, eq=False)
class MemberTask:
    """One perceptron of an ensemble to fit (``fit_member``): standardised descriptors,
    class indices, sample weights and the random stream (seed, member)."""

    x: np.ndarray
    y: np.ndarray
    sample_w: np.ndarray
    n_classes: int
    seed: int
    member: int
    settings: TrainingSettings


def fit_member(task: MemberTask) -> list[np.ndarray]:
    """[w1, b1, w2, b2] of one member of an ensemble (a top-level function, so that a
    process pool can fit the members side by side)."""
    return _fit(task.x, task.y, task.sample_w, task.n_classes,
                np.random.default_rng([task.seed, task.member]), task.settings)


def train(descriptors: np.ndarray, labels: Sequence[str], classes: Sequence[str], *,
          cues: Sequence[str] = tuple(CUES), seed: int = 0,
          settings: TrainingSettings = TrainingSettings(),
          map_members: Callable[[Callable, list], Iterable] = map) -> Verifier:
    """Fit a ``Verifier`` of ``classes`` on descriptors (N, DESCRIPTOR_LEN) with their
    class ``labels`` (N,), reading only ``cues``: ``settings.members`` perceptrons, member
    m from the random stream (seed, m), fitted by ``map_members(fit_member, tasks)`` (which
    returns the results in the tasks' order; a process pool's map fits them side by side);
    the same inputs and seed give the same arrays."""
    classes = tuple(classes)
    index = {c: i for i, c in enumerate(classes)}
    unknown = sorted(set(labels) - set(index))
    if unknown:
        raise InputError(f"labels {unknown} are not among the classes {list(classes)}")
    x = np.asarray(descriptors, np.float32)[:, cue_columns(cues)]
    y = np.array([index[s] for s in labels], dtype=np.int64)
    if len(x) != len(y) or not len(x):
        raise InputError(f"need as many labels as descriptors (>0), got {len(y)} and {len(x)}")
    mean = x.mean(axis=0)
    scale = np.maximum(x.std(axis=0), 1e-3)
    x = (x - mean) / scale
    sample_w = np.where(y == index.get(BACKGROUND, -1), settings.background_weight, 1.0
                        ).astype(np.float32)
    members = list(map_members(fit_member, [
        MemberTask(x, y, sample_w, len(classes), int(seed), m, settings)
        for m in range(settings.members)]))
    w1, b1, w2, b2 = (np.stack([p[k] for p in members]) for k in range(4))
    return Verifier(classes=classes, cues=tuple(c for c in CUES if c in cues), mean=mean,
                    scale=scale, w1=w1, b1=b1, w2=w2, b2=b2)


def _fit(x: np.ndarray, y: np.ndarray, sample_w: np.ndarray, c: int,
         rng: np.random.Generator, settings: TrainingSettings) -> list[np.ndarray]:
    """One perceptron's [w1, b1, w2, b2] fitted by Adam on standardised ``x``."""
    d, h = x.shape[1], settings.hidden
    params = [rng.normal(0, np.sqrt(2.0 / d), (d, h)).astype(np.float32), np.zeros(h, np.float32),
              rng.normal(0, np.sqrt(1.0 / h), (h, c)).astype(np.float32), np.zeros(c, np.float32)]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    b1, b2, eps, step = 0.9, 0.999, 1e-8, 0
    for _ in range(settings.epochs):
        order = rng.permutation(len(x))
        for s in range(0, len(x), settings.batch):
            idx = order[s:s + settings.batch]
            xb, yb, wb = x[idx], y[idx], sample_w[idx]
            if settings.input_noise > 0:
                xb = xb + rng.normal(0, settings.input_noise, xb.shape).astype(np.float32)
            if settings.dropout > 0:
                keep = (rng.random(settings.hidden) >= settings.dropout) / (1 - settings.dropout)
                hid, p = _forward((params[0] * keep.astype(np.float32), params[1] * keep,
                                   params[2], params[3]), xb)
            else:
                hid, p = _forward(params, xb)
            g = p.copy()
            g[np.arange(len(idx)), yb] -= 1.0
            g *= (wb / wb.sum())[:, None]
            grads = [None, None, hid.T @ g, g.sum(axis=0)]
            gh = (g @ params[2].T) * (hid > 0)
            grads[0], grads[1] = xb.T @ gh, gh.sum(axis=0)
            grads[0] = grads[0] + settings.weight_decay * params[0]
            grads[2] = grads[2] + settings.weight_decay * params[2]
            step += 1
            for k, gk in enumerate(grads):
                m[k] = b1 * m[k] + (1 - b1) * gk
                v[k] = b2 * v[k] + (1 - b2) * gk * gk
                mh = m[k] / (1 - b1 ** step)
                vh = v[k] / (1 - b2 ** step)
                params[k] = (params[k] - settings.learning_rate * mh / (np.sqrt(vh) + eps)
                             ).astype(np.float32)
    return params


def verifiers_path(db_path) -> Path:
    """The file holding the verifiers of database ``DB.npz``: ``DB.verifiers.npz`` beside it."""
    p = Path(db_path)
    return p.with_name(p.stem + ".verifiers.npz")


def save_verifiers(db_path, verifiers: Mapping[str, Verifier]) -> Path:
    """Store ``verifiers`` (name -> Verifier) for database ``db_path`` in
    ``verifiers_path(db_path)``, beside those already there (a name stored is replaced), as
    plain arrays ``<name>/<array>`` with ``names`` and the database's ``database_sha256``:
    the database itself is not rewritten, and a verifier is never used with a database it
    was not trained for. Atomic."""
    db_path = Path(db_path)
    try:
        keep = dict(load_verifiers(db_path))
    except FileFormatError:
        keep = {}  # made for another database: replaced whole
    keep.update(verifiers)
    arrays = {"names": np.array(sorted(keep), dtype=np.str_),
              "database_sha256": np.array(file_digest(db_path))}
    for name, ver in keep.items():
        if not name or "/" in name:
            raise InputError(f"a verifier's name must be a plain name, got {name!r}")
        arrays.update({f"{name}/{k}": v for k, v in ver.to_arrays().items()})
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(verifiers_path(db_path), buf.getvalue())


def load_verifiers(db_path) -> dict[str, Verifier]:
    """Name -> Verifier stored for database ``db_path`` (empty when none is); a file made
    for another database, or malformed arrays, raise FileFormatError naming the file and
    the field."""
    path = verifiers_path(db_path)
    if not path.is_file():
        return {}
    with load_npz(path) as data:
        for key in ("names", "database_sha256"):
            if key not in data.files:
                raise FileFormatError(path, "missing array", field=key)
        if str(data["database_sha256"]) != file_digest(Path(db_path)):
            raise FileFormatError(path, f"made for another version of {db_path} (it was "
                                  "learnt or calibrated again since): train the verifiers "
                                  "again with pfmf learn --methods extended",
                                  field="database_sha256")
        names = data["names"]
        if names.dtype.kind != "U" or names.ndim != 1:
            raise FileFormatError(path, "expected a 1-D text array", field="names")
        out = {}
        for name in names.tolist():
            prefix = f"{name}/"
            arrays = {k[len(prefix):]: data[k] for k in data.files if k.startswith(prefix)}
            out[name] = Verifier.from_arrays(arrays, source=f"{path} {prefix}")
    return out
